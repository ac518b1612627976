//! `ehac._ehac`: the native half of the Python package. It wraps the `ehac` library
//! (`Model`, `SimResult`) and the optimizer; the Python half (`ehac/__init__.py`)
//! turns results into numpy arrays and runs studies on Dask.
//!
//! Simulations run with the GIL released, on a clone of the model (two `Arc`s and
//! the parameter overrides), so other Python threads go on and a `set` during a run
//! cannot change it.

use std::path::{Path, PathBuf};

use ehac::{CompileOptions, SimOptions, SimResult};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyKeyError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{IntoPyDict, PyBytes, PyDict};

create_exception!(_ehac, Error, PyException, "Any failure of ehac, with its rendered diagnostic.");
create_exception!(_ehac, CompileError, Error, "A model that does not compile.");
create_exception!(_ehac, SimulationError, Error, "A simulation that failed (solver, initialization).");
create_exception!(_ehac, StudyError, Error, "An optimizer study that cannot run.");

/// An exception of type `E` whose message is the rendered diagnostics and whose
/// `codes` attribute lists their codes.
fn diagnostics<E: pyo3::PyTypeInfo>(py: Python<'_>, e: &ehac::Error) -> PyErr {
    let err = PyErr::new::<E, _>(e.render());
    let _ = err.value(py).setattr("codes", e.codes());
    err
}

fn compile_options(model: Option<String>, libraries: Vec<PathBuf>, interpreter: bool) -> CompileOptions {
    CompileOptions {
        libraries,
        model,
        interpreter,
        ..CompileOptions::default()
    }
}

/// Compiles a model file.
#[pyfunction]
#[pyo3(signature = (path, *, model=None, libraries=Vec::new(), interpreter=false))]
fn compile(
    py: Python<'_>,
    path: PathBuf,
    model: Option<String>,
    libraries: Vec<PathBuf>,
    interpreter: bool,
) -> PyResult<Model> {
    let options = compile_options(model, libraries, interpreter);
    let compiled = py.detach(|| ehac::Model::compile_file(&path, &options));
    compiled
        .map(|model| Model { model })
        .map_err(|e| diagnostics::<CompileError>(py, &e))
}

/// Compiles model source text; `name` is the file name its messages show.
#[pyfunction]
#[pyo3(signature = (text, *, name="<string>".to_string(), model=None, libraries=Vec::new(), interpreter=false))]
fn compile_string(
    py: Python<'_>,
    text: String,
    name: String,
    model: Option<String>,
    libraries: Vec<PathBuf>,
    interpreter: bool,
) -> PyResult<Model> {
    let options = compile_options(model, libraries, interpreter);
    let compiled = py.detach(|| ehac::Model::compile_str(&name, &text, &options));
    compiled
        .map(|model| Model { model })
        .map_err(|e| diagnostics::<CompileError>(py, &e))
}

/// A parameter value from Python: a number in SI units or text with a unit.
#[derive(FromPyObject)]
enum Value {
    Number(f64),
    Text(String),
}

/// Sets one parameter: an unknown name is a `KeyError` (with the similar names), a
/// structural parameter or a bad unit a `ValueError`.
fn set(model: &mut ehac::Model, name: &str, value: &Value) -> PyResult<()> {
    let set = match value {
        Value::Number(v) => model.set(name, *v),
        Value::Text(t) => model.set_text(name, t),
    };
    set.map_err(|e| match e.codes().as_slice() {
        [UNKNOWN_PARAMETER] => PyKeyError::new_err(e.render().trim_end().to_string()),
        _ => PyValueError::new_err(e.render().trim_end().to_string()),
    })
}

/// The code of `Model::set`'s error for a name the model does not have.
const UNKNOWN_PARAMETER: &str = "E0602";

/// A compiled model and the parameter values of its next simulation.
#[pyclass(module = "ehac._ehac")]
struct Model {
    model: ehac::Model,
}

#[pyclass(module = "ehac._ehac", frozen)]
struct Options(SimOptions);

