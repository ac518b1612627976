//! The study driver: compile the model once, find the start (Ziegler–Nichols or the
//! model's values), run the loops, and write the table and the plot.
//!
//! Every simulation runs on a clone of the one compiled [`Model`] (an `Arc` and a
//! vector of overrides): PSO workers each hold one and only `set` parameters and
//! `simulate`. A simulation that fails, or that the criteria judge unstable, costs
//! `+∞` and is counted; it never stops the study.
//!
//! After Ziegler–Nichols and after every PSO generation the state goes to
//! `checkpoint.toml` in the output directory, with a fingerprint of the study and
//! model text. `resume` continues from it (refusing a checkpoint of another study
//! or model); since the swarm is deterministic, an interrupted and resumed study
//! ends exactly where an uninterrupted one does. Setting `cancel` (the CLI does on
//! Ctrl-C) discards the generation under way and ends the study with the best
//! parameters found so far, written like a finished study's.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use ehac::{Model, SimResult};
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};

use crate::cost::Cost;
use crate::criteria::CriteriaError;
use crate::pso::{Dimension, Objective, Swarm};
use crate::report::{Report, Stage};
use crate::study::{Location, Range, Role, Start, Study};
use crate::zn::{self, Ultimate, ZnError};
use crate::Error;

/// Runs the simulations of a PSO generation elsewhere, e.g. on a cluster: each point
/// holds the values of the study's parameters, in their order; a result per point in
/// the same order, `None` for a run that failed. The results must be what
/// [`Model::simulate`] gives for the same parameters, so that a study ends where it
/// ends on threads. An `Err` (the cluster, not a run, failed) stops the study with
/// it; the checkpoint of the last generation stays for `resume`.
pub trait Batch: Send + Sync {
    fn simulate(&self, study: &Study, points: &[Vec<f64>]) -> Result<Vec<Option<SimResult>>, String>;
}

/// How to run a study.
#[derive(Clone, Default)]
pub struct RunOptions {
    /// Worker threads; `None`: rayon's default (one per core).
    pub threads: Option<usize>,
    /// Continue from the checkpoint in the output directory, if there is one.
    pub resume: bool,
    /// Draw progress bars on stderr (when it is a terminal).
    pub progress: bool,
    /// Set to stop after the generation under way is discarded.
    pub cancel: Arc<AtomicBool>,
    /// Output directory instead of the study's.
    pub output: Option<PathBuf>,
    /// Where the PSO's simulations run instead of the threads (Ziegler–Nichols and
    /// the table's rows run here).
    pub batch: Option<Arc<dyn Batch>>,
}

/// What a checkpoint holds: enough to continue without redoing finished work.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Checkpoint {
    fingerprint: String,
    ultimate: Option<Ultimate>,
    start: Option<Vec<f64>>,
    #[serde(default)]
    finished: Vec<Finished>,
    current: Option<Swarm>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Finished {
    parameters: Vec<f64>,
    ln_cost: f64,
    evaluations: usize,
    failures: usize,
}

const CHECKPOINT: &str = "checkpoint.toml";

