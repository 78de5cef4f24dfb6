//! Variants and parameters of the matcher. `PARAMETERS` is the one table of the parameters (name, type,
//! default, bounds, documentation): `IcpParams::default()` and `IcpParams::validate` read it, the bindings
//! export it, and the Python package builds its pydantic model from it.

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

/// What `interp` does with a data point whose projection falls past the free end of a model surface (the
/// nearest model point is linked to a neighbour on one side only, and the point lies beyond it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InterpEnds {
    /// Pair it with the end point: the closest point of the polyline.
    Clamp,
    /// Leave it unassociated: it sees what the model scan did not (a wall beyond the model's visible end).
    Reject,
}

impl InterpEnds {
    pub fn parse(s: &str) -> Result<InterpEnds> {
        match s {
            "clamp" => Ok(InterpEnds::Clamp),
            "reject" => Ok(InterpEnds::Reject),
            _ => Err(CoreError::Param(format!(
                "interp_ends: unknown {s:?} (expected clamp, reject)"
            ))),
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            InterpEnds::Clamp => "clamp",
            InterpEnds::Reject => "reject",
        }
    }
}

/// What each scan of an odometry run is matched against.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MapPolicy {
    /// The scan before it (chained scan-to-scan odometry).
    None,
    /// A local map of keyframes near the robot ([`crate::localmap`]).
    Local,
}

impl MapPolicy {
    pub fn parse(s: &str) -> Result<MapPolicy> {
        match s {
            "none" => Ok(MapPolicy::None),
            "local" => Ok(MapPolicy::Local),
            _ => Err(CoreError::Param(format!(
                "map: unknown {s:?} (expected none, local)"
            ))),
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            MapPolicy::None => "none",
            MapPolicy::Local => "local",
        }
    }
}

/// The variants of the project, in the order the package and the report list them.
pub const VARIANTS: [&str; 5] = ["nn-at", "nn-dist", "interp-at", "interp-dist", "plicp-at"];
/// Further variants `Variant::parse` accepts, run only when asked for by name.
pub const EXTRA_VARIANTS: [&str; 1] = ["plicp-dist"];

/// The names `nn_search` takes (`NnMethod::parse`).
pub const NN_METHODS: &[&str] = &["angular", "kdtree", "grid", "brute"];
/// The names `guess_policy` takes (`GuessPolicy::parse`).
pub const GUESS_POLICIES: &[&str] = &["robust", "encoder", "constant-velocity", "none"];
/// The names `interp_ends` takes (`InterpEnds::parse`).
pub const INTERP_ENDS: &[&str] = &["clamp", "reject"];
/// The names `map` takes (`MapPolicy::parse`).
pub const MAP_POLICIES: &[&str] = &["none", "local"];

/// The type of a parameter's value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    /// A non-negative integer.
    Int,
    Float,
    /// One of these names.
    Enum(&'static [&'static str]),
}

impl Kind {
    pub fn name(&self) -> &'static str {
        match self {
            Kind::Int => "int",
            Kind::Float => "float",
            Kind::Enum(_) => "enum",
        }
    }
}

/// A parameter's value, as set by name.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value<'a> {
    Int(usize),
    Float(f64),
    Name(&'a str),
}

/// One parameter of the matcher: its name, type, default, bounds and documentation. Numeric values must
/// lie in `[min, max]`, or `(min, max]` when `min_exclusive`; an enum has no bounds (NaN).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamSpec {
    pub name: &'static str,
    pub kind: Kind,
    pub default: Value<'static>,
    pub min: f64,
    pub min_exclusive: bool,
    pub max: f64,
    pub doc: &'static str,
}

const fn int(
    name: &'static str,
    default: usize,
    min: usize,
    max: usize,
    doc: &'static str,
) -> ParamSpec {
    ParamSpec {
        name,
        kind: Kind::Int,
        default: Value::Int(default),
        min: min as f64,
        min_exclusive: false,
        max: max as f64,
        doc,
    }
}