#[pymethods]
impl Options {
    #[new]
    #[pyo3(signature = (*, start=None, stop=None, interval=None, tolerance=None, outputs=Vec::new(), atol=None, times=None, solver=None, step=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        start: Option<f64>,
        stop: Option<f64>,
        interval: Option<f64>,
        tolerance: Option<f64>,
        outputs: Vec<String>,
        atol: Option<f64>,
        times: Option<Vec<f64>>,
        solver: Option<String>,
        step: Option<f64>,
    ) -> PyResult<Options> {
        let solver = solver
            .map(|name| name.parse::<ehac::Solver>())
            .transpose()
            .map_err(PyValueError::new_err)?;
        Ok(Options(SimOptions {
            start,
            stop,
            interval,
            tolerance,
            outputs,
            atol,
            times,
            solver,
            step,
            ..SimOptions::default()
        }))
    }
}

#[pymethods]
impl Model {
    #[getter]
    fn name(&self) -> String {
        self.model.compiled().name.clone()
    }

    /// Warnings of the compilation, rendered; empty when there are none.
    #[getter]
    fn warnings(&self) -> String {
        self.model.warnings()
    }

    #[getter]
    fn is_native(&self) -> bool {
        self.model.is_native()
    }

    /// Every recordable variable, in declaration order.
    #[getter]
    fn variables(&self) -> Vec<String> {
        self.model.compiled().outputs.iter().map(|o| o.name.clone()).collect()
    }

    /// The unit of every parameter and variable.
    #[getter]
    fn units(&self) -> Vec<(String, String)> {
        let c = self.model.compiled();
        let params = c.params.iter().map(|p| (p.name.clone(), p.dim.to_string()));
        let outputs = c.outputs.iter().map(|o| (o.name.clone(), o.dim.to_string()));
        params.chain(outputs).collect()
    }

    /// The current value of every parameter (SI), derived ones evaluated.
    fn parameters(&self) -> Vec<(String, f64)> {
        let names = self.model.compiled().params.iter().map(|p| p.name.clone());
        names.zip(self.model.parameter_values()).collect()
    }

    /// Names of the parameters that can be set without compiling again.
    fn settable(&self) -> Vec<String> {
        let params = &self.model.compiled().params;
        params.iter().filter(|p| !p.structural).map(|p| p.name.clone()).collect()
    }

    fn get(&self, name: &str) -> PyResult<f64> {
        match self.model.parameter(name) {
            Some(v) => Ok(v),
            // `set` on a copy words the error, with the similar names.
            None => set(&mut self.model.clone(), name, &Value::Number(0.0)).map(|()| f64::NAN),
        }
    }

    fn set(&mut self, name: &str, value: Value) -> PyResult<()> {
        set(&mut self.model, name, &value)
    }

    fn reset(&mut self) {
        self.model.reset();
    }

    fn copy(&self) -> Model {
        Model {
            model: self.model.clone(),
        }
    }

    fn simulate(&self, py: Python<'_>, options: &Options) -> PyResult<Result> {
        let model = self.model.clone();
        let result = py.detach(|| model.simulate(&options.0));
        match result {
            Ok(result) => Ok(Result { result, model }),
            Err(e) => Err(diagnostics::<SimulationError>(py, &e)),
        }
    }