/// FNV-1a: a fingerprint that stays the same across Rust versions, unlike `DefaultHasher`.
fn fingerprint(parts: &[&[u8]]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for part in parts {
        for &b in part.iter().chain(&[0u8]) {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    format!("{h:016x}")
}

/// Writes `text` to `path` as every output of ehac is written: a regular file by a
/// temporary file renamed over it, so a reader (or a Ctrl-C) never sees half a
/// file; a device or pipe straight through.
pub(crate) fn write_atomic(path: &Path, text: &[u8]) -> Result<(), Error> {
    ehac::files::write(path, text).map_err(|source| Error::Io {
        action: "write",
        path: path.to_path_buf(),
        source,
    })
}

impl Checkpoint {
    fn load(path: &Path, fingerprint: &str, study: &Study) -> Result<Option<Checkpoint>, Error> {
        let text = match ehac::files::read_text(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => {
                return Err(Error::Io {
                    action: "read",
                    path: path.to_path_buf(),
                    source,
                })
            }
        };
        let c: Checkpoint = toml::from_str(&text).map_err(|e| Error::Checkpoint {
            path: path.to_path_buf(),
            message: e.message().to_string(),
        })?;
        if c.fingerprint != fingerprint {
            return Err(Error::Checkpoint {
                path: path.to_path_buf(),
                message:
                    "it was written for another version of the study or the model; run without --resume to start over"
                        .into(),
            });
        }
        c.check(study).map_err(|message| Error::Checkpoint {
            path: path.to_path_buf(),
            message: format!("{message}; run without --resume to start over"),
        })?;
        Ok(Some(c))
    }

    /// A checkpoint edited by hand (or damaged) must still fit the study: as many
    /// values as tuned parameters, no more loops or generations than it has, and
    /// costs that are numbers; otherwise the report's table would be misaligned.
    fn check(&self, study: &Study) -> Result<(), String> {
        let n = study.parameters.len();
        let fits = |what: &str, x: &[f64]| {
            if x.len() != n {
                Err(format!("{what} has {} values for {n} tuned parameters", x.len()))
            } else if x.iter().any(|v| !v.is_finite()) {
                Err(format!("{what} holds a value that is not a finite number"))
            } else {
                Ok(())
            }
        };
        if let Some(start) = &self.start {
            fits("`start`", start)?;
        }
        if self.finished.len() > study.loops.len() {
            return Err(format!(
                "{} loops are finished, the study has {}",
                self.finished.len(),
                study.loops.len()
            ));
        }
        for (k, f) in self.finished.iter().enumerate() {
            fits(&format!("finished loop {}", k + 1), &f.parameters)?;
            if f.ln_cost.is_nan() {
                return Err(format!("finished loop {} has a cost that is not a number", k + 1));
            }
        }
        if let Some(swarm) = &self.current {
            let Some(l) = study.loops.get(self.finished.len()) else {
                return Err("a loop is under way after the last loop of the study".into());
            };
            let dims = swarm.space.len();
            let generations = l.pso.generations;
            if dims != n || swarm.global_position.len() != n {
                return Err(format!("the swarm searches {dims} parameters, the study tunes {n}"));
            }
            if swarm.generation > generations {
                return Err(format!(
                    "the swarm is at generation {}, the loop has {generations}",
                    swarm.generation
                ));
            }
            let particles = swarm.settings.population.max(1);
            let shaped = |v: &Vec<Vec<f64>>| {
                v.len() == particles && v.iter().all(|p| p.len() == n && p.iter().all(|x| x.is_finite()))
            };
            if !shaped(&swarm.position)
                || !shaped(&swarm.velocity)
                || !shaped(&swarm.best_position)
                || swarm.best_cost.len() != particles
            {
                return Err(format!(
                    "the swarm does not hold {particles} particles of {n} finite coordinates"
                ));
            }
            if swarm.best_cost.iter().chain([&swarm.global_cost]).any(|c| c.is_nan()) {
                return Err("the swarm holds a cost that is not a number".into());
            }
        }
        Ok(())
    }

    fn save(&self, path: &Path) -> Result<(), Error> {
        let text = toml::to_string(self).map_err(|e| Error::Checkpoint {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        write_atomic(path, text.as_bytes())
    }
}

/// The compiled model and what every run of it needs.
struct Simulator<'a> {
    model: Model,
    study: &'a Study,
    simulations: AtomicUsize,
    batch: Option<Arc<dyn Batch>>,
}

impl Simulator<'_> {
    fn simulate(&self, model: &mut Model, x: &[f64]) -> Result<SimResult, ehac::Error> {
        for (p, &v) in self.study.parameters.iter().zip(x) {
            model.set(&p.name, v)?;
        }
        self.simulations.fetch_add(1, Ordering::Relaxed);
        model.simulate(&self.study.sim)
    }

    /// Criteria values, `None` for an unstable run.
    fn measure(&self, r: &SimResult) -> Result<Option<Vec<f64>>, CriteriaError> {
        if !self.study.criteria.stable(r, self.study.stability_limit)? {
            return Ok(None);
        }
        self.study.criteria.evaluate(r).map(Some)
    }
}

/// The PSO objective of one loop: `ln F` against the loop's reference.
struct LoopObjective<'a> {
    sim: &'a Simulator<'a>,
    cost: &'a Cost,
    reference: &'a [f64],
    floors: Vec<f64>,
    cancel: &'a AtomicBool,
    /// Why the batch failed, which cancels the generation.
    batch_error: Mutex<Option<String>>,
}

impl Objective for LoopObjective<'_> {
    type Worker = Model;

    fn worker(&self) -> Model {
        self.sim.model.clone()
    }

    fn cost(&self, model: &mut Model, x: &[f64]) -> f64 {
        match self.sim.simulate(model, x) {
            Ok(r) => self.ln_cost(&r),
            Err(_) => f64::INFINITY,
        }
    }

    fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed) || self.batch_error.lock().is_ok_and(|e| e.is_some())
    }

    fn costs(&self, points: &[Vec<f64>]) -> Option<Vec<f64>> {
        let batch = self.sim.batch.as_ref()?;
        let results = match batch.simulate(self.sim.study, points) {
            Ok(results) => results,
            Err(message) => {
                if let Ok(mut e) = self.batch_error.lock() {
                    *e = Some(message);
                }
                return Some(vec![f64::NAN; points.len()]);
            }
        };
        self.sim.simulations.fetch_add(points.len(), Ordering::Relaxed);
        let costs = (0..points.len()).map(|k| match results.get(k).and_then(Option::as_ref) {
            Some(r) => self.ln_cost(r),
            None => f64::INFINITY,
        });
        Some(costs.collect())
    }
}