/// A float in `[min, max]`.
const fn float(
    name: &'static str,
    default: f64,
    min: f64,
    max: f64,
    doc: &'static str,
) -> ParamSpec {
    ParamSpec {
        name,
        kind: Kind::Float,
        default: Value::Float(default),
        min,
        min_exclusive: false,
        max,
        doc,
    }
}

/// A float in `(min, max]`.
const fn float_gt(
    name: &'static str,
    default: f64,
    min: f64,
    max: f64,
    doc: &'static str,
) -> ParamSpec {
    ParamSpec {
        min_exclusive: true,
        ..float(name, default, min, max, doc)
    }
}

const fn names(
    name: &'static str,
    choices: &'static [&'static str],
    default: &'static str,
    doc: &'static str,
) -> ParamSpec {
    ParamSpec {
        name,
        kind: Kind::Enum(choices),
        default: Value::Name(default),
        min: f64::NAN,
        min_exclusive: false,
        max: f64::NAN,
        doc,
    }
}

/// What a parameter's field holds, set and read by name as a [`Value`].
pub trait ParamType: Sized {
    fn from_value(name: &str, v: Value<'_>) -> Result<Self>;
    fn to_value(&self) -> Value<'static>;
}

impl ParamType for usize {
    fn from_value(name: &str, v: Value<'_>) -> Result<Self> {
        match v {
            Value::Int(u) => Ok(u),
            _ => Err(wrong_type(name, &v)),
        }
    }

    fn to_value(&self) -> Value<'static> {
        Value::Int(*self)
    }
}

impl ParamType for f64 {
    fn from_value(name: &str, v: Value<'_>) -> Result<Self> {
        match v {
            Value::Float(x) => Ok(x),
            Value::Int(u) => Ok(u as f64),
            _ => Err(wrong_type(name, &v)),
        }
    }

    fn to_value(&self) -> Value<'static> {
        Value::Float(*self)
    }
}

/// An enum parameter: set from one of its names (`parse`), read as its name.
macro_rules! enum_param {
    ($($t:ty),*) => {$(
        impl ParamType for $t {
            fn from_value(name: &str, v: Value<'_>) -> Result<Self> {
                match v {
                    Value::Name(s) => <$t>::parse(s),
                    _ => Err(wrong_type(name, &v)),
                }
            }

            fn to_value(&self) -> Value<'static> {
                Value::Name(self.name())
            }
        }
    )*};
}

enum_param!(NnMethod, GuessPolicy, InterpEnds, MapPolicy);

/// Declares every parameter once (`field: type = kind(default, bounds...), doc;`) and generates from that one
/// list the struct `IcpParams`, the table `PARAMETERS`, `IcpParams::set` / `get` and `Default`.
macro_rules! parameters {
    ($($field:ident: $ty:ty = $kind:ident($($arg:expr),*), $doc:literal;)*) => {
        /// All parameters of one match; `PARAMETERS` documents each. Distances in metres, angles in radians.
        #[derive(Clone, Debug, PartialEq)]
        pub struct IcpParams {
            $(#[doc = $doc] pub $field: $ty,)*
        }

        /// Every parameter of `IcpParams`: the one source of their defaults, bounds and documentation (the
        /// Python package's `IcpParams` is built from it). Distances in metres, angles in radians.
        pub const PARAMETERS: &[ParamSpec] = &[$($kind(stringify!($field), $($arg,)* $doc),)*];

        impl IcpParams {
            /// Set the parameter `name` (its value checked by `validate`, a name of an enum here).
            pub fn set(&mut self, name: &str, v: Value<'_>) -> Result<()> {
                match name {
                    $(stringify!($field) => self.$field = <$ty as ParamType>::from_value(name, v)?,)*
                    _ => return Err(unknown(name)),
                }
                Ok(())
            }

            /// The value of the parameter `name`.
            pub fn get(&self, name: &str) -> Result<Value<'static>> {
                match name {
                    $(stringify!($field) => Ok(self.$field.to_value()),)*
                    _ => Err(unknown(name)),
                }
            }
        }

        impl Default for IcpParams {
            /// The defaults of `PARAMETERS`.
            fn default() -> Self {
                const DEFAULT_OF_ITS_TYPE: &str =
                    "each default of PARAMETERS is of its field's type (tests::table_and_fields_agree)";
                IcpParams {
                    $($field: <$ty as ParamType>::from_value(
                        stringify!($field),
                        $kind(stringify!($field), $($arg,)* $doc).default,
                    )
                    .expect(DEFAULT_OF_ITS_TYPE),)*
                }
            }
        }
    };
}

