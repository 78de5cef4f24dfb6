//! Zhang's (1994) adaptive distance threshold (docs/algorithms.md 3.5, where its three refinements of the published rule are stated).

/// One update of the rule.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ZhangUpdate {
    /// The new threshold Dmax(I).
    pub dmax: f64,
    /// Mean and (population) standard deviation of the distances kept by Dmax(I-1).
    pub mu: f64,
    pub sigma: f64,
    /// Which branch set Dmax(I): 1 (mu < D: mu + 3 sigma), 2 (mu < 3D: mu + 2 sigma), 3 (mu < 6D: mu + sigma),
    /// 4 (otherwise: xi, the valley after the histogram peak).
    pub branch: u8,
    /// How many distances Dmax(I-1) kept.
    pub n_kept: usize,
}

/// The valley after the peak of the histogram of `d` (`bins` bins from min to max): the lower edge of the
/// first bin after the peak whose count is at most `ratio` times the peak count; the maximum when none is.
pub fn xi_valley(d: &[f64], bins: usize, ratio: f64) -> f64 {
    xi_valley_of(d.iter().copied(), bins, ratio, &mut Vec::new())
}

/// `xi_valley` of the values `d` yields, counting in `count` (a reusable buffer).
fn xi_valley_of<I: Iterator<Item = f64> + Clone>(
    d: I,
    bins: usize,
    ratio: f64,
    count: &mut Vec<usize>,
) -> f64 {
    let (mut lo, mut hi, mut any) = (f64::INFINITY, f64::NEG_INFINITY, false);
    for x in d.clone() {
        lo = lo.min(x);
        hi = hi.max(x);
        any = true;
    }
    if !any {
        return 0.0;
    }
    if hi.is_nan() || lo.is_nan() || hi <= lo {
        return hi;
    }
    let w = (hi - lo) / bins as f64;
    count.clear();
    count.resize(bins, 0);
    for x in d {
        let b = (((x - lo) / w) as usize).min(bins - 1);
        count[b] += 1;
    }
    let mut peak = 0;
    for b in 1..bins {
        if count[b] > count[peak] {
            peak = b;
        }
    }
    let limit = ratio * count[peak] as f64;
    for (b, &c) in count.iter().enumerate().skip(peak + 1) {
        if c as f64 <= limit {
            return lo + b as f64 * w;
        }
    }
    hi
}

/// Zhang's rule: keep `d <= dmax_prev`, take their mean and standard deviation, and choose Dmax(I) by
/// comparing the mean with the data resolution `res` (D). `None` when no distance passes `dmax_prev`.
pub fn zhang_update(
    d: &[f64],
    dmax_prev: f64,
    res: f64,
    xi_bins: usize,
    xi_ratio: f64,
) -> Option<ZhangUpdate> {
    zhang_update_with(d, dmax_prev, res, xi_bins, xi_ratio, &mut Vec::new())
}

/// As [`zhang_update`], with a reusable buffer for the histogram (no allocation once it is large enough).
pub fn zhang_update_with(
    d: &[f64],
    dmax_prev: f64,
    res: f64,
    xi_bins: usize,
    xi_ratio: f64,
    count: &mut Vec<usize>,
) -> Option<ZhangUpdate> {
    // sums without data-dependent branches (adding +0.0 for a rejected distance leaves a sum unchanged)
    let (mut n, mut s) = (0usize, 0.0);
    for &x in d {
        let keep = x <= dmax_prev;
        n += keep as usize;
        s += if keep { x } else { 0.0 };
    }
    if n == 0 {
        return None;
    }
    let mu = s / n as f64;
    let mut v = 0.0;
    for &x in d {
        let keep = x <= dmax_prev;
        v += if keep { (x - mu) * (x - mu) } else { 0.0 };
    }
    let sigma = (v / n as f64).sqrt();
    let (dmax, branch) = if mu < res {
        (mu + 3.0 * sigma, 1)
    } else if mu < 3.0 * res {
        (mu + 2.0 * sigma, 2)
    } else if mu < 6.0 * res {
        (mu + sigma, 3)
    } else {
        (
            xi_valley_of(
                d.iter().copied().filter(|&x| x <= dmax_prev),
                xi_bins,
                xi_ratio,
                count,
            ),
            4,
        )
    };
    Some(ZhangUpdate {
        dmax,
        mu,
        sigma,
        branch,
        n_kept: n,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    // Hand-computed cases, one per branch (D = 0.1).
    #[test]
    fn branch1_mu_below_d() {
        // kept {0.02, 0.04, 0.06} (0.5 > dmax_prev 0.3 is dropped): mu = 0.04, sigma = sqrt(8e-4/3)
        let u = zhang_update(&[0.02, 0.04, 0.06, 0.5], 0.3, 0.1, 16, 0.6).unwrap();
        let sigma = (0.0008f64 / 3.0).sqrt();
        assert_eq!(u.branch, 1);
        assert_eq!(u.n_kept, 3);
        assert!((u.mu - 0.04).abs() < 1e-15);
        assert!((u.sigma - sigma).abs() < 1e-15);
        assert!((u.dmax - (0.04 + 3.0 * sigma)).abs() < 1e-15);
    }

    #[test]
    fn branch2_mu_below_3d() {
        // {0.1, 0.3}: mu = 0.2, sigma = 0.1 -> 0.2 + 0.2 = 0.4
        let u = zhang_update(&[0.1, 0.3], 1.0, 0.1, 16, 0.6).unwrap();
        assert_eq!(u.branch, 2);
        assert!((u.dmax - 0.4).abs() < 1e-15);
    }

    #[test]
    fn branch3_mu_below_6d() {
        // {0.3, 0.5}: mu = 0.4, sigma = 0.1 -> 0.5
        let u = zhang_update(&[0.3, 0.5, 2.0], 1.0, 0.1, 16, 0.6).unwrap();
        assert_eq!(u.branch, 3);
        assert!((u.dmax - 0.5).abs() < 1e-15);
    }

    #[test]
    fn branch4_valley() {
        // 4 bins over [0.6, 1.4] of width 0.2: counts [3, 1, 0, 1]; the peak is bin 0, the first bin after
        // it with count <= 0.6 * 3 is bin 1, xi = 0.6 + 0.2 = 0.8. mu = 0.84 >= 6 D = 0.6.
        let d = [0.6, 0.65, 0.7, 0.85, 1.4];
        let u = zhang_update(&d, 2.0, 0.1, 4, 0.6).unwrap();
        assert_eq!(u.branch, 4);
        assert!((u.mu - 0.84).abs() < 1e-12);
        assert!((u.dmax - 0.8).abs() < 1e-12, "{}", u.dmax);
    }

    #[test]
    fn nothing_kept() {
        assert!(zhang_update(&[1.0, 2.0], 0.5, 0.1, 16, 0.6).is_none());
    }
}