impl LoopObjective<'_> {
    fn ln_cost(&self, r: &SimResult) -> f64 {
        match self.sim.measure(r) {
            Ok(Some(values)) => self.cost.ln_cost(&values, self.reference, &self.floors, true),
            _ => f64::INFINITY,
        }
    }
}

fn style(template: &str) -> ProgressStyle {
    ProgressStyle::with_template(template)
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ")
}

/// Runs a study: Ziegler–Nichols (or the model's values), then every loop.
pub fn run(study: &Study, options: &RunOptions) -> Result<Report, Error> {
    match options.threads {
        Some(n) => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| Error::Threads(n, e.to_string()))?;
            pool.install(|| run_here(study, options))
        }
        None => run_here(study, options),
    }
}

fn study_error(study: &Study, at: Location, message: String) -> Error {
    Error::Study {
        path: study.path.clone(),
        line: at.line,
        column: at.column,
        message,
    }
}

/// Compiles the model and checks that the study's parameters and signals exist.
fn compile(study: &Study) -> Result<Model, Error> {
    let mut model = Model::compile_file(&study.model, &study.compile)?;
    let name = model.compiled().name.clone();
    for p in &study.parameters {
        let Some(current) = model.parameter(&p.name) else {
            return Err(study_error(
                study,
                p.at,
                format!("model `{name}` has no parameter `{}`", p.name),
            ));
        };
        // Refuses structural parameters, which cannot change without compiling again.
        model.set(&p.name, p.value.unwrap_or(current))?;
    }
    model.reset();
    for (signal, at) in &study.signals {
        if !model.compiled().outputs.iter().any(|o| o.name == *signal) {
            return Err(study_error(
                study,
                *at,
                format!("model `{name}` has no variable `{signal}`"),
            ));
        }
    }
    Ok(model)
}

