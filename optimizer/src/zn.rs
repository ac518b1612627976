//! Ziegler–Nichols by simulation: the ultimate gain `Ku` and period `Tu` of the
//! P-only loop, and PID gains from them.
//!
//! The proportional gain is raised (×10 per try) until the step response oscillates
//! with growing amplitude, or lowered until it decays, and then the bracket
//! `[stable, unstable]` is bisected on a log scale until it is narrower than the
//! tolerance; `Ku` is its geometric mean. A response is judged by its peak-to-peak
//! swings between consecutive extrema after the step: the growth per cycle is
//! `ln(P_{j+2}/P_j)` averaged over the later half of the swings (the start is
//! dominated by the step transient), which needs no knowledge of the value the
//! oscillation is centered on. Fewer than three swings, or swings that have decayed
//! below 1e-6 of the step height, mean a decaying response; a failed simulation
//! means a growing one. `Tu` is the mean distance between successive maxima (each
//! refined by a parabola through three samples) in the run at `Ku`.
//!
//! The run must cover a few periods of the ultimate oscillation, or a slowly growing
//! response is taken for a decaying one.

use serde::{Deserialize, Serialize};

/// Which tuning rule turns `Ku`, `Tu` into gains (all for a parallel PID
/// `u = Kp e + Ki ∫e + Kd de/dt`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rule {
    /// `Kp = 0.6 Ku`, `Ti = Tu/2`, `Td = Tu/8`, so `Ki = Kp/Ti`, `Kd = Kp·Td`.
    #[default]
    Classic,
    /// The set Dörr et al. 2022 used: `Kp = 0.6 Ku`, and `Ti`, `Td` entered as the
    /// gains (`Ki = 2/Tu`, `Kd = Tu/8`), the ideal form's numbers in a parallel block.
    Paper,
}

/// Gains of a parallel PID.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gains {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
}

pub fn gains(rule: Rule, ku: f64, tu: f64) -> Gains {
    let kp = 0.6 * ku;
    match rule {
        Rule::Classic => Gains {
            kp,
            ki: kp / (tu / 2.0),
            kd: kp * tu / 8.0,
        },
        Rule::Paper => Gains {
            kp,
            ki: 2.0 / tu,
            kd: tu / 8.0,
        },
    }
}

/// How a P-only step response behaves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Oscillation {
    /// Growth of the swing per cycle (`ln` of the ratio); `-∞` when nothing oscillates.
    pub growth: f64,
    /// Mean period, when at least two maxima were found.
    pub period: Option<f64>,
}

impl Oscillation {
    pub fn growing(&self) -> bool {
        self.growth > 0.0
    }
}

/// Judges the response `y` at times `time` after the step at `t_s` of height `h`.
pub fn oscillation(time: &[f64], y: &[f64], t_s: f64, h: f64) -> Oscillation {
    let start = time.partition_point(|&t| t < t_s);
    let (time, y) = (&time[start..], &y[start..]);
    // Extrema where the slope changes sign; flat stretches (events) are skipped.
    let mut extrema: Vec<usize> = Vec::new();
    let mut last_slope = 0.0;
    let mut last_index = 0;
    for k in 1..y.len() {
        let slope = y[k] - y[k - 1];
        if slope == 0.0 {
            continue;
        }
        if last_slope != 0.0 && slope.signum() != f64::signum(last_slope) {
            extrema.push(last_index);
        }
        last_slope = slope;
        last_index = k;
    }
    let floor = 1e-6 * h.abs();
    let swings: Vec<f64> = extrema
        .windows(2)
        .map(|w| (y[w[1]] - y[w[0]]).abs())
        .take_while(|&p| p > floor)
        .collect();
    let mut growth = f64::NEG_INFINITY;
    if swings.len() >= 3 {
        let last = swings.len() - 1;
        let first = (last / 2).min(last - 2);
        let first = first + (last - first) % 2;
        growth = (swings[last] / swings[first]).ln() / ((last - first) / 2) as f64;
    }
    let maxima: Vec<f64> = extrema
        .iter()
        .filter(|&&k| k > 0 && k + 1 < y.len() && y[k] > y[k - 1])
        .map(|&k| peak_time(time, y, k))
        .collect();
    let period = (maxima.len() >= 2).then(|| {
        let from = maxima.len() / 2 - usize::from(maxima.len() / 2 == maxima.len() - 1);
        (maxima[maxima.len() - 1] - maxima[from]) / (maxima.len() - 1 - from) as f64
    });
    Oscillation { growth, period }
}

