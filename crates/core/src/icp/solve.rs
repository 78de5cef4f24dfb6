//! The closed-form solves of one ICP iteration (docs/algorithms.md 3.6): the weighted point-to-point fit
//! (`nn`, `interp`) and the exact minimiser of the point-to-line cost (`plicp`), over the pairs the
//! threshold keeps.

use super::associate::{dot, Corr};
use crate::scan::Scan;
use crate::se2::Pose2;

/// Weighted closed-form point-to-point fit (weights 0/1): the pose mapping `src` onto `dst`.
pub(super) fn solve_point_to_point(data: &Scan, corr: &[Corr], dmax: f64) -> Option<Pose2> {
    let (mut n, mut px, mut py, mut mx, mut my) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (i, c) in corr.iter().enumerate() {
        if c.ok && c.d <= dmax {
            let p = data.pts[i];
            n += 1.0;
            px += p[0];
            py += p[1];
            mx += c.target[0];
            my += c.target[1];
        }
    }
    if n < 2.0 {
        return None;
    }
    px /= n;
    py /= n;
    mx /= n;
    my /= n;
    let (mut sxx, mut sxy, mut syx, mut syy) = (0.0, 0.0, 0.0, 0.0);
    for (i, c) in corr.iter().enumerate() {
        if c.ok && c.d <= dmax {
            let p = data.pts[i];
            let (ax, ay) = (p[0] - px, p[1] - py);
            let (bx, by) = (c.target[0] - mx, c.target[1] - my);
            sxx += ax * bx;
            sxy += ax * by;
            syx += ay * bx;
            syy += ay * by;
        }
    }
    let theta = (sxy - syx).atan2(sxx + syy);
    let (s, co) = theta.sin_cos();
    Some(Pose2::new(
        mx - (co * px - s * py),
        my - (s * px + co * py),
        theta,
    ))
}

/// Exact minimiser of the point-to-line cost sum (n^T (R p' + t - q))^2 for fixed segments, over the
/// increment (t, phi) applied to the already transformed points p' (Censi 2008 solves the same constrained
/// quadratic with a Lagrange multiplier and a quartic). Here t is eliminated in closed form, which leaves
/// a trigonometric polynomial of degree 2 in phi on the unit circle; its global minimum is bracketed by
/// sampling and polished by Newton's method to machine precision.
pub(super) fn solve_point_to_line(tp: &[[f64; 2]], corr: &[Corr], dmax: f64) -> Option<Pose2> {
    let (mm, v) = point_to_line_sums(tp, corr, dmax)?;
    let red = Reduced::of(&mm, &v)?;
    let phi = red.minimum();
    Some(red.pose_at(phi))
}

/// The cost's quadratic form in x = (tx, ty, c, s): J(x) = x^T M x - 2 v^T x, over the pairs kept within
/// `dmax`; None with fewer than three.
#[allow(clippy::needless_range_loop)] // index loops over a 4x4 matrix read as the algebra does
fn point_to_line_sums(
    tp: &[[f64; 2]],
    corr: &[Corr],
    dmax: f64,
) -> Option<([[f64; 4]; 4], [f64; 4])> {
    let mut mm = [[0.0f64; 4]; 4];
    let mut v = [0.0f64; 4];
    let mut n = 0usize;
    for (i, c) in corr.iter().enumerate() {
        if !(c.ok && c.d <= dmax) {
            continue;
        }
        let p = tp[i];
        let nr = c.normal;
        let a = [
            nr[0],
            nr[1],
            nr[0] * p[0] + nr[1] * p[1],
            -nr[0] * p[1] + nr[1] * p[0],
        ];
        let b = dot(nr, c.target);
        for r in 0..4 {
            for k in r..4 {
                mm[r][k] += a[r] * a[k];
            }
            v[r] += b * a[r];
        }
        n += 1;
    }
    if n < 3 {
        return None;
    }
    for r in 0..4 {
        for k in 0..r {
            mm[r][k] = mm[k][r];
        }
    }
    Some((mm, v))
}

