//! Bindings of the core's multi-scan reference (navscope_core::reference): batch edge matching, fit shares
//! and the robust pose-graph solve. Numpy in and out; the GIL released around the work.

use navscope_core::{
    fit_shares, match_edges, neighbour_pairs, solve_graph, EdgeOptions, GraphEdge, GraphOptions,
    Pose2, Variant, EDGE_STATUSES,
};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::{core_err, guarded, params_of, polar_scans};

fn poses_of(a: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Vec<Pose2>> {
    let s = a.as_array();
    if s.ncols() != 3 {
        return Err(PyValueError::new_err(format!(
            "{what}: expected an (N, 3) array of poses, got {} columns",
            s.ncols()
        )));
    }
    Ok(s.rows()
        .into_iter()
        .map(|r| Pose2::new(r[0], r[1], r[2]))
        .collect())
}

fn pairs_of(a: &PyReadonlyArray2<'_, i64>, n: usize, what: &str) -> PyResult<Vec<(u32, u32)>> {
    let s = a.as_array();
    if s.ncols() != 2 {
        return Err(PyValueError::new_err(format!(
            "{what}: expected an (E, 2) array of scan indices, got {} columns",
            s.ncols()
        )));
    }
    let mut out = Vec::with_capacity(s.nrows());
    for (k, r) in s.rows().into_iter().enumerate() {
        let ok = |v: i64| v >= 0 && (v as usize) < n;
        if !ok(r[0]) || !ok(r[1]) {
            return Err(PyValueError::new_err(format!(
                "{what}: row {k} = ({}, {}) names a scan outside 0..{n}",
                r[0], r[1]
            )));
        }
        out.push((r[0] as u32, r[1] as u32));
    }
    Ok(out)
}

fn poses_array<'py>(py: Python<'py>, p: &[Pose2]) -> Bound<'py, numpy::PyArray2<f64>> {
    Array2::from_shape_vec(
        (p.len(), 3),
        p.iter().flat_map(|q| [q.x, q.y, q.theta]).collect(),
    )
    .expect("N x 3")
    .into_pyarray(py)
}

fn stack3<'py>(py: Python<'py>, ms: &[[[f64; 3]; 3]]) -> Bound<'py, numpy::PyArray3<f64>> {
    Array3::from_shape_vec(
        (ms.len(), 3, 3),
        ms.iter()
            .flat_map(|m| m.iter().flatten().copied())
            .collect(),
    )
    .expect("E x 3 x 3")
    .into_pyarray(py)
}

fn edge_options(d: Option<&Bound<'_, PyDict>>) -> PyResult<EdgeOptions> {
    let mut o = EdgeOptions::default();
    let Some(d) = d else {
        return Ok(o);
    };
    for (k, v) in d.iter() {
        let key: String = k.extract()?;
        if key == "threads" {
            o.threads = v.extract()?;
            continue;
        }
        let x: f64 = v.extract()?;
        if !(x.is_finite() && x >= 0.0) {
            return Err(PyValueError::new_err(format!(
                "{key}: {x} must be a finite number >= 0"
            )));
        }
        match key.as_str() {
            "min_kept_ratio" => o.min_kept_ratio = x,
            "max_move_t" => o.max_move_t = x,
            "max_move_theta" => o.max_move_theta = x,
            "cov_scale" => o.cov_scale = x,
            "cov_floor_t" => o.cov_floor_t = x,
            "cov_floor_theta" => o.cov_floor_theta = x,
            _ => return Err(PyValueError::new_err(format!("{key}: unknown edge option"))),
        }
    }
    Ok(o)
}

/// Index pairs (E, 2) of each scan with its next `neighbours` scans within `window` seconds.
#[pyfunction]
fn reference_pairs<'py>(
    py: Python<'py>,
    stamps: PyReadonlyArray1<'py, f64>,
    neighbours: usize,
    window: f64,
) -> PyResult<Bound<'py, numpy::PyArray2<i64>>> {
    let t = stamps.as_array().to_vec();
    let p = neighbour_pairs(&t, neighbours, window);
    Ok(Array2::from_shape_vec(
        (p.len(), 2),
        p.iter().flat_map(|&(i, j)| [i as i64, j as i64]).collect(),
    )
    .expect("E x 2")
    .into_pyarray(py))
}