// Every parameter of `IcpParams`, declared once: its field, type, kind with default and bounds, and doc. The
// struct, `PARAMETERS`, `IcpParams::set` / `get` and `Default` are generated from this list.
parameters! {
    max_iterations: usize = int(100, 1, 100_000),
        "Iteration cap; stopping there gives reason 'max_iterations'.";
    eps_t: f64 = float_gt(1e-4, 0.0, 1.0),
        "Convergence: stop when the translation step is below this (m).";
    eps_theta: f64 = float_gt(1e-4, 0.0, 1.0),
        "Convergence: and the rotation step is below this (rad).";
    dmax: f64 = float_gt(0.5, 0.0, 1000.0),
        "Static threshold of the 'dist' variants: pairs farther than this (m) get weight 0.";
    dmax0_factor: f64 = float_gt(20.0, 0.0, 10_000.0),
        "'at' variants: Dmax(0) = dmax0_factor * D, D the data resolution (median spacing of \
            consecutive points of the data scan), as in Zhang (1994).";
    xi_bins: usize = int(16, 2, 4096),
        "'at' variants: bins of the distance histogram whose valley gives xi.";
    xi_valley_ratio: f64 = float_gt(0.6, 0.0, 1.0),
        "'at' variants: the valley is the first bin after the peak whose count is at most this \
            fraction of the peak count.";
    gap_min: f64 = float(0.15, 0.0, 100.0),
        "Surface jump (interp, plicp, normals): consecutive model points farther apart than \
            max(gap_min, gap_ratio * range * angle_step) are on different surfaces (m).";
    gap_ratio: f64 = float(6.0, 0.0, 1000.0),
        "Surface jump: multiple of the head-on beam spacing (range * angle_step) allowed \
            between consecutive points of one surface (6 allows incidence up to about 80 degrees).";
    gap_holes: usize = int(1000, 0, 100_000),
        "Surface jump across beams without a return: the gap_ratio allowance holds across at most this \
            many consecutive such beams; across more, only gap_min links (a beam that returned nothing passed \
            where a surface joining the two points would be).";
    normal_window: usize = int(2, 1, 50),
        "Model normals (for H and the covariance): principal axis of up to this many linked \
            neighbours on each side.";
    min_pairs: usize = int(10, 3, 1_000_000),
        "Fewer kept pairs than this is a failed match with reason 'too_few_correspondences'.";
    max_correction_t: f64 = float_gt(2.0, 0.0, 1e6),
        "Divergence: the estimate moving farther than this from the guess (m) stops the match \
            with reason 'diverged' (the pose returned is then the guess).";
    max_correction_theta: f64 = float_gt(1.0, 0.0, 10.0),
        "Divergence: the same for rotation (rad).";
    nn_search: NnMethod = names(NN_METHODS, "angular"),
        "Nearest-neighbour search: the scan's angular order (fastest, measured), a kd-tree, a \
            uniform grid or brute force; all exact.";
    sweeps: usize = int(1, 1, 8),
        "Interleaved sweeps of the scanner (1: not interlaced; 2: e.g. a SICK LMS at 0.5 deg, two \
            1-degree sweeps taken one after the other). With 2 or more, the segment and normal neighbours of a \
            model point come from its own sweep (beam index modulo sweeps). The VO solutions set it from the \
            log's interlace estimate (navscope.icp.interlace).";
    min_valid_ratio: f64 = float(0.1, 0.0, 1.0),
        "A match that settles keeping fewer than this fraction of its valid data points is not \
            converged: reason 'too_few_correspondences'.";
    max_condition: f64 = float(1e6, 1.0, 1e300),
        "A match that settles with a normal-matrix condition number above this (the geometry does \
            not fix the pose: identical or collinear points) is not converged: reason 'degenerate'.";
    max_rotation_condition: f64 = float(100.0, 1.0, 1e300),
        "A match that settles with a rotation condition number above this (eig2 times the rotation's \
            entry of the scaled normal matrix's inverse: the scene does not fix the heading once the \
            translation is free, as in a round room) is not converged: reason 'degenerate'.";
    dmax0_min: f64 = float(0.05, 0.0, 1000.0),
        "'at' variants: floor of Zhang's Dmax(0) (m), so that dense point sets (a resolution of \
            micrometres) start from a physical distance.";
    guess_policy: GuessPolicy = names(GUESS_POLICIES, "robust"),
        "First guess of each pair in odometry and ScanMatcher: 'encoder' the guess given, \
            'constant-velocity' the previous pair's estimate, 'none' zero motion, 'robust' the guess given, and \
            when it and the constant-velocity prediction differ by more than hypothesis_t or hypothesis_theta \
            also the prediction and zero motion, keeping a converged result with the most data points within \
            inlier_radius of the model (by hypothesis_margin over the given guess's; then the smaller residual). \
            Without given guesses 'robust' is 'constant-velocity'. A single match (navscope.match) uses its guess.";
    hypothesis_t: f64 = float(0.15, 0.0, 1e6),
        "'robust': when the given guess and the constant-velocity prediction are farther apart than \
            this (m), or than hypothesis_theta in rotation, all hypotheses are matched (about 5 % of the pairs of \
            Intel, 2 % of FR079); otherwise only the given guess.";
    hypothesis_theta: f64 = float(0.15, 0.0, 10.0),
        "'robust': the same in rotation (rad).";
    hypothesis_margin: f64 = float(0.02, 0.0, 1.0),
        "'robust': the given guess's result is kept unless another converged one has more inliers \
            by more than this fraction of the data points.";
    inlier_radius: f64 = float_gt(0.05, 0.0, 1000.0),
        "'robust': a data point is an inlier when it lies within this (m) of the model at the \
            final pose (point-to-point for nn, to the segment for interp, to the line for plicp).";
    interp_ends: InterpEnds = names(INTERP_ENDS, "clamp"),
        "'interp': a data point whose projection falls past the free end of a model surface (its nearest \
            model point is linked on one side only, and it lies beyond that point): 'clamp' pairs it with the end \
            point (the closest point of the polyline), 'reject' leaves it unassociated, as it sees what the model \
            scan did not (a wall beyond the model's visible end, the far side of an occlusion). interp-dist \
            defaults to 'reject' (chosen by measurement: a static threshold keeps such points and they pull the \
            estimate back along walls that grow into view).";
    map: MapPolicy = names(MAP_POLICIES, "none"),
        "Odometry and ScanMatcher: what each scan is matched against. 'none' the scan before it (chained \
            scan-to-scan odometry); 'local' a local map: the keyframes (scans taken when the robot has moved \
            keyframe_distance or turned keyframe_angle since the last keyframe) within map_radius of the robot, \
            wherever and whenever they were taken (a robot coming back matches against what it mapped there \
            before), each keyframe's points with the surfaces and normals of its own scan, merged in the frame of \
            the newest keyframe. The estimate and diagnostics of a match are expressed as for a chained pair (the \
            motion from the previous scan, in that scan's frame). A single match (navscope.match) ignores it.";
    keyframe_distance: f64 = float_gt(0.6, 0.0, 1e6),
        "'local' map: a scan becomes a keyframe when the robot has moved farther than this (m) since the \
            last keyframe, or turned more than keyframe_angle.";
    keyframe_angle: f64 = float_gt(0.35, 0.0, 10.0),
        "'local' map: ... or turned more than this (rad) since the last keyframe.";
    map_radius: f64 = float_gt(10.0, 0.0, 1e6),
        "'local' map: the model is made of the stored keyframes whose pose lies within this distance (m) of \
            the robot's, chosen again at every new keyframe.";
    map_keyframes: usize = int(20, 1, 100_000),
        "'local' map: at most this many keyframes in the model (the nearest to the robot within \
            map_radius, the newest kept), which bounds the cost of a match.";
    map_capacity: usize = int(5000, 1, 10_000_000),
        "'local' map: at most this many keyframes are stored (the memory bound: about 16 bytes per point); \
            beyond it the keyframe farthest from the robot is dropped.";
    map_spacing: f64 = float(0.03, 0.0, 100.0),
        "'local' map: thin the model over square cells of this size (m): a cell that holds points of a \
            keyframe nearer to the robot takes none of a farther one's (the links across a dropped point cut), \
            so that overlapping keyframes do not pile up copies of one wall; 0 keeps every point.";
    map_gate_t: f64 = float_gt(0.05, 0.0, 1e6),
        "'local' map: a match against the map that moves the estimate farther than this (m) from its first \
            guess, or more than map_gate_theta in rotation, is in doubt (as one that keeps fewer than half of its \
            points within inlier_radius, or whose guesses disagreed): the scan is then matched against the \
            previous scan by the guess policy, the map match is made again from that estimate and kept only when \
            it stays within this gate of it (a map can hold the estimate back along a corridor).";
    map_gate_theta: f64 = float_gt(0.05, 0.0, 10.0),
        "'local' map: the same gate in rotation (rad).";
    map_gain: f64 = float(0.05, 0.0, 1.0),
        "'local' map: the share of the map match's correction taken at each scan. The motion from the \
            previous scan is its chained match (the guess policy against the previous scan); the match against \
            the map, started there, pulls the estimate by this share of the way to the map's pose, in \
            translation and rotation (a complementary filter: locally the pose follows consecutive scans, over \
            a path the map bounds the drift). 1 takes the map's pose; 0 is chained odometry.";
}

