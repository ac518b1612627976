//! The `ehac` command line: `run`, `check` and `flatten` a model, `compare` results
//! with a reference, `optimize` controller parameters by a study file.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use clap::{Parser, Subcommand};

mod linearize;

use ehac::{CompileOptions, Error, Model, SimOptions};
use ehac_dsl::Diagnostic;

/// The compiler allocates millions of small nodes and vectors for a large model:
/// mimalloc serves them faster than the system allocator (a 100 000-stage ladder
/// compiles in about two thirds of the time).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(
    name = "ehac",
    version,
    about = "Compile and simulate acausal multi-domain models written in .eham"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Args)]
struct Source {
    /// The model file
    file: PathBuf,
    /// Additional library directory (repeatable); EHAC_LIBRARY_PATH is searched too
    #[arg(long = "lib", value_name = "DIR")]
    libraries: Vec<PathBuf>,
    /// The model to compile; default: the last `model` in the file
    #[arg(long)]
    model: Option<String>,
    /// Evaluate with the tape interpreter instead of native code (same results, slower)
    #[arg(long)]
    interpreter: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Compile and simulate a model, writing results as CSV (or MAT v4 for `-o x.mat`)
    Run {
        #[command(flatten)]
        source: Source,
        /// Stop time in seconds, or with a unit (`20ms`)
        #[arg(long)]
        stop: Option<String>,
        /// Output interval in seconds, or with a unit
        #[arg(long)]
        interval: Option<String>,
        /// Relative tolerance
        #[arg(long)]
        tolerance: Option<f64>,
        /// Absolute tolerance, scaled per variable by its `nominal` (default: tolerance x 0.01)
        #[arg(long)]
        atol: Option<f64>,
        /// Integrator: ida (default), dopri5, erk:<TABLE>, esdirk, cvode-bdf, cvode-adams
        #[arg(long)]
        solver: Option<String>,
        /// Fixed step of an explicit method, in seconds or with a unit (`100us`);
        /// it must divide every sample clock's period
        #[arg(long)]
        step: Option<String>,
        /// Record only at these times: comma-separated (`0.1,0.4,2ms`), or a file of
        /// times separated by commas or lines
        #[arg(long, value_name = "T1,T2,...|FILE")]
        times: Option<String>,
        /// Set a parameter: NAME=VALUE, the value with an optional unit (`r.R=2kOhm`)
        #[arg(long = "param", value_name = "NAME=VALUE")]
        params: Vec<String>,
        /// Apply a parameter file (`name = value` lines; repeatable, before --param)
        #[arg(long = "params", value_name = "FILE")]
        param_files: Vec<PathBuf>,
        /// Output file: CSV, or the Dymola/OpenModelica MAT v4 layout when it ends in `.mat`
        #[arg(long, short, default_value = "results.csv")]
        out: PathBuf,
        /// Variables to write: comma-separated patterns with `*` (default: all)
        #[arg(long)]
        vars: Option<String>,
        /// Also write an SVG plot of the results
        #[arg(long, value_name = "FILE.svg")]
        plot: Option<PathBuf>,
        /// What to plot: panels separated by `;`, signals in a panel by `,`
        /// (default: every written variable in its own panel, up to 8)
        #[arg(long, value_name = "a,b;c")]
        plot_vars: Option<String>,
    },
    /// Export a model as an FMI 2.0 FMU for Linux x86_64, Co-Simulation and (with an ODE form)
    /// Model Exchange (sources, parameters and solver inside; it compiles the model when instantiated)
    Fmu {
        #[command(flatten)]
        source: Source,
        /// A parameter file whose values become the FMU's defaults
        #[arg(long = "params", value_name = "FILE")]
        param_file: Option<PathBuf>,
        /// The FMU file to write
        #[arg(long, short)]
        out: PathBuf,
    },
    /// Linearize a model about an operating point: A, B, C, D for its declared inputs
    /// and outputs (the states where it declares none), the eigenvalues with natural
    /// frequency and damping, and the frequency response of one input to one output
    Linearize {
        #[command(flatten)]
        source: Source,
        /// Simulate to this time (seconds, or with a unit: `200ms`) and linearize there
        #[arg(long, conflicts_with = "steady", required_unless_present = "steady")]
        at: Option<String>,
        /// Linearize at the steady state Newton's method finds from the initialized start
        #[arg(long)]
        steady: bool,
        /// Relative tolerance of the run to the operating point
        #[arg(long)]
        tolerance: Option<f64>,
        /// Absolute tolerance of that run
        #[arg(long)]
        atol: Option<f64>,
        /// Integrator of that run: ida (default), dopri5, erk:<TABLE>, esdirk, cvode-bdf, cvode-adams
        #[arg(long)]
        solver: Option<String>,
        /// Set a parameter: NAME=VALUE, the value with an optional unit (`r.R=2kOhm`)
        #[arg(long = "param", value_name = "NAME=VALUE")]
        params: Vec<String>,
        /// Apply a parameter file (`name = value` lines; repeatable, before --param)
        #[arg(long = "params", value_name = "FILE")]
        param_files: Vec<PathBuf>,
        /// The input of the frequency response (default: the first)
        #[arg(long)]
        input: Option<String>,
        /// The output of the frequency response (default: the first)
        #[arg(long)]
        output: Option<String>,
        /// Write the Bode plot of that pair as SVG
        #[arg(long, value_name = "FILE.svg")]
        bode: Option<PathBuf>,
        /// Frequency band of the response in Hz, FROM:TO (default: a decade around the modes)
        #[arg(long, value_name = "FROM:TO")]
        band: Option<String>,
    },
    /// Compile a model and print its equations, states, algebraic variables and parameters
    Check {
        #[command(flatten)]
        source: Source,
        /// Set a parameter: NAME=VALUE; a structural one compiles the model with it
        #[arg(long = "param", value_name = "NAME=VALUE")]
        params: Vec<String>,
    },
    /// List the library components with their nodes, ports and parameters (Markdown)
    Doc {
        /// Only components whose name contains this
        #[arg(default_value = "")]
        filter: String,
        /// Additional library directory (repeatable)
        #[arg(long = "lib", value_name = "DIR")]
        libraries: Vec<PathBuf>,
    },
    /// Print the flat DAE of a model
    Flatten {
        #[command(flatten)]
        source: Source,
    },
    /// Compare a result with a reference, signal by signal: |y - y_ref| <= rel x max|y_ref|
    /// at the reference's time stamps, rows near its events (repeated time stamps) skipped.
    /// Exit status 1 when a signal is outside its band, 2 when a file cannot be read.
    Compare {
        /// The result CSV (ehac's `name [unit]` header or quoted names)
        result: PathBuf,
        /// The reference CSV, first column time (e.g. a Modelica reference result)
        reference: PathBuf,
        /// Signals to compare, comma-separated: NAME, or RESULT_NAME=REFERENCE_NAME where the
        /// two files name it differently (default: every signal of the reference)
        #[arg(long)]
        signals: Option<String>,
        /// Half-height of the band relative to the signal's peak (or range)
        #[arg(long, default_value_t = 2e-3)]
        rel: f64,
        /// What the band is relative to: the peak magnitude, or the range (max - min) for signals with a large constant offset
        #[arg(long, value_enum, default_value_t = BandKind::Peak)]
        band: BandKind,
    },
    /// Tune controller parameters by simulation: Ziegler–Nichols, then PSO loops with the
    /// cost functions of Dörr et al. 2022. Writes a table, a plot and a checkpoint into the
    /// study's output directory; Ctrl-C stops keeping the best so far (exit status 130).
    Optimize {
        /// The study file (TOML)
        study: PathBuf,
        /// Worker threads for the simulations (default: one per core)
        #[arg(long, value_name = "N")]
        threads: Option<usize>,
        /// Continue from the checkpoint in the output directory
        #[arg(long)]
        resume: bool,
    },
    /// Step-response criteria of a result (Dörr et al. 2022, Eq. 7-11): ITSE, rise
    /// time, settling time, overshoot and, given a controller output, noise
    Metrics {
        /// A result CSV written by `ehac run` (or any CSV with time first)
        result: PathBuf,
        /// The controlled output
        #[arg(long)]
        output: String,
        /// The step: TIME:FROM:TO in SI units, e.g. `0:0:0.005`
        #[arg(long, value_name = "TIME:FROM:TO")]
        step: String,
        /// The controller output, for the noise criterion
        #[arg(long)]
        control: Option<String>,
        /// Settling band, as a fraction of the step height
        #[arg(long, default_value_t = 0.02)]
        band: f64,
        /// Settling time and overshoot as the paper prints them (Eq. 9 from the time of
        /// the overshoot, Eq. 10 over the settled value); use with `--band 0.1`
        #[arg(long)]
        paper: bool,
    },
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum BandKind {
    Peak,
    Range,
}

/// A failure to report: diagnostics with sources, a plain message, or a comparison
/// whose report is already printed.
enum Failure {
    Diagnostics(Error),
    Message(String),
    /// A comparison found signals outside their bands; the report is printed.
    Mismatch,
    /// An optimization was stopped by Ctrl-C; the best so far is written.
    Interrupted,
}

impl From<Error> for Failure {
    fn from(e: Error) -> Self {
        Failure::Diagnostics(e)
    }
}

/// `println!` that ignores a closed stdout (`ehac run ... | head`): whatever
/// the reader stopped wanting is not an error, and never a panic.
macro_rules! say {
    ($($arg:tt)*) => {
        emit(&format!("{}\n", format_args!($($arg)*)))
    };
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Diagnostics(e)) => {
            ehac::render::to_stderr(&e.diagnostics, &e.sources);
            ExitCode::FAILURE
        }
        Err(Failure::Message(m)) => {
            eprintln!("error: {m}");
            ExitCode::from(2)
        }
        Err(Failure::Mismatch) => ExitCode::FAILURE,
        Err(Failure::Interrupted) => ExitCode::from(130),
    }
}

