//! Variants and parameters of the matcher. The Python package documents each parameter (pydantic); the
//! core checks the same bounds again so that no value can make it misbehave.

use crate::error::{CoreError, Result};
use crate::nn::NnMethod;

/// How a data point is paired with the model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Association {
    /// The nearest model point (point-to-point).
    Nn,
    /// The pseudo-point: the closest point of the model's polyline at the nearest model point (the
    /// projection onto each of its two segments along the scan, clamped to the segment, the nearer of the
    /// two), then the point-to-point closed form.
    Interp,
    /// Point-to-line metric (Censi's PLICP) with the same segment, solved exactly.
    Plicp,
}

/// How pairs are weighted (0 or 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Threshold {
    /// Zhang's adaptive rule.
    At,
    /// A static maximum distance.
    Dist,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Variant {
    pub assoc: Association,
    pub threshold: Threshold,
}

impl Variant {
    pub fn parse(s: &str) -> Result<Variant> {
        let (a, t) = s
            .split_once('-')
            .ok_or_else(|| CoreError::Param(format!("variant: unknown {s:?} (expected nn-at, nn-dist, interp-at, interp-dist, plicp-at)")))?;
        let assoc = match a {
            "nn" => Association::Nn,
            "interp" => Association::Interp,
            "plicp" => Association::Plicp,
            _ => {
                return Err(CoreError::Param(format!(
                    "variant: unknown association {a:?} in {s:?} (nn, interp, plicp)"
                )))
            }
        };
        let threshold = match t {
            "at" => Threshold::At,
            "dist" => Threshold::Dist,
            _ => {
                return Err(CoreError::Param(format!(
                    "variant: unknown threshold {t:?} in {s:?} (at, dist)"
                )))
            }
        };
        Ok(Variant { assoc, threshold })
    }

    pub fn name(&self) -> String {
        let a = match self.assoc {
            Association::Nn => "nn",
            Association::Interp => "interp",
            Association::Plicp => "plicp",
        };
        let t = match self.threshold {
            Threshold::At => "at",
            Threshold::Dist => "dist",
        };
        format!("{a}-{t}")
    }
}

/// Where the first guess of each pair of an odometry run comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GuessPolicy {
    /// The guesses given (e.g. encoder increments; zero motion when none are given).
    Encoder,
    /// The previous pair's estimate.
    ConstantVelocity,
    /// Zero motion.
    None,
    /// The given guess, and when it and the constant-velocity prediction differ by more than
    /// `hypothesis_t` / `hypothesis_theta`, also the prediction and zero motion; the best match is kept
    /// (see `odometry`).
    Robust,
}

impl GuessPolicy {
    pub fn parse(s: &str) -> Result<GuessPolicy> {
        Ok(match s {
            "encoder" => GuessPolicy::Encoder,
            "constant-velocity" => GuessPolicy::ConstantVelocity,
            "none" => GuessPolicy::None,
            "robust" => GuessPolicy::Robust,
            _ => {
                return Err(CoreError::Param(format!(
                "guess_policy: unknown {s:?} (expected robust, encoder, constant-velocity, none)"
            )))
            }
        })
    }

    pub fn name(&self) -> &'static str {
        match self {
            GuessPolicy::Encoder => "encoder",
            GuessPolicy::ConstantVelocity => "constant-velocity",
            GuessPolicy::None => "none",
            GuessPolicy::Robust => "robust",
        }
    }
}

/// All parameters of one match. See `python/navscope/config.py` for the documentation of each.
#[derive(Clone, Debug, PartialEq)]
pub struct IcpParams {
    pub max_iterations: usize,
    pub eps_t: f64,
    pub eps_theta: f64,
    pub dmax: f64,
    pub dmax0_factor: f64,
    pub xi_bins: usize,
    pub xi_valley_ratio: f64,
    pub gap_min: f64,
    pub gap_ratio: f64,
    pub normal_window: usize,
    pub min_pairs: usize,
    pub max_correction_t: f64,
    pub max_correction_theta: f64,
    pub nn_search: NnMethod,
    /// Interleaved sweeps of the scanner (1: none); segment and normal neighbours come from one sweep.
    pub sweeps: usize,
    /// A converged match keeping fewer than this fraction of its data points is `too_few_correspondences`.
    pub min_valid_ratio: f64,
    /// A match whose normal matrix has a larger condition number is `degenerate`, not converged.
    pub max_condition: f64,
    /// Floor of Zhang's initial threshold (m), so that dense point sets start from a physical distance.
    pub dmax0_min: f64,
    pub guess_policy: GuessPolicy,
    /// Robust policy: hypotheses farther apart than this (m, rad) are all matched.
    pub hypothesis_t: f64,
    pub hypothesis_theta: f64,
    /// Inlier radius of the robust policy's criterion (m).
    pub inlier_radius: f64,
    /// Fraction of the data points by which another hypothesis must beat the given guess's inliers.
    pub hypothesis_margin: f64,
}

