//! Step-response criteria on the sampled signals of a [`SimResult`] (Dörr et al.
//! 2022, Eq. 7–11), and the stability test the cost's `f3` relies on.
//!
//! Every criterion is "lower is better" and is evaluated on the output grid as
//! recorded: rows before and after an event share a time stamp, so a jump adds
//! nothing to an integral but does count in `noise`. Time is measured from the step
//! time `t_s`; samples before it are ignored, except by the [`Stat`] extremes, which
//! look at the whole run.
//!
//! With `h = to - from` the step height and `y_final` either the setpoint after the
//! step or the last sample of the output ([`FinalValue`]):
//! - **ITSE** `∫_{t_s}^{t_end} (t - t_s) e(t)² dt`, `e = setpoint - y`, trapezoids on
//!   the output grid (a segment straddling `t_s` is cut there).
//! - **rise time** from the first crossing of `from + 0.1 h` to the first crossing of
//!   `from + 0.9 h`, both linearly interpolated between samples. A response that
//!   never reaches 90 % gets the rest of the run, `t_end - t_s`: it ranks behind every
//!   response that does, without an infinite cost.
//! - **settling time**, two definitions ([`Settling`]). `from_step`: the last time
//!   `|y - y_final| > band·|h|`, interpolated where the output enters the band for
//!   good, minus `t_s` (`t_end - t_s` if it is still outside at the end, 0 if it never
//!   left). `from_overshoot`, Eq. 9 as printed: the same instant minus the time of
//!   the overshoot `t_hO` (the first sample where `y` has its largest excursion in the
//!   step's direction). Eq. 9 is negative when the output enters the band before its
//!   peak and stays in it (an overshoot smaller than the band): it is then 0, the
//!   response having settled by its overshoot; a response still outside the band at
//!   the end gets `t_end - t_s`, as in `from_step`.
//! - **overshoot**, two definitions ([`Overshoot`]). `over_final_value`:
//!   `max(y - y_final)/h` over `t ≥ t_s`, at least 0. `over_settled`, Eq. 10 as
//!   printed: `max(y - y_last)/(y_last - from)` with `y_last` the last sample (the
//!   "settled final position"), at least 0; for a step from 0 that is Eq. 10's
//!   `y_final` in the denominator, and the displacement keeps it meaningful for steps
//!   that do not start at 0. Negative steps count overshoot downwards in both.
//! - **noise** `Σ|Δu|` of the controller output over consecutive samples at
//!   `t ≥ t_s` (Eq. 11): a total variation, so it depends on the output interval;
//!   compare runs on the same grid.
//! - user-defined **extremes**: the maximum, minimum or maximum magnitude of any
//!   recorded signal over the whole run, for bounds such as `max |u|`.
//! - opt-in **oscillation** of the output, for calibration against a measured
//!   oscillation (a Ziegler–Nichols experiment's `Tu` at its `Ku`, say): `period`,
//!   the mean period of the later oscillation (the rest of the run when fewer than
//!   two maxima), and `growth`, the growth of its swing per cycle (`ln` of the ratio;
//!   0 for a sustained oscillation, `-∞` when nothing oscillates), both as
//!   [`crate::zn::oscillation`] judges a P-only run.

use ehac::SimResult;
use serde::{Deserialize, Serialize};

use crate::zn;

/// The setpoint step the closed loop answers.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Step {
    /// When the setpoint changes (s).
    pub time: f64,
    /// Setpoint before the step.
    #[serde(default)]
    pub from: f64,
    /// Setpoint after the step.
    pub to: f64,
}

impl Step {
    pub fn height(&self) -> f64 {
        self.to - self.from
    }

    /// The setpoint at `t`; at the step time itself, the value after it.
    pub fn setpoint(&self, t: f64) -> f64 {
        if t < self.time {
            self.from
        } else {
            self.to
        }
    }
}

/// What `y_final` of the settling time and the overshoot is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FinalValue {
    /// The setpoint after the step: a permanent offset never settles (Eq. 9's `U_s`).
    #[default]
    Setpoint,
    /// The last sample of the output (Eq. 10's "settled final position"); the run must
    /// be long enough for the response to settle.
    Last,
}