fn options(source: &Source) -> CompileOptions {
    CompileOptions {
        libraries: source.libraries.clone(),
        model: source.model.clone(),
        interpreter: source.interpreter,
        structural: Vec::new(),
    }
}

/// Compiles the model and applies the parameter files, then the `--param`s. A
/// `--param` on a structural parameter compiles the model again with that value,
/// saying so on stderr, instead of being refused as `Model::set` refuses it.
fn compile_with_params(source: &Source, param_files: &[PathBuf], params: &[String]) -> Result<Model, Failure> {
    let mut model = Model::compile_file(&source.file, &options(source))?;
    eprint!("{}", model.warnings());
    let refuse = |d: Diagnostic, model: &Model| {
        Failure::Diagnostics(Error {
            diagnostics: d.into(),
            sources: model.sources().clone(),
            partial: None,
        })
    };
    let mut pairs: Vec<(&str, &str)> = Vec::new();
    for p in params {
        let Some((name, value)) = p.split_once('=') else {
            let d = Diagnostic::error(
                "E0604",
                format!("bad --param `{p}`: expected NAME=VALUE, e.g. --param r.R=2kOhm"),
            );
            return Err(refuse(d, &model));
        };
        let name = name.trim();
        if pairs.iter().any(|(n, _)| *n == name) {
            let d = Diagnostic::error("E0607", format!("`{name}` is set twice by --param"))
                .with_help("give each parameter once");
            return Err(refuse(d, &model));
        }
        pairs.push((name, value));
    }
    let mut structural = Vec::new();
    for &(name, value) in &pairs {
        if let Some(si) = model.structural_value(name, value) {
            structural.push((name.to_string(), si?));
        }
    }
    if !structural.is_empty() {
        let list: Vec<String> = structural.iter().map(|(n, v)| format!("{n} = {v}")).collect();
        eprintln!(
            "compiling {} again with the structural parameter{} {}",
            source.file.display(),
            if list.len() == 1 { "" } else { "s" },
            list.join(", ")
        );
        let mut with = options(source);
        with.structural = structural;
        model = Model::compile_file(&source.file, &with)?;
        eprint!("{}", model.warnings());
    }
    for file in param_files {
        model.set_file(file)?;
    }
    for (name, value) in pairs {
        if model.structural_value(name, value).is_none() {
            model.set_text(name, value)?;
        }
    }
    Ok(model)
}