    /// Linearizes about the time `at` of a run, or with `steady` about a steady state:
    /// the names, the operating point, the matrices A, B, C, D as lists of rows and
    /// the eigenvalues of A as (real, imaginary) pairs.
    #[pyo3(signature = (options, at=None, steady=false))]
    fn linearize<'py>(
        &self,
        py: Python<'py>,
        options: &Options,
        at: Option<f64>,
        steady: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let point = match (at, steady) {
            (Some(t), false) => ehac::OperatingPoint::At(t),
            (None, true) => ehac::OperatingPoint::Steady,
            _ => return Err(PyValueError::new_err("give either `at` (a time) or `steady=True`")),
        };
        let model = self.model.clone();
        let lin = py
            .detach(|| model.linearize(point, &options.0))
            .map_err(|e| diagnostics::<SimulationError>(py, &e))?;
        let modes = lin.modes().map_err(PyValueError::new_err)?;
        let rows = |m: &ehac::faer::Mat<f64>| -> Vec<Vec<f64>> {
            (0..m.nrows()).map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect()).collect()
        };
        let out = PyDict::new(py);
        out.set_item("time", lin.time)?;
        out.set_item("states", &lin.states)?;
        out.set_item("inputs", &lin.inputs)?;
        out.set_item("outputs", &lin.outputs)?;
        out.set_item("outputs_are_states", lin.outputs_are_states)?;
        out.set_item("x", &lin.x)?;
        out.set_item("u", &lin.u)?;
        out.set_item("a", rows(&lin.a))?;
        out.set_item("b", rows(&lin.b))?;
        out.set_item("c", rows(&lin.c))?;
        out.set_item("d", rows(&lin.d))?;
        let eigenvalues: Vec<(f64, f64)> = modes.iter().map(|m| (m.eigenvalue.re, m.eigenvalue.im)).collect();
        out.set_item("eigenvalues", eigenvalues)?;
        Ok(out)
    }

    /// Runs one simulation per parameter set on `threads` threads (default: one per
    /// core). A failed run is its `SimulationError` in the list when `keep_errors`,
    /// else the first failure is raised.
    #[pyo3(signature = (runs, options, threads=None, keep_errors=false))]
    fn sweep(
        &self,
        py: Python<'_>,
        runs: Vec<Vec<(String, Value)>>,
        options: &Options,
        threads: Option<usize>,
        keep_errors: bool,
    ) -> PyResult<Vec<Py<PyAny>>> {
        let mut models = Vec::with_capacity(runs.len());
        for run in &runs {
            let mut model = self.model.clone();
            for (name, value) in run {
                set(&mut model, name, value)?;
            }
            models.push(model);
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.unwrap_or(0))
            .build()
            .map_err(|e| PyValueError::new_err(format!("cannot start worker threads: {e}")))?;
        let results: Vec<std::result::Result<SimResult, ehac::Error>> = py.detach(|| {
            use rayon::prelude::*;
            pool.install(|| models.par_iter().map(|m| m.simulate(&options.0)).collect())
        });
        let mut out = Vec::with_capacity(results.len());
        for (k, (result, model)) in results.into_iter().zip(models).enumerate() {
            match result {
                Ok(result) => out.push(Py::new(py, Result { result, model })?.into_any()),
                Err(e) => {
                    let err = diagnostics::<SimulationError>(py, &e);
                    let _ = err.value(py).setattr("run", k);
                    if !keep_errors {
                        return Err(err);
                    }
                    out.push(err.into_value(py).into_any());
                }
            }
        }
        Ok(out)
    }
}

/// The sampled result of one simulation, with the model and parameters it ran with.
#[pyclass(module = "ehac._ehac", frozen)]
struct Result {
    result: SimResult,
    model: ehac::Model,
}

#[pymethods]
impl Result {
    /// A result from its samples as `data` gives them, computed elsewhere (a Dask
    /// worker) with the parameters `model` has now.
    #[staticmethod]
    fn from_samples(model: &Model, names: Vec<String>, units: Vec<String>, data: &[u8], events: usize) -> PyResult<Result> {
        Ok(Result {
            result: samples(names, units, data, events)?,
            model: model.model.clone(),
        })
    }

    #[getter]
    fn names(&self) -> Vec<String> {
        self.result.names.clone()
    }

    #[getter]
    fn units(&self) -> Vec<String> {
        self.result.units.clone()
    }

    #[getter]
    fn events(&self) -> usize {
        self.result.events
    }