/// Where the settling time is measured from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Settling {
    /// From the step time.
    #[default]
    FromStep,
    /// From the time of the overshoot, Eq. 9 as printed (0 where that is negative).
    FromOvershoot,
}

/// What the overshoot is measured over and relative to.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Overshoot {
    /// Over `y_final` ([`FinalValue`]), relative to the step height.
    #[default]
    OverFinalValue,
    /// Over the last sample, relative to its displacement from the step's start:
    /// Eq. 10 as printed.
    OverSettled,
}

/// A statistic of a whole signal, for user-defined bounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stat {
    Max,
    Min,
    MaxAbs,
}

/// What a criterion measures.
#[derive(Clone, Debug, PartialEq)]
pub enum Kind {
    Itse,
    RiseTime,
    SettlingTime,
    Overshoot,
    Noise,
    Extreme { signal: String, stat: Stat },
    Period,
    Growth,
}

/// A named criterion and the floor of its normalization in the cost functions (the
/// reference value is replaced by the floor when it is smaller, so a reference of 0
/// does not divide by zero).
#[derive(Clone, Debug, PartialEq)]
pub struct Criterion {
    pub name: String,
    pub kind: Kind,
    pub floor: f64,
}

/// The names of the signals the criteria read.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Signals {
    /// The controlled output `y`.
    pub output: String,
    /// The setpoint as the model computes it; without it the step description is the
    /// setpoint.
    pub setpoint: Option<String>,
    /// The controller output, for `noise`.
    pub control: Option<String>,
}

/// A criterion's value could not be computed: the configuration does not fit the model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CriteriaError {
    #[error("the simulation result has no signal `{0}`")]
    MissingSignal(String),
    #[error("the simulation result has no samples at or after the step time {0} s")]
    NoSamplesAfterStep(f64),
}

/// The criteria of a study, evaluated together on one simulation result.
#[derive(Clone, Debug, PartialEq)]
pub struct Criteria {
    pub step: Step,
    pub signals: Signals,
    /// Half-width of the settling band relative to the step height (0.02: 2 %).
    pub band: f64,
    pub final_value: FinalValue,
    pub settling: Settling,
    pub overshoot: Overshoot,
    pub list: Vec<Criterion>,
}

/// Names of the built-in criteria, as written in study files.
pub const ITSE: &str = "itse";
pub const RISE_TIME: &str = "rise_time";
pub const SETTLING_TIME: &str = "settling_time";
pub const OVERSHOOT: &str = "overshoot";
pub const NOISE: &str = "noise";
pub const PERIOD: &str = "period";
pub const GROWTH: &str = "growth";

/// Floor of a criterion's normalization unless the study gives one: 1 % of the step
/// height for the overshoot (references of 0 are common), a tiny value otherwise.
fn default_floor(kind: &Kind) -> f64 {
    match kind {
        Kind::Overshoot => 0.01,
        _ => 1e-12,
    }
}

impl Criteria {
    /// The built-in criteria: ITSE, rise time, settling time, overshoot, and noise when
    /// a controller output is named.
    pub fn standard(step: Step, signals: Signals, band: f64, final_value: FinalValue) -> Criteria {
        let mut kinds = vec![
            (ITSE, Kind::Itse),
            (RISE_TIME, Kind::RiseTime),
            (SETTLING_TIME, Kind::SettlingTime),
            (OVERSHOOT, Kind::Overshoot),
        ];
        if signals.control.is_some() {
            kinds.push((NOISE, Kind::Noise));
        }
        let list = kinds
            .into_iter()
            .map(|(name, kind)| Criterion {
                name: name.to_string(),
                floor: default_floor(&kind),
                kind,
            })
            .collect();
        Criteria {
            step,
            signals,
            band,
            final_value,
            settling: Settling::default(),
            overshoot: Overshoot::default(),
            list,
        }
    }

    /// Adds a user-defined extreme of a signal.
    pub fn add_extreme(&mut self, name: &str, signal: &str, stat: Stat) {
        let kind = Kind::Extreme {
            signal: signal.to_string(),
            stat,
        };
        self.list.push(Criterion {
            name: name.to_string(),
            floor: default_floor(&kind),
            kind,
        });
    }