fn run(command: Command) -> Result<(), Failure> {
    match command {
        Command::Run {
            source,
            stop,
            interval,
            tolerance,
            atol,
            solver,
            step,
            times,
            params,
            param_files,
            out,
            vars,
            plot,
            plot_vars,
        } => {
            ehac::results::Format::of(&out).map_err(Failure::Message)?;
            if let Some(path) = &plot {
                ehac::plot::check_format(path).map_err(Failure::Message)?;
            }
            let started = Instant::now();
            let model = compile_with_params(&source, &param_files, &params)?;
            let compiled_in = started.elapsed();
            let sim = SimOptions {
                stop: stop.as_deref().map(seconds).transpose().map_err(Failure::Message)?,
                interval: interval.as_deref().map(seconds).transpose().map_err(Failure::Message)?,
                tolerance,
                atol,
                solver: solver
                    .as_deref()
                    .map(str::parse)
                    .transpose()
                    .map_err(Failure::Message)?,
                step: step.as_deref().map(seconds).transpose().map_err(Failure::Message)?,
                times: times
                    .as_deref()
                    .map(output_times)
                    .transpose()
                    .map_err(Failure::Message)?,
                outputs: vars
                    .map(|v| v.split(',').map(|s| s.trim().to_string()).collect())
                    .unwrap_or_default(),
                interrupt: Some(interrupt_flag()?),
                ..SimOptions::default()
            };
            let result = model.simulate(&sim).map_err(|e| stopped_run(e, &model, &out))?;
            let simulated_in = started.elapsed() - compiled_in;
            ehac::results::write(&result, &model, &out).map_err(Failure::Message)?;
            if let Some(path) = &plot {
                let groups: Vec<Vec<String>> = match &plot_vars {
                    Some(spec) => spec
                        .split(';')
                        .map(|g| g.split(',').map(|s| s.trim().to_string()).collect())
                        .collect(),
                    None => result.names.iter().take(8).map(|n| vec![n.clone()]).collect(),
                };
                let title = format!("{} ({})", model.compiled().name, source.file.display());
                ehac::plot::write(&result, &groups, &title, path).map_err(Failure::Message)?;
                say!("plotted to {}", path.display());
            }
            summary(
                &model,
                &result,
                &out,
                compiled_in.as_secs_f64(),
                simulated_in.as_secs_f64(),
            );
            Ok(())
        }
        Command::Fmu {
            source,
            param_file,
            out,
        } => {
            let runtime = ehac::fmu::runtime_library().map_err(Failure::Message)?;
            let options = options(&source);
            let fmu = ehac::fmu::export(&source.file, &options, param_file.as_deref(), &runtime, &out)?;
            let interfaces = match &fmu.co_simulation_only {
                None => "Co-Simulation and Model Exchange".to_string(),
                Some(why) => format!("Co-Simulation only: {why}"),
            };
            say!(
                "wrote {} (model identifier {}, {} variables, GUID {}; {interfaces})",
                out.display(),
                fmu.identifier,
                fmu.variables,
                fmu.guid
            );
            Ok(())
        }
        Command::Linearize {
            source,
            at,
            steady,
            tolerance,
            atol,
            solver,
            params,
            param_files,
            input,
            output,
            bode,
            band,
        } => {
            if let Some(path) = &bode {
                ehac::plot::check_format(path).map_err(Failure::Message)?;
            }
            let model = compile_with_params(&source, &param_files, &params)?;
            let point = match at.as_deref().map(seconds).transpose().map_err(Failure::Message)? {
                Some(t) if !steady => ehac::OperatingPoint::At(t),
                _ => ehac::OperatingPoint::Steady,
            };
            let sim = SimOptions {
                tolerance,
                atol,
                solver: solver
                    .as_deref()
                    .map(str::parse)
                    .transpose()
                    .map_err(Failure::Message)?,
                interrupt: Some(interrupt_flag()?),
                ..SimOptions::default()
            };
            let lin = model.linearize(point, &sim)?;
            let modes = lin.modes().map_err(Failure::Message)?;
            emit(&linearize::report(&lin, &modes));
            if lin.inputs.is_empty() {
                if input.is_some() || bode.is_some() {
                    return Err(Failure::Message(
                        "no frequency response: the model declares no inputs (declare one with `input NAME` and an equation giving it)".into(),
                    ));
                }
                return Ok(());
            }
            let pick = |names: &[String], wanted: &Option<String>, kind: &str| match wanted {
                None => Ok(0),
                Some(w) => names
                    .iter()
                    .position(|n| n == w)
                    .ok_or_else(|| Failure::Message(format!("no {kind} `{w}`; the {kind}s are {}", names.join(", ")))),
            };
            let pair = (
                pick(&lin.inputs, &input, "input")?,
                pick(&lin.outputs, &output, "output")?,
            );
            let band = match band.as_deref() {
                None => linearize::band(&modes),
                Some(text) => frequency_band(text).map_err(Failure::Message)?,
            };
            emit(&linearize::bode(&lin, pair, band, bode.as_deref()).map_err(Failure::Message)?);
            Ok(())
        }
        Command::Check { source, params } => {
            let model = compile_with_params(&source, &[], &params)?;
            emit(&ehac::dump::summary(model.compiled()));
            match model.solvers() {
                Ok(()) => emit("solvers: ida (default), dopri5, erk:<TABLE>, esdirk, cvode-bdf, cvode-adams\n"),
                Err(why) => emit(&format!("solvers: ida only ({why})\n")),
            }
            Ok(())
        }
        Command::Doc { filter, libraries } => {
            let options = CompileOptions {
                libraries,
                ..CompileOptions::default()
            };
            emit(&ehac::library_doc(&options, &filter)?);
            Ok(())
        }
        Command::Flatten { source } => {
            emit(&ehac::flatten_file(&source.file, &options(&source))?);
            Ok(())
        }
        Command::Compare {
            result,
            reference,
            signals,
            rel,
            band,
        } => compare(&result, &reference, signals.as_deref(), rel, band),
        Command::Optimize { study, threads, resume } => optimize(&study, threads, resume),
        Command::Metrics {
            result,
            output,
            step,
            control,
            band,
            paper,
        } => metrics(&result, output, &step, control, band, paper),
    }
}

