//! Python bindings for navscope-core: a thin translation layer. Numpy in and out, the GIL released around
//! the matching, core errors mapped to `ValueError`, and no panic crosses the boundary (each entry point
//! runs under `catch_unwind` and turns a panic into a `RuntimeError`).

use std::panic::{catch_unwind, AssertUnwindSafe};

mod reference;

use navscope_core::{match_scans_recorded, Correspondence, Record, CORRESPONDENCE_COLUMNS};
use navscope_core::{
    odometry_with, param, zhang_update, CoreError, IcpParams, Kind, MapMatcher, MapPolicy,
    MatchResult, Model, NnIndex, NnMethod, Odometry, PolarGeometry, Pose2, Scan, StreamMatcher,
    Value, Variant, Workspace, DIAGNOSTIC_COLUMNS, EXTRA_VARIANTS, HYPOTHESES, ITERATION_COLUMNS,
    PARAMETERS, REASONS, VARIANTS, VARIANT_DEFAULTS,
};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

pub(crate) fn core_err(e: CoreError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// Run `f` without the GIL and without letting a panic escape.
pub(crate) fn guarded<T: Send, F: FnOnce() -> T + Send>(
    py: Python<'_>,
    what: &str,
    f: F,
) -> PyResult<T> {
    py.detach(|| catch_unwind(AssertUnwindSafe(f)))
        .map_err(|e| {
            let msg = e
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            PyRuntimeError::new_err(format!("internal error in navscope core ({what}): {msg}"))
        })
}

/// The parameters of a call: the core's defaults, then each entry of `d` by its `PARAMETERS` entry (any
/// parameter the table lists is accepted, of the type it declares), then the table's bounds.
fn parse_params(d: Option<&Bound<'_, PyDict>>) -> PyResult<IcpParams> {
    let mut p = IcpParams::default();
    if let Some(d) = d {
        for (k, v) in d.iter() {
            let key: String = k.extract()?;
            let bad = |_: PyErr| PyValueError::new_err(format!("{key}: bad value {v}"));
            let Some(spec) = param(&key) else {
                return Err(PyValueError::new_err(format!("{key}: unknown parameter")));
            };
            let name: String;
            let value = match spec.kind {
                Kind::Int => Value::Int(v.extract::<usize>().map_err(bad)?),
                Kind::Float => Value::Float(v.extract::<f64>().map_err(bad)?),
                Kind::Enum(_) => {
                    name = v.extract().map_err(bad)?;
                    Value::Name(&name)
                }
            };
            p.set(&key, value).map_err(core_err)?;
        }
    }
    p.validate().map_err(core_err)?;
    Ok(p)
}

/// Validated parameters, parsed once: a caller that matches many pairs passes the same `Params` to every
/// call instead of a dict that each call would parse and check again.
#[pyclass(name = "Params", module = "navscope._core", frozen)]
struct PyParams {
    p: IcpParams,
}

#[pymethods]
impl PyParams {
    #[new]
    #[pyo3(signature = (params=None))]
    fn new(params: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Ok(PyParams {
            p: parse_params(params)?,
        })
    }
}

/// The parameters of a call given as None (the defaults), a dict (parsed and checked) or a `Params`.
pub(crate) fn params_of(obj: Option<&Bound<'_, PyAny>>) -> PyResult<IcpParams> {
    let Some(o) = obj.filter(|o| !o.is_none()) else {
        return parse_params(None);
    };
    if let Ok(p) = o.cast::<PyParams>() {
        return Ok(p.get().p.clone());
    }
    match o.cast::<PyDict>() {
        Ok(d) => parse_params(Some(d)),
        Err(_) => Err(PyValueError::new_err(format!(
            "params: expected a dict or a Params, got {}",
            o.get_type().name()?
        ))),
    }
}

fn value_py<'py>(py: Python<'py>, v: Value<'_>) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Int(u) => u.into_pyobject(py)?.into_any(),
        Value::Float(x) => x.into_pyobject(py)?.into_any(),
        Value::Name(s) => s.into_pyobject(py)?.into_any(),
    })
}