/// The time of the vertex of the parabola through samples `k-1`, `k`, `k+1`.
fn peak_time(time: &[f64], y: &[f64], k: usize) -> f64 {
    let (t0, t1, t2) = (time[k - 1], time[k], time[k + 1]);
    let (y0, y1, y2) = (y[k - 1], y[k], y[k + 1]);
    let d01 = (y1 - y0) / (t1 - t0);
    let d12 = (y2 - y1) / (t2 - t1);
    let curvature = (d12 - d01) / (t2 - t0);
    if !curvature.is_finite() || curvature >= 0.0 {
        return t1;
    }
    // y' = d01 + curvature (2t - t0 - t1) = 0.
    0.5 * (t0 + t1 - d01 / curvature)
}

/// Search settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Settings {
    pub rule: Rule,
    /// The first proportional gain tried.
    pub start: f64,
    /// Relative width of the final bracket (0.01: `Ku` within 1 %).
    pub tolerance: f64,
    /// Powers of ten tried in each direction before giving up.
    pub decades: u32,
    /// Known `Ku` and `Tu` skip the search.
    pub ku: Option<f64>,
    pub tu: Option<f64>,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            rule: Rule::Classic,
            start: 1.0,
            tolerance: 0.01,
            decades: 12,
            ku: None,
            tu: None,
        }
    }
}

/// The result of the search.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ultimate {
    pub ku: f64,
    pub tu: f64,
    pub simulations: usize,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ZnError {
    #[error("the P-only loop does not oscillate with growing amplitude up to Kp = {0:e}: the plant has no ultimate gain (less than 180° of phase lag?) or the run is too short to see the oscillation; give `ku` and `tu` in [ziegler_nichols]")]
    NoUltimateGain(f64),
    #[error("the P-only loop is unstable down to Kp = {0:e}: check the sign of the loop")]
    AlwaysUnstable(f64),
    #[error("no oscillation period could be measured near Ku = {0:e}: the run is too short for two periods")]
    NoPeriod(f64),
    #[error("cancelled")]
    Cancelled,
}

/// One P-only run: `Ok(None)` when the simulation failed (counted as unstable),
/// `Err(Cancelled)` to stop.
pub type Probe<'a> = dyn FnMut(f64) -> Result<Option<Oscillation>, ZnError> + 'a;

