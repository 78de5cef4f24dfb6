//! Scan geometry: polar ranges to points in scan order, validity, resolution, surface links and normals.

use crate::error::{CoreError, Result};

/// The valid points of one scan, in scan order, in the scan's own (sensor) frame.
#[derive(Clone, Debug)]
pub struct Scan {
    /// Valid points, in scan order.
    pub pts: Vec<[f64; 2]>,
    /// For each valid point, its row (beam index) in the input.
    pub rows: Vec<u32>,
    /// Number of input rows (beams), valid or not.
    pub n_rows: usize,
    /// Median distance between consecutive valid points (Zhang's data resolution D), metres; 0 if undefined.
    pub resolution: f64,
    /// Angular step between consecutive beams (radians, > 0), measured or given.
    pub angle_step: f64,
    /// Bearing of each valid point in (-pi, pi] (its beam angle for polar scans).
    pub bearing: Vec<f64>,
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let m = v.len() / 2;
    let (_, x, _) = v.select_nth_unstable_by(m, |a, b| a.total_cmp(b));
    *x
}

/// The beam geometry of a polar scanner, with each beam's direction computed once: `(sin, cos, bearing)`
/// of `angle_min + j * angle_increment`, bearing wrapped to (-pi, pi].
#[derive(Clone, Debug)]
pub struct PolarGeometry {
    pub angle_min: f64,
    pub angle_increment: f64,
    pub range_min: f64,
    pub range_max: f64,
    dirs: Vec<[f64; 3]>,
}

impl PolarGeometry {
    /// Checks the geometry (finite angles, non-zero increment, `range_max > range_min`).
    pub fn new(
        angle_min: f64,
        angle_increment: f64,
        range_min: f64,
        range_max: f64,
        n_beams: usize,
    ) -> Result<Self> {
        if !angle_min.is_finite() || !angle_increment.is_finite() || angle_increment == 0.0 {
            return Err(CoreError::Input(format!(
                "scan geometry: angle_min={angle_min} and angle_increment={angle_increment} must be finite, the increment non-zero"
            )));
        }
        if range_min.is_nan() || range_max.is_nan() || range_max <= range_min {
            return Err(CoreError::Input(format!(
                "scan geometry: range_max ({range_max}) must be greater than range_min ({range_min})"
            )));
        }
        let dirs = (0..n_beams)
            .map(|j| {
                let a = angle_min + angle_increment * j as f64;
                let (s, c) = a.sin_cos();
                [s, c, crate::se2::wrap_angle(a)]
            })
            .collect();
        Ok(PolarGeometry {
            angle_min,
            angle_increment,
            range_min,
            range_max,
            dirs,
        })
    }

    pub fn n_beams(&self) -> usize {
        self.dirs.len()
    }
}

impl Scan {
    /// Points given as (x, y) rows in scan order; rows with a non-finite coordinate are invalid.
    pub fn from_xy(xy: &[[f64; 2]]) -> Scan {
        let mut pts = Vec::with_capacity(xy.len());
        let mut rows = Vec::with_capacity(xy.len());
        for (i, p) in xy.iter().enumerate() {
            if p[0].is_finite() && p[1].is_finite() {
                pts.push(*p);
                rows.push(i as u32);
            }
        }
        // bearings once; the angular step is the median per-row bearing difference of consecutive valid
        // points (a point at the origin has no bearing and is left out)
        let bearing: Vec<f64> = pts.iter().map(|p| p[1].atan2(p[0])).collect();
        let mut steps: Vec<f64> = Vec::with_capacity(pts.len());
        for k in 1..pts.len() {
            let (a, b) = (pts[k - 1], pts[k]);
            if a[0] == 0.0 && a[1] == 0.0 || b[0] == 0.0 && b[1] == 0.0 {
                continue;
            }
            let da = crate::se2::wrap_angle(bearing[k] - bearing[k - 1]).abs();
            let dr = (rows[k] - rows[k - 1]) as f64;
            steps.push(da / dr);
        }
        let step = median(&mut steps);
        let mut s = Scan {
            pts,
            rows,
            n_rows: xy.len(),
            resolution: 0.0,
            angle_step: step,
            bearing,
        };
        s.resolution = s.compute_resolution();
        s
    }

