//! The robust guess policy (odometry that stalls, then jumps), interlaced scanners (segment neighbours from
//! one sweep), and the matcher's refusal to report a convergence it has not reached (degenerate and dense
//! point sets).

use std::f64::consts::PI;

use navscope_core::{
    match_scans, odometry, GuessPolicy, Hypothesis, IcpParams, Model, Pose2, Reason, Scan, Variant,
    Workspace,
};

// (proptest keeps failing cases in proptest-regressions/ beside the sources)
use proptest::prelude::*;

const VARIANTS: [&str; 5] = ["nn-at", "nn-dist", "interp-at", "interp-dist", "plicp-at"];

/// Ray-cast the segments from `pose`, beam j at `a0 + j * inc` (robot frame); `sweep_pose(j)` may move the
/// sensor for some beams (an interlaced scanner's later sweep).
fn cast(
    segs: &[[f64; 4]],
    n: usize,
    a0: f64,
    inc: f64,
    pose_of: impl Fn(usize) -> Pose2,
) -> Vec<f64> {
    (0..n)
        .map(|j| {
            let pose = pose_of(j);
            let a = a0 + inc * j as f64 + pose.theta;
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
    let mut s = poly(&[[0.0, 0.0], [9.0, 0.0], [9.0, 6.0], [0.0, 6.0]]);
    s.extend(poly(&[[5.0, 1.0], [6.0, 1.0], [6.0, 2.0], [5.0, 2.0]]));
    s.extend(poly(&[[2.0, 4.0], [2.6, 4.2], [2.4, 4.8]]));
    s.push([1.0, 1.0, 2.5, 0.4]);
    s
}

fn err(a: &Pose2, b: &Pose2) -> (f64, f64) {
    (
        ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt(),
        navscope_core::wrap_angle(a.theta - b.theta).abs(),
    )
}

/// A path of `n` poses turning at `w` rad per step while moving `v` m per step, and its 181-beam scans.
fn path_scans(n: usize, v: f64, w: f64) -> (Vec<Pose2>, Vec<Scan>) {
    let segs = room();
    let mut p = Pose2::new(3.0, 3.0, 0.2);
    let mut path = Vec::new();
    for _ in 0..n {
        path.push(p);
        p = p.compose(&Pose2::new(v, 0.0, w));
    }
    let inc = PI / 180.0;
    let scans = path
        .iter()
        .map(|q| {
            Scan::from_polar(
                &cast(&segs, 181, -PI / 2.0, inc, |_| *q),
                -PI / 2.0,
                inc,
                0.0,
                30.0,
            )
            .unwrap()
        })
        .collect();
    (path, scans)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(8))]
    /// Odometry that freezes for `stall` pairs, then releases the accumulated motion in one increment: with
    /// the robust policy every pair is recovered (the encoder policy starts the jump's pair far off).
    #[test]
    fn a_stall_then_jump_guess_is_recovered_from(
        v in 0.03f64..0.08, w in 0.05f64..0.1, stall in 3usize..6, at in 2usize..4,
    ) {
        let n = at + stall + 4;
        let (path, scans) = path_scans(n, v, w);
        let truth: Vec<Pose2> = path.windows(2).map(|p| p[0].inverse().compose(&p[1])).collect();
        let mut guesses = truth.clone();
        let mut acc = Pose2::IDENTITY;
        for g in guesses.iter_mut().skip(at).take(stall) {
            acc = acc.compose(g);
            *g = Pose2::IDENTITY;
        }
        // the release: everything missed plus this step's own motion
        guesses[at + stall] = acc.compose(&truth[at + stall]);
        let p = IcpParams { guess_policy: GuessPolicy::Robust, ..IcpParams::default() };
        let o = odometry(&scans, Variant::parse("plicp-at").unwrap(), &p, Some(&guesses));
        for (k, (r, t)) in o.results.iter().zip(&truth).enumerate() {
            let (et, er) = err(&r.pose, t);
            prop_assert!(r.converged, "pair {} reason {:?}", k, r.reason);
            prop_assert!(et < 5e-3 && er < 2e-3, "pair {}: error {:.4} m {:.5} rad, won {:?}", k, et, er, r.hypothesis);
        }
        // the jump disagrees with the prediction by more than the policy's bound: every hypothesis was matched
        let jump = &o.results[at + stall];
        prop_assert!(jump.spread_theta > p.hypothesis_theta || jump.spread_t > p.hypothesis_t);
        prop_assert!(jump.hypotheses >= 2, "{:?}", jump.hypotheses);
    }
}

