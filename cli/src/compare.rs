//! Comparing simulated trajectories with reference results (`ehac compare` and the
//! validation tests): reading ehac's CSV and the Modelica reference CSV, and the
//! band rule of the Modelica Association's regression tests in the simple form
//! ehac uses.
//!
//! The rule: the simulated signal, interpolated linearly at each reference time
//! stamp, must lie within `rel × scale` of the reference, where the scale is the
//! reference's peak magnitude (or its range, for signals with a large constant
//! offset). A time stamp that appears twice in a row marks an event; reference
//! rows within `window × (stop − start)` of an event are skipped, because a step
//! that happens a little earlier or later is not a wrong result. A repeated
//! final time stamp is the terminal event of the reference tool and counts as one
//! point.

use std::fmt;
use std::path::Path;

use crate::SimResult;

/// Signals sampled at common time stamps: `columns[j][k]` is signal `j` at
/// `time[k]`. The same time may appear on consecutive rows (before and after an
/// event).
#[derive(Clone, Debug, Default)]
pub struct Table {
    pub names: Vec<String>,
    pub time: Vec<f64>,
    pub columns: Vec<Vec<f64>>,
}

impl Table {
    /// The outputs of a simulation.
    pub fn from_result(result: &SimResult) -> Table {
        let columns = (0..result.names.len())
            .map(|j| result.rows.iter().map(|r| r[j]).collect())
            .collect();
        Table {
            names: result.names.clone(),
            time: result.time.clone(),
            columns,
        }
    }

    /// The table as a simulation result (units unknown, no solver statistics),
    /// for the commands that take a CSV where a run's result goes.
    pub fn to_result(&self) -> SimResult {
        let rows = (0..self.time.len())
            .map(|k| self.columns.iter().map(|c| c[k]).collect())
            .collect();
        SimResult {
            names: self.names.clone(),
            units: vec![String::new(); self.names.len()],
            time: self.time.clone(),
            rows,
            stats: crate::SolverStats::default(),
            events: 0,
            terminated: None,
        }
    }

    pub fn read(path: &Path) -> Result<Table, String> {
        let text = crate::files::read_text(path).map_err(|e| format!("cannot read `{}`: {e}", path.display()))?;
        Table::parse(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// CSV text with a header line; the first column is time, whatever its name.
    /// Names may be quoted (`"mass1.s"`, the Modelica reference files) and may carry
    /// a unit in brackets after a space (`mass1.s [m]`, ehac's files); both are
    /// stripped.
    pub fn parse(text: &str) -> Result<Table, String> {
        let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
        let Some((_, header)) = lines.next() else {
            return Err("the file is empty".into());
        };
        let fields = split_fields(header);
        if fields.len() < 2 {
            return Err("the header needs a time column and at least one signal".into());
        }
        let names: Vec<String> = fields[1..].iter().map(|f| signal_name(f)).collect();
        let mut table = Table {
            columns: vec![Vec::new(); names.len()],
            names,
            time: Vec::new(),
        };
        for (index, line) in lines {
            let line_no = index + 1;
            let fields = split_fields(line);
            if fields.len() != table.names.len() + 1 {
                return Err(format!(
                    "line {line_no}: {} values, the header has {} columns",
                    fields.len(),
                    table.names.len() + 1
                ));
            }
            let mut values = Vec::with_capacity(fields.len());
            for f in &fields {
                let v: f64 = f
                    .parse()
                    .map_err(|_| format!("line {line_no}: `{f}` is not a number"))?;
                values.push(v);
            }
            if !values[0].is_finite() {
                return Err(format!(
                    "line {line_no}: the time `{}` is not a finite number",
                    fields[0]
                ));
            }
            if table.time.last().is_some_and(|&last| values[0] < last) {
                return Err(format!("line {line_no}: time {} goes backwards", values[0]));
            }
            table.time.push(values[0]);
            for (column, &v) in table.columns.iter_mut().zip(&values[1..]) {
                column.push(v);
            }
        }
        if table.time.is_empty() {
            return Err("the file has a header but no data rows".into());
        }
        Ok(table)
    }

    pub fn column_index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// Signal `j` at `t`, interpolated linearly; at a repeated time stamp the
    /// value of its last row (after the event); clamped outside the time range.
    pub fn value_at(&self, j: usize, t: f64) -> f64 {
        let column = &self.columns[j];
        let k = self.time.partition_point(|&x| x <= t);
        if k == 0 {
            return column[0];
        }
        if k == self.time.len() {
            return column[k - 1];
        }
        // time[k - 1] <= t < time[k], so the two rows never share a time stamp.
        let (t0, t1) = (self.time[k - 1], self.time[k]);
        column[k - 1] + (column[k] - column[k - 1]) * (t - t0) / (t1 - t0)
    }

    /// Times that appear on two consecutive rows, except the final time (the
    /// terminal event of the tool that wrote the file, not a discontinuity).
    pub fn event_times(&self) -> Vec<f64> {
        let last = self.time.last().copied();
        let mut events: Vec<f64> = Vec::new();
        for w in self.time.windows(2) {
            if w[0] == w[1] && Some(w[1]) != last && events.last() != Some(&w[1]) {
                events.push(w[1]);
            }
        }
        events
    }
}

/// Splits a CSV line at commas outside double quotes; quotes are removed (`""`
/// inside quotes is one quote) and fields trimmed.
fn split_fields(line: &str) -> Vec<String> {
    let mut fields = Vec::new();
    let mut field = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                field.push('"');
                chars.next();
            }
            '"' => quoted = !quoted,
            ',' if !quoted => fields.push(std::mem::take(&mut field).trim().to_string()),
            _ => field.push(c),
        }
    }
    fields.push(field.trim().to_string());
    fields
}