    /// Adds the output's oscillation period and growth per cycle.
    pub fn add_oscillation(&mut self) {
        for (name, kind) in [(PERIOD, Kind::Period), (GROWTH, Kind::Growth)] {
            self.list.push(Criterion {
                name: name.to_string(),
                floor: default_floor(&kind),
                kind,
            });
        }
    }

    pub fn index(&self, name: &str) -> Option<usize> {
        self.list.iter().position(|c| c.name == name)
    }

    pub fn names(&self) -> Vec<&str> {
        self.list.iter().map(|c| c.name.as_str()).collect()
    }

    /// The signals a simulation must record for these criteria.
    pub fn recorded_signals(&self) -> Vec<String> {
        let mut names = vec![self.signals.output.clone()];
        names.extend(self.signals.setpoint.iter().cloned());
        names.extend(self.signals.control.iter().cloned());
        for c in &self.list {
            if let Kind::Extreme { signal, .. } = &c.kind {
                if !names.contains(signal) {
                    names.push(signal.clone());
                }
            }
        }
        names
    }

    /// The setpoint at every sample: the model's signal if named, else the step.
    fn setpoint(&self, r: &SimResult) -> Result<Vec<f64>, CriteriaError> {
        match &self.signals.setpoint {
            Some(name) => column(r, name),
            None => Ok(r.time.iter().map(|&t| self.step.setpoint(t)).collect()),
        }
    }

    /// Every criterion's value, in the order of `list`.
    pub fn evaluate(&self, r: &SimResult) -> Result<Vec<f64>, CriteriaError> {
        let y = column(r, &self.signals.output)?;
        let t = &r.time;
        let t_s = self.step.time;
        if !t.last().is_some_and(|&end| end >= t_s) {
            return Err(CriteriaError::NoSamplesAfterStep(t_s));
        }
        let y_final = match self.final_value {
            FinalValue::Setpoint => self.step.to,
            FinalValue::Last => y.last().copied().unwrap_or(self.step.to),
        };
        let mut values = Vec::with_capacity(self.list.len());
        for c in &self.list {
            let v = match &c.kind {
                Kind::Itse => {
                    let sp = self.setpoint(r)?;
                    let e: Vec<f64> = sp.iter().zip(&y).map(|(s, y)| s - y).collect();
                    itse(t, &e, t_s)
                }
                Kind::RiseTime => rise_time(t, &y, &self.step),
                Kind::SettlingTime => {
                    let from_step = settling_time(t, &y, y_final, &self.step, self.band);
                    match self.settling {
                        Settling::FromStep => from_step,
                        Settling::FromOvershoot => settling_from_overshoot(t, &y, &self.step, from_step),
                    }
                }
                Kind::Overshoot => match self.overshoot {
                    Overshoot::OverFinalValue => overshoot(t, &y, y_final, &self.step),
                    Overshoot::OverSettled => overshoot_over_settled(t, &y, &self.step),
                },
                Kind::Noise => {
                    let name = self.signals.control.as_deref().unwrap_or_default();
                    noise(t, &column(r, name)?, t_s)
                }
                Kind::Extreme { signal, stat } => extreme(&column(r, signal)?, *stat),
                Kind::Period => {
                    let horizon = t.last().map_or(0.0, |&end| end - t_s);
                    zn::oscillation(t, &y, t_s, self.step.height())
                        .period
                        .unwrap_or(horizon)
                }
                Kind::Growth => zn::oscillation(t, &y, t_s, self.step.height()).growth,
            };
            values.push(v);
        }
        Ok(values)
    }

    /// Whether the run is usable as a stable closed loop: every recorded value is
    /// finite and the output stays within `limit·|h|` of the setpoint. A diverging
    /// loop leaves that band long before the solver gives up.
    pub fn stable(&self, r: &SimResult, limit: f64) -> Result<bool, CriteriaError> {
        if r.rows.iter().flatten().any(|v| !v.is_finite()) {
            return Ok(false);
        }
        let y = column(r, &self.signals.output)?;
        let sp = self.setpoint(r)?;
        let band = limit * self.step.height().abs();
        Ok(y.iter().zip(&sp).all(|(y, s)| (y - s).abs() <= band))
    }
}