impl Default for IcpParams {
    fn default() -> Self {
        IcpParams {
            max_iterations: 100,
            eps_t: 1e-4,
            eps_theta: 1e-4,
            dmax: 0.5,
            dmax0_factor: 20.0,
            xi_bins: 16,
            xi_valley_ratio: 0.6,
            gap_min: 0.15,
            gap_ratio: 6.0,
            normal_window: 2,
            min_pairs: 10,
            max_correction_t: 2.0,
            max_correction_theta: 1.0,
            nn_search: NnMethod::Angular,
            sweeps: 1,
            min_valid_ratio: 0.1,
            max_condition: 1e6,
            dmax0_min: 0.05,
            guess_policy: GuessPolicy::Robust,
            hypothesis_t: 0.15,
            hypothesis_theta: 0.15,
            inlier_radius: 0.05,
            hypothesis_margin: 0.02,
        }
    }
}

fn check_f(name: &str, v: f64, lo: f64, hi: f64, lo_open: bool) -> Result<()> {
    let ok = v.is_finite() && (if lo_open { v > lo } else { v >= lo }) && v <= hi;
    if ok {
        Ok(())
    } else {
        let l = if lo_open { "(" } else { "[" };
        Err(CoreError::Param(format!(
            "{name}: {v} is outside {l}{lo}, {hi}]"
        )))
    }
}

fn check_u(name: &str, v: usize, lo: usize, hi: usize) -> Result<()> {
    if v >= lo && v <= hi {
        Ok(())
    } else {
        Err(CoreError::Param(format!(
            "{name}: {v} is outside [{lo}, {hi}]"
        )))
    }
}

impl IcpParams {
    /// Check every bound; the message names the parameter.
    pub fn validate(&self) -> Result<()> {
        check_u("max_iterations", self.max_iterations, 1, 100_000)?;
        check_f("eps_t", self.eps_t, 0.0, 1.0, true)?;
        check_f("eps_theta", self.eps_theta, 0.0, 1.0, true)?;
        check_f("dmax", self.dmax, 0.0, 1000.0, true)?;
        check_f("dmax0_factor", self.dmax0_factor, 0.0, 10_000.0, true)?;
        check_u("xi_bins", self.xi_bins, 2, 4096)?;
        check_f("xi_valley_ratio", self.xi_valley_ratio, 0.0, 1.0, true)?;
        check_f("gap_min", self.gap_min, 0.0, 100.0, false)?;
        check_f("gap_ratio", self.gap_ratio, 0.0, 1000.0, false)?;
        check_u("normal_window", self.normal_window, 1, 50)?;
        check_u("min_pairs", self.min_pairs, 3, 1_000_000)?;
        check_f("max_correction_t", self.max_correction_t, 0.0, 1e6, true)?;
        check_f(
            "max_correction_theta",
            self.max_correction_theta,
            0.0,
            10.0,
            true,
        )?;
        check_u("sweeps", self.sweeps, 1, 8)?;
        check_f("min_valid_ratio", self.min_valid_ratio, 0.0, 1.0, false)?;
        check_f("max_condition", self.max_condition, 1.0, 1e300, false)?;
        check_f("dmax0_min", self.dmax0_min, 0.0, 1000.0, false)?;
        check_f("hypothesis_t", self.hypothesis_t, 0.0, 1e6, false)?;
        check_f("hypothesis_theta", self.hypothesis_theta, 0.0, 10.0, false)?;
        check_f("inlier_radius", self.inlier_radius, 0.0, 1000.0, true)?;
        check_f("hypothesis_margin", self.hypothesis_margin, 0.0, 1.0, false)?;
        Ok(())
    }
}