/// `mass1.s [m]` -> `mass1.s`; Modelica names such as `a[1]` have no space
/// before their bracket and stay whole.
fn signal_name(field: &str) -> String {
    match field.rfind(" [") {
        Some(k) if field.ends_with(']') => field[..k].trim().to_string(),
        _ => field.to_string(),
    }
}

/// What the band's half-height is relative to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Band {
    /// The reference's peak magnitude, `max |y_ref|`.
    Peak,
    /// The reference's range, `max y_ref - min y_ref`: for signals with a large
    /// constant offset, whose peak would make the band generous.
    Range,
    /// The peak of the variation around a known offset, `max |y_ref - offset|`.
    Around(f64),
}

/// A signal to compare and its band.
#[derive(Clone, Debug, PartialEq)]
pub struct Signal {
    /// The reference's column.
    pub name: String,
    /// The simulation's column: the same name unless the models name it differently.
    pub result: String,
    pub band: Band,
}

impl Signal {
    pub fn new(name: &str, band: Band) -> Signal {
        Signal {
            name: name.to_string(),
            result: name.to_string(),
            band,
        }
    }

    /// Compares the simulation's column `result` with the reference's `name`.
    pub fn from_result(self, result: &str) -> Signal {
        Signal {
            result: result.to_string(),
            ..self
        }
    }