/// One per-variant default: where `variant` departs from the table's default of the parameter `name`, with
/// the measurement that chose it (benchmarks/bench_accuracy.py on Intel, FR079 and the simulated worlds).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VariantDefault {
    pub variant: &'static str,
    pub name: &'static str,
    pub value: Value<'static>,
    pub reason: &'static str,
}

const fn vd(
    variant: &'static str,
    name: &'static str,
    value: Value<'static>,
    reason: &'static str,
) -> VariantDefault {
    VariantDefault {
        variant,
        name,
        value,
        reason,
    }
}

const WIDE_GAPS: &str = "surfaces cut at a larger jump, so that segments on walls seen at a slant are kept. \
     plicp-at: Intel 0.276 -> 0.272 deg, all relations 1.22 -> 1.18 m; FR079 0.632 -> 0.548 m at 0.373 -> \
     0.374 deg; dm-mapping ATE 0.613 -> 0.616 m; real-quirks unchanged. interp-at (gap_min 0.1 m): Intel 0.296 \
     -> 0.292 deg, 0.94 -> 0.83 m; FR079 1.14 -> 1.03 m at 0.399 -> 0.402 deg; dm-mapping ATE 0.82 -> 0.76 m. \
     Measured and not kept for plicp-at: gap_ratio 9 (FR079 0.548 -> 0.606 m, 0.374 -> 0.383 deg).";
