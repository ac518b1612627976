//! ehac as a library: compile a model once, set parameters, simulate many times.
//! The command line (package `ehac-cli`, `cli-bin/`) and the optimizer
//! (`ehac-optimize`) are both built on this API.
//!
//! ```no_run
//! let mut model = ehac::Model::compile_file("rc.eham".as_ref(), &ehac::CompileOptions::default())?;
//! model.set("r.R", 2e3)?;
//! let result = model.simulate(&ehac::SimOptions::default())?;
//! println!("{:?}", result.final_value("c.v"));
//! # Ok::<(), ehac::Error>(())
//! ```

pub mod compare;
pub mod csv;
mod doc;
pub mod files;
pub mod fmu;
mod loader;
pub mod mat;
pub mod plot;
pub mod render;
pub mod results;
mod stepping;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use ehac_compiler::CompiledModel;
use ehac_dsl::{Diagnostic, Diagnostics, SourceMap};

pub use ehac_compiler::dump;
/// The dense linear algebra of [`Linearization`]'s matrices.
pub use ehac_runtime::faer;
use ehac_runtime::params;
pub use ehac_runtime::{
    limits, LinearSolverKind, Native, SimOptions, SimResult, Solver, SolverStats, System, Terminated, INTERRUPTED,
};
pub use ehac_runtime::{Linearization, Mode, OperatingPoint};
pub use loader::LIBRARY_PATH_VAR;
pub use params::quantity;
pub use stepping::Simulation;

static COMPILATIONS: AtomicUsize = AtomicUsize::new(0);

/// How many models this process has compiled; lets tests prove that re-running a
/// model with new parameters does not compile again.
pub fn compilations() -> usize {
    COMPILATIONS.load(Ordering::Relaxed)
}

/// Diagnostics together with the sources they point into, ready to render.
#[derive(Debug, Clone)]
pub struct Error {
    pub diagnostics: Diagnostics,
    pub sources: SourceMap,
    /// For a simulation that stopped early (a solver failure, chattering, a value
    /// that is not a number, an interrupt): the rows it recorded before.
    pub partial: Option<Box<SimResult>>,
}

impl Error {
    fn new(diagnostics: impl Into<Diagnostics>, sources: SourceMap) -> Self {
        Error {
            diagnostics: diagnostics.into(),
            sources,
            partial: None,
        }
    }

    /// The diagnostics as text with file:line:col and carets (no colors).
    pub fn render(&self) -> String {
        render::to_string(&self.diagnostics, &self.sources)
    }

    /// The error codes, in order, for tests.
    pub fn codes(&self) -> Vec<&'static str> {
        self.diagnostics.iter().map(|d| d.code).collect()
    }
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.render())
    }
}

impl std::error::Error for Error {}

#[derive(Debug, Clone, Default)]
pub struct CompileOptions {
    /// User library directories, searched in addition to the standard library.
    pub libraries: Vec<PathBuf>,
    /// The model to compile; default: the last `model` declared in the file.
    pub model: Option<String>,
    /// Evaluate with the tape interpreter instead of generating native code (for
    /// comparison; both give the same bits).
    pub interpreter: bool,
    /// Structural parameters with values (SI) other than the text's, by full name:
    /// the model compiles as if its text said so (`--param N=1000`).
    pub structural: Vec<(String, f64)>,
}

/// A compiled model and the parameter values of the next simulation.
#[derive(Clone)]
pub struct Model {
    compiled: Arc<CompiledModel>,
    native: Option<Arc<Native>>,
    sources: Arc<SourceMap>,
    overrides: Vec<Option<f64>>,
}

impl Model {
    pub fn compile_file(path: &Path, options: &CompileOptions) -> Result<Model, Error> {
        let (sources, library, name) = loader::load_file(path, options)?;
        Self::compile_loaded(sources, library, &name, options)
    }

    /// Compiles model source given as text; `name` is the file name shown in messages.
    pub fn compile_str(name: &str, text: &str, options: &CompileOptions) -> Result<Model, Error> {
        let (sources, library, model) = loader::load_text(name, text, options)?;
        Self::compile_loaded(sources, library, &model, options)
    }