/// `FROM:TO` in Hz, both positive and ascending.
fn frequency_band(text: &str) -> Result<(f64, f64), String> {
    let bad = || format!("bad --band `{text}`: expected FROM:TO in Hz, e.g. 1:1000");
    let (a, b) = text.split_once(':').ok_or_else(bad)?;
    let (a, b): (f64, f64) = (
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    );
    if a > 0.0 && b > a && b.is_finite() {
        Ok((a, b))
    } else {
        Err(bad())
    }
}

/// Writes a (possibly long) text to stdout; a reader that stops early (`| head`)
/// is not an error.
fn emit(text: &str) {
    use std::io::Write;
    let _ = std::io::stdout().lock().write_all(text.as_bytes());
}

/// Prints the step-response criteria of one signal of a result file.
fn metrics(
    path: &Path,
    output: String,
    step: &str,
    control: Option<String>,
    band: f64,
    paper: bool,
) -> Result<(), Failure> {
    use ehac_optimize::criteria::{Criteria, FinalValue, Overshoot, Settling, Signals, Step};
    let parts: Vec<f64> = step
        .split(':')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| Failure::Message(format!("bad --step `{step}`: expected TIME:FROM:TO, e.g. 0:0:0.005")))?;
    let [time, from, to] = parts[..] else {
        return Err(Failure::Message(format!(
            "bad --step `{step}`: expected TIME:FROM:TO, e.g. 0:0:0.005"
        )));
    };
    let table = ehac::compare::Table::read(path).map_err(Failure::Message)?;
    let result = table.to_result();
    let signals = Signals {
        output,
        setpoint: None,
        control,
    };
    let mut criteria = Criteria::standard(Step { time, from, to }, signals, band, FinalValue::Setpoint);
    if paper {
        criteria.settling = Settling::FromOvershoot;
        criteria.overshoot = Overshoot::OverSettled;
    }
    let values = criteria
        .evaluate(&result)
        .map_err(|e| Failure::Message(e.to_string()))?;
    for (name, value) in criteria.names().iter().zip(values) {
        say!("{name:>14} = {value:.6e}");
    }
    Ok(())
}

