//! Profiling helper (for `perf record`): odometry over a text file of scans, one line per scan
//! `gx gy gtheta r1 .. rB` (initial guess of the scan in the previous one's frame, then ranges over 180
//! degrees from -90; 0 = no return). Prints the time per pair, the cost of preparing a model scan and
//! how often the nearest-neighbour cache answered. Usage: `profile_odometry FILE VARIANT [REPEATS]`,
//! environment `NN=angular|kdtree|grid|brute` chooses the search, `MAXIT=K` caps the iterations (with 1, the
//! time per pair is the fixed part: model, first association from an empty cache, final diagnostics).
use std::hint::black_box;
use std::time::Instant;

use navscope_core::{
    match_scans, odometry, IcpParams, Model, NnIndex, NnMethod, Pose2, Scan, Surfaces, Variant,
    Workspace,
};

/// The measured work, kept out of line so that an instruction counter can be limited to it
/// (`valgrind --tool=callgrind --toggle-collect='profile_odometry::run*'`).
#[inline(never)]
fn run(
    scans: &[Scan],
    variant: Variant,
    params: &IcpParams,
    guesses: &[Pose2],
) -> navscope_core::Odometry {
    odometry(scans, variant, params, Some(guesses))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!("usage: profile_odometry FILE VARIANT [REPEATS]");
        std::process::exit(2);
    }
    let text = std::fs::read_to_string(&args[1]).expect("readable file");
    let variant = Variant::parse(&args[2]).expect("variant");
    let repeats: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    let mut scans = Vec::new();
    let mut guesses = Vec::new();
    for line in text.lines() {
        let v: Vec<f64> = line
            .split_whitespace()
            .filter_map(|t| t.parse().ok())
            .collect();
        if v.len() < 4 {
            continue;
        }
        guesses.push(Pose2::new(v[0], v[1], v[2]));
        let r = &v[3..];
        let inc = std::f64::consts::PI / r.len() as f64;
        scans.push(
            Scan::from_polar(r, -std::f64::consts::FRAC_PI_2, inc, 0.01, 40.0).expect("scan"),
        );
    }
    if scans.len() < 2 {
        eprintln!("need at least two scans");
        std::process::exit(2);
    }
    let mut params = IcpParams::default();
    if let Ok(m) = std::env::var("MAXIT") {
        params.max_iterations = m.parse().expect("int");
    }
    if let Ok(m) = std::env::var("NN") {
        params.nn_search = NnMethod::parse(&m).expect("method");
    }
    let t0 = Instant::now();
    let mut iters = 0u64;
    for _ in 0..repeats {
        let o = run(&scans, variant, &params, &guesses[1..]);
        iters += o.results.iter().map(|r| r.iterations as u64).sum::<u64>();
    }
    let pairs = ((scans.len() - 1) * repeats).max(1);
    println!(
        "{} pairs, {:.1} us/pair, {:.2} iterations/pair",
        pairs,
        t0.elapsed().as_secs_f64() * 1e6 / pairs as f64,
        iters as f64 / pairs as f64
    );
    let per_scan = |t: Instant| t.elapsed().as_secs_f64() * 1e6 / scans.len() as f64;
    let tb = Instant::now();
    for s in &scans {
        black_box(Model::new(s.clone(), &params));
    }
    let model_us = per_scan(tb);
    let tb = Instant::now();
    for s in &scans {
        black_box(Surfaces::new(
            s,
            params.gap_min,
            params.gap_ratio,
            params.gap_holes,
            params.normal_window,
        ));
    }
    let surf_us = per_scan(tb);
    let tb = Instant::now();
    for s in &scans {
        black_box(NnIndex::build_with_bearings(
            &s.pts,
            Some(&s.bearing),
            params.nn_search,
        ));
    }
    println!(
        "model preparation {model_us:.1} us/scan (surfaces {surf_us:.1}, index {:.1})",
        per_scan(tb)
    );
    let mut ws = Workspace::new();
    for k in 1..scans.len() {
        let model = Model::new(scans[k - 1].clone(), &params);
        match_scans(&scans[k], &model, variant, &params, guesses[k], &mut ws);
    }
    println!(
        "nearest-neighbour cache: {} answers, {} full searches",
        ws.cache_hits, ws.searches
    );
}