    /// `result` alone, or `result as name` when they differ.
    fn label(&self) -> String {
        if self.result == self.name {
            self.name.clone()
        } else {
            format!("{} as {}", self.result, self.name)
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub struct Options {
    /// Half-height of the band relative to the band's scale.
    pub rel: f64,
    /// Rows this close to an event, as a fraction of the reference's time span,
    /// are skipped.
    pub window: f64,
}

impl Default for Options {
    /// The Modelica Association's tolerance, 2e-3, for both.
    fn default() -> Self {
        Options {
            rel: 2e-3,
            window: 2e-3,
        }
    }
}

/// The largest deviation of one signal and where it happens.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Deviation {
    pub time: f64,
    pub simulated: f64,
    pub reference: f64,
    /// `|simulated - reference|`; infinite when the simulated value is not a number.
    pub deviation: f64,
}

/// The outcome for one signal (or one end value).
#[derive(Clone, Debug)]
pub struct SignalReport {
    pub name: String,
    /// How the limit was computed, e.g. `2e-3 x peak 0.5`.
    pub band: String,
    /// The magnitude deviations are measured against (peak, range, |reference|).
    pub scale: f64,
    /// The largest allowed deviation (absolute).
    pub tolerance: f64,
    pub compared: usize,
    pub skipped: usize,
    pub worst: Option<Deviation>,
    /// Why the signal could not be compared (missing, not covered by the run).
    pub problem: Option<String>,
}

impl SignalReport {
    /// The largest deviation relative to the band's scale.
    pub fn relative(&self) -> f64 {
        self.worst.map_or(0.0, |w| w.deviation / self.scale)
    }

    pub fn passed(&self) -> bool {
        self.problem.is_none() && self.worst.is_none_or(|w| w.deviation <= self.tolerance)
    }

    fn problem(name: &str, band: String, problem: String) -> SignalReport {
        SignalReport {
            name: name.to_string(),
            band,
            scale: 1.0,
            tolerance: 0.0,
            compared: 0,
            skipped: 0,
            worst: None,
            problem: Some(problem),
        }
    }
}

/// The outcome of one comparison; `Display` renders it as a table.
#[derive(Clone, Debug, Default)]
pub struct Report {
    /// Event times found in the reference.
    pub events: Vec<f64>,
    /// Half-width (seconds) of the interval skipped around each event.
    pub window: f64,
    pub signals: Vec<SignalReport>,
}

impl Report {
    pub fn passed(&self) -> bool {
        self.signals.iter().all(SignalReport::passed)
    }

    pub fn failures(&self) -> usize {
        self.signals.iter().filter(|s| !s.passed()).count()
    }
}

/// Compares `signals` of `simulated` with `reference` by the band rule. A signal
/// missing from either table, or reference time stamps outside the simulated
/// run, fail with a message instead of a deviation.
pub fn compare(simulated: &Table, reference: &Table, signals: &[Signal], options: &Options) -> Report {
    if simulated.time.is_empty() || reference.time.is_empty() {
        let problem = |s: &Signal| {
            SignalReport::problem(
                &s.label(),
                band_label(s.band, options.rel),
                "a table has no rows".into(),
            )
        };
        return Report {
            signals: signals.iter().map(problem).collect(),
            ..Report::default()
        };
    }
    let (t_first, t_last) = (reference.time[0], reference.time[reference.time.len() - 1]);
    let window = options.window * (t_last - t_first);
    let events = reference.event_times();
    let near_event = |t: f64| events.iter().any(|&e| (t - e).abs() <= window);
    // Float noise in the last digits of a time stamp is not a coverage gap.
    let slack = 1e-9 * (t_last - t_first).abs().max(t_last.abs());
    let covered = |t: f64| t >= simulated.time[0] - slack && t <= simulated.time[simulated.time.len() - 1] + slack;
    let mut reports = Vec::new();
    for signal in signals {
        let (name, label) = (signal.label(), band_label(signal.band, options.rel));
        let Some(r) = reference.column_index(&signal.name) else {
            reports.push(SignalReport::problem(
                &name,
                label,
                format!("`{}` is not in the reference", signal.name),
            ));
            continue;
        };
        let Some(s) = simulated.column_index(&signal.result) else {
            reports.push(SignalReport::problem(
                &name,
                label,
                format!("`{}` is not in the simulation result", signal.result),
            ));
            continue;
        };
        let y_ref = &reference.columns[r];
        let scale = band_scale(signal.band, y_ref);
        // An identically zero reference has no magnitude to be relative to: the
        // band is then `rel` in the signal's unit.
        let (scale, label) = if scale > 0.0 {
            (scale, format!("{label} {scale:.4e}"))
        } else {
            (1.0, format!("{label} 0, so absolute"))
        };
        let mut report = SignalReport {
            name,
            band: label,
            scale,
            tolerance: options.rel * scale,
            compared: 0,
            skipped: 0,
            worst: None,
            problem: None,
        };
        for (k, (&t, &y)) in reference.time.iter().zip(y_ref).enumerate() {
            let repeated = reference.time.get(k + 1) == Some(&t);
            if near_event(t) || repeated {
                // Of a repeated final time stamp only the last row is compared.
                report.skipped += 1;
                continue;
            }
            if !covered(t) {
                report.problem = Some(format!(
                    "the simulation covers t = {} .. {} s, the reference reaches t = {t} s",
                    simulated.time[0],
                    simulated.time[simulated.time.len() - 1]
                ));
                break;
            }
            let v = simulated.value_at(s, t);
            let d = (v - y).abs();
            let d = if d.is_nan() { f64::INFINITY } else { d };
            report.compared += 1;
            if report.worst.is_none_or(|w| d > w.deviation) {
                report.worst = Some(Deviation {
                    time: t,
                    simulated: v,
                    reference: y,
                    deviation: d,
                });
            }
        }
        reports.push(report);
    }
    Report {
        events,
        window,
        signals: reports,
    }
}

fn band_label(band: Band, rel: f64) -> String {
    match band {
        Band::Peak => format!("{rel:e} x peak"),
        Band::Range => format!("{rel:e} x range"),
        Band::Around(offset) => format!("{rel:e} x peak about {offset}"),
    }
}

fn band_scale(band: Band, y: &[f64]) -> f64 {
    let finite = || y.iter().copied().filter(|v| v.is_finite());
    match band {
        Band::Peak => finite().fold(0.0, |m, v| m.max(v.abs())),
        Band::Range => {
            let (lo, hi) = finite().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
            if hi >= lo {
                hi - lo
            } else {
                0.0
            }
        }
        Band::Around(offset) => finite().fold(0.0, |m, v| m.max((v - offset).abs())),
    }
}

/// A published value of a signal at one time (e.g. the end of the run).
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub name: String,
    pub time: f64,
    pub value: f64,
}

/// Compares single values with the mixed rule `|y_sim - y_ref| <= abs + rel |y_ref|`;
/// the relative deviation reported is against `|y_ref|`.
pub fn compare_points(simulated: &Table, points: &[Point], abs: f64, rel: f64) -> Report {
    let label = format!("{abs:e} + {rel:e} x |ref|");
    if simulated.time.is_empty() {
        let problem =
            |p: &Point| SignalReport::problem(&p.name, label.clone(), "the simulation result has no rows".into());
        return Report {
            signals: points.iter().map(problem).collect(),
            ..Report::default()
        };
    }
    let (t0, t1) = (simulated.time[0], simulated.time[simulated.time.len() - 1]);
    let slack = 1e-9 * (t1 - t0).abs().max(t1.abs());
    let mut reports = Vec::new();
    for p in points {
        let label = label.clone();
        let Some(s) = simulated.column_index(&p.name) else {
            reports.push(SignalReport::problem(
                &p.name,
                label,
                format!("`{}` is not in the simulation result", p.name),
            ));
            continue;
        };
        if p.time < t0 - slack || p.time > t1 + slack {
            reports.push(SignalReport::problem(
                &p.name,
                label,
                format!("the simulation covers t = {t0} .. {t1} s, not t = {} s", p.time),
            ));
            continue;
        }
        let v = simulated.value_at(s, p.time);
        let d = (v - p.value).abs();
        let d = if d.is_nan() { f64::INFINITY } else { d };
        let scale = p.value.abs();
        reports.push(SignalReport {
            name: p.name.clone(),
            band: label,
            scale: if scale > 0.0 { scale } else { 1.0 },
            tolerance: abs + rel * scale,
            compared: 1,
            skipped: 0,
            worst: Some(Deviation {
                time: p.time,
                simulated: v,
                reference: p.value,
                deviation: d,
            }),
            problem: None,
        });
    }
    Report {
        events: Vec::new(),
        window: 0.0,
        signals: reports,
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if !self.events.is_empty() {
            let times: Vec<String> = self.events.iter().map(|t| format!("{t}")).collect();
            writeln!(
                f,
                "events in the reference at t = {} s; rows within ±{} s of them are skipped",
                times.join(", "),
                number(self.window)
            )?;
        }
        let width = self.signals.iter().map(|s| s.name.len()).max().unwrap_or(0).max(6);
        writeln!(
            f,
            "{:width$}  {:6}  {:>9}  {:>9}  {:>9}  {:>10}  {:>22}  {:>22}  {:>6}  {:>7}  band",
            "signal", "result", "dev/scale", "limit", "|dev|", "at t [s]", "simulated", "reference", "rows", "skipped"
        )?;
        for s in &self.signals {
            let verdict = if s.passed() { "ok" } else { "FAIL" };
            match (&s.problem, s.worst) {
                (Some(problem), _) => writeln!(f, "{:width$}  {verdict:6}  {problem}", s.name)?,
                (None, None) => writeln!(
                    f,
                    "{:width$}  {verdict:6}  no rows compared ({} skipped)",
                    s.name, s.skipped
                )?,
                (None, Some(w)) => writeln!(
                    f,
                    "{:width$}  {verdict:6}  {:>9.3e}  {:>9.3e}  {:>9.3e}  {:>10}  {:>22}  {:>22}  {:>6}  {:>7}  {}",
                    s.name,
                    s.relative(),
                    s.tolerance / s.scale,
                    w.deviation,
                    number(w.time),
                    number(w.simulated),
                    number(w.reference),
                    s.compared,
                    s.skipped,
                    s.band,
                )?,
            }
        }
        let failures = self.failures();
        if failures == 0 {
            write!(f, "all {} signals within their bands", self.signals.len())
        } else {
            write!(f, "{failures} of {} signals outside their bands", self.signals.len())
        }
    }
}

/// All digits (the values are what a reader checks by hand), in exponent form
/// only where plain digits would be long.
fn number(v: f64) -> String {
    if v == 0.0 || (1e-3..1e6).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MSL: &str = "\"time\",\"x\",\"a[1]\"\n0,0,1\n0.5,1,1\n1,2,1\n1,3,2\n1.5,4,2\n2,5,2\n2,5,2\n";

    #[test]
    fn reads_quoted_names_and_units() {
        let t = Table::parse(MSL).expect("valid CSV");
        assert_eq!(t.names, ["x", "a[1]"]);
        let e = Table::parse("time [s],c.v [V]\n0e0,1e0\n").expect("valid CSV");
        assert_eq!(e.names, ["c.v"]);
        assert_eq!(e.columns[0], [1.0]);
    }

    #[test]
    fn repeated_final_time_is_not_an_event() {
        let t = Table::parse(MSL).expect("valid CSV");
        assert_eq!(t.event_times(), [1.0]);
        // At the event the value after it; never interpolated across it.
        assert_eq!(t.value_at(0, 1.0), 3.0);
        assert_eq!(t.value_at(0, 0.75), 1.5);
        assert_eq!(t.value_at(0, 1.25), 3.5);
    }

    #[test]
    fn reports_the_worst_row_and_skips_events() {
        let reference = Table::parse(MSL).expect("valid CSV");
        let mut simulated = reference.clone();
        simulated.columns[0][4] += 0.02; // 4e-3 of the peak 5, at t = 1.5
        let options = Options { rel: 2e-3, window: 0.1 };
        let report = compare(
            &simulated,
            &reference,
            &[Signal::new("x", Band::Peak), Signal::new("y", Band::Peak)],
            &options,
        );
        let x = &report.signals[0];
        assert!(!x.passed());
        let w = x.worst.expect("rows were compared");
        assert_eq!((w.time, w.reference), (1.5, 4.0));
        assert!((x.relative() - 4e-3).abs() < 1e-12);
        // Rows within 0.2 s of t = 1 (both event rows) and the first final row.
        assert_eq!(x.skipped, 3);
        assert!(report.signals[1].problem.is_some());
        let text = report.to_string();
        assert!(
            text.contains("FAIL") && text.contains("2 of 2 signals outside"),
            "{text}"
        );
    }

    #[test]
    fn range_band_is_tighter_for_offset_signals() {
        let reference = Table::parse("time,s\n0,-0.5\n1,-0.49\n2,-0.5\n").expect("valid CSV");
        let mut simulated = reference.clone();
        simulated.columns[0][1] = -0.4905;
        let options = Options::default();
        let peak = compare(&simulated, &reference, &[Signal::new("s", Band::Peak)], &options);
        let range = compare(&simulated, &reference, &[Signal::new("s", Band::Range)], &options);
        let around = compare(
            &simulated,
            &reference,
            &[Signal::new("s", Band::Around(-0.5))],
            &options,
        );
        assert!(peak.passed());
        assert!(!range.passed() && !around.passed());
    }
}