const INTERP_AT_HOLES: &str = "gap_ratio 9 alone linked the two walls of a 2.2 m corridor at 20 m range \
     across the beams down the corridor that return nothing (condition number 203 instead of 1e15: the weak \
     direction hidden); a beam without a return passed where a surface joining its neighbours would be, so \
     the incidence allowance holds across at most one such beam (a single dropout on a wall) and longer holes \
     link within gap_min only; with that, gap_ratio 9: Intel 0.828 -> 0.794 m at 0.292 -> 0.291 deg; FR079 \
     1.033 -> 1.029 m at 0.402 -> 0.401 deg; dm-mapping ATE 0.757 -> 0.753 m; real-quirks ATE unchanged. \
     Measured and not kept for plicp-at: gap_holes 1 (dm-mapping ATE 0.616 -> 0.631 m, FR079 0.548 -> 0.551 m).";
const INTERP_DIST_DMAX: &str = "the encoder guess is good to a few cm per step, so a 0.1 m static threshold \
     (local rotational error on Intel 0.48 -> 0.33 deg, on FR079 1.66 -> 0.66 deg); nn-dist gets worse with a \
     tighter threshold on both logs and keeps 0.5 m.";
const INTERP_DIST_ENDS: &str = "within the static threshold the data points past a model surface's free end \
     are pulled onto the end point, which holds the estimate back along walls that grow into view (dm-mapping \
     ATE 6.2 -> 1.8 m; Intel all relations 1.77 -> 1.25 m, FR079 1.66 -> 0.60 m); interp-at keeps the clamp \
     (rejecting made it worse on FR079 and dm-mapping).";