fn column(r: &SimResult, name: &str) -> Result<Vec<f64>, CriteriaError> {
    r.column(name)
        .ok_or_else(|| CriteriaError::MissingSignal(name.to_string()))
}

/// `∫_{t_s}^{t_end} (t - t_s) e² dt` by trapezoids on the samples.
pub fn itse(time: &[f64], e: &[f64], t_s: f64) -> f64 {
    let mut sum = 0.0;
    for k in 1..time.len() {
        let (t0, t1) = (time[k - 1], time[k]);
        if t1 <= t_s || t1 <= t0 {
            continue;
        }
        // Cut a segment that straddles the step time at it.
        let (a, ea) = if t0 < t_s {
            (t_s, lerp(t0, e[k - 1], t1, e[k], t_s))
        } else {
            (t0, e[k - 1])
        };
        let f = |t: f64, e: f64| (t - t_s) * e * e;
        sum += 0.5 * (f(a, ea) + f(t1, e[k])) * (t1 - a);
    }
    sum
}

fn lerp(t0: f64, y0: f64, t1: f64, y1: f64, t: f64) -> f64 {
    if t1 == t0 {
        y1
    } else {
        y0 + (y1 - y0) * (t - t0) / (t1 - t0)
    }
}

/// The first time at or after `t_s` when `z` reaches `level`, interpolated.
fn first_crossing(time: &[f64], z: &[f64], t_s: f64, level: f64) -> Option<f64> {
    let start = time.partition_point(|&t| t < t_s);
    for k in start..time.len() {
        if z[k] >= level {
            if k == start || time[k] == time[k - 1] {
                return Some(time[k]);
            }
            let (t0, z0, t1, z1) = (time[k - 1], z[k - 1], time[k], z[k]);
            return Some(t0 + (level - z0) / (z1 - z0) * (t1 - t0));
        }
    }
    None
}

/// 10 % → 90 % of the step height; the rest of the run if 90 % is never reached.
pub fn rise_time(time: &[f64], y: &[f64], step: &Step) -> f64 {
    let h = step.height();
    let z: Vec<f64> = y.iter().map(|y| (y - step.from) / h).collect();
    let horizon = time.last().map_or(0.0, |&end| end - step.time);
    match (
        first_crossing(time, &z, step.time, 0.1),
        first_crossing(time, &z, step.time, 0.9),
    ) {
        (Some(t10), Some(t90)) => t90 - t10,
        _ => horizon,
    }
}

/// The last time the output is outside `y_final ± band·|h|`, from the step time.
pub fn settling_time(time: &[f64], y: &[f64], y_final: f64, step: &Step, band: f64) -> f64 {
    let b = band * step.height().abs();
    let start = time.partition_point(|&t| t < step.time);
    let Some(k) = (start..time.len()).rev().find(|&k| (y[k] - y_final).abs() > b) else {
        return 0.0;
    };
    if k + 1 == time.len() {
        return time[k] - step.time;
    }
    // Where the output enters the band between samples k (outside) and k + 1 (inside).
    let s = (y[k] - y_final).signum();
    let (d0, d1) = (s * (y[k] - y_final), s * (y[k + 1] - y_final));
    let frac = if d0 == d1 { 1.0 } else { (d0 - b) / (d0 - d1) };
    time[k] + frac * (time[k + 1] - time[k]) - step.time
}

/// `max(y - y_final)/h` after the step, at least 0.
pub fn overshoot(time: &[f64], y: &[f64], y_final: f64, step: &Step) -> f64 {
    let h = step.height();
    let start = time.partition_point(|&t| t < step.time);
    y[start..].iter().map(|y| (y - y_final) / h).fold(0.0, f64::max)
}