/// Match every pair (i, j) of `pairs` (sorted by i): scan j against scan i from `poses[i]^-1 poses[j]`,
/// batch and in parallel. Returns a dict of per-edge columns.
#[pyfunction]
#[pyo3(signature = (ranges, angle_min, angle_increment, range_min, range_max, poses, pairs, variant, params=None, options=None))]
#[allow(clippy::too_many_arguments)]
fn reference_edges<'py>(
    py: Python<'py>,
    ranges: PyReadonlyArray2<'py, f64>,
    angle_min: f64,
    angle_increment: f64,
    range_min: f64,
    range_max: f64,
    poses: PyReadonlyArray2<'py, f64>,
    pairs: PyReadonlyArray2<'py, i64>,
    variant: &str,
    params: Option<&Bound<'py, PyAny>>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let v = Variant::parse(variant).map_err(core_err)?;
    let p = params_of(params)?;
    let o = edge_options(options)?;
    let scans = polar_scans(&ranges, angle_min, angle_increment, range_min, range_max)?;
    let ps = poses_of(&poses, "poses")?;
    let pr = pairs_of(&pairs, scans.len(), "pairs")?;
    let edges = guarded(py, "reference edges", move || {
        match_edges(&scans, &ps, &pr, v, &p, &o)
    })?
    .map_err(core_err)?;
    let d = PyDict::new(py);
    let col = |f: &dyn Fn(&navscope_core::EdgeMatch) -> f64| -> Array1<f64> {
        edges.iter().map(f).collect()
    };
    d.set_item(
        "i",
        edges
            .iter()
            .map(|e| e.i as i64)
            .collect::<Array1<i64>>()
            .into_pyarray(py),
    )?;
    d.set_item(
        "j",
        edges
            .iter()
            .map(|e| e.j as i64)
            .collect::<Array1<i64>>()
            .into_pyarray(py),
    )?;
    let pose: Vec<Pose2> = edges.iter().map(|e| e.pose).collect();
    let guess: Vec<Pose2> = edges.iter().map(|e| e.guess).collect();
    d.set_item("pose", poses_array(py, &pose))?;
    d.set_item("guess", poses_array(py, &guess))?;
    let status: Vec<&str> = edges.iter().map(|e| e.status.name()).collect();
    d.set_item("status", status)?;
    let reason: Vec<&str> = edges.iter().map(|e| e.reason.name()).collect();
    d.set_item("reason", reason)?;
    d.set_item("n_points", col(&|e| e.n_points as f64).into_pyarray(py))?;
    d.set_item("n_valid", col(&|e| e.n_valid as f64).into_pyarray(py))?;
    d.set_item("residual", col(&|e| e.residual).into_pyarray(py))?;
    d.set_item("condition", col(&|e| e.condition).into_pyarray(py))?;
    d.set_item("time_us", col(&|e| e.time_us).into_pyarray(py))?;
    let info: Vec<[[f64; 3]; 3]> = edges.iter().map(|e| e.info).collect();
    d.set_item("info", stack3(py, &info))?;
    Ok(d)
}

/// For each pair (i, j) at its relative pose `rel` (scan j in the frame of scan i): the valid points of scan
/// j within `radius` of scan i, and its valid points. Returns (inliers (E,), n_points (E,)).
#[pyfunction]
#[pyo3(signature = (ranges, angle_min, angle_increment, range_min, range_max, pairs, rel, variant, radius, params=None))]
#[allow(clippy::too_many_arguments)]
fn reference_fit<'py>(
    py: Python<'py>,
    ranges: PyReadonlyArray2<'py, f64>,
    angle_min: f64,
    angle_increment: f64,
    range_min: f64,
    range_max: f64,
    pairs: PyReadonlyArray2<'py, i64>,
    rel: PyReadonlyArray2<'py, f64>,
    variant: &str,
    radius: f64,
    params: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyTuple>> {
    let v = Variant::parse(variant).map_err(core_err)?;
    let p = params_of(params)?;
    let scans = polar_scans(&ranges, angle_min, angle_increment, range_min, range_max)?;
    let pr = pairs_of(&pairs, scans.len(), "pairs")?;
    let rl = poses_of(&rel, "rel")?;
    let out = guarded(py, "reference fit", move || {
        fit_shares(&scans, &pr, &rl, v, &p, radius)
    })?
    .map_err(core_err)?;
    let inl: Array1<i64> = out.iter().map(|o| o.0 as i64).collect();
    let n: Array1<i64> = out.iter().map(|o| o.1 as i64).collect();
    PyTuple::new(py, [inl.into_pyarray(py), n.into_pyarray(py)])
}