/// `PARAMETERS` as a tuple of dicts: name, kind ("int", "float", "enum"), default, min, max (None for an
/// enum; integers for an int), min_exclusive, choices (a tuple for an enum, else None), doc.
fn parameters_py<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
    let mut out = Vec::with_capacity(PARAMETERS.len());
    for spec in PARAMETERS {
        let d = PyDict::new(py);
        d.set_item("name", spec.name)?;
        d.set_item("kind", spec.kind.name())?;
        d.set_item("default", value_py(py, spec.default)?)?;
        match spec.kind {
            Kind::Int => {
                d.set_item("min", spec.min as usize)?;
                d.set_item("max", spec.max as usize)?;
            }
            Kind::Float => {
                d.set_item("min", spec.min)?;
                d.set_item("max", spec.max)?;
            }
            Kind::Enum(_) => {
                d.set_item("min", py.None())?;
                d.set_item("max", py.None())?;
            }
        }
        d.set_item("min_exclusive", spec.min_exclusive)?;
        match spec.kind {
            Kind::Enum(choices) => d.set_item("choices", PyTuple::new(py, choices)?)?,
            _ => d.set_item("choices", py.None())?,
        }
        d.set_item("doc", spec.doc)?;
        out.push(d);
    }
    PyTuple::new(py, out)
}

/// `VARIANT_DEFAULTS` as a tuple of dicts: variant, name, value, reason.
fn variant_defaults_py<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
    let mut out = Vec::with_capacity(VARIANT_DEFAULTS.len());
    for v in VARIANT_DEFAULTS {
        let d = PyDict::new(py);
        d.set_item("variant", v.variant)?;
        d.set_item("name", v.name)?;
        d.set_item("value", value_py(py, v.value)?)?;
        d.set_item("reason", v.reason)?;
        out.push(d);
    }
    PyTuple::new(py, out)
}

fn xy_rows(a: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Vec<[f64; 2]>> {
    let s = a.shape();
    if s[1] != 2 {
        return Err(PyValueError::new_err(format!(
            "{what}: expected an (N, 2) array, got shape ({}, {})",
            s[0], s[1]
        )));
    }
    let v = a.as_array();
    Ok((0..s[0]).map(|i| [v[[i, 0]], v[[i, 1]]]).collect())
}

fn m3<'py>(py: Python<'py>, m: &[[f64; 3]; 3]) -> Bound<'py, numpy::PyArray2<f64>> {
    Array2::from_shape_vec((3, 3), m.iter().flatten().copied().collect())
        .expect("3x3")
        .into_pyarray(py)
}

fn trace_dict<'py>(
    py: Python<'py>,
    rs: &[&MatchResult],
    pair_base: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let n: usize = rs.iter().map(|r| r.trace.len()).sum();
    let mut pair = Vec::with_capacity(n);
    let mut it = Vec::with_capacity(n);
    let mut nc = Vec::with_capacity(n);
    let mut nv = Vec::with_capacity(n);
    let mut cols: [Vec<f64>; 9] = Default::default();
    for (k, r) in rs.iter().enumerate() {
        for t in &r.trace {
            pair.push((pair_base + k) as i64);
            it.push(t.iteration as i64);
            nc.push(t.n_candidates as i64);
            nv.push(t.n_valid as i64);
            for (c, v) in cols.iter_mut().zip([
                t.dmax,
                t.mean_dist,
                t.median_dist,
                t.step.x,
                t.step.y,
                t.step.theta,
                t.pose.x,
                t.pose.y,
                t.pose.theta,
            ]) {
                c.push(v);
            }
        }
    }
    let d = PyDict::new(py);
    d.set_item("pair", PyArray1::from_vec(py, pair))?;
    d.set_item("iteration", PyArray1::from_vec(py, it))?;
    d.set_item("n_candidates", PyArray1::from_vec(py, nc))?;
    d.set_item("n_valid", PyArray1::from_vec(py, nv))?;
    // the float columns, in ITERATION_COLUMNS' order after pair, iteration and the two counts
    for (name, c) in ITERATION_COLUMNS[4..].iter().zip(cols) {
        d.set_item(*name, PyArray1::from_vec(py, c))?;
    }
    Ok(d)
}