const INTERP_DIST_GAPS: &str = "gap_ratio 8.5, gap_min 0.1 m, gap_holes 1 (instead of 6, 0.15 m and any \
     hole): Intel 1.465 -> 1.459 cm, 0.3314 -> 0.3314 deg, all relations 1.252 -> 1.061 m; FR079 2.83 -> 2.74 \
     cm, 0.411 -> 0.408 deg, 0.598 -> 0.554 m; dm-mapping ATE 1.81 -> 0.41 m (the longest holes: beams past \
     the corridor's range); real-quirks ATE 0.1455 -> 0.1457 m. Neighbours measured: gap_holes 1 at 6 / 0.15 \
     m (Intel 0.332 deg); 8 / 0.1 m with gap_holes 0, 1 or 2 (Intel 0.332-0.334 deg); 9 / 0.1 m (FR079 2.84 \
     cm, 0.413 deg); 6 / 0.15 m with any hole (dm-mapping ATE 1.8 -> 2.0 m at 8 / 0.1 m).";

/// The per-variant defaults: only the differences from `PARAMETERS`, which every variant (and the
/// extra ones) shares otherwise; [`IcpParams::for_variant`] applies them. The Python package's
/// `IcpParams.for_variant` reads the same table through the bindings.
pub const VARIANT_DEFAULTS: &[VariantDefault] = &[
    vd("interp-at", "gap_ratio", Value::Float(9.0), INTERP_AT_HOLES),
    vd("interp-at", "gap_min", Value::Float(0.1), WIDE_GAPS),
    vd("interp-at", "gap_holes", Value::Int(1), INTERP_AT_HOLES),
    vd("interp-dist", "dmax", Value::Float(0.1), INTERP_DIST_DMAX),
    vd(
        "interp-dist",
        "interp_ends",
        Value::Name("reject"),
        INTERP_DIST_ENDS,
    ),
    vd(
        "interp-dist",
        "gap_ratio",
        Value::Float(8.5),
        INTERP_DIST_GAPS,
    ),
    vd(
        "interp-dist",
        "gap_min",
        Value::Float(0.1),
        INTERP_DIST_GAPS,
    ),
    vd("interp-dist", "gap_holes", Value::Int(1), INTERP_DIST_GAPS),
    vd("plicp-at", "gap_ratio", Value::Float(8.0), WIDE_GAPS),
    vd("plicp-at", "gap_min", Value::Float(0.1), WIDE_GAPS),
];

/// The entry of `PARAMETERS` named `name`.
pub fn param(name: &str) -> Option<&'static ParamSpec> {
    PARAMETERS.iter().find(|p| p.name == name)
}

fn unknown(name: &str) -> CoreError {
    CoreError::Param(format!("{name}: unknown parameter"))
}