/// Eq. 9: `from_step`, the settling time measured from the step, re-measured from the
/// time of the overshoot; 0 where the output was in the band for good before its peak.
/// A response that never settles keeps the rest of the run.
pub fn settling_from_overshoot(time: &[f64], y: &[f64], step: &Step, from_step: f64) -> f64 {
    let horizon = time.last().map_or(0.0, |&end| end - step.time);
    if from_step >= horizon {
        return horizon;
    }
    let start = time.partition_point(|&t| t < step.time);
    let s = step.height().signum();
    let peak = (start..time.len()).fold(start, |best, k| if s * y[k] > s * y[best] { k } else { best });
    (from_step - (time[peak] - step.time)).max(0.0)
}

/// Eq. 10: `max(y - y_last)/(y_last - from)` after the step, at least 0.
pub fn overshoot_over_settled(time: &[f64], y: &[f64], step: &Step) -> f64 {
    let settled = y.last().copied().unwrap_or(step.to);
    let displacement = settled - step.from;
    if displacement * step.height() <= 0.0 {
        // The output ends where it started or beyond it backwards: it never made the
        // step, so there is no settled value to overshoot; the whole excursion counts.
        return overshoot(time, y, step.to, step);
    }
    let start = time.partition_point(|&t| t < step.time);
    y[start..]
        .iter()
        .map(|y| (y - settled) / displacement)
        .fold(0.0, f64::max)
}

/// `Σ|Δu|` over consecutive samples at or after `t_s`.
pub fn noise(time: &[f64], u: &[f64], t_s: f64) -> f64 {
    let start = time.partition_point(|&t| t < t_s);
    u[start..].windows(2).map(|w| (w[1] - w[0]).abs()).sum()
}