fn optimize(path: &Path, threads: Option<usize>, resume: bool) -> Result<(), Failure> {
    let failure = |e: ehac_optimize::Error| match e {
        ehac_optimize::Error::Model(e) => Failure::Diagnostics(e),
        other => Failure::Message(other.to_string()),
    };
    let study = ehac_optimize::Study::load(path).map_err(failure)?;
    let options = ehac_optimize::RunOptions {
        threads,
        resume,
        progress: true,
        ..ehac_optimize::RunOptions::default()
    };
    let cancel = options.cancel.clone();
    // The first Ctrl-C lets the study stop cleanly; a second one, for a study that
    // takes long to get there, ends the process at once.
    ctrlc::set_handler(move || {
        if cancel.swap(true, std::sync::atomic::Ordering::SeqCst) {
            std::process::exit(130);
        }
    })
    .map_err(|e| Failure::Message(format!("cannot install the Ctrl-C handler: {e}")))?;
    let report = ehac_optimize::run(&study, &options).map_err(failure)?;
    if !report.stages.is_empty() {
        emit(&report.markdown());
    }
    let files: Vec<String> = report.files.iter().map(|f| f.display().to_string()).collect();
    say!("{} simulations in {:.1} s", report.simulations, report.seconds);
    if !files.is_empty() {
        say!("wrote {}", files.join(", "));
    }
    if report.interrupted {
        eprintln!(
            "interrupted: the best parameters so far are written; continue with `ehac optimize {} --resume`",
            path.display()
        );
        return Err(Failure::Interrupted);
    }
    Ok(())
}

