//! `pcresample._native`: the extension module under the `pcresample` Python package. A thin
//! layer over the core's front door ([`pcresample_core::Pipeline`]): numpy arrays in,
//! numpy arrays out, every computation off the GIL (`detached.rs`). The package's
//! `__init__.py` gives these functions their documented signatures; this module checks
//! and converts, and the core does the work.

mod arrays;
mod detached;
mod errors;
mod files;
mod options;

use arrays::{indices, xyz_of, Xyz};
use detached::detached;
use errors::to_py;
use numpy::{IntoPyArray, PyArray1, PyArrayMethods};
use options::Options;
use pcresample_core as core;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::atomic::{AtomicUsize, Ordering};

/// GPU engines opened in this process (each compiles every kernel once).
static GPU_ENGINES: AtomicUsize = AtomicUsize::new(0);

/// An opened device: a GPU context with its compiled kernels, or the CPU path.
#[pyclass(frozen, module = "pcresample._native")]
struct Engine {
    inner: core::Engine,
}

#[pymethods]
impl Engine {
    /// Opens `device`: "auto" (a hardware GPU when one opens, else the CPU), "gpu" or "cpu".
    #[new]
    fn new(py: Python<'_>, device: &str) -> PyResult<Self> {
        let choice: core::DeviceChoice = device.parse().map_err(|e| to_py(py, e))?;
        let inner = py.detach(|| core::Engine::open(choice)).map_err(|e| to_py(py, e))?;
        if inner.gpu().is_some() {
            GPU_ENGINES.fetch_add(1, Ordering::Relaxed);
        }
        Ok(Self { inner })
    }

    /// One line naming the device, e.g. "CPU: 8 threads".
    #[getter]
    fn description(&self) -> String {
        self.inner.describe()
    }

    /// "gpu" or "cpu".
    #[getter]
    fn kind(&self) -> &'static str {
        if self.inner.gpu().is_some() {
            "gpu"
        } else {
            "cpu"
        }
    }
}

/// How many GPU engines this process has opened (tests check that calls reuse one).
#[pyfunction]
fn gpu_engines_opened() -> usize {
    GPU_ENGINES.load(Ordering::Relaxed)
}

/// One attribute signal: its channels (each N values) and weight.
type Signal = (Vec<f32>, f32);

/// Resamples `xyz`: a dict of the sample's arrays, the scores, sigma and the timings.
#[pyfunction]
#[pyo3(signature = (engine, xyz, options, attributes, progress=None))]
fn resample<'py>(
    py: Python<'py>,
    engine: &Engine,
    xyz: &Bound<'py, PyAny>,
    options: Options,
    attributes: Vec<Signal>,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let config = options.config(!attributes.is_empty()).map_err(|e| to_py(py, e))?;
    let points = xyz_of(xyz)?;
    let out = run(py, engine, points, config, &attributes, progress.as_ref())?;
    let d = PyDict::new(py);
    let s = out.sample;
    d.set_item("indices", indices(py, &s.indices))?;
    d.set_item("multiplicity", s.multiplicity.into_pyarray(py))?;
    d.set_item("probability", s.probability.into_pyarray(py))?;
    d.set_item("weights", s.weight.into_pyarray(py))?;
    d.set_item("draws", s.draws)?;
    d.set_item("scores", out.scores.into_pyarray(py))?;
    d.set_item("sigma", out.sigma)?;
    d.set_item("graph", out.graph.to_string())?;
    d.set_item("device", engine.inner.describe())?;
    let t = PyDict::new(py);
    t.set_item("graph", out.seconds.graph)?;
    t.set_item("filter", out.seconds.filter)?;
    t.set_item("sample", out.seconds.sample)?;
    d.set_item("timings", t)?;
    Ok(d)
}