/// The cost with the translation eliminated: f(phi) = s00 c^2 + 2 s01 c s + s11 s^2 + h0 c + h1 s, and what
/// gives the translation back at a phi (A^-1 of the translation block, B, g1).
struct Reduced {
    s00: f64,
    s01: f64,
    s11: f64,
    h: [f64; 2],
    ai: [[f64; 2]; 2],
    b: [[f64; 2]; 2],
    g1: [f64; 2],
}

impl Reduced {
    /// A, B, D the blocks of M and g = -2 v; S = D - B^T A^-1 B, h = g2 - B^T A^-1 g1 (A ridged; None when it
    /// is not positive definite).
    #[allow(clippy::needless_range_loop)]
    fn of(mm: &[[f64; 4]; 4], v: &[f64; 4]) -> Option<Reduced> {
        let ridge = 1e-10 * (mm[0][0] + mm[1][1]).max(1e-300);
        let a = [[mm[0][0] + ridge, mm[0][1]], [mm[1][0], mm[1][1] + ridge]];
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        if det.is_nan() || det <= 0.0 {
            return None;
        }
        let ai = [
            [a[1][1] / det, -a[0][1] / det],
            [-a[1][0] / det, a[0][0] / det],
        ];
        let b = [[mm[0][2], mm[0][3]], [mm[1][2], mm[1][3]]];
        let d = [[mm[2][2], mm[2][3]], [mm[3][2], mm[3][3]]];
        let g1 = [-2.0 * v[0], -2.0 * v[1]];
        let g2 = [-2.0 * v[2], -2.0 * v[3]];
        let mut aib = [[0.0; 2]; 2];
        for r in 0..2 {
            for k in 0..2 {
                aib[r][k] = ai[r][0] * b[0][k] + ai[r][1] * b[1][k];
            }
        }
        let mut s = [[0.0; 2]; 2];
        for r in 0..2 {
            for k in 0..2 {
                s[r][k] = d[r][k] - (b[0][r] * aib[0][k] + b[1][r] * aib[1][k]);
            }
        }
        let aig1 = [
            ai[0][0] * g1[0] + ai[0][1] * g1[1],
            ai[1][0] * g1[0] + ai[1][1] * g1[1],
        ];
        let h = [
            g2[0] - (b[0][0] * aig1[0] + b[1][0] * aig1[1]),
            g2[1] - (b[0][1] * aig1[0] + b[1][1] * aig1[1]),
        ];
        Some(Reduced {
            s00: s[0][0],
            s01: 0.5 * (s[0][1] + s[1][0]),
            s11: s[1][1],
            h,
            ai,
            b,
            g1,
        })
    }

    #[inline]
    fn f(&self, c: f64, sn: f64) -> f64 {
        self.s00 * c * c
            + 2.0 * self.s01 * c * sn
            + self.s11 * sn * sn
            + self.h[0] * c
            + self.h[1] * sn
    }

    /// The global minimum over phi: bracketed by 48 samples (and phi = 0, usually the best start once the
    /// loop has started), polished by Newton's method, or by golden sections where the bracket is flat or not
    /// convex.
    fn minimum(&self) -> f64 {
        const NS: usize = 48;
        let mut best_k = 0;
        let mut best_f = f64::INFINITY;
        for k in 0..NS {
            let phi = -std::f64::consts::PI + 2.0 * std::f64::consts::PI * k as f64 / NS as f64;
            let (sn, c) = phi.sin_cos();
            let val = self.f(c, sn);
            if val < best_f {
                best_f = val;
                best_k = k;
            }
        }
        let step = 2.0 * std::f64::consts::PI / NS as f64;
        let mut phi = -std::f64::consts::PI + step * best_k as f64;
        if self.f(1.0, 0.0) <= best_f {
            phi = 0.0;
        }
        let (lo, hi) = (phi - step, phi + step);
        self.newton(phi, lo, hi)
            .unwrap_or_else(|| self.golden_section(lo, hi))
    }