fn compare(result: &Path, reference: &Path, signals: Option<&str>, rel: f64, band: BandKind) -> Result<(), Failure> {
    use ehac::compare::{Band, Options, Signal, Table};
    if !(rel > 0.0 && rel.is_finite()) {
        return Err(Failure::Message(format!(
            "--rel {rel}: expected a positive number such as 2e-3"
        )));
    }
    let simulated = Table::read(result).map_err(Failure::Message)?;
    let reference = Table::read(reference).map_err(Failure::Message)?;
    let band = match band {
        BandKind::Peak => Band::Peak,
        BandKind::Range => Band::Range,
    };
    let signals: Vec<Signal> = match signals {
        Some(list) => list
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(|s| match s.split_once('=') {
                Some((result, name)) => Signal::new(name.trim(), band).from_result(result.trim()),
                None => Signal::new(s, band),
            })
            .collect(),
        None => reference.names.iter().map(|n| Signal::new(n, band)).collect(),
    };
    let report = ehac::compare::compare(
        &simulated,
        &reference,
        &signals,
        &Options {
            rel,
            ..Options::default()
        },
    );
    say!("{report}");
    if report.passed() {
        Ok(())
    } else {
        Err(Failure::Mismatch)
    }
}

/// A flag that the first Ctrl-C sets, so that a run stops and keeps its rows; a
/// second one ends the process at once.
fn interrupt_flag() -> Result<Arc<AtomicBool>, Failure> {
    let flag = Arc::new(AtomicBool::new(false));
    let set = flag.clone();
    ctrlc::set_handler(move || {
        if set.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
    })
    .map_err(|e| Failure::Message(format!("cannot install the Ctrl-C handler: {e}")))?;
    Ok(flag)
}

