//! Bounds on the work a run may take on, checked before it starts: a model of a
//! few lines (`stop = 1e308*10`, `interval = 1e-30 ms`, `when sample(0, 1e-12 s)`)
//! would otherwise allocate until the process is killed. Each limit is stated in
//! the error and can be raised by an environment variable.

use ehac_compiler::lower::BranchTrigger;
use ehac_compiler::CompiledModel;
use ehac_dsl::Diagnostic;

use crate::params;

/// The most values (rows times columns) a run records: 2 GB of results.
pub const MAX_VALUES: f64 = 2.5e8;
pub const MAX_VALUES_VAR: &str = "EHAC_MAX_VALUES";

/// The most clock ticks (`sample` events) a run may take.
pub const MAX_TICKS: f64 = 1e7;
pub const MAX_TICKS_VAR: &str = "EHAC_MAX_TICKS";

fn limit(var: &str, default: f64) -> f64 {
    std::env::var(var)
        .ok()
        .and_then(|v| v.trim().parse::<f64>().ok())
        .filter(|v| *v > 0.0)
        .unwrap_or(default)
}

/// The span `t0..t_end` of a run recorded every `interval` with `columns` outputs,
/// and its clocks over the same span: refused when their estimate passes a limit.
pub fn check_run(
    model: &CompiledModel,
    p: &[f64],
    (t0, t_end, interval): (f64, f64, f64),
    columns: usize,
) -> Result<(), Diagnostic> {
    if !t0.is_finite() || !t_end.is_finite() {
        return Err(Diagnostic::error(
            "E0716",
            format!("the run must start and stop at finite times, not from {t0} s to {t_end} s"),
        )
        .with_help("set a finite `stop` in the experiment or with --stop"));
    }
    let ticks = ticks(model, p, t0, t_end)?;
    // One row per output time, and two (before and after) per clock tick.
    let rows = (t_end - t0) / interval + 1.0 + 2.0 * ticks;
    let values = rows * (columns + 1) as f64;
    let max = limit(MAX_VALUES_VAR, MAX_VALUES);
    if values > max {
        return Err(Diagnostic::error(
            "E0716",
            format!(
                "the run would record about {rows:.3e} rows of {} values, {values:.3e} values in all, past the limit of {max:.3e}",
                columns + 1
            ),
        )
        .with_note(format!("from {} to {} every {}", time(t0), time(t_end), time(interval)))
        .with_help(format!(
            "choose a longer --interval, an earlier --stop or fewer --vars, or set {MAX_VALUES_VAR} to raise the limit"
        )));
    }
    Ok(())
}

/// A time for a message, to six digits: `0.01 s`, `1e300 s`, `1e-5 s`.
fn time(t: f64) -> String {
    let short: f64 = format!("{t:.5e}").parse().unwrap_or(t);
    if short != 0.0 && !(1e-3..1e6).contains(&short.abs()) {
        format!("{short:e} s")
    } else {
        format!("{short} s")
    }
}

/// How many ticks the clocks take in `t0..=t_end`; refused past [`MAX_TICKS`],
/// pointing at the `when` of the clock with the most.
fn ticks(model: &CompiledModel, p: &[f64], t0: f64, t_end: f64) -> Result<f64, Diagnostic> {
    let mut total = 0.0;
    let mut busiest = None;
    let mut most = 0.0;
    for (c, clock) in model.clocks.iter().enumerate() {
        let start = params::eval(model, clock.start, p).max(t0);
        let period = params::eval(model, clock.period, p);
        // A period that is not positive is reported when the run sets up its clocks.
        if !(period > 0.0) || start > t_end {
            continue;
        }
        let n = ((t_end - start) / period).floor() + 1.0;
        total += n;
        if n > most {
            most = n;
            busiest = Some((c, period));
        }
    }
    let max = limit(MAX_TICKS_VAR, MAX_TICKS);
    match busiest {
        Some((c, period)) if total > max => {
            let mut d = Diagnostic::error(
                "E0717",
                format!("the run would take about {total:.3e} `sample` events, past the limit of {max:.3e}"),
            )
            .with_note(format!(
                "this clock ticks every {} from {} to {}",
                time(period),
                time(t0),
                time(t_end)
            ))
            .with_help(format!(
                "choose a longer sample period or an earlier stop, or set {MAX_TICKS_VAR} to raise the limit"
            ));
            let span = model
                .whens
                .iter()
                .flatten()
                .find(|b| b.trigger == BranchTrigger::Clock(c));
            if let Some(b) = span {
                d = d.at(b.span, "in this `when`");
            }
            Err(d)
        }
        _ => Ok(total),
    }
}