/// Solve the pose graph: `init` (N, 3), edges `ij` (E, 2), measurements `z` (E, 3), information `info`
/// (E, 3, 3), `robust` (E,) whether the Cauchy weight applies. Returns a dict: poses (N, 3), weights (E,),
/// chi2 (E,), pair_covariance (N-1, 3, 3), iterations, converged.
#[pyfunction]
#[pyo3(signature = (init, ij, z, info, robust, cauchy=2.0, max_iterations=20, tol=1e-5))]
#[allow(clippy::too_many_arguments)]
fn solve_pose_graph<'py>(
    py: Python<'py>,
    init: PyReadonlyArray2<'py, f64>,
    ij: PyReadonlyArray2<'py, i64>,
    z: PyReadonlyArray2<'py, f64>,
    info: PyReadonlyArray3<'py, f64>,
    robust: PyReadonlyArray1<'py, bool>,
    cauchy: f64,
    max_iterations: usize,
    tol: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let x0 = poses_of(&init, "init")?;
    let pr = pairs_of(&ij, x0.len(), "ij")?;
    let zs = poses_of(&z, "z")?;
    let inf = info.as_array();
    let rb = robust.as_array();
    if zs.len() != pr.len() || inf.shape() != [pr.len(), 3, 3] || rb.len() != pr.len() {
        return Err(PyValueError::new_err(format!(
            "edges: ij has {} rows, z {}, info shape {:?}, robust {}: expected (E, 3), (E, 3, 3), (E,)",
            pr.len(),
            zs.len(),
            inf.shape(),
            rb.len()
        )));
    }
    if !(cauchy.is_finite() && tol.is_finite() && tol > 0.0) {
        return Err(PyValueError::new_err(
            "cauchy and tol must be finite (tol > 0)",
        ));
    }
    let edges: Vec<GraphEdge> = pr
        .iter()
        .enumerate()
        .map(|(k, &(i, j))| {
            let mut m = [[0.0; 3]; 3];
            for (r, row) in m.iter_mut().enumerate() {
                for (c, v) in row.iter_mut().enumerate() {
                    *v = inf[[k, r, c]];
                }
            }
            GraphEdge {
                i: i as usize,
                j: j as usize,
                z: zs[k],
                info: m,
                robust: rb[k],
            }
        })
        .collect();
    let opts = GraphOptions {
        cauchy,
        max_iterations,
        tol,
        ..GraphOptions::default()
    };
    let sol =
        guarded(py, "pose graph", move || solve_graph(&x0, &edges, &opts))?.map_err(core_err)?;
    let d = PyDict::new(py);
    d.set_item("poses", poses_array(py, &sol.poses))?;
    d.set_item("weights", Array1::from(sol.weights).into_pyarray(py))?;
    d.set_item("chi2", Array1::from(sol.chi2).into_pyarray(py))?;
    d.set_item("pair_covariance", stack3(py, &sol.pair_covariance))?;
    d.set_item("iterations", sol.iterations)?;
    d.set_item("converged", sol.converged)?;
    Ok(d)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("EDGE_STATUSES", PyTuple::new(m.py(), EDGE_STATUSES)?)?;
    m.add_function(wrap_pyfunction!(reference_pairs, m)?)?;
    m.add_function(wrap_pyfunction!(reference_edges, m)?)?;
    m.add_function(wrap_pyfunction!(reference_fit, m)?)?;
    m.add_function(wrap_pyfunction!(solve_pose_graph, m)?)?;
    Ok(())
}