/// Where the given guess and the prediction agree, one match is made (the policy's cost there is nil).
#[test]
fn agreeing_hypotheses_are_matched_once() {
    let (path, scans) = path_scans(6, 0.05, 0.03);
    let truth: Vec<Pose2> = path
        .windows(2)
        .map(|p| p[0].inverse().compose(&p[1]))
        .collect();
    let o = odometry(
        &scans,
        Variant::parse("plicp-at").unwrap(),
        &IcpParams::default(),
        Some(&truth),
    );
    for r in &o.results {
        assert_eq!((r.hypotheses, r.hypothesis), (1, Hypothesis::Given));
    }
    let enc = IcpParams {
        guess_policy: GuessPolicy::Encoder,
        ..IcpParams::default()
    };
    let e = odometry(
        &scans,
        Variant::parse("plicp-at").unwrap(),
        &enc,
        Some(&truth),
    );
    for (a, b) in o.results.iter().zip(&e.results) {
        assert_eq!(a.pose, b.pose);
    }
}

/// Scan of an interlaced scanner at `pose` moving by `motion` per second: the even beams at the pose, the
/// odd ones `offset` seconds later. 0.5-degree beams, as a SICK LMS.
fn interlaced(pose: Pose2, motion: Pose2, offset: f64) -> Scan {
    let later = pose.compose(&Pose2::new(
        motion.x * offset,
        motion.y * offset,
        motion.theta * offset,
    ));
    let inc = PI / 360.0;
    let r = cast(&room(), 361, -PI / 2.0, inc, |j| {
        if j % 2 == 1 {
            later
        } else {
            pose
        }
    });
    Scan::from_polar(&r, -PI / 2.0, inc, 0.0, 30.0).unwrap()
}

/// A pair of an interlaced scanner turning fast: matched with same-sweep neighbours, its rotation is
/// recovered to the accuracy of the same pair from a scanner that is not interlaced.
#[test]
fn an_interlaced_pair_is_recovered_as_well_as_a_plain_one() {
    let rate = Pose2::new(0.3, 0.0, 1.2); // m/s, rad/s
    let dt = 0.1;
    let p0 = Pose2::new(3.0, 2.5, 0.3);
    let p1 = p0.compose(&Pose2::new(rate.x * dt, 0.0, rate.theta * dt));
    let truth = p0.inverse().compose(&p1);
    let v = Variant::parse("plicp-at").unwrap();
    let solve = |a: &Scan, b: &Scan, sweeps: usize| {
        let p = IcpParams {
            sweeps,
            eps_t: 1e-6,
            eps_theta: 1e-6,
            ..IcpParams::default()
        };
        let m = Model::new(a.clone(), &p);
        let r = match_scans(b, &m, v, &p, Pose2::IDENTITY, &mut Workspace::new());
        eprintln!("sweeps {sweeps}: {:?} {:?} vs {truth:?}", r.reason, r.pose);
        (err(&r.pose, &truth), r.converged)
    };
    let (plain, ok) = solve(&interlaced(p0, rate, 0.0), &interlaced(p1, rate, 0.0), 1);
    assert!(ok);
    let (a, b) = (interlaced(p0, rate, 0.013), interlaced(p1, rate, 0.013));
    let (mixed, _) = solve(&a, &b, 1);
    let (swept, ok) = solve(&a, &b, 2);
    assert!(ok);
    // the rotation of an interlaced pair with same-sweep neighbours is as good as the plain pair's (the
    // odd sweep's own 15.6 mrad offset averages out between the two scans), and better than mixed segments
    assert!(
        swept.1 <= plain.1.max(2e-4) * 1.5,
        "swept {swept:?} plain {plain:?} mixed {mixed:?}"
    );
    assert!(swept.1 < mixed.1, "swept {swept:?} mixed {mixed:?}");
}

/// Identical or collinear points never converge: the geometry fixes no pose.
#[test]
fn degenerate_point_sets_are_never_converged() {
    let same = Scan::from_xy(&[[1.0, 2.0]; 200]);
    let line: Vec<[f64; 2]> = (0..200)
        .map(|k| [0.5 + 0.02 * k as f64, 1.0 + 0.01 * k as f64])
        .collect();
    let line = Scan::from_xy(&line);
    for v in VARIANTS {
        let p = IcpParams::default();
        for s in [&same, &line] {
            let m = Model::new(s.clone(), &p);
            let r = match_scans(
                s,
                &m,
                Variant::parse(v).unwrap(),
                &p,
                Pose2::new(0.01, 0.0, 0.0),
                &mut Workspace::new(),
            );
            assert!(!r.converged, "{v}: {:?} cond {}", r.reason, r.condition);
            assert!(
                matches!(r.reason, Reason::Degenerate | Reason::TooFewCorrespondences),
                "{v}: {:?}",
                r.reason
            );
            assert!(r.pose.is_finite());
        }
    }
}

fn ellipse(n: usize, shift: [f64; 2]) -> Scan {
    let pts: Vec<[f64; 2]> = (0..n)
        .map(|k| {
            let a = 2.0 * PI * k as f64 / n as f64;
            [3.0 * a.cos() + shift[0], 1.5 * a.sin() + shift[1]]
        })
        .collect();
    Scan::from_xy(&pts)
}