fn diag_dict<'py>(py: Python<'py>, rs: &[&MatchResult]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let ints =
        |f: &dyn Fn(&MatchResult) -> i64| PyArray1::from_vec(py, rs.iter().map(|r| f(r)).collect());
    let flts =
        |f: &dyn Fn(&MatchResult) -> f64| PyArray1::from_vec(py, rs.iter().map(|r| f(r)).collect());
    d.set_item(
        "pair",
        PyArray1::from_vec(py, (0..rs.len() as i64).collect()),
    )?;
    d.set_item(
        "converged",
        PyArray1::from_vec(py, rs.iter().map(|r| r.converged).collect()),
    )?;
    d.set_item(
        "reason",
        PyList::new(py, rs.iter().map(|r| r.reason.name()))?,
    )?;
    d.set_item("iterations", ints(&|r| r.iterations as i64))?;
    d.set_item("n_points", ints(&|r| r.n_points as i64))?;
    d.set_item("n_candidates", ints(&|r| r.n_candidates as i64))?;
    d.set_item("n_valid", ints(&|r| r.n_valid as i64))?;
    d.set_item(
        "valid_ratio",
        flts(&|r| {
            if r.n_points > 0 {
                r.n_valid as f64 / r.n_points as f64
            } else {
                0.0
            }
        }),
    )?;
    d.set_item(
        "rejection_ratio",
        flts(&|r| {
            if r.n_candidates > 0 {
                1.0 - r.n_valid as f64 / r.n_candidates as f64
            } else {
                1.0
            }
        }),
    )?;
    d.set_item("residual", flts(&|r| r.residual))?;
    d.set_item("inliers", ints(&|r| r.inliers as i64))?;
    d.set_item(
        "inlier_ratio",
        flts(&|r| {
            if r.n_points > 0 {
                r.inliers as f64 / r.n_points as f64
            } else {
                0.0
            }
        }),
    )?;
    d.set_item(
        "hypothesis",
        PyList::new(py, rs.iter().map(|r| r.hypothesis.name()))?,
    )?;
    d.set_item("hypotheses", ints(&|r| r.hypotheses as i64))?;
    d.set_item("spread_t", flts(&|r| r.spread_t))?;
    d.set_item("spread_theta", flts(&|r| r.spread_theta))?;
    d.set_item("hypothesis_diff_t", flts(&|r| r.hypothesis_diff_t))?;
    d.set_item("hypothesis_diff_theta", flts(&|r| r.hypothesis_diff_theta))?;
    d.set_item("dmax", flts(&|r| r.dmax))?;
    d.set_item("eig0", flts(&|r| r.eigenvalues[0]))?;
    d.set_item("eig1", flts(&|r| r.eigenvalues[1]))?;
    d.set_item("eig2", flts(&|r| r.eigenvalues[2]))?;
    d.set_item("condition", flts(&|r| r.condition))?;
    d.set_item("rotation_condition", flts(&|r| r.rotation_condition))?;
    d.set_item("n_all", ints(&|r| r.n_all as i64))?;
    d.set_item("residual_all", flts(&|r| r.residual_all))?;
    d.set_item("condition_all", flts(&|r| r.condition_all))?;
    d.set_item("weak_x", flts(&|r| r.weak[0]))?;
    d.set_item("weak_y", flts(&|r| r.weak[1]))?;
    d.set_item("weak_theta", flts(&|r| r.weak[2]))?;
    d.set_item("cov_xx", flts(&|r| r.covariance[0][0]))?;
    d.set_item("cov_xy", flts(&|r| r.covariance[0][1]))?;
    d.set_item("cov_xt", flts(&|r| r.covariance[0][2]))?;
    d.set_item("cov_yy", flts(&|r| r.covariance[1][1]))?;
    d.set_item("cov_yt", flts(&|r| r.covariance[1][2]))?;
    d.set_item("cov_tt", flts(&|r| r.covariance[2][2]))?;
    d.set_item("dx", flts(&|r| r.pose.x))?;
    d.set_item("dy", flts(&|r| r.pose.y))?;
    d.set_item("dtheta", flts(&|r| r.pose.theta))?;
    d.set_item("guess_dx", flts(&|r| r.guess.x))?;
    d.set_item("guess_dy", flts(&|r| r.guess.y))?;
    d.set_item("guess_dtheta", flts(&|r| r.guess.theta))?;
    d.set_item("time_us", flts(&|r| r.time_us))?;
    Ok(d)
}

/// The outcome of one match, held by the core: the scalars are read on demand, and the arrays and the
/// trace are built only when asked for (`navscope.MatchResult` keeps what it has read), so that a match
/// from Python costs little more than the same match inside `odometry`.
#[pyclass(name = "Match", module = "navscope._core", frozen)]
struct PyMatch {
    r: MatchResult,
}