/// Finds `Ku` and `Tu` by probing P-only runs with `probe(kp)`.
pub fn find_ultimate(settings: &Settings, probe: &mut Probe) -> Result<Ultimate, ZnError> {
    let mut simulations = 0;
    let mut run = |kp: f64| -> Result<Option<Oscillation>, ZnError> {
        simulations += 1;
        probe(kp)
    };
    let unstable = |o: &Option<Oscillation>| o.as_ref().is_none_or(Oscillation::growing);
    let mut kp = settings.start;
    let first = run(kp)?;
    let (mut lo, mut hi, mut periods) = if unstable(&first) {
        let mut k = 0;
        loop {
            k += 1;
            if k > settings.decades {
                return Err(ZnError::AlwaysUnstable(kp));
            }
            kp /= 10.0;
            if !unstable(&run(kp)?) {
                break (kp, kp * 10.0, first.and_then(|o| o.period));
            }
        }
    } else {
        let mut k = 0;
        loop {
            k += 1;
            if k > settings.decades {
                return Err(ZnError::NoUltimateGain(kp));
            }
            kp *= 10.0;
            let o = run(kp)?;
            if unstable(&o) {
                break (kp / 10.0, kp, o.and_then(|o| o.period));
            }
        }
    };
    while hi / lo > 1.0 + settings.tolerance {
        let mid = (lo * hi).sqrt();
        let o = run(mid)?;
        if unstable(&o) {
            hi = mid;
            periods = o.and_then(|o| o.period).or(periods);
        } else {
            lo = mid;
        }
    }
    let ku = (lo * hi).sqrt();
    let at_ku = run(ku)?.and_then(|o| o.period);
    let tu = at_ku.or(periods).ok_or(ZnError::NoPeriod(ku))?;
    Ok(Ultimate { ku, tu, simulations })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A synthetic loop: `y = 1 - exp(σ t) cos(ω t)` with `σ = kp - 2`, so
    /// `Ku = 2`, and `ω = 2π` (`Tu = 1`).
    fn synthetic(kp: f64) -> Oscillation {
        let time: Vec<f64> = (0..=4000).map(|k| k as f64 * 0.005).collect();
        let y: Vec<f64> = time
            .iter()
            .map(|&t| 1.0 - ((kp - 2.0) * t).exp() * (std::f64::consts::TAU * t).cos())
            .collect();
        oscillation(&time, &y, 0.0, 1.0)
    }

    #[test]
    fn judges_growth_and_period() {
        let decaying = synthetic(1.5);
        assert!((decaying.growth + 0.5).abs() < 1e-3, "{decaying:?}");
        let growing = synthetic(2.3);
        assert!((growing.growth - 0.3).abs() < 1e-3, "{growing:?}");
        assert!((growing.period.unwrap_or_default() - 1.0).abs() < 1e-4, "{growing:?}");
        // A first-order rise has no extrema.
        let time: Vec<f64> = (0..100).map(|k| k as f64 * 0.1).collect();
        let y: Vec<f64> = time.iter().map(|t| 1.0 - (-t).exp()).collect();
        assert_eq!(
            oscillation(&time, &y, 0.0, 1.0),
            Oscillation {
                growth: f64::NEG_INFINITY,
                period: None
            }
        );
    }

    #[test]
    fn bisection_finds_the_ultimate_gain() {
        let mut probe = |kp: f64| Ok(Some(synthetic(kp)));
        let u = find_ultimate(&Settings::default(), &mut probe).unwrap_or_else(|e| panic!("{e}"));
        assert!((u.ku - 2.0).abs() < 0.02, "{u:?}");
        assert!((u.tu - 1.0).abs() < 1e-3, "{u:?}");
        // From above: start unstable and go down.
        let mut probe = |kp: f64| Ok(if kp > 50.0 { None } else { Some(synthetic(kp)) });
        let u = find_ultimate(
            &Settings {
                start: 100.0,
                ..Settings::default()
            },
            &mut probe,
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert!((u.ku - 2.0).abs() < 0.02, "{u:?}");
    }

    #[test]
    fn a_loop_without_ultimate_gain_is_reported() {
        let mut probe = |_: f64| {
            Ok(Some(Oscillation {
                growth: -1.0,
                period: Some(1.0),
            }))
        };
        let settings = Settings {
            decades: 3,
            ..Settings::default()
        };
        assert_eq!(
            find_ultimate(&settings, &mut probe),
            Err(ZnError::NoUltimateGain(1000.0))
        );
    }

    #[test]
    fn rules() {
        let classic = gains(Rule::Classic, 10.0, 2.0);
        assert_eq!(
            classic,
            Gains {
                kp: 6.0,
                ki: 6.0,
                kd: 1.5
            }
        );
        // EHA-NOTES §9: Ku = 23,000 and Tu = 5.797 ms give the paper's 13,800 / 345 / 0.0007246.
        let paper = gains(Rule::Paper, 23_000.0, 5.797e-3);
        assert!(
            (paper.kp - 13_800.0).abs() < 1e-9 && (paper.ki - 345.0).abs() < 0.1 && (paper.kd - 7.246e-4).abs() < 1e-7,
            "{paper:?}"
        );
    }
}
