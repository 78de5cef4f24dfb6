//! The correspondences the matcher made, recorded on request (docs/algorithms.md 3.8): the pairs each
//! iteration's solve used and those of the final association at the returned pose (the diagnostics' pairs),
//! as the core made them, so that a study of a pair (the report's drill-down, `navscope analyze`) shows the
//! matcher's own association rather than an imitation of it.

use super::associate::{dot, sub};
use super::Workspace;
use crate::params::Association;
use crate::scan::Scan;

/// Which correspondences a match records (none by default: recording costs a copy of every kept pair).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Record {
    #[default]
    None,
    /// The final association at the returned pose, with the final threshold.
    Final,
    /// Each iteration's pairs as well as the final ones.
    Iterations,
}

impl Record {
    /// Every mode, in the enum's order.
    pub const ALL: [Record; 3] = [Record::None, Record::Final, Record::Iterations];

    pub const fn name(&self) -> &'static str {
        match self {
            Record::None => "none",
            Record::Final => "final",
            Record::Iterations => "iterations",
        }
    }

    /// The mode of a name (`none`, `final`, `iterations`).
    pub fn parse(s: &str) -> Option<Record> {
        Record::ALL.into_iter().find(|r| r.name() == s)
    }
}

/// One pair the matcher kept: a data point and its partner on the model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Correspondence {
    /// The 1-based iteration whose solve used the pair; 0 for the final association at the returned pose.
    pub iteration: u32,
    /// The data point's and the nearest model point's rows (beam indices) in their inputs.
    pub data_row: u32,
    pub model_row: u32,
    /// The point the pair pulls the data point towards, in the model frame (m): the nearest model point
    /// (`nn`), the closest point of the model polyline (`interp`), the foot of the perpendicular on the model
    /// line (`plicp`).
    pub target: [f64; 2],
    /// The pair's distance as the threshold judged it (m): point-to-point, or point-to-line for `plicp`.
    pub dist: f64,
}

/// The columns of a correspondence table, in order.
pub const CORRESPONDENCE_COLUMNS: [&str; 6] = [
    "iteration",
    "data_row",
    "model_row",
    "target_x",
    "target_y",
    "dist",
];

/// Append the pairs of the workspace's current association that the threshold `dmax` keeps, labelled
/// `iteration`, when the workspace records that kind of association.
pub(super) fn record_pairs(
    ws: &mut Workspace,
    data: &Scan,
    model: &Scan,
    assoc: Association,
    iteration: u32,
    dmax: f64,
) {
    let wanted = match ws.record {
        Record::None => false,
        Record::Final => iteration == 0,
        Record::Iterations => true,
    };
    if !wanted {
        return;
    }
    for (i, cr) in ws.corr.iter().enumerate() {
        if !(cr.ok && cr.d <= dmax) {
            continue;
        }
        let target = if assoc == Association::Plicp {
            // the foot of the perpendicular from the moved data point on the line through `target`
            let p = ws.tp[i];
            let s = dot(cr.normal, sub(p, cr.target));
            [p[0] - s * cr.normal[0], p[1] - s * cr.normal[1]]
        } else {
            cr.target
        };
        ws.pairs.push(Correspondence {
            iteration,
            data_row: data.rows[i],
            model_row: model.rows[cr.j as usize],
            target,
            dist: cr.d,
        });
    }
}
