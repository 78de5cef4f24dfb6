//! Why the ICP loop stopped and what it recorded (docs/algorithms.md 3.7, 3.8): the termination reasons
//! [`Reason`] with their names [`REASONS`], the per-iteration record [`IterRecord`] and the column names
//! of the per-iteration table.

use crate::se2::Pose2;

/// Why the loop stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reason {
    Converged,
    MaxIterations,
    TooFewCorrespondences,
    Oscillation,
    Diverged,
    /// The loop settled, but the geometry does not fix the pose: the normal matrix's condition number is
    /// above `max_condition` (e.g. all points identical or on one line).
    Degenerate,
}

impl Reason {
    /// Every reason, in the enum's order.
    pub const ALL: [Reason; 6] = [
        Reason::Converged,
        Reason::MaxIterations,
        Reason::TooFewCorrespondences,
        Reason::Oscillation,
        Reason::Diverged,
        Reason::Degenerate,
    ];

    pub const fn name(&self) -> &'static str {
        match self {
            Reason::Converged => "converged",
            Reason::MaxIterations => "max_iterations",
            Reason::TooFewCorrespondences => "too_few_correspondences",
            Reason::Oscillation => "oscillation",
            Reason::Diverged => "diverged",
            Reason::Degenerate => "degenerate",
        }
    }
}

/// One iteration of the loop, as recorded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IterRecord {
    /// 1-based.
    pub iteration: u32,
    /// Data points with an association (for interp/plicp: whose model segment is on one surface).
    pub n_candidates: u32,
    /// Pairs the threshold kept.
    pub n_valid: u32,
    /// The threshold used for the weights of this iteration (m).
    pub dmax: f64,
    /// Mean and median distance of the kept pairs before the step (m).
    pub mean_dist: f64,
    pub median_dist: f64,
    /// The pose change of this iteration (new minus old, model frame; dtheta wrapped).
    pub step: Pose2,
    /// The pose after this iteration.
    pub pose: Pose2,
}
/// The names of the stop reasons (`Reason::ALL`), in the termination enum's order.
pub const REASONS: [&str; 6] = {
    let mut out = [""; 6];
    let mut i = 0;
    while i < Reason::ALL.len() {
        out[i] = Reason::ALL[i].name();
        i += 1;
    }
    out
};

/// The columns of the per-iteration table (`IterRecord`s joined to their pair by `pair`), in order.
pub const ITERATION_COLUMNS: [&str; 13] = [
    "pair",
    "iteration",
    "n_candidates",
    "n_valid",
    "dmax",
    "mean_dist",
    "median_dist",
    "step_dx",
    "step_dy",
    "step_dtheta",
    "x",
    "y",
    "theta",
];