    /// Newton's method from `phi` inside (lo, hi); None when it leaves the bracket, meets a non-positive
    /// curvature or does not settle in 30 steps.
    fn newton(&self, mut phi: f64, lo: f64, hi: f64) -> Option<f64> {
        let (s00, s01, s11, h) = (self.s00, self.s01, self.s11, self.h);
        for _ in 0..30 {
            let (sn, c) = phi.sin_cos();
            let (s2, c2) = (2.0 * sn * c, c * c - sn * sn);
            let d1 = (s11 - s00) * s2 + 2.0 * s01 * c2 - h[0] * sn + h[1] * c;
            let d2 = 2.0 * (s11 - s00) * c2 - 4.0 * s01 * s2 - h[0] * c - h[1] * sn;
            if d2.is_nan() || d2 <= 0.0 {
                return None;
            }
            let next = phi - d1 / d2;
            if !(next > lo && next < hi) {
                return None;
            }
            let done = (next - phi).abs() <= 1e-15 * (1.0 + phi.abs());
            phi = next;
            if done {
                return Some(phi);
            }
        }
        None
    }

    fn golden_section(&self, lo: f64, hi: f64) -> f64 {
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let (mut a, mut bb) = (lo, hi);
        let fv = |x: f64| {
            let (sn, c) = x.sin_cos();
            self.f(c, sn)
        };
        let mut x1 = bb - g * (bb - a);
        let mut x2 = a + g * (bb - a);
        let (mut f1, mut f2) = (fv(x1), fv(x2));
        for _ in 0..80 {
            if f1 <= f2 {
                bb = x2;
                x2 = x1;
                f2 = f1;
                x1 = bb - g * (bb - a);
                f1 = fv(x1);
            } else {
                a = x1;
                x1 = x2;
                f1 = f2;
                x2 = a + g * (bb - a);
                f2 = fv(x2);
            }
        }
        0.5 * (a + bb)
    }

    /// The increment at `phi`: the translation that minimises the cost for that rotation.
    fn pose_at(&self, phi: f64) -> Pose2 {
        let (ai, b, g1) = (&self.ai, &self.b, &self.g1);
        let (sn, c) = phi.sin_cos();
        let rhs = [
            b[0][0] * c + b[0][1] * sn + 0.5 * g1[0],
            b[1][0] * c + b[1][1] * sn + 0.5 * g1[1],
        ];
        let t = [
            -(ai[0][0] * rhs[0] + ai[0][1] * rhs[1]),
            -(ai[1][0] * rhs[0] + ai[1][1] * rhs[1]),
        ];
        Pose2::new(t[0], t[1], phi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_to_line_solve_is_the_exact_minimiser() {
        // points on three non-parallel lines, moved by a known increment: the solve returns it exactly
        let truth = Pose2::new(0.12, -0.07, 0.2);
        let lines = [
            ([0.0, 3.0], [1.0, 0.0]),
            ([4.0, 0.0], [0.0, 1.0]),
            ([-2.0, -2.0], [0.6, -0.8]),
        ];
        let mut tp = Vec::new();
        let mut corr = Vec::new();
        let inv = truth.inverse();
        for (q, dir) in lines {
            for k in -5..=5 {
                let m = [
                    q[0] + 0.3 * k as f64 * dir[0],
                    q[1] + 0.3 * k as f64 * dir[1],
                ];
                // the data point is the model point moved back, then slid along its line
                let p = inv.apply([m[0] + 0.05 * dir[0], m[1] + 0.05 * dir[1]]);
                tp.push(p);
                corr.push(Corr {
                    ok: true,
                    j: 0,
                    target: m,
                    normal: [-dir[1], dir[0]],
                    d: 0.0,
                });
            }
        }
        // exact up to the 1e-10 relative ridge on the translation (which the ICP loop, solving for ever
        // smaller increments, removes)
        let inc = solve_point_to_line(&tp, &corr, 1.0).unwrap();
        assert!(
            (inc.x - truth.x).abs() < 1e-9 && (inc.y - truth.y).abs() < 1e-9,
            "{inc:?}"
        );
        assert!((inc.theta - truth.theta).abs() < 1e-9);
    }
}