fn wrong_type(name: &str, v: &Value<'_>) -> CoreError {
    CoreError::Param(format!("{name}: bad value {v:?}"))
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

fn check_u(name: &str, v: usize, lo: f64, hi: f64) -> Result<()> {
    if v as f64 >= lo && v as f64 <= hi {
        Ok(())
    } else {
        Err(CoreError::Param(format!(
            "{name}: {v} is outside [{lo}, {hi}]"
        )))
    }
}

impl IcpParams {
    /// The defaults of `variant` (any name `Variant::parse` takes): `PARAMETERS` with the variant's entries
    /// of `VARIANT_DEFAULTS`.
    pub fn for_variant(variant: &str) -> Result<IcpParams> {
        Variant::parse(variant)?;
        let mut p = IcpParams::default();
        for d in VARIANT_DEFAULTS.iter().filter(|d| d.variant == variant) {
            p.set(d.name, d.value)?;
        }
        Ok(p)
    }

    /// Check every bound of `PARAMETERS`; the message names the parameter.
    pub fn validate(&self) -> Result<()> {
        for spec in PARAMETERS {
            match self.get(spec.name)? {
                Value::Int(v) => check_u(spec.name, v, spec.min, spec.max)?,
                Value::Float(v) => check_f(spec.name, v, spec.min, spec.max, spec.min_exclusive)?,
                // parsed when set: always one of the names
                Value::Name(_) => {}
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_and_fields_agree() {
        let mut p = IcpParams::default();
        for spec in PARAMETERS {
            let v = p.get(spec.name).expect(spec.name);
            assert_eq!(v, spec.default, "{}", spec.name);
            match (spec.kind, v) {
                (Kind::Int, Value::Int(_)) | (Kind::Float, Value::Float(_)) => {
                    assert!(spec.min <= spec.max, "{}", spec.name);
                }
                (Kind::Enum(choices), Value::Name(n)) => {
                    assert!(choices.contains(&n), "{}", spec.name)
                }
                _ => panic!("{}: kind {:?} but value {v:?}", spec.name, spec.kind),
            }
            assert!(spec.doc.len() > 20, "{}", spec.name);
            p.set(spec.name, spec.default).expect(spec.name);
        }
        let mut names: Vec<&str> = PARAMETERS.iter().map(|s| s.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), PARAMETERS.len(), "a name twice");
        assert!(p.get("no_such").is_err() && p.set("no_such", Value::Int(1)).is_err());
    }

    #[test]
    fn defaults_are_the_documented_ones() {
        let d = IcpParams::default();
        let expected = IcpParams {
            max_iterations: 100,
            eps_t: 1e-4,
            eps_theta: 1e-4,
            dmax: 0.5,
            dmax0_factor: 20.0,
            xi_bins: 16,
            xi_valley_ratio: 0.6,
            gap_min: 0.15,
            gap_ratio: 6.0,
            gap_holes: 1000,
            normal_window: 2,
            min_pairs: 10,
            max_correction_t: 2.0,
            max_correction_theta: 1.0,
            nn_search: NnMethod::Angular,
            sweeps: 1,
            min_valid_ratio: 0.1,
            max_condition: 1e6,
            max_rotation_condition: 100.0,
            dmax0_min: 0.05,
            guess_policy: GuessPolicy::Robust,
            hypothesis_t: 0.15,
            hypothesis_theta: 0.15,
            inlier_radius: 0.05,
            hypothesis_margin: 0.02,
            interp_ends: InterpEnds::Clamp,
            map: MapPolicy::None,
            keyframe_distance: 0.6,
            keyframe_angle: 0.35,
            map_radius: 10.0,
            map_keyframes: 20,
            map_capacity: 5000,
            map_spacing: 0.03,
            map_gate_t: 0.05,
            map_gate_theta: 0.05,
            map_gain: 0.05,
        };
        assert_eq!(d, expected);
        d.validate().unwrap();
    }

    fn with(spec: &ParamSpec, v: Value<'_>) -> Result<()> {
        let mut p = IcpParams::default();
        p.set(spec.name, v)?;
        p.validate()
    }

    #[test]
    fn validation_follows_the_bounds() {
        for spec in PARAMETERS {
            match spec.kind {
                Kind::Int => {
                    let (lo, hi) = (spec.min as usize, spec.max as usize);
                    assert!(with(spec, Value::Int(lo)).is_ok(), "{} at {lo}", spec.name);
                    assert!(with(spec, Value::Int(hi)).is_ok(), "{} at {hi}", spec.name);
                    assert!(
                        with(spec, Value::Int(hi + 1)).is_err(),
                        "{} above",
                        spec.name
                    );
                    if lo > 0 {
                        let e = with(spec, Value::Int(lo - 1)).unwrap_err().to_string();
                        assert!(e.contains(spec.name), "{e}");
                    }
                }
                Kind::Float => {
                    let (lo, hi) = (spec.min, spec.max);
                    let below = if lo == 0.0 { -1e-9 } else { lo * (1.0 - 1e-12) };
                    assert!(
                        with(spec, Value::Float(hi)).is_ok(),
                        "{} at {hi}",
                        spec.name
                    );
                    assert!(
                        with(spec, Value::Float(hi * (1.0 + 1e-12))).is_err(),
                        "{} above",
                        spec.name
                    );
                    assert!(
                        with(spec, Value::Float(below)).is_err(),
                        "{} below",
                        spec.name
                    );
                    assert_eq!(
                        with(spec, Value::Float(lo)).is_err(),
                        spec.min_exclusive,
                        "{} at {lo}",
                        spec.name
                    );
                    let inside = if spec.min_exclusive {
                        lo + (hi - lo) * 1e-9
                    } else {
                        lo
                    };
                    assert!(
                        with(spec, Value::Float(inside)).is_ok(),
                        "{} just inside",
                        spec.name
                    );
                    let e = with(spec, Value::Float(f64::NAN)).unwrap_err().to_string();
                    assert!(e.starts_with(&format!("{}:", spec.name)), "{e}");
                }
                Kind::Enum(choices) => {
                    for c in choices {
                        assert!(with(spec, Value::Name(c)).is_ok(), "{} {c}", spec.name);
                    }
                    assert!(with(spec, Value::Name("no-such")).is_err(), "{}", spec.name);
                }
            }
        }
    }

    #[test]
    fn variant_defaults_are_valid_and_apply() {
        for d in VARIANT_DEFAULTS {
            assert!(
                VARIANTS.contains(&d.variant) || EXTRA_VARIANTS.contains(&d.variant),
                "{}",
                d.variant
            );
            let spec = param(d.name).expect(d.name);
            assert_ne!(
                d.value, spec.default,
                "{} {}: the table's default",
                d.variant, d.name
            );
            assert!(
                d.reason.len() > 40,
                "{} {}: give the reason",
                d.variant,
                d.name
            );
            let n = VARIANT_DEFAULTS
                .iter()
                .filter(|e| e.variant == d.variant && e.name == d.name)
                .count();
            assert_eq!(n, 1, "{} {} twice", d.variant, d.name);
        }
        for v in VARIANTS.iter().chain(&EXTRA_VARIANTS) {
            let p = IcpParams::for_variant(v).unwrap();
            p.validate().unwrap();
            for spec in PARAMETERS {
                let own = VARIANT_DEFAULTS
                    .iter()
                    .find(|d| d.variant == *v && d.name == spec.name);
                let want = own.map_or(spec.default, |d| d.value);
                assert_eq!(p.get(spec.name).unwrap(), want, "{v} {}", spec.name);
            }
        }
        let p = IcpParams::for_variant("interp-dist").unwrap();
        assert_eq!((p.dmax, p.interp_ends), (0.1, InterpEnds::Reject));
        assert_eq!(IcpParams::for_variant("nn-dist").unwrap().dmax, 0.5);
        assert!(IcpParams::for_variant("nn-xyz").is_err());
    }

    #[test]
    fn enum_choices_are_the_parsers() {
        for n in NN_METHODS {
            assert_eq!(NnMethod::parse(n).unwrap().name(), *n);
        }
        for n in MAP_POLICIES {
            assert_eq!(MapPolicy::parse(n).unwrap().name(), *n);
        }
        for n in GUESS_POLICIES {
            assert_eq!(GuessPolicy::parse(n).unwrap().name(), *n);
        }
        for v in VARIANTS.iter().chain(&EXTRA_VARIANTS) {
            assert_eq!(Variant::parse(v).unwrap().name(), *v);
        }
    }
}