/// The pipeline's run on `points` off the GIL: the cloud is made (recentred) and resampled
/// on a worker thread while this thread watches for Ctrl-C and reports progress.
fn run(
    py: Python<'_>,
    engine: &Engine,
    points: Xyz<'_>,
    config: core::Config,
    attributes: &[Signal],
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<core::Output> {
    let inner = &engine.inner;
    detached(py, progress, move |watch| {
        let cloud = points.cloud()?;
        let signals: Vec<core::filter::Attribute<'_>> = attributes
            .iter()
            .map(|(values, weight)| core::filter::Attribute {
                values,
                weight: *weight,
            })
            .collect();
        core::Pipeline::new(inner, config)?
            .with_progress(watch.clone())
            .run_with(&cloud, &signals)
    })
}

/// The denoised coordinates ½ (I + D⁻¹W) X, (N, 3) float64 in the input's frame.
#[pyfunction]
#[pyo3(signature = (engine, xyz, options, progress=None))]
fn denoise<'py>(
    py: Python<'py>,
    engine: &Engine,
    xyz: &Bound<'py, PyAny>,
    options: Options,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<(Bound<'py, PyAny>, f32)> {
    let graph = options
        .graph_config(core::GraphKind::default())
        .map_err(|e| to_py(py, e))?;
    let points = xyz_of(xyz)?;
    let inner = &engine.inner;
    let (moved, sigma) = detached(py, progress.as_ref(), move |_| {
        let cloud = points.cloud()?;
        let d = inner.denoise(&cloud, &graph)?;
        let o = cloud.origin();
        let world: Vec<f64> = d
            .positions
            .iter()
            .flat_map(|p| [0, 1, 2].map(|a| o[a] + f64::from(p[a])))
            .collect();
        Ok((world, d.sigma))
    })?;
    let n = moved.len() / 3;
    Ok((moved.into_pyarray(py).reshape([n, 3])?.into_any(), sigma))
}

/// A graph as scipy builds its CSR matrix: row offsets, neighbours, weights, and sigma.
type Csr<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i32>>,
    Bound<'py, PyArray1<f32>>,
    f32,
);

/// The weighted graph in CSR form: (offsets int64, neighbours int32, weights float32,
/// sigma), rows in input order.
#[pyfunction]
#[pyo3(signature = (engine, xyz, options))]
fn graph<'py>(py: Python<'py>, engine: &Engine, xyz: &Bound<'py, PyAny>, options: Options) -> PyResult<Csr<'py>> {
    let config = options
        .graph_config(core::GraphKind::default())
        .map_err(|e| to_py(py, e))?;
    let points = xyz_of(xyz)?;
    let inner = &engine.inner;
    let g = detached(py, None, move |_| inner.build_graph(&points.cloud()?, &config))?;
    let offsets: Vec<i64> = g.offsets.iter().map(|&o| o as i64).collect();
    let neighbours = i32_indices(py, &g.neighbors)?;
    Ok((
        offsets.into_pyarray(py),
        neighbours,
        g.weights.into_pyarray(py),
        g.sigma,
    ))
}

/// Neighbour indices as int32 (scipy's CSR index type); a cloud of 2^31 points or more
/// would not fit.
fn i32_indices<'py>(py: Python<'py>, v: &[u32]) -> PyResult<Bound<'py, PyArray1<i32>>> {
    let out: Result<Vec<i32>, _> = v.iter().map(|&i| i32::try_from(i)).collect();
    let out = out.map_err(|_| to_py(py, core::Error::TooLarge("a graph of 2^31 points or more".into())))?;
    Ok(out.into_pyarray(py))
}