fn run_here(study: &Study, options: &RunOptions) -> Result<Report, Error> {
    let started = Instant::now();
    let sim = Simulator {
        model: compile(study)?,
        study,
        simulations: AtomicUsize::new(0),
        batch: options.batch.clone(),
    };
    let output = options.output.clone().unwrap_or_else(|| study.output.clone());
    std::fs::create_dir_all(&output).map_err(|source| Error::Io {
        action: "create",
        path: output.clone(),
        source,
    })?;
    let checkpoint_path = output.join(CHECKPOINT);
    let model_text = ehac::files::read_text(&study.model).map_err(|source| Error::Io {
        action: "read",
        path: study.model.clone(),
        source,
    })?;
    let print = fingerprint(&[study.text.as_bytes(), model_text.as_bytes()]);
    let loaded = if options.resume {
        Checkpoint::load(&checkpoint_path, &print, study)?
    } else {
        None
    };
    let resumed = loaded.is_some();
    let mut checkpoint = loaded.unwrap_or(Checkpoint {
        fingerprint: print,
        ultimate: None,
        start: None,
        finished: Vec::new(),
        current: None,
    });
    let mut report = Report::new(study);
    report.resumed = resumed;

    let start = match checkpoint.start.clone() {
        Some(s) => s,
        None => match find_start(&sim, options)? {
            Some((start, ultimate)) => {
                checkpoint.start = Some(start.clone());
                checkpoint.ultimate = ultimate;
                checkpoint.save(&checkpoint_path)?;
                start
            }
            None => {
                report.interrupted = true;
                return Ok(finish(report, &sim, started));
            }
        },
    };
    report.ultimate = checkpoint.ultimate.clone();
    let start_name = if study.start == Start::ZieglerNichols {
        "Ziegler–Nichols"
    } else {
        "start"
    };
    let mut reference = stage(&sim, start_name, start, None)?;
    report.stages.push(reference.clone());

    for (l, lp) in study.loops.iter().enumerate() {
        let (parameters, ln_cost, evaluations, failures, complete) = match checkpoint.finished.get(l) {
            Some(f) => (f.parameters.clone(), f.ln_cost, f.evaluations, f.failures, true),
            None => {
                let space = search_space(study, l, &reference.parameters)?;
                let mut swarm = match checkpoint.current.take() {
                    Some(s) if s.space == space && s.settings == lp.pso => s,
                    _ => Swarm::new(space, lp.pso.clone(), Some(&reference.parameters)),
                };
                let objective = LoopObjective {
                    sim: &sim,
                    cost: &lp.cost,
                    reference: &reference.criteria,
                    floors: study.criteria.list.iter().map(|c| c.floor).collect(),
                    cancel: &options.cancel,
                    batch_error: Mutex::new(None),
                };
                let complete = run_swarm(
                    &mut swarm,
                    &objective,
                    &mut checkpoint,
                    &checkpoint_path,
                    options,
                    (l, study.loops.len(), &lp.name),
                )?;
                if let Some(message) = objective.batch_error.lock().ok().and_then(|mut e| e.take()) {
                    return Err(Error::Stage {
                        stage: lp.name.clone(),
                        message,
                    });
                }
                if swarm.generation == 0 {
                    report.interrupted = true;
                    break;
                }
                let (best, cost) = swarm.best();
                if complete {
                    checkpoint.finished.push(Finished {
                        parameters: best.clone(),
                        ln_cost: cost,
                        evaluations: swarm.evaluations,
                        failures: swarm.failures,
                    });
                    checkpoint.save(&checkpoint_path)?;
                }
                (best, cost, swarm.evaluations, swarm.failures, complete)
            }
        };
        let mut s = stage(&sim, &lp.name, parameters, Some(ln_cost))?;
        s.evaluations = evaluations;
        s.failures = failures;
        s.complete = complete;
        report.stages.push(s.clone());
        if !complete {
            report.interrupted = true;
            break;
        }
        reference = s;
    }
    report.files = report.write(&output)?;
    report.files.push(checkpoint_path);
    Ok(finish(report, &sim, started))
}

fn finish(mut report: Report, sim: &Simulator, started: Instant) -> Report {
    report.simulations = sim.simulations.load(Ordering::Relaxed);
    report.seconds = started.elapsed().as_secs_f64();
    report
}