fn py_match(py: Python<'_>, r: MatchResult) -> PyResult<Bound<'_, PyMatch>> {
    Bound::new(py, PyMatch { r })
}

#[pymethods]
impl PyMatch {
    #[getter]
    fn pose(&self) -> (f64, f64, f64) {
        let p = self.r.pose;
        (p.x, p.y, p.theta)
    }
    #[getter]
    fn guess(&self) -> (f64, f64, f64) {
        let p = self.r.guess;
        (p.x, p.y, p.theta)
    }
    #[getter]
    fn converged(&self) -> bool {
        self.r.converged
    }
    #[getter]
    fn reason(&self) -> &'static str {
        self.r.reason.name()
    }
    #[getter]
    fn iterations(&self) -> u32 {
        self.r.iterations
    }
    #[getter]
    fn n_points(&self) -> u32 {
        self.r.n_points
    }
    #[getter]
    fn n_candidates(&self) -> u32 {
        self.r.n_candidates
    }
    #[getter]
    fn n_valid(&self) -> u32 {
        self.r.n_valid
    }
    #[getter]
    fn residual(&self) -> f64 {
        self.r.residual
    }
    #[getter]
    fn inliers(&self) -> u32 {
        self.r.inliers
    }
    #[getter]
    fn hypothesis(&self) -> &'static str {
        self.r.hypothesis.name()
    }
    #[getter]
    fn hypotheses(&self) -> u32 {
        self.r.hypotheses
    }
    /// (m, rad) between the given guess and the constant-velocity prediction.
    #[getter]
    fn spread(&self) -> (f64, f64) {
        (self.r.spread_t, self.r.spread_theta)
    }
    #[getter]
    fn dmax(&self) -> f64 {
        self.r.dmax
    }
    #[getter]
    fn char_len(&self) -> f64 {
        self.r.char_len
    }
    #[getter]
    fn condition(&self) -> f64 {
        self.r.condition
    }
    /// The pre-rejection set (the candidates within the variant's static gate): size, mean distance (m),
    /// condition number.
    #[getter]
    fn n_all(&self) -> u32 {
        self.r.n_all
    }
    #[getter]
    fn residual_all(&self) -> f64 {
        self.r.residual_all
    }
    #[getter]
    fn condition_all(&self) -> f64 {
        self.r.condition_all
    }
    #[getter]
    fn rotation_condition(&self) -> f64 {
        self.r.rotation_condition
    }
    #[getter]
    fn time_us(&self) -> f64 {
        self.r.time_us
    }
    /// A new (3, 3) array on every call.
    fn hessian<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        m3(py, &self.r.hessian)
    }
    fn eigenvalues<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.r.eigenvalues)
    }
    fn eigenvectors<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        m3(py, &self.r.eigenvectors)
    }
    fn weak_direction<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.r.weak)
    }
    fn covariance<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        m3(py, &self.r.covariance)
    }
    /// The per-iteration columns (ITERATION_COLUMNS, `pair` all 0), new arrays on every call.
    fn trace<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        trace_dict(py, &[&self.r], 0)
    }
    /// The recorded correspondences (CORRESPONDENCE_COLUMNS; empty unless the match recorded them).
    fn correspondences<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        correspondence_dict(py, &self.r.correspondences)
    }
}

fn correspondence_dict<'py>(
    py: Python<'py>,
    cs: &[Correspondence],
) -> PyResult<Bound<'py, PyDict>> {
    let ints = |f: &dyn Fn(&Correspondence) -> u32| {
        PyArray1::from_vec(py, cs.iter().map(|c| f(c) as i64).collect())
    };
    let flts =
        |f: &dyn Fn(&Correspondence) -> f64| PyArray1::from_vec(py, cs.iter().map(f).collect());
    let d = PyDict::new(py);
    let [it, dr, mr, tx, ty, dist] = CORRESPONDENCE_COLUMNS;
    d.set_item(it, ints(&|c| c.iteration))?;
    d.set_item(dr, ints(&|c| c.data_row))?;
    d.set_item(mr, ints(&|c| c.model_row))?;
    d.set_item(tx, flts(&|c| c.target[0]))?;
    d.set_item(ty, flts(&|c| c.target[1]))?;
    d.set_item(dist, flts(&|c| c.dist))?;
    Ok(d)
}

fn pose3(g: (f64, f64, f64)) -> Pose2 {
    Pose2::new(g.0, g.1, g.2)
}

fn parse_guesses(
    g: Option<PyReadonlyArray2<'_, f64>>,
    n_pairs: usize,
) -> PyResult<Option<Vec<Pose2>>> {
    let Some(g) = g else { return Ok(None) };
    let s = g.shape();
    if s[1] != 3 || s[0] != n_pairs {
        return Err(PyValueError::new_err(format!(
            "guesses: expected shape ({n_pairs}, 3) for {} scans, got ({}, {})",
            n_pairs + 1,
            s[0],
            s[1]
        )));
    }
    let v = g.as_array();
    let out: Vec<Pose2> = (0..s[0])
        .map(|i| Pose2::new(v[[i, 0]], v[[i, 1]], v[[i, 2]]))
        .collect();
    if let Some(i) = out.iter().position(|p| !p.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "guesses: row {i} is not finite"
        )));
    }
    Ok(Some(out))
}