    /// Solver statistics: steps, residual and Jacobian evaluations, ...
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = &self.result.stats;
        let d = PyDict::new(py);
        d.set_item("steps", s.steps)?;
        d.set_item("residual_evals", s.residual_evals)?;
        d.set_item("jacobian_evals", s.jacobian_evals)?;
        Ok(d)
    }

    /// The samples as little-endian doubles, row-major: per output time, the time and
    /// then every output (numpy reads them without a copy).
    fn data<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        let width = self.result.names.len() + 1;
        let mut bytes = Vec::with_capacity(self.result.time.len() * width * 8);
        for (t, row) in self.result.time.iter().zip(&self.result.rows) {
            bytes.extend(t.to_le_bytes());
            row.iter().for_each(|v| bytes.extend(v.to_le_bytes()));
        }
        PyBytes::new(py, &bytes)
    }

    /// Writes the result in the format the extension names: MAT v4 (Dymola/OpenModelica
    /// layout) for `.mat`, CSV for `.csv`; any other extension raises `OSError`.
    fn write(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let written = py.detach(|| ehac::results::write(&self.result, &self.model, &path));
        written.map_err(pyo3::exceptions::PyOSError::new_err)
    }

    /// The step-response criteria of `ehac metrics` (Dörr et al. 2022, Eq. 7–11), in
    /// their order: ITSE, rise time, settling time, overshoot and, given `control`,
    /// noise.
    #[pyo3(signature = (output, step, control=None, band=0.02))]
    fn metrics(
        &self,
        output: String,
        step: (f64, f64, f64),
        control: Option<String>,
        band: f64,
    ) -> PyResult<Vec<(String, f64)>> {
        use ehac_optimize::criteria::{Criteria, FinalValue, Signals, Step};
        let (time, from, to) = step;
        let signals = Signals {
            output,
            setpoint: None,
            control,
        };
        let criteria = Criteria::standard(Step { time, from, to }, signals, band, FinalValue::Setpoint);
        let values = criteria
            .evaluate(&self.result)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let names = criteria.names().into_iter().map(str::to_string);
        Ok(names.zip(values).collect())
    }
}

/// A result from samples as `Result.data` writes them, computed elsewhere (a Dask
/// worker).
fn samples(names: Vec<String>, units: Vec<String>, data: &[u8], events: usize) -> PyResult<SimResult> {
    let width = names.len() + 1;
    if units.len() != names.len() || data.len() % (8 * width) != 0 {
        return Err(PyValueError::new_err("samples do not match the names"));
    }
    let values: Vec<f64> = data
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
        .collect();
    Ok(SimResult {
        names,
        units,
        time: values.chunks(width).map(|row| row[0]).collect(),
        rows: values.chunks(width).map(|row| row[1..].to_vec()).collect(),
        stats: Default::default(),
        events,
        terminated: None,
    })
}

/// A PSO generation handed to a Python callable (`ehac.dask`'s): it gets the study's
/// model (path, name, libraries, interpreter), parameter names, simulation options
/// and the points, and returns per point `None` (failed) or `(names, units, data,
/// events)`.
struct PyBatch(Py<PyAny>);

impl PyBatch {
    fn call(&self, py: Python<'_>, study: &ehac_optimize::Study, points: &[Vec<f64>]) -> PyResult<Vec<Option<SimResult>>> {
        let job = PyDict::new(py);
        job.set_item("model", &study.model)?;
        job.set_item("model_name", &study.compile.model)?;
        job.set_item("libraries", &study.compile.libraries)?;
        job.set_item("interpreter", study.compile.interpreter)?;
        let names: Vec<&str> = study.parameters.iter().map(|p| p.name.as_str()).collect();
        job.set_item("names", names)?;
        let o = &study.sim;
        let options = PyDict::new(py);
        options.set_item("start", o.start)?;
        options.set_item("stop", o.stop)?;
        options.set_item("interval", o.interval)?;
        options.set_item("tolerance", o.tolerance)?;
        options.set_item("outputs", &o.outputs)?;
        job.set_item("options", options)?;
        let replies: Vec<Option<(Vec<String>, Vec<String>, Vec<u8>, usize)>> =
            self.0.call1(py, (job, points.to_vec()))?.extract(py)?;
        if replies.len() != points.len() {
            return Err(PyValueError::new_err(format!(
                "{} results for {} runs",
                replies.len(),
                points.len()
            )));
        }
        replies
            .into_iter()
            .map(|r| r.map(|(names, units, data, events)| samples(names, units, &data, events)).transpose())
            .collect()
    }
}