    /// As [`Scan::from_xy`] for a scan matched only as the data of a match, never prepared as a model
    /// ([`crate::icp::Model`]): the same points, rows and resolution, without the bearings and the angular
    /// step, which only a model's surfaces and search index read (`bearing` is empty, `angle_step` 0). A
    /// match from it equals the match from `from_xy` bit for bit, at a fraction of the conversion's cost.
    pub fn data_from_xy(xy: &[[f64; 2]]) -> Scan {
        let mut pts = Vec::with_capacity(xy.len());
        let mut rows = Vec::with_capacity(xy.len());
        for (i, p) in xy.iter().enumerate() {
            if p[0].is_finite() && p[1].is_finite() {
                pts.push(*p);
                rows.push(i as u32);
            }
        }
        let mut s = Scan {
            pts,
            rows,
            n_rows: xy.len(),
            resolution: 0.0,
            angle_step: 0.0,
            bearing: Vec::new(),
        };
        s.resolution = s.compute_resolution();
        s
    }

    /// Polar ranges: beam `j` at angle `angle_min + j * angle_increment`. A range that is NaN, infinite,
    /// `<= range_min` or `>= range_max` is invalid and never used.
    pub fn from_polar(
        ranges: &[f64],
        angle_min: f64,
        angle_increment: f64,
        range_min: f64,
        range_max: f64,
    ) -> Result<Scan> {
        let g = PolarGeometry::new(
            angle_min,
            angle_increment,
            range_min,
            range_max,
            ranges.len(),
        )?;
        Ok(Scan::from_polar_with(ranges, &g))
    }

    /// As [`Scan::from_polar`] with the beam directions computed once for a whole log (identical points).
    /// Beams beyond the geometry's count are invalid.
    pub fn from_polar_with(ranges: &[f64], g: &PolarGeometry) -> Scan {
        let n = ranges.len().min(g.dirs.len());
        let mut pts = Vec::with_capacity(n);
        let mut rows = Vec::with_capacity(n);
        let mut bearing = Vec::with_capacity(n);
        for (j, (&r, d)) in ranges[..n].iter().zip(&g.dirs[..n]).enumerate() {
            if r.is_finite() && r > g.range_min && r < g.range_max {
                pts.push([r * d[1], r * d[0]]);
                rows.push(j as u32);
                bearing.push(d[2]);
            }
        }
        let mut s = Scan {
            pts,
            rows,
            n_rows: ranges.len(),
            resolution: 0.0,
            angle_step: g.angle_increment.abs(),
            bearing,
        };
        s.resolution = s.compute_resolution();
        s
    }

    /// The points reordered sweep by sweep for a scanner of `sweeps` interleaved sweeps: all beams with
    /// `row % sweeps == 0` in order, then those with `row % sweeps == 1`, ...; consecutive points of one
    /// sweep are then neighbours. Resolution and angle step stay those of the whole scan.
    pub fn by_sweep_into(&self, sweeps: usize, out: &mut Scan) {
        let s = sweeps.max(1);
        out.pts.clear();
        out.rows.clear();
        out.bearing.clear();
        for r in 0..s {
            for (k, &row) in self.rows.iter().enumerate() {
                if row as usize % s == r {
                    out.pts.push(self.pts[k]);
                    out.rows.push(row);
                    out.bearing.push(self.bearing[k]);
                }
            }
        }
        (out.n_rows, out.resolution, out.angle_step) =
            (self.n_rows, self.resolution, self.angle_step);
    }