fn parse_previous(p: Option<(f64, f64, f64)>) -> PyResult<Option<Pose2>> {
    let p = p.map(pose3);
    if p.is_some_and(|g| !g.is_finite()) {
        return Err(PyValueError::new_err(
            "previous: must be three finite numbers",
        ));
    }
    Ok(p)
}

/// (dmax, mu, sigma, branch, n_kept) of one Zhang update.
type ZhangOut = (f64, f64, f64, u8, usize);
/// (row index, distance, ns per query) of `nearest`.
type NearestOut<'py> = (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<f64>>, f64);

type OdoOut<'py> = (
    Bound<'py, numpy::PyArray2<f64>>,
    Bound<'py, PyDict>,
    Bound<'py, PyDict>,
);

fn odo_output<'py>(py: Python<'py>, o: &navscope_core::Odometry) -> PyResult<OdoOut<'py>> {
    let poses = Array2::from_shape_vec(
        (o.poses.len(), 3),
        o.poses.iter().flat_map(|p| [p.x, p.y, p.theta]).collect(),
    )
    .expect("N x 3")
    .into_pyarray(py);
    let rs: Vec<&MatchResult> = o.results.iter().collect();
    Ok((poses, diag_dict(py, &rs)?, trace_dict(py, &rs, 0)?))
}

/// Match two point sets (N, 2), (M, 2) in scan order; NaN rows are ignored. Returns a `Match`, with the
/// correspondences `correspondences` asks for recorded (`none`, `final` or `iterations`).
#[pyfunction]
#[pyo3(signature = (data, model, variant, guess, params=None, correspondences="none"))]
fn match_xy<'py>(
    py: Python<'py>,
    data: PyReadonlyArray2<'py, f64>,
    model: PyReadonlyArray2<'py, f64>,
    variant: &str,
    guess: (f64, f64, f64),
    params: Option<&Bound<'py, PyAny>>,
    correspondences: &str,
) -> PyResult<Bound<'py, PyMatch>> {
    let v = Variant::parse(variant).map_err(core_err)?;
    let p = params_of(params)?;
    let record = Record::parse(correspondences).ok_or_else(|| {
        PyValueError::new_err(format!(
            "correspondences: expected one of none, final, iterations, got {correspondences:?}"
        ))
    })?;
    let d = xy_rows(&data, "data_xy")?;
    let m = xy_rows(&model, "model_xy")?;
    let g = pose3(guess);
    if !g.is_finite() {
        return Err(PyValueError::new_err("guess: must be three finite numbers"));
    }
    let r = guarded(py, "match", move || {
        // the data scan is never a model: its bearings are not needed
        let ds = Scan::data_from_xy(&d);
        let model = Model::new(Scan::from_xy(&m), &p);
        let mut ws = Workspace::new();
        match_scans_recorded(&ds, &model, v, &p, g, &mut ws, record)
    })?;
    py_match(py, r)
}

/// Padded polar scans (N, B) as the core's scans: beam directions once for the whole log, rows read in
/// place when contiguous.
pub(crate) fn polar_scans(
    ranges: &PyReadonlyArray2<'_, f64>,
    angle_min: f64,
    angle_increment: f64,
    range_min: f64,
    range_max: f64,
) -> PyResult<Vec<Scan>> {
    let s = ranges.shape();
    let mut scans = Vec::with_capacity(s[0]);
    if s[0] > 0 {
        let geom = PolarGeometry::new(angle_min, angle_increment, range_min, range_max, s[1])
            .map_err(core_err)?;
        let mut row: Vec<f64> = Vec::new();
        for x in ranges.as_array().rows() {
            scans.push(match x.as_slice() {
                Some(sl) => Scan::from_polar_with(sl, &geom),
                None => {
                    row.clear();
                    row.extend(x.iter().copied());
                    Scan::from_polar_with(&row, &geom)
                }
            });
        }
    }
    Ok(scans)
}

