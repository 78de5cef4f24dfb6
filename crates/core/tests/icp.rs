//! Matcher-level tests: exact recovery on the model's own points, agreement of the search methods,
//! failure reasons, degenerate geometry, odometry.

use navscope_core::{
    match_scans, odometry, IcpParams, Model, NnMethod, Pose2, Reason, Scan, Variant, Workspace,
};
use proptest::prelude::*;

const VARIANTS: [&str; 5] = ["nn-at", "nn-dist", "interp-at", "interp-dist", "plicp-at"];

/// Ray-cast a polygonal room (list of segments) from `pose`, `n` beams over `fov` centred ahead.
fn raycast(segs: &[[f64; 4]], pose: Pose2, n: usize, fov: f64) -> Vec<f64> {
    (0..n)
        .map(|j| {
            let a = -fov / 2.0 + fov * j as f64 / (n - 1) as f64 + pose.theta;
            let d = [a.cos(), a.sin()];
            let mut best = f64::INFINITY;
            for s in segs {
                let e = [s[2] - s[0], s[3] - s[1]];
                let w = [s[0] - pose.x, s[1] - pose.y];
                let den = d[0] * (-e[1]) - d[1] * (-e[0]);
                if den.abs() < 1e-12 {
                    continue;
                }
                let t = (w[0] * (-e[1]) - w[1] * (-e[0])) / den;
                let u = (d[0] * w[1] - d[1] * w[0]) / den;
                if t > 0.0 && (0.0..=1.0).contains(&u) {
                    best = best.min(t);
                }
            }
            best
        })
        .collect()
}

fn room() -> Vec<[f64; 4]> {
    // 8 x 5 room with a box and an oblique wall piece
    let poly = |p: &[[f64; 2]]| -> Vec<[f64; 4]> {
        (0..p.len())
            .map(|k| {
                [
                    p[k][0],
                    p[k][1],
                    p[(k + 1) % p.len()][0],
                    p[(k + 1) % p.len()][1],
                ]
            })
            .collect()
    };
    let mut s = poly(&[[0.0, 0.0], [8.0, 0.0], [8.0, 5.0], [0.0, 5.0]]);
    s.extend(poly(&[[5.0, 1.0], [6.0, 1.0], [6.0, 2.0], [5.0, 2.0]]));
    s.push([1.0, 4.0, 2.5, 3.2]);
    s
}

fn tight(max_iterations: usize) -> IcpParams {
    IcpParams {
        max_iterations,
        eps_t: 1e-13,
        eps_theta: 1e-13,
        ..IcpParams::default()
    }
}

fn own_points_moved(v: &str, motion: Pose2) -> (Pose2, MatchOut) {
    let ranges = raycast(
        &room(),
        Pose2::new(2.5, 2.0, 0.3),
        361,
        2.0 * std::f64::consts::PI * 359.0 / 360.0,
    );
    let model = Scan::from_polar(
        &ranges,
        -std::f64::consts::PI * 359.0 / 360.0,
        std::f64::consts::PI / 180.0,
        0.0,
        100.0,
    )
    .unwrap();
    // data = model points moved by the inverse, so that `motion` maps data onto model
    let inv = motion.inverse();
    let data_xy: Vec<[f64; 2]> = model.pts.iter().map(|p| inv.apply(*p)).collect();
    let data = Scan::from_xy(&data_xy);
    let p = tight(3000);
    let m = Model::new(model, &p);
    let mut ws = Workspace::new();
    let r = match_scans(
        &data,
        &m,
        Variant::parse(v).unwrap(),
        &p,
        Pose2::IDENTITY,
        &mut ws,
    );
    (
        motion,
        MatchOut {
            pose: r.pose,
            reason: r.reason,
            n_valid: r.n_valid,
            n_points: r.n_points,
        },
    )
}

struct MatchOut {
    pose: Pose2,
    reason: Reason,
    n_valid: u32,
    n_points: u32,
}