    fn compute_resolution(&self) -> f64 {
        let mut d: Vec<f64> = self
            .pts
            .windows(2)
            .map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt())
            .collect();
        median(&mut d)
    }

    #[inline]
    pub fn len(&self) -> usize {
        self.pts.len()
    }

    #[inline]
    pub fn is_empty(&self) -> bool {
        self.pts.is_empty()
    }
}

/// Surface structure of a model scan: which consecutive points lie on the same surface, and unit normals.
#[derive(Clone, Debug)]
pub struct Surfaces {
    /// `link[k]`: points k and k+1 are on the same surface (their gap is below the jump threshold).
    pub link: Vec<bool>,
    /// Unit normal at each point (NaN when the point has no neighbour on its surface), pointing to the sensor.
    pub normals: Vec<[f64; 2]>,
    /// Length of the longest linked segment (m), 0 without links.
    pub max_link: f64,
    /// scratch: the centred scatter sums (xx, xy, yy) of each point's window
    scatter: Vec<[f64; 3]>,
}

/// The jump threshold between consecutive points `a` and `b` of adjacent beams:
/// `max(gap_min, gap_ratio * r * angle_step)`, i.e. a multiple of the spacing a surface seen head-on would give
/// at that range. Across more than `gap_holes` beams without a return it is `gap_min` alone
/// (`Surfaces::rebuild_swept`).
#[inline]
pub fn gap_limit(a: [f64; 2], angle_step: f64, gap_min: f64, gap_ratio: f64) -> f64 {
    let r = (a[0] * a[0] + a[1] * a[1]).sqrt();
    gap_min.max(gap_ratio * r * angle_step)
}

impl Surfaces {
    pub fn new(
        scan: &Scan,
        gap_min: f64,
        gap_ratio: f64,
        gap_holes: usize,
        window: usize,
    ) -> Surfaces {
        Self::new_swept(scan, gap_min, gap_ratio, gap_holes, window, 1)
    }

    /// As `new` for a scanner of `sweeps` interleaved sweeps, the points ordered sweep by sweep (see
    /// [`Scan::by_sweep_into`]): points of different sweeps are never linked, and the head-on spacing of one
    /// sweep is `sweeps` beam steps.
    pub fn new_swept(
        scan: &Scan,
        gap_min: f64,
        gap_ratio: f64,
        gap_holes: usize,
        window: usize,
        sweeps: usize,
    ) -> Surfaces {
        let mut s = Surfaces {
            link: Vec::new(),
            normals: Vec::new(),
            max_link: 0.0,
            scatter: Vec::new(),
        };
        s.rebuild_swept(scan, gap_min, gap_ratio, gap_holes, window, sweeps);
        s
    }

    /// Surfaces given by their parts (e.g. several scans' surfaces laid end to end, each cut from the next:
    /// [`crate::localmap`]). `link` and `normals` must have one entry per point.
    pub fn from_parts(link: Vec<bool>, normals: Vec<[f64; 2]>, max_link: f64) -> Surfaces {
        Surfaces {
            link,
            normals,
            max_link,
            scatter: Vec::new(),
        }
    }

    /// As `new`, in place: the buffers of a previous scan are reused (a whole log allocates once).
    pub fn rebuild(
        &mut self,
        scan: &Scan,
        gap_min: f64,
        gap_ratio: f64,
        gap_holes: usize,
        window: usize,
    ) {
        self.rebuild_swept(scan, gap_min, gap_ratio, gap_holes, window, 1)
    }