    fn compile_loaded(
        sources: SourceMap,
        library: ehac_compiler::Library,
        name: &str,
        options: &CompileOptions,
    ) -> Result<Model, Error> {
        COMPILATIONS.fetch_add(1, Ordering::Relaxed);
        let compiled = ehac_compiler::compile_with(library, name, &options.structural)
            .map_err(|d| Error::new(d, sources.clone()))?;
        // A host Cranelift cannot generate code for runs on the interpreter instead.
        let native = (!options.interpreter)
            .then(|| Native::compile(&compiled).ok())
            .flatten()
            .map(Arc::new);
        let overrides = vec![None; compiled.params.len()];
        Ok(Model {
            compiled: Arc::new(compiled),
            native,
            sources: Arc::new(sources),
            overrides,
        })
    }

    /// Warnings of the compilation (ignored start values, ...), rendered with
    /// file:line:col; empty when there are none.
    pub fn warnings(&self) -> String {
        render::to_string(&self.compiled.warnings, &self.sources)
    }

    pub fn compiled(&self) -> &CompiledModel {
        &self.compiled
    }

    /// `true` if the residual, Jacobian and zero crossings run as native code.
    pub fn is_native(&self) -> bool {
        self.native.is_some()
    }

    /// The model as IDA sees it, with the current parameters and every relation
    /// false: for evaluating residuals and Jacobians outside a simulation.
    pub fn system(&self) -> System<'_> {
        System::new(&self.compiled, self.native.as_deref(), self.parameter_values())
    }

    pub fn sources(&self) -> &SourceMap {
        &self.sources
    }

    /// Sets a parameter (SI units) for the following simulations. Derived parameters
    /// may be set too; their expression is then replaced by the value. Structural
    /// parameters cannot change without compiling again.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), Error> {
        let index = params::lookup(&self.compiled, name).map_err(|d| self.error(d))?;
        self.overrides[index] = Some(value);
        Ok(())
    }

    /// The value of `text` (SI, its unit checked) for `name` if that is a
    /// structural parameter, which only a new compile can change
    /// ([`CompileOptions::structural`]); `None` for any other name.
    pub fn structural_value(&self, name: &str, text: &str) -> Option<Result<f64, Error>> {
        let p = self.compiled.param_index(name)?;
        let info = &self.compiled.params[p.0 as usize];
        info.structural
            .then(|| params::parse_value(info, text).map_err(|d| self.error(d)))
    }

    /// Sets a parameter from text with an optional unit (`2 kOhm`, `0.5`), checking
    /// the unit against the parameter's.
    pub fn set_text(&mut self, name: &str, value: &str) -> Result<(), Error> {
        let index = params::lookup(&self.compiled, name).map_err(|d| self.error(d))?;
        let si = params::parse_value(&self.compiled.params[index], value).map_err(|d| self.error(d))?;
        self.overrides[index] = Some(si);
        Ok(())
    }

    /// Applies a parameter file: one `name = value` per line (value with an optional
    /// unit), `#` or `//` comments. Errors point at the file's line and column.
    /// Returns how many parameters were set.
    pub fn set_file(&mut self, path: &Path) -> Result<usize, Error> {
        let text = files::read_text(path).map_err(|e| {
            self.error(Diagnostic::error(
                "E0001",
                format!("cannot read parameter file `{}`: {e}", path.display()),
            ))
        })?;
        let mut sources = (*self.sources).clone();
        let file = sources.add(path, text.clone());
        let mut count = 0;
        let mut offset = 0;
        let mut first_set: std::collections::HashMap<usize, ehac_dsl::Span> = Default::default();
        for line in text.split_inclusive('\n') {
            let start = offset;
            offset += line.len();
            let content = line.split("//").next().unwrap_or("").split('#').next().unwrap_or("");
            if content.trim().is_empty() {
                continue;
            }
            let lead = content.len() - content.trim_start().len();
            let span = ehac_dsl::Span::new(file, start + lead, start + content.trim_end().len());
            let fail = |d: Diagnostic| Error::new(d.at(span, "in this line"), sources.clone());
            let Some((name, value)) = content.split_once('=') else {
                return Err(fail(Diagnostic::error("E0604", "expected `name = value`")));
            };
            let index = params::lookup(&self.compiled, name.trim()).map_err(|mut d| {
                d.primary = None;
                fail(d)
            })?;
            let si = params::parse_value(&self.compiled.params[index], value).map_err(|mut d| {
                d.primary = None;
                fail(d)
            })?;
            if let Some(&first) = first_set.get(&index) {
                let d = Diagnostic::error("E0607", format!("`{}` is set twice", name.trim()))
                    .at(span, "set again here")
                    .with_label(first, "first set here")
                    .with_help("keep one of the two lines");
                return Err(Error::new(d, sources.clone()));
            }
            first_set.insert(index, span);
            self.overrides[index] = Some(si);
            count += 1;
        }
        self.sources = Arc::new(sources);
        Ok(count)
    }

    /// Forgets every `set`: back to the defaults of the source.
    pub fn reset(&mut self) {
        self.overrides.iter_mut().for_each(|o| *o = None);
    }

    /// Current value of every parameter, derived ones evaluated.
    pub fn parameter_values(&self) -> Vec<f64> {
        params::values(&self.compiled, &self.overrides)
    }

    /// Whether parameter `index` was set (by `set`, `set_text` or `set_file`)
    /// rather than left at its default.
    pub fn is_overridden(&self, index: usize) -> bool {
        self.overrides.get(index).is_some_and(Option::is_some)
    }

    pub fn parameter(&self, name: &str) -> Option<f64> {
        let i = self.compiled.param_index(name)?;
        Some(self.parameter_values()[i.0 as usize])
    }

    /// The solvers this model runs with: IDA always, the ODE solvers when the model
    /// has an ODE form; the reason when it has not.
    pub fn solvers(&self) -> Result<(), String> {
        ehac_runtime::admits(&self.compiled).map_err(|d| d.message)
    }

    /// Runs one simulation. A run that stops early returns the error with the rows
    /// it recorded until then in [`Error::partial`].
    pub fn simulate(&self, options: &SimOptions) -> Result<SimResult, Error> {
        let p = self.parameter_values();
        ehac_runtime::simulate(&self.compiled, self.native.as_deref(), &p, options).map_err(|stopped| Error {
            partial: stopped.partial.map(Box::new),
            ..self.error(stopped.diagnostic)
        })
    }

    /// The linear model `A, B, C, D` of the model's declared inputs and outputs (the
    /// states as outputs where it declares none) about `point`, reached with the run
    /// settings of `options`.
    pub fn linearize(&self, point: OperatingPoint, options: &SimOptions) -> Result<Linearization, Error> {
        let p = self.parameter_values();
        ehac_runtime::linearize(&self.compiled, self.native.as_deref(), &p, point, options).map_err(|d| self.error(d))
    }

    fn error(&self, d: Diagnostic) -> Error {
        Error::new(d, (*self.sources).clone())
    }

    /// A failure outside the model's text (a file that cannot be read or written).
    fn message(&self, message: String) -> Error {
        self.error(Diagnostic::error("E0001", message))
    }
}

/// Markdown documentation of the library components whose name contains `filter`.
pub fn library_doc(options: &CompileOptions, filter: &str) -> Result<String, Error> {
    let (sources, library) = loader::load_library(options)?;
    Ok(doc::render(&library, &sources, filter))
}

/// Parses and flattens without structural analysis, for `ehac flatten`.
pub fn flatten_file(path: &Path, options: &CompileOptions) -> Result<String, Error> {
    let (sources, library, name) = loader::load_file(path, options)?;
    let flat = ehac_compiler::flatten::flatten(&library, &name).map_err(|d| Error::new(d, sources.clone()))?;
    Ok(dump::flat(&flat))
}
