//! The study file (TOML): which model, which parameters, which step, which criteria,
//! and the optimization loops; defaults are the paper's Table 2.
//!
//! ```toml
//! model = "plant.eham"            # relative to the study file
//! # model_name = "Loop"           # default: the last model of the file
//! # libraries = ["lib"]           # extra library directories
//! # output = "plant-results"      # default: <study file stem>-results
//! stop = 20.0                     # overrides of the model's experiment (s)
//! # interval = 0.01
//! # tolerance = 1e-6
//! # solver = "dopri5"            # as `ehac run --solver`; default the model's
//! # solver_step = 25e-6           # a fixed step for an explicit solver (s)
//! # start = "model"               # default "ziegler_nichols"
//!
//! [step]                          # the setpoint step the model applies
//! time = 1.0
//! from = 0.0
//! to = 1.0
//!
//! [signals]
//! output = "y"                    # controlled output
//! setpoint = "r"                  # optional: else the step above is the setpoint
//! control = "u"                   # optional: controller output, for `noise`
//!
//! [[parameter]]
//! name = "Kp"
//! role = "kp"                     # kp | ki | kd: used by Ziegler–Nichols
//! # value = 1.0                   # start value instead of the model's
//! # scale = "log"                 # auto (default) | linear | log
//!
//! [criteria]
//! band = 0.02                     # settling band, relative to the step height
//! final_value = "setpoint"        # or "last": y_final of settling and overshoot
//! settling = "from_step"          # or "from_overshoot": Eq. 9 as printed
//! overshoot = "over_final_value"  # or "over_settled": Eq. 10 as printed
//! stability_limit = 10            # |y - setpoint| beyond 10 step heights: unstable
//! floor = { overshoot = 0.01 }    # smallest normalizer per criterion
//! extreme = [{ name = "umax", signal = "u", stat = "max_abs" }]  # max | min | max_abs
//! # oscillation = true            # adds `period` and `growth` of the output
//!
//! [[bound]]                       # part of f3: soft bounds on criteria
//! criterion = "umax"
//! max = 50.0
//! alpha = 10.0
//!
//! [pso]                           # defaults: Table 2 and Clerc's coefficients
//! population = 125
//! generations = 10
//! inertia = 0.7298
//! c1 = 1.49618
//! c2 = 1.49618
//! seed = 1                        # loop l (from 0) uses seed + l
//!
//! [ziegler_nichols]
//! rule = "classic"                # or "paper" (EHA-NOTES §9)
//! start = 1.0                     # first Kp tried
//! tolerance = 0.01
//! # ku = 3.0                      # known Ku and Tu skip the search
//! # tu = 2.2
//!
//! [[loop]]                        # default: the paper's three loops
//! name = "characterization"
//! main = "itse"                   # the main criterion ...
//! # g = 0.8                       # ... with a valley at g·reference; without g it is minimized
//! # target = 5.8e-3               # ... or a valley at this absolute value (calibration)
//! alpha = 10.0
//! secondary = {}                  # criterion = alpha; default: every other built-in, alpha 1
//! range = [0.1, 10.0]             # factors to the reference, for every parameter
//! # ranges = { Ki = [0.001, 1000.0] }   # per parameter, factors
//! # bounds = { Kp = [0.5, 20.0] }       # per parameter, absolute
//! # pso = { population = 30 }           # per-loop PSO overrides (not the seed)
//! ```
//!
//! Without `[[loop]]` the study runs the paper's loops (Table 2): system
//! characterization (ITSE minimized, range 0.1–10× the start), first loop (rise time,
//! g = 0.8, 0.001–1000× the previous result), second loop (overshoot, g = 0.8, same
//! range); a user loop without a range gets 0.1–10× if it is the first and
//! 0.001–1000× otherwise. The text of Section 2.2 gives other bounds (Kp 10–1000 %,
//! Ki and Kd 0.1–100,000 %); `ranges` expresses those. Each loop's reference is the
//! previous loop's result, the first loop's the start (Ziegler–Nichols or the model).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use ehac::{CompileOptions, SimOptions};
use serde::Deserialize;
use toml::Spanned;

