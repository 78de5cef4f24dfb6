//! navscope-core: pure-Rust 2D laser scan matching (the ICP variants `nn`/`interp`/`plicp` x `at`/`dist`)
//! with per-iteration meta-data and per-match diagnostics, chained scan to scan or against a local map of
//! keyframes (`localmap`). No Python here: the bindings live in the
//! workspace root crate.

pub mod error;
pub mod icp;
pub mod linalg;
pub mod localmap;
pub mod nn;
pub mod odometry;
pub mod params;
pub mod reference;
pub mod scan;
pub mod se2;
pub mod threshold;

pub use error::{CoreError, Result};
pub use icp::{
    diagnostics_at, match_scans, match_scans_recorded, Correspondence, Hypothesis, IterRecord,
    MatchResult, Model, Reason, Record, Workspace, CORRESPONDENCE_COLUMNS, DIAGNOSTIC_COLUMNS,
    HYPOTHESES, ITERATION_COLUMNS, REASONS,
};
pub use localmap::{LocalMap, MapMatcher};
pub use nn::{NnIndex, NnMethod};
pub use odometry::{match_pair, match_pair_in, odometry, odometry_with, Odometry, StreamMatcher};
pub use params::{
    param, Association, GuessPolicy, IcpParams, InterpEnds, Kind, MapPolicy, ParamSpec, Threshold,
    Value, Variant, VariantDefault, EXTRA_VARIANTS, GUESS_POLICIES, INTERP_ENDS, MAP_POLICIES,
    NN_METHODS, PARAMETERS, VARIANTS, VARIANT_DEFAULTS,
};
pub use reference::{
    fit_shares, match_edges, neighbour_pairs, solve_graph, EdgeMatch, EdgeOptions, EdgeStatus,
    GraphEdge, GraphOptions, GraphSolution, EDGE_STATUSES,
};
pub use scan::{PolarGeometry, Scan, Surfaces};
pub use se2::{wrap_angle, Pose2};
pub use threshold::{xi_valley, zhang_update, ZhangUpdate};

pub fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}