/// Steps the swarm to the end, saving a checkpoint after every generation; false when
/// cancelled.
fn run_swarm(
    swarm: &mut Swarm,
    objective: &LoopObjective,
    checkpoint: &mut Checkpoint,
    path: &Path,
    options: &RunOptions,
    (l, loops, name): (usize, usize, &str),
) -> Result<bool, Error> {
    let settings = &swarm.settings;
    let total = (settings.population * settings.generations) as u64;
    let bar = if options.progress {
        ProgressBar::new(total)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(style("{prefix} [{bar:30}] {pos}/{len} simulations, {msg}, ETA {eta}"));
    bar.set_prefix(format!("loop {}/{loops} {name}", l + 1));
    bar.set_position(swarm.evaluations as u64);
    let message = |s: &Swarm| {
        format!(
            "generation {}/{}, best ln F {:.4}",
            (s.generation + 1).min(s.settings.generations),
            s.settings.generations,
            s.global_cost
        )
    };
    bar.set_message(message(swarm));
    while !swarm.done() {
        if swarm.step(objective, &|| bar.inc(1)).is_err() {
            bar.abandon_with_message(format!(
                "interrupted at generation {}, best ln F {:.4}",
                swarm.generation + 1,
                swarm.global_cost
            ));
            return Ok(false);
        }
        checkpoint.current = Some(swarm.clone());
        checkpoint.save(path)?;
        bar.set_message(message(swarm));
    }
    checkpoint.current = None;
    bar.finish_with_message(format!("best ln F {:.4}, {} failed", swarm.global_cost, swarm.failures));
    Ok(true)
}

/// The search space of loop `l` around the reference parameters.
fn search_space(study: &Study, l: usize, reference: &[f64]) -> Result<Vec<Dimension>, Error> {
    let lp = &study.loops[l];
    study
        .parameters
        .iter()
        .zip(&lp.ranges)
        .zip(reference)
        .map(|((p, range), &r)| {
            let (lo, hi) = match *range {
                Range::Absolute(lo, hi) => (lo, hi),
                Range::Relative(a, b) if r == 0.0 => {
                    let message = format!("loop `{}`: the reference value of `{}` is 0, so the factors [{a}, {b}] give no range; give absolute `bounds`", lp.name, p.name);
                    return Err(match lp.at {
                        Some(at) => study_error(study, at, message),
                        None => study_error(study, p.at, message),
                    });
                }
                Range::Relative(a, b) => ((a * r).min(b * r), (a * r).max(b * r)),
            };
            Dimension::new(lo, hi, p.scale).map_err(|e| study_error(study, lp.at.unwrap_or(p.at), format!("loop `{}`, `{}`: {e}", lp.name, p.name)))
        })
        .collect()
}

/// Simulates one parameter set for the table and the plot.
fn stage(sim: &Simulator, name: &str, parameters: Vec<f64>, ln_cost: Option<f64>) -> Result<Stage, Error> {
    let failed = |message: String| Error::Stage {
        stage: name.to_string(),
        message,
    };
    let mut model = sim.model.clone();
    let r = sim.simulate(&mut model, &parameters).map_err(|e| {
        failed(format!(
            "the parameters {parameters:?} cannot be simulated:\n{}",
            e.render()
        ))
    })?;
    let criteria = &sim.study.criteria;
    let stable = criteria
        .stable(&r, sim.study.stability_limit)
        .map_err(|e| failed(e.to_string()))?;
    let values = criteria.evaluate(&r).map_err(|e| failed(e.to_string()))?;
    let y = r.column(&criteria.signals.output).unwrap_or_default();
    let unit = r
        .column_index(&criteria.signals.output)
        .map(|j| r.units[j].clone())
        .unwrap_or_default();
    Ok(Stage {
        name: name.to_string(),
        parameters,
        criteria: values,
        stable,
        ln_cost,
        evaluations: 0,
        failures: 0,
        complete: true,
        time: r.time,
        output: y,
        unit,
    })
}

/// The first loop's reference parameters, and Ku and Tu if they come from
/// Ziegler–Nichols.
type StartPoint = (Vec<f64>, Option<Ultimate>);

/// The first loop's reference: Ziegler–Nichols gains or the model's values. `None`
/// when cancelled.
fn find_start(sim: &Simulator, options: &RunOptions) -> Result<Option<StartPoint>, Error> {
    let study = sim.study;
    let mut start: Vec<f64> = study
        .parameters
        .iter()
        .map(|p| p.value.or_else(|| sim.model.parameter(&p.name)).unwrap_or_default())
        .collect();
    if study.start == Start::Model {
        return Ok(Some((start, None)));
    }
    let ultimate = match (study.zn.ku, study.zn.tu) {
        (Some(ku), Some(tu)) => Ultimate { ku, tu, simulations: 0 },
        _ => match ultimate(sim, &start, options) {
            Ok(u) => u,
            Err(ZnError::Cancelled) => return Ok(None),
            Err(e) => return Err(e.into()),
        },
    };
    let gains = zn::gains(study.zn.rule, ultimate.ku, ultimate.tu);
    for (role, value) in [(Role::Kp, gains.kp), (Role::Ki, gains.ki), (Role::Kd, gains.kd)] {
        if let Some(k) = study.role(role) {
            start[k] = value;
        }
    }
    Ok(Some((start, Some(ultimate))))
}

/// Bisects the P-only loop's gain (integral and derivative gains at 0).
fn ultimate(sim: &Simulator, start: &[f64], options: &RunOptions) -> Result<Ultimate, ZnError> {
    let study = sim.study;
    let bar = if options.progress {
        ProgressBar::new_spinner()
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(style("{spinner} Ziegler–Nichols: {msg}"));
    let kp = study.role(Role::Kp).unwrap_or_default();
    let mut model = sim.model.clone();
    let mut probe = |gain: f64| {
        if options.cancel.load(Ordering::Relaxed) {
            return Err(ZnError::Cancelled);
        }
        bar.set_message(format!("P-only loop with Kp = {gain:.6e}"));
        bar.tick();
        let mut x = start.to_vec();
        x[kp] = gain;
        for role in [Role::Ki, Role::Kd] {
            if let Some(k) = study.role(role) {
                x[k] = 0.0;
            }
        }
        let Ok(r) = sim.simulate(&mut model, &x) else {
            return Ok(None);
        };
        if !study.criteria.stable(&r, study.stability_limit).unwrap_or(false) {
            return Ok(None);
        }
        let y = r.column(&study.criteria.signals.output).unwrap_or_default();
        Ok(Some(zn::oscillation(
            &r.time,
            &y,
            study.criteria.step.time,
            study.criteria.step.height(),
        )))
    };
    let result = zn::find_ultimate(&study.zn, &mut probe);
    match &result {
        Ok(u) => bar.finish_with_message(format!(
            "Ku = {:.6e}, Tu = {:.6e} s ({} simulations)",
            u.ku, u.tu, u.simulations
        )),
        Err(e) => bar.abandon_with_message(e.to_string()),
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fingerprints_separate_their_parts() {
        assert_ne!(fingerprint(&[b"ab", b"c"]), fingerprint(&[b"a", b"bc"]));
        assert_eq!(fingerprint(&[b"x"]), fingerprint(&[b"x"]));
    }

    fn study() -> Study {
        let text = "model = \"m.eham\"\nstart = \"model\"\n[step]\ntime = 1.0\nfrom = 0.0\nto = 1.0\n\
                    [signals]\noutput = \"y\"\n[[parameter]]\nname = \"Kp\"\n[[parameter]]\nname = \"Ki\"\n\
                    [pso]\npopulation = 4\ngenerations = 3\n";
        Study::parse(Path::new("s.toml"), text.into()).unwrap_or_else(|e| panic!("{e}"))
    }

    fn checkpoint(study: &Study) -> Checkpoint {
        let space = vec![Dimension::new(0.1, 10.0, crate::pso::Scale::Log).unwrap(); 2];
        let swarm = Swarm::new(space, study.loops[0].pso.clone(), Some(&[1.0, 1.0]));
        Checkpoint {
            fingerprint: String::new(),
            ultimate: None,
            start: Some(vec![1.0, 2.0]),
            finished: Vec::new(),
            current: Some(swarm),
        }
    }

    #[test]
    fn a_checkpoint_that_does_not_fit_the_study_is_refused() {
        let study = study();
        let good = checkpoint(&study);
        assert_eq!(good.check(&study), Ok(()));
        let mut short = good.clone();
        short.start = Some(vec![1.0]);
        assert_eq!(
            short.check(&study),
            Err("`start` has 1 values for 2 tuned parameters".into())
        );
        let mut ahead = good.clone();
        ahead.current.as_mut().unwrap().generation = 4;
        assert_eq!(
            ahead.check(&study),
            Err("the swarm is at generation 4, the loop has 3".into())
        );
        let mut nan = good.clone();
        nan.current.as_mut().unwrap().best_cost[1] = f64::NAN;
        assert_eq!(
            nan.check(&study),
            Err("the swarm holds a cost that is not a number".into())
        );
        let mut finished = good.clone();
        finished.finished = vec![
            Finished {
                parameters: vec![1.0, 2.0],
                ln_cost: f64::NAN,
                evaluations: 1,
                failures: 0,
            };
            1
        ];
        assert_eq!(
            finished.check(&study),
            Err("finished loop 1 has a cost that is not a number".into())
        );
        finished.finished = vec![finished.finished[0].clone(); 4];
        assert_eq!(
            finished.check(&study),
            Err("4 loops are finished, the study has 3".into())
        );
    }
}