/// Odometry over padded polar scans (N, B). Returns (poses (N, 3), diagnostics dict, iterations dict).
#[pyfunction]
#[pyo3(signature = (ranges, angle_min, angle_increment, range_min, range_max, variant, guesses=None, params=None, previous=None))]
#[allow(clippy::too_many_arguments)]
fn odometry_polar<'py>(
    py: Python<'py>,
    ranges: PyReadonlyArray2<'py, f64>,
    angle_min: f64,
    angle_increment: f64,
    range_min: f64,
    range_max: f64,
    variant: &str,
    guesses: Option<PyReadonlyArray2<'py, f64>>,
    params: Option<&Bound<'py, PyAny>>,
    previous: Option<(f64, f64, f64)>,
) -> PyResult<OdoOut<'py>> {
    let v = Variant::parse(variant).map_err(core_err)?;
    let p = params_of(params)?;
    let prev = parse_previous(previous)?;
    let g = parse_guesses(guesses, ranges.shape()[0].saturating_sub(1))?;
    let scans = polar_scans(&ranges, angle_min, angle_increment, range_min, range_max)?;
    let o = guarded(py, "odometry", move || {
        odometry_with(&scans, v, &p, g.as_deref(), prev)
    })?;
    odo_output(py, &o)
}

/// Odometry over a list of (Ni, 2) point arrays. Returns (poses, diagnostics dict, iterations dict).
#[pyfunction]
#[pyo3(signature = (scans, variant, guesses=None, params=None, previous=None))]
fn odometry_xy<'py>(
    py: Python<'py>,
    scans: Vec<PyReadonlyArray2<'py, f64>>,
    variant: &str,
    guesses: Option<PyReadonlyArray2<'py, f64>>,
    params: Option<&Bound<'py, PyAny>>,
    previous: Option<(f64, f64, f64)>,
) -> PyResult<OdoOut<'py>> {
    let v = Variant::parse(variant).map_err(core_err)?;
    let p = params_of(params)?;
    let prev = parse_previous(previous)?;
    let g = parse_guesses(guesses, scans.len().saturating_sub(1))?;
    let mut pts = Vec::with_capacity(scans.len());
    for (k, a) in scans.iter().enumerate() {
        pts.push(xy_rows(a, &format!("scans[{k}]"))?);
    }
    let o = guarded(py, "odometry", move || {
        let sc: Vec<Scan> = pts.iter().map(|x| Scan::from_xy(x)).collect();
        odometry_with(&sc, v, &p, g.as_deref(), prev)
    })?;
    odo_output(py, &o)
}

/// Zhang's rule, one update: returns (dmax, mu, sigma, branch, n_kept); None when nothing passes dmax_prev.
#[pyfunction]
#[pyo3(signature = (distances, dmax_prev, resolution, xi_bins=16, xi_valley_ratio=0.6))]
fn zhang_threshold(
    distances: PyReadonlyArray1<'_, f64>,
    dmax_prev: f64,
    resolution: f64,
    xi_bins: usize,
    xi_valley_ratio: f64,
) -> PyResult<Option<ZhangOut>> {
    if xi_bins < 2 {
        return Err(PyValueError::new_err("xi_bins: must be at least 2"));
    }
    let d = distances.as_array();
    if d.iter().any(|x| !x.is_finite() || *x < 0.0) {
        return Err(PyValueError::new_err(
            "distances: must be finite and non-negative",
        ));
    }
    let v: Vec<f64> = d.iter().copied().collect();
    Ok(
        zhang_update(&v, dmax_prev, resolution, xi_bins, xi_valley_ratio)
            .map(|u| (u.dmax, u.mu, u.sigma, u.branch, u.n_kept)),
    )
}

/// Nearest model point of every query with one search method, and the time it took (ns per query, best
/// of `repeats`). For tests (exactness) and the benchmark (speed); NaN model rows are dropped first.
#[pyfunction]
#[pyo3(signature = (model, queries, method, repeats=1))]
fn nearest<'py>(
    py: Python<'py>,
    model: PyReadonlyArray2<'py, f64>,
    queries: PyReadonlyArray2<'py, f64>,
    method: &str,
    repeats: usize,
) -> PyResult<NearestOut<'py>> {
    let m = NnMethod::parse(method).map_err(core_err)?;
    let mp = xy_rows(&model, "model")?;
    let q = xy_rows(&queries, "queries")?;
    let (idx, dist, ns) = guarded(py, "nearest", move || {
        let scan = Scan::from_xy(&mp);
        let mut best = f64::INFINITY;
        let mut idx = vec![-1i64; q.len()];
        let mut dist = vec![f64::NAN; q.len()];
        for _ in 0..repeats.max(1) {
            let t0 = std::time::Instant::now();
            let ix = NnIndex::build(&scan.pts, m);
            for (k, p) in q.iter().enumerate() {
                if let Some((j, d2)) = ix.nearest(*p) {
                    idx[k] = scan.rows[j as usize] as i64;
                    dist[k] = d2.sqrt();
                }
            }
            best = best.min(t0.elapsed().as_secs_f64() * 1e9 / q.len().max(1) as f64);
        }
        (idx, dist, best)
    })?;
    Ok((
        PyArray1::from_vec(py, idx),
        PyArray1::from_vec(py, dist),
        ns,
    ))
}