#[test]
fn every_variant_recovers_a_known_transform_on_its_own_points() {
    for v in VARIANTS {
        let (want, got) = own_points_moved(v, Pose2::new(0.03, -0.02, 0.01));
        let e = (got.pose.x - want.x)
            .abs()
            .max((got.pose.y - want.y).abs())
            .max((got.pose.theta - want.theta).abs());
        assert!(e < 1e-9, "{v}: error {e:e}, reason {:?}", got.reason);
        assert_eq!(got.reason, Reason::Converged, "{v}");
        // Zhang's rule keeps mu + 3 sigma of the rounding-level distances: nearly all pairs
        assert!(
            got.n_valid as f64 >= 0.95 * got.n_points as f64,
            "{v}: {} of {}",
            got.n_valid,
            got.n_points
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn recovery_within_the_basin(x in -0.03f64..0.03, y in -0.03f64..0.03, th in -0.01f64..0.01) {
        for v in VARIANTS {
            let (want, got) = own_points_moved(v, Pose2::new(x, y, th));
            let e = (got.pose.x - want.x).abs().max((got.pose.y - want.y).abs()).max((got.pose.theta - want.theta).abs());
            prop_assert!(e < 1e-9, "{} error {:e} reason {:?}", v, e, got.reason);
        }
    }
}

#[test]
fn search_methods_give_the_same_match() {
    let segs = room();
    let a = raycast(
        &segs,
        Pose2::new(2.0, 2.5, 0.0),
        271,
        1.5 * std::f64::consts::PI,
    );
    let b = raycast(
        &segs,
        Pose2::new(2.15, 2.45, 0.05),
        271,
        1.5 * std::f64::consts::PI,
    );
    let inc = 1.5 * std::f64::consts::PI / 270.0;
    let sa = Scan::from_polar(&a, -0.75 * std::f64::consts::PI, inc, 0.0, 30.0).unwrap();
    let sb = Scan::from_polar(&b, -0.75 * std::f64::consts::PI, inc, 0.0, 30.0).unwrap();
    for v in VARIANTS {
        let mut poses = Vec::new();
        for m in [
            NnMethod::Brute,
            NnMethod::Angular,
            NnMethod::KdTree,
            NnMethod::Grid,
        ] {
            let p = IcpParams {
                nn_search: m,
                ..IcpParams::default()
            };
            let model = Model::new(sa.clone(), &p);
            let r = match_scans(
                &sb,
                &model,
                Variant::parse(v).unwrap(),
                &p,
                Pose2::IDENTITY,
                &mut Workspace::new(),
            );
            poses.push((r.pose, r.iterations, r.n_valid));
        }
        for q in &poses[1..] {
            assert!(
                (q.0.x - poses[0].0.x).abs() < 1e-12
                    && (q.0.theta - poses[0].0.theta).abs() < 1e-12,
                "{v}"
            );
            assert_eq!((q.1, q.2), (poses[0].1, poses[0].2), "{v}");
        }
    }
}

#[test]
fn failures_have_a_reason_and_a_finite_pose() {
    let p = IcpParams::default();
    let empty = Scan::from_xy(&[]);
    let nan = Scan::from_xy(&[[f64::NAN, 1.0]; 50]);
    let two = Scan::from_xy(&[[1.0, 0.0], [1.0, 0.1]]);
    let ranges = raycast(
        &room(),
        Pose2::new(2.5, 2.0, 0.0),
        181,
        std::f64::consts::PI,
    );
    let good = Scan::from_polar(
        &ranges,
        -std::f64::consts::FRAC_PI_2,
        std::f64::consts::PI / 180.0,
        0.0,
        30.0,
    )
    .unwrap();
    for v in VARIANTS {
        let v = Variant::parse(v).unwrap();
        for (d, m) in [
            (&empty, &good),
            (&good, &empty),
            (&nan, &good),
            (&two, &good),
            (&good, &two),
        ] {
            let model = Model::new(m.clone(), &p);
            let r = match_scans(
                d,
                &model,
                v,
                &p,
                Pose2::new(0.1, 0.0, 0.0),
                &mut Workspace::new(),
            );
            assert_eq!(r.reason, Reason::TooFewCorrespondences);
            assert!(!r.converged && r.pose.is_finite());
        }
        // a guess far off: nothing within the gate, or a runaway estimate
        let model = Model::new(good.clone(), &p);
        let r = match_scans(
            &good,
            &model,
            v,
            &p,
            Pose2::new(50.0, 0.0, 0.0),
            &mut Workspace::new(),
        );
        assert!(!r.converged && r.pose.is_finite());
        assert!(
            matches!(r.reason, Reason::TooFewCorrespondences | Reason::Diverged),
            "{:?}",
            r.reason
        );
    }
}

#[test]
fn corridor_weak_direction_is_its_axis_and_round_room_is_rotation() {
    // a corridor along x, 2 m wide, 60 m long, seen from its middle
    let corridor = vec![[-30.0, -1.0, 30.0, -1.0], [-30.0, 1.0, 30.0, 1.0]];
    let fov = 1.5 * std::f64::consts::PI;
    let ranges = raycast(&corridor, Pose2::new(0.0, 0.0, 0.0), 541, fov);
    let s = Scan::from_polar(&ranges, -fov / 2.0, fov / 540.0, 0.0, 20.0).unwrap();
    // a round room, radius 4, seen off-centre
    let circle: Vec<[f64; 4]> = (0..720)
        .map(|k| {
            let (a, b) = (
                k as f64 * std::f64::consts::PI / 360.0,
                (k + 1) as f64 * std::f64::consts::PI / 360.0,
            );
            [4.0 * a.cos(), 4.0 * a.sin(), 4.0 * b.cos(), 4.0 * b.sin()]
        })
        .collect();
    let fov2 = 2.0 * std::f64::consts::PI * 359.0 / 360.0;
    let rr = raycast(&circle, Pose2::new(0.7, -0.4, 0.0), 360, fov2);
    let c = Scan::from_polar(&rr, -fov2 / 2.0, fov2 / 359.0, 0.0, 20.0).unwrap();
    for v in VARIANTS {
        let p = IcpParams::default();
        let model = Model::new(s.clone(), &p);
        let r = match_scans(
            &s,
            &model,
            Variant::parse(v).unwrap(),
            &p,
            Pose2::IDENTITY,
            &mut Workspace::new(),
        );
        assert!(r.weak[0].abs() > 0.99, "{v} corridor weak {:?}", r.weak);
        assert!(r.condition > 1e3, "{v} corridor condition {}", r.condition);
        let model = Model::new(c.clone(), &p);
        let r = match_scans(
            &c,
            &model,
            Variant::parse(v).unwrap(),
            &p,
            Pose2::IDENTITY,
            &mut Workspace::new(),
        );
        // unobservable: rotation about the room's centre c = (-0.7, 0.4) in the sensor frame, i.e.
        // t = theta (c_y, -c_x); in the scaled coordinates (x, y, L theta) the direction (0.4, 0.7, L)
        let e = [0.4, 0.7, r.char_len];
        let ne = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
        let cos = (r.weak[0] * e[0] + r.weak[1] * e[1] + r.weak[2] * e[2]).abs() / ne;
        assert!(cos > 0.999, "{v} round room weak {:?} vs {e:?}", r.weak);
        assert!(
            r.eigenvalues[0] < 1e-3 * r.eigenvalues[1],
            "{v} {:?}",
            r.eigenvalues
        );
    }
}

#[test]
fn odometry_composes_relative_poses() {
    let segs = room();
    let path = [
        Pose2::new(2.0, 2.0, 0.0),
        Pose2::new(2.1, 2.02, 0.02),
        Pose2::new(2.2, 2.05, 0.05),
    ];
    let fov = 1.5 * std::f64::consts::PI;
    let scans: Vec<Scan> = path
        .iter()
        .map(|p| {
            Scan::from_polar(
                &raycast(&segs, *p, 541, fov),
                -fov / 2.0,
                fov / 540.0,
                0.0,
                30.0,
            )
            .unwrap()
        })
        .collect();
    let o = odometry(
        &scans,
        Variant::parse("plicp-at").unwrap(),
        &IcpParams::default(),
        None,
    );
    assert_eq!(o.poses.len(), 3);
    let want = path[0].inverse().compose(&path[2]);
    let got = o.poses[2];
    assert!(
        (got.x - want.x).abs() < 2e-3
            && (got.y - want.y).abs() < 2e-3
            && (got.theta - want.theta).abs() < 1e-3
    );
    for r in &o.results {
        assert!(r.converged);
        for t in &r.trace {
            assert!(t.n_valid <= t.n_candidates && t.n_candidates <= r.n_points);
        }
    }
}