impl ehac_optimize::Batch for PyBatch {
    fn simulate(
        &self,
        study: &ehac_optimize::Study,
        points: &[Vec<f64>],
    ) -> std::result::Result<Vec<Option<SimResult>>, String> {
        Python::attach(|py| self.call(py, study, points).map_err(|e| e.to_string()))
    }
}

/// Runs an optimizer study file; returns the report's table and where it was written.
#[pyfunction]
#[pyo3(signature = (study, *, threads=None, resume=false, output=None, progress=false, batch=None))]
fn optimize<'py>(
    py: Python<'py>,
    study: PathBuf,
    threads: Option<usize>,
    resume: bool,
    output: Option<PathBuf>,
    progress: bool,
    batch: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let failure = |py: Python<'_>, e: ehac_optimize::Error| match e {
        ehac_optimize::Error::Model(e) => diagnostics::<StudyError>(py, &e),
        other => StudyError::new_err(other.to_string()),
    };
    let loaded = ehac_optimize::Study::load(&study).map_err(|e| failure(py, e))?;
    let options = ehac_optimize::RunOptions {
        threads,
        resume,
        progress,
        output,
        batch: batch.map(|b| std::sync::Arc::new(PyBatch(b)) as std::sync::Arc<dyn ehac_optimize::Batch>),
        ..ehac_optimize::RunOptions::default()
    };
    let report = py
        .detach(|| ehac_optimize::run(&loaded, &options))
        .map_err(|e| failure(py, e))?;
    report_dict(py, &report)
}

fn report_dict<'py>(py: Python<'py>, report: &ehac_optimize::Report) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let mut stages = Vec::new();
    for s in &report.stages {
        let stage = PyDict::new(py);
        stage.set_item("name", &s.name)?;
        let parameters: Vec<(&String, f64)> = report.parameter_names.iter().zip(s.parameters.iter().copied()).collect();
        stage.set_item("parameters", parameters.into_py_dict(py)?)?;
        let criteria: Vec<(&String, f64)> = report.criteria_names.iter().zip(s.criteria.iter().copied()).collect();
        stage.set_item("criteria", criteria.into_py_dict(py)?)?;
        stage.set_item("stable", s.stable)?;
        stage.set_item("ln_cost", s.ln_cost)?;
        stage.set_item("evaluations", s.evaluations)?;
        stage.set_item("failures", s.failures)?;
        stage.set_item("complete", s.complete)?;
        stages.push(stage);
    }
    d.set_item("stages", stages)?;
    d.set_item("interrupted", report.interrupted)?;
    d.set_item("resumed", report.resumed)?;
    d.set_item("simulations", report.simulations)?;
    d.set_item("seconds", report.seconds)?;
    let files: Vec<&Path> = report.files.iter().map(PathBuf::as_path).collect();
    d.set_item("files", files)?;
    d.set_item("markdown", report.markdown())?;
    Ok(d)
}

/// How many models this process has compiled (a Dask worker: once per model).
#[pyfunction]
fn compilations() -> usize {
    ehac::compilations()
}

#[pymodule]
fn _ehac(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("Error", py.get_type::<Error>())?;
    m.add("CompileError", py.get_type::<CompileError>())?;
    m.add("SimulationError", py.get_type::<SimulationError>())?;
    m.add("StudyError", py.get_type::<StudyError>())?;
    m.add_class::<Model>()?;
    m.add_class::<Options>()?;
    m.add_class::<Result>()?;
    m.add_function(wrap_pyfunction!(compile, m)?)?;
    m.add_function(wrap_pyfunction!(compile_string, m)?)?;
    m.add_function(wrap_pyfunction!(optimize, m)?)?;
    m.add_function(wrap_pyfunction!(compilations, m)?)?;
    Ok(())
}