use crate::cost::{Bound, Cost, Main, Secondary, Shape};
use crate::criteria::{self, Criteria, FinalValue, Overshoot, Settling, Signals, Stat, Step};
use crate::pso::{self, Scale};
use crate::{zn, Error};

/// The part a parameter plays for Ziegler–Nichols.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    Kp,
    Ki,
    Kd,
}

/// Where the first loop starts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Start {
    /// Ziegler–Nichols by simulation (needs a parameter with role `kp`).
    #[default]
    ZieglerNichols,
    /// The parameters' `value`, or the model's defaults.
    Model,
}

/// A place in the study file, for messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Location {
    pub line: usize,
    pub column: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Parameter {
    pub name: String,
    pub role: Option<Role>,
    pub value: Option<f64>,
    pub scale: Scale,
    pub at: Location,
}

/// Search bounds of one parameter in one loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Range {
    /// Factors to the reference value.
    Relative(f64, f64),
    Absolute(f64, f64),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Loop {
    pub name: String,
    pub cost: Cost,
    /// Per parameter, in the order of `Study::parameters`.
    pub ranges: Vec<Range>,
    pub pso: pso::Settings,
    pub at: Option<Location>,
}

/// A study file, checked and resolved (parameter names are checked against the
/// model when it runs).
#[derive(Clone, Debug)]
pub struct Study {
    pub path: PathBuf,
    /// The file's text, part of the checkpoint's fingerprint.
    pub text: String,
    pub model: PathBuf,
    pub compile: CompileOptions,
    pub output: PathBuf,
    /// Stop, interval and tolerance; the outputs are set from the criteria.
    pub sim: SimOptions,
    pub start: Start,
    pub parameters: Vec<Parameter>,
    pub criteria: Criteria,
    /// Every signal the criteria read, with where the study names it.
    pub signals: Vec<(String, Location)>,
    pub stability_limit: f64,
    pub zn: zn::Settings,
    pub loops: Vec<Loop>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStudy {
    model: String,
    model_name: Option<String>,
    #[serde(default)]
    libraries: Vec<String>,
    output: Option<String>,
    stop: Option<f64>,
    interval: Option<f64>,
    tolerance: Option<f64>,
    solver: Option<String>,
    solver_step: Option<f64>,
    #[serde(default)]
    start: Start,
    step: Step,
    signals: Spanned<Signals>,
    #[serde(rename = "parameter")]
    parameters: Vec<RawParameter>,
    #[serde(default)]
    criteria: RawCriteria,
    #[serde(default, rename = "bound")]
    bounds: Vec<RawBound>,
    #[serde(default)]
    pso: pso::Settings,
    #[serde(default)]
    ziegler_nichols: zn::Settings,
    #[serde(rename = "loop")]
    loops: Option<Vec<Spanned<RawLoop>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawParameter {
    name: Spanned<String>,
    role: Option<Role>,
    value: Option<f64>,
    #[serde(default = "auto")]
    scale: Scale,
}

fn auto() -> Scale {
    Scale::Auto
}

#[derive(Deserialize)]
#[serde(default, deny_unknown_fields)]
struct RawCriteria {
    band: f64,
    final_value: FinalValue,
    settling: Settling,
    overshoot: Overshoot,
    stability_limit: f64,
    floor: BTreeMap<Spanned<String>, f64>,
    extreme: Vec<RawExtreme>,
    oscillation: bool,
}

impl Default for RawCriteria {
    fn default() -> Self {
        RawCriteria {
            band: 0.02,
            final_value: FinalValue::Setpoint,
            settling: Settling::default(),
            overshoot: Overshoot::default(),
            stability_limit: 10.0,
            floor: BTreeMap::new(),
            extreme: Vec::new(),
            oscillation: false,
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawExtreme {
    name: Spanned<String>,
    signal: Spanned<String>,
    stat: Stat,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBound {
    criterion: Spanned<String>,
    min: Option<f64>,
    max: Option<f64>,
    #[serde(default = "bound_alpha")]
    alpha: f64,
}

const MAIN_ALPHA: f64 = 30.0;
const SECONDARY_ALPHA: f64 = 1.0;

fn bound_alpha() -> f64 {
    10.0
}

fn main_alpha() -> f64 {
    MAIN_ALPHA
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLoop {
    name: String,
    main: Spanned<String>,
    g: Option<f64>,
    target: Option<f64>,
    #[serde(default = "main_alpha")]
    alpha: f64,
    secondary: Option<BTreeMap<Spanned<String>, f64>>,
    range: Option<[f64; 2]>,
    #[serde(default)]
    ranges: BTreeMap<Spanned<String>, [f64; 2]>,
    #[serde(default)]
    bounds: BTreeMap<Spanned<String>, [f64; 2]>,
    #[serde(default)]
    pso: PsoOverride,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct PsoOverride {
    population: Option<usize>,
    generations: Option<usize>,
    inertia: Option<f64>,
    c1: Option<f64>,
    c2: Option<f64>,
}

impl PsoOverride {
    fn apply(&self, base: &pso::Settings, seed: u64) -> pso::Settings {
        pso::Settings {
            population: self.population.unwrap_or(base.population),
            generations: self.generations.unwrap_or(base.generations),
            inertia: self.inertia.unwrap_or(base.inertia),
            c1: self.c1.unwrap_or(base.c1),
            c2: self.c2.unwrap_or(base.c2),
            seed,
        }
    }
}

/// The paper's ranges: 0.1–10× for the first loop, 0.001–1000× after.
fn default_range(index: usize) -> [f64; 2] {
    if index == 0 {
        [0.1, 10.0]
    } else {
        [1e-3, 1e3]
    }
}

/// Turns byte offsets of the study text into line and column (both from 1).
struct Locator<'a> {
    path: &'a Path,
    text: &'a str,
}

impl Locator<'_> {
    fn at(&self, offset: usize) -> Location {
        let before = &self.text[..offset.min(self.text.len())];
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        Location { line, column }
    }

    fn error(&self, offset: usize, message: impl Into<String>) -> Error {
        let Location { line, column } = self.at(offset);
        Error::Study {
            path: self.path.to_path_buf(),
            line,
            column,
            message: message.into(),
        }
    }

    fn spanned<T>(&self, s: &Spanned<T>, message: impl Into<String>) -> Error {
        self.error(s.span().start, message)
    }
}

impl Study {
    pub fn load(path: &Path) -> Result<Study, Error> {
        let text = ehac::files::read_text(path).map_err(|source| Error::Io {
            action: "read",
            path: path.to_path_buf(),
            source,
        })?;
        Study::parse(path, text)
    }

    /// Parses study text; `path` names the file in messages and anchors relative paths.
    pub fn parse(path: &Path, text: String) -> Result<Study, Error> {
        let loc = Locator { path, text: &text };
        let raw: RawStudy =
            toml::from_str(&text).map_err(|e| loc.error(e.span().map_or(0, |s| s.start), e.message().trim_end()))?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let stem = path
            .file_stem()
            .map_or("study".into(), |s| s.to_string_lossy().into_owned());

        if raw.step.height() == 0.0 {
            return Err(loc.error(
                text.find("[step]").unwrap_or(0),
                "the step has no height: `from` and `to` are equal",
            ));
        }
        if !positive(raw.criteria.band) || !positive(raw.criteria.stability_limit) {
            return Err(loc.error(
                text.find("[criteria]").unwrap_or(0),
                "`band` and `stability_limit` must be positive",
            ));
        }
        let parameters = resolve_parameters(&loc, &raw)?;
        let criteria = resolve_criteria(&loc, &raw)?;
        let bounds = raw
            .bounds
            .iter()
            .map(|b| {
                let criterion = criterion_index(&loc, &criteria, &b.criterion)?;
                if b.min.is_none() && b.max.is_none() {
                    return Err(loc.spanned(&b.criterion, "a bound needs `min`, `max` or both"));
                }
                Ok(Bound {
                    criterion,
                    min: b.min,
                    max: b.max,
                    alpha: b.alpha,
                })
            })
            .collect::<Result<Vec<_>, Error>>()?;
        let loops = match &raw.loops {
            Some(loops) if loops.is_empty() => {
                return Err(loc.error(
                    text.find("loop").unwrap_or(0),
                    "`loop` is empty: give at least one loop or leave it out",
                ))
            }
            Some(loops) => loops
                .iter()
                .enumerate()
                .map(|(i, l)| resolve_loop(&loc, &criteria, &parameters, &bounds, &raw.pso, i, l))
                .collect::<Result<Vec<_>, Error>>()?,
            None => paper_loops(&criteria, &parameters, &bounds, &raw.pso),
        };
        if raw.start == Start::ZieglerNichols && !parameters.iter().any(|p| p.role == Some(Role::Kp)) {
            return Err(loc.error(0, "the study starts from Ziegler–Nichols but no parameter has `role = \"kp\"`: add the roles, or `start = \"model\"`"));
        }
        check_bounded(&loc, &raw, &loops)?;
        let solver = raw
            .solver
            .as_deref()
            .map(str::parse)
            .transpose()
            .map_err(|why: String| loc.error(text.find("solver").unwrap_or(0), why))?;
        if raw.ziegler_nichols.ku.is_some() != raw.ziegler_nichols.tu.is_some() {
            return Err(loc.error(
                text.find("[ziegler_nichols]").unwrap_or(0),
                "give both `ku` and `tu`, or neither",
            ));
        }
        Ok(Study {
            path: path.to_path_buf(),
            model: dir.join(&raw.model),
            compile: CompileOptions {
                libraries: raw.libraries.iter().map(|l| dir.join(l)).collect(),
                model: raw.model_name.clone(),
                ..CompileOptions::default()
            },
            output: dir.join(raw.output.clone().unwrap_or_else(|| format!("{stem}-results"))),
            sim: SimOptions {
                stop: raw.stop,
                interval: raw.interval,
                tolerance: raw.tolerance,
                solver,
                step: raw.solver_step,
                outputs: criteria.recorded_signals(),
                ..SimOptions::default()
            },
            start: raw.start,
            parameters,
            signals: signal_locations(&loc, &raw, &criteria),
            criteria,
            stability_limit: raw.criteria.stability_limit,
            zn: raw.ziegler_nichols.clone(),
            loops,
            text,
        })
    }

    pub fn role(&self, role: Role) -> Option<usize> {
        self.parameters.iter().position(|p| p.role == Some(role))
    }
}

fn resolve_parameters(loc: &Locator, raw: &RawStudy) -> Result<Vec<Parameter>, Error> {
    if raw.parameters.is_empty() {
        return Err(loc.error(0, "no `[[parameter]]` to tune"));
    }
    let mut out: Vec<Parameter> = Vec::new();
    for p in &raw.parameters {
        if out.iter().any(|q| q.name == *p.name.get_ref()) {
            return Err(loc.spanned(&p.name, format!("parameter `{}` is listed twice", p.name.get_ref())));
        }
        if let Some(role) = p.role {
            if out.iter().any(|q| q.role == Some(role)) {
                return Err(loc.spanned(
                    &p.name,
                    format!("two parameters have the role `{role:?}`").to_lowercase(),
                ));
            }
        }
        out.push(Parameter {
            name: p.name.get_ref().clone(),
            role: p.role,
            value: p.value,
            scale: p.scale,
            at: loc.at(p.name.span().start),
        });
    }
    Ok(out)
}

fn resolve_criteria(loc: &Locator, raw: &RawStudy) -> Result<Criteria, Error> {
    let mut criteria = Criteria::standard(
        raw.step,
        raw.signals.get_ref().clone(),
        raw.criteria.band,
        raw.criteria.final_value,
    );
    criteria.settling = raw.criteria.settling;
    criteria.overshoot = raw.criteria.overshoot;
    if raw.criteria.oscillation {
        criteria.add_oscillation();
    }
    for e in &raw.criteria.extreme {
        if criteria.index(e.name.get_ref()).is_some() {
            return Err(loc.spanned(
                &e.name,
                format!("a criterion named `{}` exists already", e.name.get_ref()),
            ));
        }
        criteria.add_extreme(e.name.get_ref(), e.signal.get_ref(), e.stat);
    }
    for (name, &floor) in &raw.criteria.floor {
        let k = criterion_index(loc, &criteria, name)?;
        if !positive(floor) {
            return Err(loc.spanned(name, "a floor must be positive"));
        }
        criteria.list[k].floor = floor;
    }
    Ok(criteria)
}

fn signal_locations(loc: &Locator, raw: &RawStudy, criteria: &Criteria) -> Vec<(String, Location)> {
    let table = loc.at(raw.signals.span().start);
    let mut out: Vec<(String, Location)> = criteria.recorded_signals().into_iter().map(|s| (s, table)).collect();
    // A signal only an extreme reads is found where that extreme names it.
    let named = raw.signals.get_ref();
    for e in &raw.criteria.extreme {
        let signal = e.signal.get_ref();
        if *signal == named.output || named.setpoint.as_ref() == Some(signal) || named.control.as_ref() == Some(signal)
        {
            continue;
        }
        if let Some(entry) = out.iter_mut().find(|(s, _)| s == signal) {
            entry.1 = loc.at(e.signal.span().start);
        }
    }
    out
}

/// The largest swarm and the most generations a loop may have: each particle of
/// each generation is a simulation, and a swarm's state is held in memory.
pub const MAX_POPULATION: usize = 100_000;
pub const MAX_GENERATIONS: usize = 100_000;

/// Settings that would make a study run forever or allocate without bound.
fn check_bounded(loc: &Locator, raw: &RawStudy, loops: &[Loop]) -> Result<(), Error> {
    let at = |key: &str| loc.text.find(key).unwrap_or(0);
    for (key, value) in [
        ("stop", raw.stop),
        ("interval", raw.interval),
        ("tolerance", raw.tolerance),
        ("solver_step", raw.solver_step),
    ] {
        if let Some(v) = value {
            if !(positive(v) && v.is_finite()) {
                return Err(loc.error(at(key), format!("`{key} = {v}`: expected a positive finite number")));
            }
        }
    }
    let zn = &raw.ziegler_nichols;
    if !(1e-12..1.0).contains(&zn.tolerance) {
        return Err(loc.error(
            at("[ziegler_nichols]"),
            format!(
                "Ziegler–Nichols `tolerance = {}`: expected a relative width from 1e-12 to below 1, such as 0.01",
                zn.tolerance
            ),
        ));
    }
    if !(positive(zn.start) && zn.start.is_finite()) || !(1..=300).contains(&zn.decades) {
        return Err(loc.error(
            at("[ziegler_nichols]"),
            "Ziegler–Nichols `start` must be a positive finite gain and `decades` from 1 to 300",
        ));
    }
    for (i, l) in loops.iter().enumerate() {
        let (population, generations) = (l.pso.population, l.pso.generations);
        if !(1..=MAX_POPULATION).contains(&population) || !(1..=MAX_GENERATIONS).contains(&generations) {
            return Err(loc.error(
                loc.text.find("population").or(loc.text.find("generations")).unwrap_or(0),
                format!(
                    "loop {}: `population = {population}`, `generations = {generations}`: each must be from 1 to {MAX_POPULATION}",
                    i + 1
                ),
            ));
        }
    }
    Ok(())
}

/// False for NaN too.
fn positive(x: f64) -> bool {
    x > 0.0
}

fn criterion_index(loc: &Locator, criteria: &Criteria, name: &Spanned<String>) -> Result<usize, Error> {
    criteria.index(name.get_ref()).ok_or_else(|| {
        let hint = if name.get_ref() == criteria::NOISE {
            " (`noise` needs `control` in [signals])"
        } else {
            ""
        };
        loc.spanned(
            name,
            format!(
                "unknown criterion `{}`{hint}; the criteria are {}",
                name.get_ref(),
                criteria.names().join(", ")
            ),
        )
    })
}

fn parameter_index(loc: &Locator, parameters: &[Parameter], name: &Spanned<String>) -> Result<usize, Error> {
    parameters
        .iter()
        .position(|p| p.name == *name.get_ref())
        .ok_or_else(|| {
            loc.spanned(
                name,
                format!("`{}` is not a tuned parameter (add a [[parameter]])", name.get_ref()),
            )
        })
}

fn check_pair(loc: &Locator, at: usize, [lo, hi]: [f64; 2]) -> Result<(), Error> {
    if lo < hi && lo.is_finite() && hi.is_finite() {
        Ok(())
    } else {
        Err(loc.error(
            at,
            format!("[{lo}, {hi}] is not a range: the first number must be the smaller"),
        ))
    }
}

fn resolve_loop(
    loc: &Locator,
    criteria: &Criteria,
    parameters: &[Parameter],
    bounds: &[Bound],
    pso: &pso::Settings,
    index: usize,
    l: &Spanned<RawLoop>,
) -> Result<Loop, Error> {
    let raw = l.get_ref();
    let main = criterion_index(loc, criteria, &raw.main)?;
    let shape = match (raw.g, raw.target) {
        (Some(_), Some(_)) => {
            return Err(loc.spanned(
                &raw.main,
                "give `g` (relative to the reference) or `target` (absolute), not both",
            ))
        }
        (Some(g), None) => Shape::Valley { g },
        (None, Some(value)) if value.is_finite() && value != 0.0 => Shape::Target { value },
        (None, Some(_)) => {
            return Err(loc.spanned(
                &raw.main,
                "a `target` must be finite and non-zero: it normalizes the criterion",
            ))
        }
        (None, None) => Shape::Minimize,
    };
    let secondary = match &raw.secondary {
        Some(map) => map
            .iter()
            .map(|(name, &alpha)| {
                let k = criterion_index(loc, criteria, name)?;
                if k == main {
                    return Err(loc.spanned(
                        name,
                        "the main criterion cannot also be secondary (Eq. 14: A and B are disjoint)",
                    ));
                }
                Ok(Secondary { criterion: k, alpha })
            })
            .collect::<Result<Vec<_>, Error>>()?,
        None => other_builtins(criteria, main),
    };
    let all = raw.range.unwrap_or(default_range(index));
    check_pair(loc, l.span().start, all)?;
    let mut ranges = vec![Range::Relative(all[0], all[1]); parameters.len()];
    for (name, &pair) in &raw.ranges {
        check_pair(loc, name.span().start, pair)?;
        ranges[parameter_index(loc, parameters, name)?] = Range::Relative(pair[0], pair[1]);
    }
    for (name, &pair) in &raw.bounds {
        check_pair(loc, name.span().start, pair)?;
        ranges[parameter_index(loc, parameters, name)?] = Range::Absolute(pair[0], pair[1]);
    }
    Ok(Loop {
        name: raw.name.clone(),
        cost: Cost {
            main: vec![Main {
                criterion: main,
                alpha: raw.alpha,
                shape,
            }],
            secondary,
            bounds: bounds.to_vec(),
        },
        ranges,
        pso: raw.pso.apply(pso, pso.seed.wrapping_add(index as u64)),
        at: Some(loc.at(l.span().start)),
    })
}

/// Every built-in criterion except `main`, weighted 1.
fn other_builtins(criteria: &Criteria, main: usize) -> Vec<Secondary> {
    criteria
        .list
        .iter()
        .enumerate()
        .filter(|(k, c)| {
            *k != main
                && !matches!(
                    c.kind,
                    criteria::Kind::Extreme { .. } | criteria::Kind::Period | criteria::Kind::Growth
                )
        })
        .map(|(k, _)| Secondary {
            criterion: k,
            alpha: SECONDARY_ALPHA,
        })
        .collect()
}

/// Table 2: characterization by ITSE, then rise time and overshoot at g = 0.8.
fn paper_loops(criteria: &Criteria, parameters: &[Parameter], bounds: &[Bound], pso: &pso::Settings) -> Vec<Loop> {
    let index = |name: &str| criteria.index(name).unwrap_or_default();
    let plan = [
        ("characterization", criteria::ITSE, Shape::Minimize, false),
        ("rise time", criteria::RISE_TIME, Shape::Valley { g: 0.8 }, true),
        ("overshoot", criteria::OVERSHOOT, Shape::Valley { g: 0.8 }, true),
    ];
    plan.iter()
        .enumerate()
        .map(|(i, &(name, main, shape, with_secondary))| {
            let main = index(main);
            let [lo, hi] = default_range(i);
            Loop {
                name: name.to_string(),
                cost: Cost {
                    main: vec![Main {
                        criterion: main,
                        alpha: MAIN_ALPHA,
                        shape,
                    }],
                    secondary: if with_secondary {
                        other_builtins(criteria, main)
                    } else {
                        Vec::new()
                    },
                    bounds: bounds.to_vec(),
                },
                ranges: vec![Range::Relative(lo, hi); parameters.len()],
                pso: pso::Settings {
                    seed: pso.seed.wrapping_add(i as u64),
                    ..pso.clone()
                },
                at: None,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"
model = "plant.eham"
[step]
time = 1.0
to = 1.0
[signals]
output = "y"
control = "u"
[[parameter]]
name = "Kp"
role = "kp"
[[parameter]]
name = "Ki"
role = "ki"
"#;

    fn parse(text: &str) -> Result<Study, Error> {
        Study::parse(Path::new("dir/study.toml"), text.to_string())
    }

    fn message(text: &str) -> String {
        match parse(text) {
            Ok(_) => panic!("the study should not parse"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn defaults_are_the_papers_loops() {
        let s = parse(MINIMAL).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.model, Path::new("dir/plant.eham"));
        assert_eq!(s.output, Path::new("dir/study-results"));
        assert_eq!(
            s.loops.iter().map(|l| l.name.as_str()).collect::<Vec<_>>(),
            ["characterization", "rise time", "overshoot"]
        );
        assert_eq!(s.loops[0].ranges, vec![Range::Relative(0.1, 10.0); 2]);
        assert_eq!(s.loops[2].ranges[1], Range::Relative(1e-3, 1e3));
        assert!(s.loops[0].cost.secondary.is_empty());
        // The rise-time loop weighs ITSE, settling time, overshoot and noise.
        assert_eq!(s.loops[1].cost.secondary.len(), 4);
        assert_eq!(s.loops[1].cost.main[0].shape, Shape::Valley { g: 0.8 });
        assert_eq!(
            (
                s.loops[1].pso.population,
                s.loops[1].pso.generations,
                s.loops[1].pso.seed
            ),
            (125, 10, 2)
        );
        assert_eq!(s.sim.outputs, ["y", "u"]);
    }

    #[test]
    fn loops_and_bounds() {
        let text = format!(
            "{MINIMAL}{}",
            r#"
[criteria]
extreme = [{ name = "umax", signal = "u", stat = "max_abs" }]
floor = { overshoot = 0.05 }
[[bound]]
criterion = "umax"
max = 3.0
[[loop]]
name = "fast"
main = "rise_time"
g = 0.5
secondary = { overshoot = 2.0 }
ranges = { Ki = [0.01, 100.0] }
bounds = { Kp = [1.0, 2.0] }
pso = { population = 7 }
"#
        );
        let s = parse(&text).unwrap_or_else(|e| panic!("{e}"));
        let l = &s.loops[0];
        assert_eq!(l.ranges, vec![Range::Absolute(1.0, 2.0), Range::Relative(0.01, 100.0)]);
        assert_eq!(
            l.cost.secondary,
            vec![Secondary {
                criterion: 3,
                alpha: 2.0
            }]
        );
        assert_eq!(
            l.cost.bounds,
            vec![Bound {
                criterion: 5,
                min: None,
                max: Some(3.0),
                alpha: 10.0
            }]
        );
        assert_eq!((l.pso.population, l.pso.generations), (7, 10));
        assert_eq!(s.criteria.list[3].floor, 0.05);
        assert_eq!(s.sim.outputs, ["y", "u"]);
    }

    #[test]
    fn a_calibration_loop_targets_the_oscillation() {
        let text = format!(
            "{MINIMAL}{}",
            r#"
[criteria]
oscillation = true
[[bound]]
criterion = "growth"
min = -0.1
max = 0.1
[[loop]]
name = "calibration"
main = "period"
target = 5.8e-3
"#
        );
        let s = parse(&text).unwrap_or_else(|e| panic!("{e}"));
        let (period, growth) = (s.criteria.index("period").unwrap(), s.criteria.index("growth").unwrap());
        let l = &s.loops[0];
        assert_eq!(l.cost.main[0].criterion, period);
        assert_eq!(l.cost.main[0].shape, Shape::Target { value: 5.8e-3 });
        // The oscillation criteria are no default secondaries: the built-in five less `period`'s none.
        assert!(l
            .cost
            .secondary
            .iter()
            .all(|c| c.criterion != growth && c.criterion < 5));
        assert_eq!(l.cost.bounds[0].criterion, growth);
        let both = text.replace("target = 5.8e-3", "target = 5.8e-3\ng = 0.8");
        assert!(message(&both).contains("not both"));
        let zero = text.replace("target = 5.8e-3", "target = 0.0");
        assert!(message(&zero).contains("finite and non-zero"));
    }

    #[test]
    fn the_solver_and_its_step_reach_the_runs() {
        let text = MINIMAL.replace(
            "model = \"plant.eham\"",
            "model = \"plant.eham\"\nsolver = \"dopri5\"\nsolver_step = 25e-6",
        );
        let s = parse(&text).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.sim.solver, Some("dopri5".parse().unwrap_or(ehac::Solver::Ida)));
        assert_eq!(s.sim.step, Some(25e-6));
        let bad = MINIMAL.replace("model = \"plant.eham\"", "model = \"plant.eham\"\nsolver = \"rk4\"");
        let m = message(&bad);
        assert!(m.contains("unknown solver `rk4`") && m.contains(":3:"), "{m}");
        let zero = MINIMAL.replace("model = \"plant.eham\"", "model = \"plant.eham\"\nsolver_step = 0.0");
        assert!(message(&zero).contains("`solver_step = 0`"), "{}", message(&zero));
    }

    #[test]
    fn errors_point_into_the_file() {
        let typo = MINIMAL.replace("role = \"ki\"", "role = \"ki\"\nrolle = 1");
        let m = message(&typo);
        assert!(m.starts_with("dir/study.toml:15:1: unknown field `rolle`"), "{m}");
        let unknown = format!("{MINIMAL}[[loop]]\nname = \"x\"\nmain = \"speed\"\n");
        let m = message(&unknown);
        assert!(
            m.starts_with("dir/study.toml:17:8: unknown criterion `speed`; the criteria are itse, rise_time"),
            "{m}"
        );
        let not_tuned = format!("{MINIMAL}[[loop]]\nname = \"x\"\nmain = \"itse\"\nbounds = {{ Kd = [1.0, 2.0] }}\n");
        assert!(message(&not_tuned).contains("`Kd` is not a tuned parameter"));
        let bad_range = format!("{MINIMAL}[[loop]]\nname = \"x\"\nmain = \"itse\"\nrange = [10.0, 0.1]\n");
        assert!(message(&bad_range).contains("[10, 0.1] is not a range"));
        let both = format!("{MINIMAL}[[loop]]\nname = \"x\"\nmain = \"itse\"\nsecondary = {{ itse = 1.0 }}\n");
        assert!(message(&both).contains("cannot also be secondary"));
        let no_kp = MINIMAL.replace("role = \"kp\"", "");
        assert!(message(&no_kp).contains("no parameter has `role = \"kp\"`"));
        let flat = MINIMAL.replace("to = 1.0", "to = 0.0");
        assert!(message(&flat).contains("the step has no height"));
    }
}