pub fn extreme(values: &[f64], stat: Stat) -> f64 {
    match stat {
        Stat::Max => values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        Stat::Min => values.iter().copied().fold(f64::INFINITY, f64::min),
        Stat::MaxAbs => values.iter().map(|v| v.abs()).fold(0.0, f64::max),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(end: f64, n: usize) -> Vec<f64> {
        (0..=n).map(|k| end * k as f64 / n as f64).collect()
    }

    const STEP: Step = Step {
        time: 0.0,
        from: 0.0,
        to: 1.0,
    };

    fn close(a: f64, b: f64, tol: f64) {
        assert!((a - b).abs() <= tol, "{a} is not {b} within {tol}");
    }

    #[test]
    fn first_order_step() {
        // y = 1 - exp(-t/τ): e = exp(-t/τ), ITSE = ∫ t e^{-2t/τ} = τ²/4 on [0, ∞).
        let tau = 0.5;
        let t = grid(20.0, 20_000);
        let y: Vec<f64> = t.iter().map(|t| 1.0 - (-t / tau).exp()).collect();
        let e: Vec<f64> = y.iter().map(|y| 1.0 - y).collect();
        close(itse(&t, &e, 0.0), tau * tau / 4.0, 1e-6);
        // 10 % at τ ln(10/9), 90 % at τ ln 10: tr = τ ln 9.
        close(rise_time(&t, &y, &STEP), tau * 9f64.ln(), 1e-6);
        // Inside 2 % for good at τ ln 50.
        close(settling_time(&t, &y, 1.0, &STEP, 0.02), tau * 50f64.ln(), 1e-5);
        assert_eq!(overshoot(&t, &y, 1.0, &STEP), 0.0);
        // Monotone u from 0 to 1: total variation 1.
        close(noise(&t, &y, 0.0), 1.0 - (-40.0f64).exp(), 1e-12);
    }

    #[test]
    fn time_is_measured_from_the_step() {
        let tau = 0.5;
        let ts = 1.0;
        let step = Step {
            time: ts,
            from: 2.0,
            to: 3.0,
        };
        let t = grid(20.0, 19_000);
        let y: Vec<f64> = t
            .iter()
            .map(|&t| if t < ts { 2.0 } else { 3.0 - (-(t - ts) / tau).exp() })
            .collect();
        let e: Vec<f64> = t.iter().zip(&y).map(|(&t, y)| step.setpoint(t) - y).collect();
        close(itse(&t, &e, ts), tau * tau / 4.0, 1e-5);
        close(rise_time(&t, &y, &step), tau * 9f64.ln(), 1e-5);
        close(settling_time(&t, &y, 3.0, &step, 0.02), tau * 50f64.ln(), 1e-5);
    }

    #[test]
    fn damped_sine_overshoot_and_settling() {
        // y = 1 - exp(-a t) cos(ω t) peaks where tan(ω t) = -a/ω, first at
        // t_p = (π - atan(a/ω))/ω; the overshoot is y(t_p) - 1.
        let (a, w) = (0.5, 4.0);
        let t = grid(30.0, 300_000);
        let y: Vec<f64> = t.iter().map(|&t| 1.0 - (-a * t).exp() * (w * t).cos()).collect();
        let tp = (std::f64::consts::PI - (a / w).atan()) / w;
        let peak = -(-a * tp).exp() * (w * tp).cos();
        close(overshoot(&t, &y, 1.0, &STEP), peak, 1e-6);
        // Relative to the step height: doubling the step from 0 to 2 keeps the overshoot.
        let y2: Vec<f64> = y.iter().map(|y| 2.0 * y).collect();
        close(overshoot(&t, &y2, 2.0, &Step { to: 2.0, ..STEP }), peak, 1e-6);
        // The envelope exp(-a t) bounds the settling time: the last excursion beyond 2 %
        // happens before exp(-a t) = 0.02.
        let ts = settling_time(&t, &y, 1.0, &STEP, 0.02);
        let envelope = 50f64.ln() / a;
        assert!(
            ts <= envelope && ts > envelope - std::f64::consts::PI / w,
            "settling {ts}, envelope {envelope}"
        );
        let k = t.partition_point(|&x| x < ts);
        assert!((y[k - 1] - 1.0).abs() >= 0.02 - 1e-6 && (y[k + 1] - 1.0).abs() <= 0.02);
    }

    #[test]
    fn ramp() {
        // y = t/2 reaches 0.1 at 0.2 and 0.9 at 1.8, then holds at 1.
        let t = grid(4.0, 400);
        let y: Vec<f64> = t.iter().map(|&t| (t / 2.0).min(1.0)).collect();
        close(rise_time(&t, &y, &STEP), 1.6, 1e-12);
        // Enters the 2 % band at y = 0.98, t = 1.96.
        close(settling_time(&t, &y, 1.0, &STEP, 0.02), 1.96, 1e-12);
        // ITSE: e = 1 - t/2 on [0, 2]: ∫ t (1 - t/2)² dt = 2 - 8/3 + 1 = 1/3; trapezoid error O(h²).
        let e: Vec<f64> = y.iter().map(|y| 1.0 - y).collect();
        close(itse(&t, &e, 0.0), 1.0 / 3.0, 1e-4);
        close(noise(&t, &y, 0.0), 1.0, 1e-12);
        close(noise(&t, &y, 1.0), 0.5, 1e-12);
    }

    #[test]
    fn response_that_never_rises_gets_the_rest_of_the_run() {
        let t = grid(5.0, 50);
        let y = vec![0.5; t.len()];
        assert_eq!(rise_time(&t, &y, &STEP), 5.0);
        assert_eq!(settling_time(&t, &y, 1.0, &STEP, 0.02), 5.0);
    }

    #[test]
    fn negative_step_counts_downward_overshoot() {
        let step = Step {
            time: 0.0,
            from: 1.0,
            to: 0.0,
        };
        let t = vec![0.0, 1.0, 2.0, 3.0];
        let y = vec![1.0, -0.2, 0.05, 0.0];
        close(overshoot(&t, &y, 0.0, &step), 0.2, 1e-12);
        // 10 % of the way down (0.9) and 90 % (0.1) are both crossed in the first segment.
        close(rise_time(&t, &y, &step), (0.9 - 0.1) / 1.2, 1e-12);
    }

    #[test]
    fn paper_settling_counts_from_the_overshoot() {
        // The damped sine of `damped_sine_overshoot_and_settling`, 10 % band: Eq. 9 is
        // the settling time from the step less the time of the first (largest) peak.
        let (a, w) = (0.5, 4.0);
        let t = grid(30.0, 300_000);
        let y: Vec<f64> = t.iter().map(|&t| 1.0 - (-a * t).exp() * (w * t).cos()).collect();
        let tp = (std::f64::consts::PI - (a / w).atan()) / w;
        let from_step = settling_time(&t, &y, 1.0, &STEP, 0.1);
        close(settling_from_overshoot(&t, &y, &STEP, from_step), from_step - tp, 1e-4);
        // Damped harder, the overshoot (6.7 %) stays inside the band: in the band for
        // good before the peak, so 0.
        let small: Vec<f64> = t.iter().map(|&t| 1.0 - (-4.0 * t).exp() * (4.0 * t).cos()).collect();
        let from_step = settling_time(&t, &small, 1.0, &STEP, 0.1);
        assert_eq!(settling_from_overshoot(&t, &small, &STEP, from_step), 0.0);
        // Never settled: the rest of the run, as from the step.
        let flat = vec![0.5; t.len()];
        assert_eq!(
            settling_from_overshoot(&t, &flat, &STEP, settling_time(&t, &flat, 1.0, &STEP, 0.1)),
            30.0
        );
    }

    #[test]
    fn paper_overshoot_is_relative_to_the_settled_value() {
        // Peaks at 1.2 and settles at 0.8 (a permanent deviation): Eq. 10 gives
        // (1.2 - 0.8)/0.8 = 0.5, the setpoint-based definition (1.2 - 1)/1 = 0.2.
        let t = vec![0.0, 1.0, 2.0, 3.0];
        let y = vec![0.0, 1.2, 0.9, 0.8];
        close(overshoot_over_settled(&t, &y, &STEP), 0.5, 1e-12);
        close(overshoot(&t, &y, 1.0, &STEP), 0.2, 1e-12);
        // From 2 to 3, settling at 2.8 after a peak at 3.2: relative to the 0.8 moved.
        let step = Step {
            from: 2.0,
            to: 3.0,
            ..STEP
        };
        let y = vec![2.0, 3.2, 2.9, 2.8];
        close(overshoot_over_settled(&t, &y, &step), 0.5, 1e-12);
    }

    #[test]
    fn oscillation_criteria_of_a_sustained_sine() {
        // y = 1 + 0.1 sin(2 pi t / 0.02) after the step: period 20 ms, no growth.
        let t = grid(0.5, 50_000);
        let y: Vec<f64> = t
            .iter()
            .map(|&t| 1.0 + 0.1 * (2.0 * std::f64::consts::PI * t / 0.02).sin())
            .collect();
        let r = SimResult {
            names: vec!["y".into()],
            units: vec![String::new()],
            time: t.clone(),
            rows: y.iter().map(|&v| vec![v]).collect(),
            stats: Default::default(),
            events: 0,
            terminated: None,
        };
        let mut c = Criteria::standard(
            STEP,
            Signals {
                output: "y".into(),
                setpoint: None,
                control: None,
            },
            0.02,
            FinalValue::Setpoint,
        );
        c.add_oscillation();
        let v = c.evaluate(&r).unwrap();
        close(v[c.index(PERIOD).unwrap()], 0.02, 1e-7);
        close(v[c.index(GROWTH).unwrap()], 0.0, 1e-6);
    }

    #[test]
    fn extremes() {
        let u = [1.0, -3.0, 2.0];
        assert_eq!(extreme(&u, Stat::Max), 2.0);
        assert_eq!(extreme(&u, Stat::Min), -3.0);
        assert_eq!(extreme(&u, Stat::MaxAbs), 3.0);
    }

    #[test]
    fn a_jump_at_an_event_adds_nothing_to_the_integral() {
        // Two rows at t = 1 (before and after an event).
        let t = vec![0.0, 1.0, 1.0, 2.0];
        let e = vec![1.0, 1.0, 0.0, 0.0];
        // ∫_0^1 t dt = 0.5 with trapezoids exact for a linear integrand.
        close(itse(&t, &e, 0.0), 0.5, 1e-15);
        close(noise(&t, &e, 0.0), 1.0, 1e-15);
    }
}