/// Streaming matcher: one scan in, its pose and the meta-data of its match out.
#[pyclass(name = "StreamMatcher", module = "navscope._core")]
struct PyStreamMatcher {
    inner: StreamMatcher,
}

#[pymethods]
impl PyStreamMatcher {
    #[new]
    #[pyo3(signature = (variant, params=None))]
    fn new(variant: &str, params: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let v = Variant::parse(variant).map_err(core_err)?;
        let p = params_of(params)?;
        Ok(PyStreamMatcher {
            inner: StreamMatcher::new(v, p),
        })
    }

    /// Add a scan as (N, 2) points; returns the match dict against the previous scan, or None for the first.
    #[pyo3(signature = (xy, guess=None))]
    fn push_xy<'py>(
        &mut self,
        py: Python<'py>,
        xy: PyReadonlyArray2<'py, f64>,
        guess: Option<(f64, f64, f64)>,
    ) -> PyResult<Option<Bound<'py, PyMatch>>> {
        let pts = xy_rows(&xy, "xy")?;
        let g = guess.map(pose3);
        if g.is_some_and(|g| !g.is_finite()) {
            return Err(PyValueError::new_err("guess: must be three finite numbers"));
        }
        let inner = &mut self.inner;
        let r = guarded(py, "push", move || inner.push(Scan::from_xy(&pts), g))?;
        r.map(|r| py_match(py, r)).transpose()
    }

    /// Add a scan as polar ranges.
    #[pyo3(signature = (ranges, angle_min, angle_increment, range_min, range_max, guess=None))]
    #[allow(clippy::too_many_arguments)]
    fn push_polar<'py>(
        &mut self,
        py: Python<'py>,
        ranges: PyReadonlyArray1<'py, f64>,
        angle_min: f64,
        angle_increment: f64,
        range_min: f64,
        range_max: f64,
        guess: Option<(f64, f64, f64)>,
    ) -> PyResult<Option<Bound<'py, PyMatch>>> {
        let row: Vec<f64> = ranges.as_array().iter().copied().collect();
        let scan = Scan::from_polar(&row, angle_min, angle_increment, range_min, range_max)
            .map_err(core_err)?;
        let g = guess.map(pose3);
        if g.is_some_and(|g| !g.is_finite()) {
            return Err(PyValueError::new_err("guess: must be three finite numbers"));
        }
        let inner = &mut self.inner;
        let r = guarded(py, "push", move || inner.push(scan, g))?;
        r.map(|r| py_match(py, r)).transpose()
    }

    /// Pose of the latest scan in the frame of the first.
    #[getter]
    fn pose(&self) -> (f64, f64, f64) {
        let p = self.inner.pose();
        (p.x, p.y, p.theta)
    }

    #[getter]
    fn count(&self) -> usize {
        self.inner.count()
    }

    #[getter]
    fn variant(&self) -> String {
        self.inner.variant.name()
    }

    fn reset(&mut self) {
        self.inner.reset();
    }
}

/// Odometry against a local map (`map = "local"`), block by block: the map, the pose and the guess policy's
/// prediction carry over from one block of scans to the next, so a log matched in blocks gives the poses of
/// one call over the whole log.
#[pyclass(name = "MapOdometry", module = "navscope._core")]
struct PyMapOdometry {
    inner: MapMatcher,
    ws: Workspace,
}

#[pymethods]
impl PyMapOdometry {
    #[new]
    #[pyo3(signature = (variant, params=None, previous=None))]
    fn new(
        variant: &str,
        params: Option<&Bound<'_, PyAny>>,
        previous: Option<(f64, f64, f64)>,
    ) -> PyResult<Self> {
        let v = Variant::parse(variant).map_err(core_err)?;
        let p = params_of(params)?;
        if p.map != MapPolicy::Local {
            return Err(PyValueError::new_err(
                "map: MapOdometry matches against a local map; set map='local'",
            ));
        }
        let prev = parse_previous(previous)?;
        Ok(PyMapOdometry {
            inner: MapMatcher::with_previous(v, p, prev),
            ws: Workspace::new(),
        })
    }