    /// As `new_swept`, in place.
    pub fn rebuild_swept(
        &mut self,
        scan: &Scan,
        gap_min: f64,
        gap_ratio: f64,
        gap_holes: usize,
        window: usize,
        sweeps: usize,
    ) {
        let sweeps = sweeps.max(1);
        let n = scan.len();
        let p = &scan.pts;
        let link = &mut self.link;
        link.clear();
        link.resize(n, false);
        let mut max_link2 = 0.0f64;
        // squared form of gap_limit (no square roots): max(gap_min^2, (gap_ratio * angle_step)^2 * r^2)
        let step = if sweeps > 1 {
            scan.angle_step * sweeps as f64
        } else {
            scan.angle_step
        };
        let (g2, k2) = (gap_min * gap_min, (gap_ratio * step).powi(2));
        let rows = &scan.rows;
        for k in 0..n.saturating_sub(1) {
            let d2 = (p[k + 1][0] - p[k][0]).powi(2) + (p[k + 1][1] - p[k][1]).powi(2);
            let r2 = (p[k][0] * p[k][0] + p[k][1] * p[k][1])
                .max(p[k + 1][0] * p[k + 1][0] + p[k + 1][1] * p[k + 1][1]);
            // the incidence allowance holds across at most gap_holes beams of the sweep without a return: a
            // beam between the two points that returned nothing passed where a surface joining them would be
            // (the two walls of a corridor at the end of the range), so across longer holes only gap_min links
            let near =
                rows[k + 1] as usize <= rows[k] as usize + sweeps * gap_holes.saturating_add(1);
            let lim2 = if near { g2.max(k2 * r2) } else { g2 };
            link[k] = d2 <= lim2
                && (sweeps == 1 || rows[k] as usize % sweeps == rows[k + 1] as usize % sweeps);
            if link[k] {
                max_link2 = max_link2.max(d2);
            }
        }
        // two passes: the window sums (data-dependent window lengths, branchy) into a buffer, then the
        // eigenvectors, a straight arithmetic loop whose square roots and divisions overlap across points
        let scatter = &mut self.scatter;
        scatter.clear();
        scatter.resize(n, [f64::NAN; 3]);
        for k in 0..n {
            // grow the window along linked neighbours only
            let mut lo = k;
            while lo > 0 && k - lo < window && link[lo - 1] {
                lo -= 1;
            }
            let mut hi = k;
            while hi + 1 < n && hi - k < window && link[hi] {
                hi += 1;
            }
            if hi == lo {
                continue;
            }
            // scatter matrix of the window in one pass, relative to the point itself (no cancellation)
            let m = (hi - lo + 1) as f64;
            let (mut sx, mut sy, mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for q in &p[lo..=hi] {
                let (dx, dy) = (q[0] - p[k][0], q[1] - p[k][1]);
                sx += dx;
                sy += dy;
                sxx += dx * dx;
                sxy += dx * dy;
                syy += dy * dy;
            }
            let (cx, cy) = (sx / m, sy / m);
            scatter[k] = [sxx - m * cx * cx, sxy - m * cx * cy, syy - m * cy * cy];
        }
        let normals = &mut self.normals;
        normals.clear();
        normals.resize(n, [f64::NAN, f64::NAN]);
        for ((nk, sc), pk) in normals.iter_mut().zip(scatter.iter()).zip(p.iter()) {
            let [sxx, sxy, syy] = *sc;
            // minor eigenvector of the 2x2 scatter matrix, without trigonometry
            let half = 0.5 * (sxx - syy);
            let lmin = 0.5 * (sxx + syy) - (half * half + sxy * sxy).sqrt();
            let (ax, ay) = (sxy, lmin - sxx);
            let (bx, by) = (lmin - syy, sxy);
            let (vx, vy) = if ax * ax + ay * ay >= bx * bx + by * by {
                (ax, ay)
            } else {
                (bx, by)
            };
            let l = (vx * vx + vy * vy).sqrt();
            let nrm = [vx / l, vy / l];
            // point the normal towards the sensor; the eigenvector's sign is arbitrary, so a branch on it
            // mispredicts about every other point, and late (after the square root and division)
            let away = nrm[0] * pk[0] + nrm[1] * pk[1] > 0.0;
            let oriented = std::hint::select_unpredictable(away, [-nrm[0], -nrm[1]], nrm);
            // no neighbour on its surface (NaN sums) or a degenerate window: NaN, as documented
            *nk = std::hint::select_unpredictable(l > 0.0, oriented, [f64::NAN, f64::NAN]);
        }
        self.max_link = max_link2.sqrt();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polar_validity() {
        let r = [1.0, f64::NAN, 0.05, 30.0, f64::INFINITY, 2.0];
        let s = Scan::from_polar(&r, 0.0, 0.1, 0.1, 30.0).unwrap();
        assert_eq!(s.rows, vec![0, 5]);
        assert!((s.pts[1][0] - 2.0 * 0.5f64.cos()).abs() < 1e-12);
        assert!(Scan::from_polar(&r, 0.0, 0.0, 0.1, 30.0).is_err());
        assert!(Scan::from_polar(&r, 0.0, 0.1, 3.0, 1.0).is_err());
    }

    #[test]
    fn wall_normals_and_jumps() {
        // a wall y = 2 seen from the origin, then a jump to a wall y = 5
        let mut xy = Vec::new();
        for j in 0..20 {
            xy.push([-1.0 + 0.1 * j as f64, 2.0]);
        }
        for j in 0..20 {
            xy.push([1.5 + 0.1 * j as f64, 5.0]);
        }
        let s = Scan::from_xy(&xy);
        let surf = Surfaces::new(&s, 0.2, 3.0, 1000, 2);
        assert!(surf.link[0] && !surf.link[19] && surf.link[20]);
        for k in 0..40 {
            let n = surf.normals[k];
            assert!(
                (n[0]).abs() < 1e-9 && (n[1] + 1.0).abs() < 1e-9,
                "{k}: {n:?}"
            );
        }
        assert!((s.resolution - 0.1).abs() < 1e-9);
    }

    #[test]
    fn no_incidence_allowance_across_long_holes() {
        // the two walls of a 2.2 m corridor seen to 20 m: the 8 beams down the corridor return nothing, and the
        // last point on one wall and the first on the other (2.2 m apart, within 9 head-on spacings of
        // 0.35 m) are not one surface unless holes that long are allowed
        let step = 1f64.to_radians();
        let r = 20.0;
        let mut ranges = vec![f64::NAN; 10];
        ranges[0] = r;
        ranges[9] = r;
        let s = Scan::from_polar(&ranges, 0.0, step, 0.1, 80.0).unwrap();
        let gap =
            ((s.pts[1][0] - s.pts[0][0]).powi(2) + (s.pts[1][1] - s.pts[0][1]).powi(2)).sqrt();
        assert!(gap < 9.0 * r * step, "{gap}");
        assert!(!Surfaces::new(&s, 0.1, 9.0, 1, 2).link[0]);
        assert!(!Surfaces::new(&s, 0.1, 9.0, 7, 2).link[0]);
        assert!(Surfaces::new(&s, 0.1, 9.0, 8, 2).link[0]);
        // adjacent beams, one 2.2 m farther than the other (a wall at about 84 degrees of incidence): linked
        let s = Scan::from_polar(&[r, r + 2.2], 0.0, step, 0.1, 80.0).unwrap();
        assert!(Surfaces::new(&s, 0.1, 9.0, 0, 2).link[0]);
        // the same slanted wall with one dropout: linked when single holes are allowed, else not
        let s = Scan::from_polar(&[r, f64::NAN, r + 2.2], 0.0, step, 0.1, 80.0).unwrap();
        assert!(Surfaces::new(&s, 0.1, 9.0, 1, 2).link[0]);
        assert!(!Surfaces::new(&s, 0.1, 9.0, 0, 2).link[0]);
        // a small gap across a hole stays within gap_min and is always linked
        let s = Scan::from_polar(&[1.5, f64::NAN, f64::NAN, 1.5], 0.0, step, 0.1, 80.0).unwrap();
        assert!(Surfaces::new(&s, 0.1, 9.0, 0, 2).link[0]);
    }
}