/// A run that stopped early: its rows go to `NAME.partial.EXT` beside `out`, so
/// they cannot be mistaken for a finished result, and the error is reported.
fn stopped_run(e: Error, model: &Model, out: &Path) -> Failure {
    if let Some(partial) = &e.partial {
        // A regular file gets a partial file beside it; a device or a FIFO (where a
        // name beside it would be a new file in `/dev`) gets the rows themselves.
        let path = if std::fs::metadata(out).is_ok_and(|m| !m.is_file()) {
            out.to_path_buf()
        } else {
            let stem = out.file_stem().and_then(|s| s.to_str()).unwrap_or("results");
            let name = match out.extension().and_then(|x| x.to_str()) {
                Some(ext) => format!("{stem}.partial.{ext}"),
                None => format!("{stem}.partial"),
            };
            out.with_file_name(name)
        };
        match ehac::results::write(partial, model, &path) {
            Ok(()) => eprintln!(
                "the run stopped early: wrote the {} rows up to t = {} s to {} (partial)",
                partial.time.len(),
                partial.time.last().copied().unwrap_or_default(),
                path.display()
            ),
            Err(err) => eprintln!("error: the partial result: {err}"),
        }
    }
    if e.codes() == [ehac::INTERRUPTED] {
        ehac::render::to_stderr(&e.diagnostics, &e.sources);
        return Failure::Interrupted;
    }
    Failure::Diagnostics(e)
}

/// `--times`: times separated by commas, or the name of a file holding them
/// (separated by commas or lines).
fn output_times(arg: &str) -> Result<Vec<f64>, String> {
    let list = |text: &str| -> Result<Vec<f64>, String> {
        text.split(|c| c == ',' || c == '\n')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(seconds)
            .collect()
    };
    if let Ok(times) = list(arg) {
        return Ok(times);
    }
    let text = std::fs::read_to_string(arg)
        .map_err(|e| format!("bad --times `{arg}`: neither times (`0.1,0.4`) nor a readable file ({e})"))?;
    list(&text).map_err(|e| format!("in the --times file `{arg}`: {e}"))
}

/// `0.02`, `1e-3`, `20ms`, `20 ms`: a time in seconds.
fn seconds(text: &str) -> Result<f64, String> {
    match ehac::quantity(text)? {
        (value, dim) if dim.is_none() || dim.to_string() == "s" => Ok(value),
        _ => Err(format!("`{text}` is not a time")),
    }
}

fn summary(model: &Model, result: &ehac::SimResult, out: &Path, compile_s: f64, simulate_s: f64) {
    let c = model.compiled();
    let s = &result.stats;
    let t_end = result.time.last().copied().unwrap_or_default();
    say!(
        "{}: {} unknowns ({} states), compiled in {:.1} ms",
        c.name,
        c.size(),
        c.report.states.len(),
        compile_s * 1e3
    );
    say!(
        "simulated to t = {t_end} s in {:.1} ms: {} steps, {} residual and {} Jacobian evaluations, {} events",
        simulate_s * 1e3,
        s.steps,
        s.residual_evals,
        s.jacobian_evals,
        result.events
    );
    if let Some(end) = &result.terminated {
        say!("terminated at t = {} s: {}", end.time, end.message);
    }
    let shown = result.names.len().min(8);
    for (j, name) in result.names.iter().enumerate().take(shown) {
        let v = result.rows.last().map_or(f64::NAN, |r| r[j]);
        say!("  {name} = {v:.6e} {}", result.units[j]);
    }
    if result.names.len() > shown {
        say!("  ... and {} more", result.names.len() - shown);
    }
    say!(
        "wrote {} rows x {} columns to {}",
        result.time.len(),
        result.names.len() + 1,
        out.display()
    );
}