    /// Push padded polar scans (N, B); `guesses` (N, 3): row i the given increment into scan i from the scan
    /// before it (the row of the very first scan is not used). Returns (poses (N, 3) in the frame of the first
    /// scan ever pushed, diagnostics dict, iterations dict), pair 0 being this block's first match.
    #[pyo3(signature = (ranges, angle_min, angle_increment, range_min, range_max, guesses=None))]
    #[allow(clippy::too_many_arguments)]
    fn extend_polar<'py>(
        &mut self,
        py: Python<'py>,
        ranges: PyReadonlyArray2<'py, f64>,
        angle_min: f64,
        angle_increment: f64,
        range_min: f64,
        range_max: f64,
        guesses: Option<PyReadonlyArray2<'py, f64>>,
    ) -> PyResult<OdoOut<'py>> {
        let s = ranges.shape();
        let g = match guesses {
            None => None,
            Some(g) => {
                if g.shape()[0] != s[0] || g.shape()[1] != 3 {
                    return Err(PyValueError::new_err(format!(
                        "guesses: expected shape ({}, 3), one row per scan, got ({}, {})",
                        s[0],
                        g.shape()[0],
                        g.shape()[1]
                    )));
                }
                let v = g.as_array();
                let out: Vec<Pose2> = (0..s[0])
                    .map(|i| Pose2::new(v[[i, 0]], v[[i, 1]], v[[i, 2]]))
                    .collect();
                if let Some(i) = out.iter().position(|p| !p.is_finite()) {
                    return Err(PyValueError::new_err(format!(
                        "guesses: row {i} is not finite"
                    )));
                }
                Some(out)
            }
        };
        let geom = PolarGeometry::new(angle_min, angle_increment, range_min, range_max, s[1])
            .map_err(core_err)?;
        let r = ranges.as_array();
        let scans: Vec<Scan> = r
            .rows()
            .into_iter()
            .map(|x| Scan::from_polar_with(&x.iter().copied().collect::<Vec<f64>>(), &geom))
            .collect();
        let (inner, ws) = (&mut self.inner, &mut self.ws);
        let o = guarded(py, "odometry", move || {
            let mut o = Odometry {
                poses: Vec::with_capacity(scans.len()),
                results: Vec::with_capacity(scans.len()),
            };
            for (k, sc) in scans.iter().enumerate() {
                if let Some(r) = inner.push(sc, g.as_ref().map(|g| g[k]), ws) {
                    o.results.push(r);
                }
                o.poses.push(inner.pose());
            }
            o
        })?;
        odo_output(py, &o)
    }

    /// Pose of the latest scan in the frame of the first.
    #[getter]
    fn pose(&self) -> (f64, f64, f64) {
        let p = self.inner.pose();
        (p.x, p.y, p.theta)
    }

    /// Scans pushed so far.
    #[getter]
    fn count(&self) -> usize {
        self.inner.count()
    }

    /// Keyframes stored, and the scan indices of the current model's keyframes (nearest first).
    #[getter]
    fn keyframes(&self) -> (Vec<usize>, Vec<usize>) {
        (
            self.inner.map.keyframes().iter().map(|k| k.scan).collect(),
            self.inner.map.active_scans(),
        )
    }
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", navscope_core::version())?;
    let py = m.py();
    m.add("VARIANTS", PyTuple::new(py, VARIANTS)?)?;
    m.add("EXTRA_VARIANTS", PyTuple::new(py, EXTRA_VARIANTS)?)?;
    m.add("REASONS", PyTuple::new(py, REASONS)?)?;
    m.add("HYPOTHESES", PyTuple::new(py, HYPOTHESES)?)?;
    m.add("DIAGNOSTIC_COLUMNS", PyTuple::new(py, DIAGNOSTIC_COLUMNS)?)?;
    m.add("ITERATION_COLUMNS", PyTuple::new(py, ITERATION_COLUMNS)?)?;
    m.add(
        "CORRESPONDENCE_COLUMNS",
        PyTuple::new(py, CORRESPONDENCE_COLUMNS)?,
    )?;
    m.add("PARAMETERS", parameters_py(py)?)?;
    m.add("VARIANT_DEFAULTS", variant_defaults_py(py)?)?;
    m.add_function(wrap_pyfunction!(match_xy, m)?)?;
    m.add_function(wrap_pyfunction!(odometry_polar, m)?)?;
    m.add_function(wrap_pyfunction!(odometry_xy, m)?)?;
    m.add_function(wrap_pyfunction!(zhang_threshold, m)?)?;
    m.add_function(wrap_pyfunction!(nearest, m)?)?;
    reference::register(m)?;
    m.add_class::<PyStreamMatcher>()?;
    m.add_class::<PyMapOdometry>()?;
    m.add_class::<PyMatch>()?;
    m.add_class::<PyParams>()?;
    Ok(())
}