/// The evaluation of `methods` at M points: one dict per method.
#[pyfunction]
#[pyo3(signature = (engine, xyz, methods, count, seed, trials, progress=None))]
#[allow(clippy::too_many_arguments, reason = "the Python signature")]
fn evaluate<'py>(
    py: Python<'py>,
    engine: &Engine,
    xyz: &Bound<'py, PyAny>,
    methods: Vec<String>,
    count: usize,
    seed: u64,
    trials: usize,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let chosen = methods
        .iter()
        .map(|name| {
            core::eval::Method::ALL
                .into_iter()
                .find(|m| m.name() == name)
                .ok_or_else(|| {
                    let all: Vec<&str> = core::eval::Method::ALL.iter().map(|m| m.name()).collect();
                    errors::parameter(
                        py,
                        format!("unknown method `{name}` (expected one of: {})", all.join(", ")),
                    )
                })
        })
        .collect::<PyResult<Vec<_>>>()?;
    let points = xyz_of(xyz)?;
    let inner = &engine.inner;
    let results = detached(py, progress.as_ref(), move |watch| {
        let cloud = points.cloud()?;
        let reference = core::eval::Reference::new(cloud.positions())?;
        let mut out = Vec::with_capacity(chosen.len());
        for (i, &method) in chosen.iter().enumerate() {
            watch.at(i, chosen.len());
            out.push(core::eval::evaluate(
                &cloud, &reference, method, count, seed, trials, inner,
            )?);
            if watch.cancelled() {
                return Err(core::Error::Cancelled);
            }
        }
        Ok(out)
    })?;
    results.iter().map(|e| evaluation(py, e)).collect()
}

/// The metrics of a kept subset `indices` of `xyz`, with `trials` ICP trials.
#[pyfunction]
#[pyo3(signature = (xyz, indices, seed, trials))]
fn measure<'py>(
    py: Python<'py>,
    xyz: &Bound<'py, PyAny>,
    indices: numpy::PyReadonlyArray1<'py, i64>,
    seed: u64,
    trials: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let points = xyz_of(xyz)?;
    let kept = arrays::u32_indices(py, indices.as_slice()?, points.len())?;
    let (metrics, registration) = detached(py, None, move |_| {
        let cloud = points.cloud()?;
        let reference = core::eval::Reference::new(cloud.positions())?;
        let distinct = reference.distinct(&kept)?;
        let metrics = reference.metrics(&distinct)?;
        let registration = core::eval::icp::register(&reference.points, &distinct, reference.spacing, trials, seed)?;
        Ok((metrics, registration))
    })?;
    let d = metrics_dict(py, &metrics)?;
    registration_items(&d, &registration)?;
    Ok(d)
}

fn evaluation<'py>(py: Python<'py>, e: &core::eval::Evaluation) -> PyResult<Bound<'py, PyDict>> {
    let d = metrics_dict(py, &e.metrics)?;
    d.set_item("method", e.method.name())?;
    d.set_item("seconds", e.seconds)?;
    registration_items(&d, &e.registration)?;
    Ok(d)
}

fn metrics_dict<'py>(py: Python<'py>, m: &core::eval::Metrics) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("kept", m.kept)?;
    d.set_item("chamfer_h", m.chamfer_h)?;
    d.set_item("hausdorff95_h", m.hausdorff95_h)?;
    d.set_item("feature_share", m.feature_share)?;
    d.set_item("feature_ratio", m.feature_ratio)?;
    d.set_item("normal_deviation_deg", m.normal_deviation_deg)?;
    Ok(d)
}

fn registration_items(d: &Bound<'_, PyDict>, r: &core::eval::Registration) -> PyResult<()> {
    d.set_item("icp_trials", r.trials)?;
    // (median, min, max) over the trials.
    let spread = |s: &core::eval::Spread| (s.median, s.min, s.max);
    d.set_item("icp_translation_h", spread(&r.translation_h))?;
    d.set_item("icp_rotation_deg", spread(&r.rotation_deg))?;
    Ok(())
}

/// The names of the evaluation's methods, baselines first.
#[pyfunction]
fn methods() -> Vec<&'static str> {
    core::eval::Method::ALL.iter().map(|m| m.name()).collect()
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Engine>()?;
    m.add_function(wrap_pyfunction!(resample, m)?)?;
    m.add_function(wrap_pyfunction!(denoise, m)?)?;
    m.add_function(wrap_pyfunction!(graph, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(measure, m)?)?;
    m.add_function(wrap_pyfunction!(methods, m)?)?;
    m.add_function(wrap_pyfunction!(gpu_engines_opened, m)?)?;
    m.add_function(wrap_pyfunction!(files::read, m)?)?;
    m.add_function(wrap_pyfunction!(files::write, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