/// A dense ellipse (5 x 10^4 points, 0.3 mm apart) shifted by 1 cm: every variant recovers the shift, none
/// reports a convergence without moving (point-to-point slides slowly along a smooth curve and stops within
/// a few millimetres, as it does on any smooth surface).
#[test]
fn dense_point_sets_are_matched() {
    let n = 50_000;
    let model = ellipse(n, [0.0, 0.0]);
    let data = ellipse(n, [-0.01, 0.0]);
    for v in VARIANTS {
        let p = IcpParams::default();
        let m = Model::new(model.clone(), &p);
        let r = match_scans(
            &data,
            &m,
            Variant::parse(v).unwrap(),
            &p,
            Pose2::IDENTITY,
            &mut Workspace::new(),
        );
        assert!(r.converged, "{v}: {:?}", r.reason);
        let tol = if v.starts_with("nn") { 3e-3 } else { 1e-3 };
        assert!(
            (r.pose.x - 0.01).abs() < tol && r.pose.y.abs() < 1e-3 && r.pose.theta.abs() < 1e-3,
            "{v}: {:?}",
            r.pose
        );
        assert!(
            r.n_valid as f64 >= p.min_valid_ratio * n as f64,
            "{v}: {} valid",
            r.n_valid
        );
    }
}

/// 181 beams over 180 degrees cast from `pose`, each range perturbed by up to 5 mm (a fixed pattern).
fn noisy_scan(segs: &[[f64; 4]], pose: Pose2) -> Scan {
    let inc = PI / 180.0;
    let r: Vec<f64> = cast(segs, 181, -PI / 2.0, inc, |_| pose)
        .iter()
        .enumerate()
        .map(|(j, d)| d + 0.005 * (j as f64 * 12.9898).sin())
        .collect();
    Scan::from_polar(&r, -PI / 2.0, inc, 0.0, 30.0).unwrap()
}

fn polygon(n: usize, r: f64) -> Vec<[f64; 4]> {
    let p = |k: usize| {
        let a = 2.0 * PI * (k % n) as f64 / n as f64;
        [r * a.cos(), r * a.sin()]
    };
    (0..n)
        .map(|k| [p(k)[0], p(k)[1], p(k + 1)[0], p(k + 1)[1]])
        .collect()
}

/// A round room fixes no rotation about its centre: whatever the translation's condition, the rotation's
/// (`rotation_condition`) is far above `max_rotation_condition` and the match is never converged (`degenerate`
/// once it settles), from the centre
/// or off it. A room with corners converges; along a corridor the weak direction is a translation, so the
/// rotation's condition stays near 1 while the whole's is large.
#[test]
fn an_unobservable_rotation_is_degenerate() {
    let p = IcpParams::default();
    let step = Pose2::new(0.03, 0.0, 0.02);
    let corridor = vec![[-50.0, -1.0, 50.0, -1.0], [-50.0, 1.0, 50.0, 1.0]];
    let cases: [(&str, Vec<[f64; 4]>, Pose2, bool); 4] = [
        (
            "round, centre",
            polygon(360, 4.0),
            Pose2::new(0.1, 0.0, 0.3),
            true,
        ),
        (
            "round, off centre",
            polygon(360, 4.0),
            Pose2::new(0.0, -2.0, 0.0),
            true,
        ),
        ("room", room(), Pose2::new(3.0, 3.0, 0.2), false),
        ("corridor", corridor, Pose2::new(0.0, 0.0, 0.0), false),
    ];
    for v in VARIANTS {
        for (name, segs, at, rot_weak) in &cases {
            let a = noisy_scan(segs, *at);
            let b = noisy_scan(segs, at.compose(&step));
            let m = Model::new(a, &p);
            let r = match_scans(
                &b,
                &m,
                Variant::parse(v).unwrap(),
                &p,
                step,
                &mut Workspace::new(),
            );
            let (rc, c) = (r.rotation_condition, r.condition);
            assert!(
                rc <= c * (1.0 + 1e-9),
                "{v} {name}: rotation {rc} > whole {c}"
            );
            if *rot_weak {
                assert!(rc > p.max_rotation_condition, "{v} {name}: {rc}");
                // never converged: degenerate once settled (a loop the free rotation keeps from settling
                // ends at the cap instead)
                assert!(!r.converged, "{v} {name}: cond {c}, rot {rc}");
                assert!(
                    matches!(r.reason, Reason::Degenerate | Reason::MaxIterations),
                    "{v} {name}: {:?}",
                    r.reason
                );
            } else {
                assert!(rc < 20.0, "{v} {name}: rotation condition {rc} (whole {c})");
                assert_ne!(
                    r.reason,
                    Reason::Degenerate,
                    "{v} {name}: cond {c}, rot {rc}"
                );
            }
        }
    }
}
