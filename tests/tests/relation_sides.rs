//! Relations agree with the sign of their function once the solution has moved off
//! its zero (issue 14 §1, review of the event handling): a relation restarted
//! exactly on its zero, one left by a higher derivative, one on `pre` values, and
//! the look past a zero scaled by the solver's steps, not by the run.

use ehac::SimOptions;
use ehac_tests::{compile, simulate, simulate_with};

fn run_error(text: &str) -> ehac::Error {
    match compile(text).simulate(&SimOptions::default()) {
        Ok(r) => panic!("the run succeeded with {} rows, expected an error", r.time.len()),
        Err(e) => e,
    }
}

fn column(result: &ehac::SimResult, name: &str) -> Vec<f64> {
    result
        .column(name)
        .unwrap_or_else(|| panic!("no output `{name}`; outputs are {:?}", result.names))
}

#[test]
fn a_sliding_mode_at_an_exact_or_inexact_root_is_chattering() {
    // Below 0.3 x rises, above it x falls: no solution leaves x = 0.3, and
    // x = 0.3 itself satisfies neither branch. Reaching it from 0 (an exact root)
    // or from 0.0123 at a rate of 1.37 (an inexact one) must not run on past it.
    for (x0, rate) in [("0", "1"), ("0.0123", "1.37")] {
        let e = run_error(&format!(
            r#"
model T1
  variable x: Real(start = {x0})
equations
  der(x) = (if x < 0.3 then {rate} else -2) / 1 s
experiment
  stop = 1 s
end
"#
        ));
        let text = e.render();
        assert_eq!(e.codes(), ["E0705"], "{text}");
        let t_slide = (0.3 - x0.parse::<f64>().unwrap_or_default()) / rate.parse::<f64>().unwrap_or(1.0);
        let partial = e.partial.as_deref().expect("the rows before the sliding mode");
        let last = partial.time.last().copied().unwrap_or_default();
        assert!(
            (last - t_slide).abs() < 1e-5,
            "stopped at {last} s, the sliding mode starts at {t_slide} s\n{text}"
        );
        for x in column(partial, "x") {
            // Within the tolerance the solution is known to (rtol 1e-6).
            assert!(x <= 0.3 + 1e-6, "x = {x} passed the sliding surface");
        }
    }
}

#[test]
fn a_relation_left_after_its_crossing_switches_back() {
    // x rises at 1 to x = 1 at t = 1, where the `when` turns it back: x = 2 - t
    // after, so `x > 1` is false again right after t = 1 (once x is below 1 by
    // more than the tolerance it is known to).
    let r = simulate(&compile(
        r#"
model R1
  variable x: Real(start = 0)
  variable v: Real(start = 1)
  variable y: Real
equations
  der(x) = v / 1 s
  der(v) = 0 / 1 s
  y = if x > 1 then 1 else 0
  when x > 1 then
    reinit(v, -1)
  end
experiment
  stop = 2 s, interval = 0.25 s
end
"#,
    ));
    let (x, y) = (column(&r, "x"), column(&r, "y"));
    for (k, &t) in r.time.iter().enumerate() {
        let exact = if t <= 1.0 { t } else { 2.0 - t };
        assert!((x[k] - exact).abs() < 1e-9, "x({t}) = {}, exact {exact}", x[k]);
        if (t - 1.0).abs() > 1e-5 {
            assert_eq!(y[k], 0.0, "y({t}) with x = {}", x[k]);
        }
    }
    for t in [1.25, 1.5, 1.75, 2.0] {
        assert_eq!(r.value_at("y", t), Some(0.0), "y({t})");
    }
}

#[test]
fn a_relation_whose_function_leaves_zero_by_its_second_derivative_switches() {
    // x = t²/2 from rest: x > 0 for every t > 0 (y switches once x is above the
    // absolute tolerance, 1e-8). And x reset to rest at 0 at t = 0.5 s from
    // x = -1 + t²/2: x = (t - 0.5)²/2 after, again positive.
    let from_rest = simulate(&compile(
        r#"
model A1
  variable x: Real(start = 0)
  variable v: Real(start = 0)
  variable y: Real
equations
  der(x) = v / 1 s
  der(v) = 1 / 1 s
  y = if x > 0 then 1 else -1
experiment
  stop = 1 s, interval = 0.25 s
end
"#,
    ));
    let (x, y) = (column(&from_rest, "x"), column(&from_rest, "y"));
    for (k, &t) in from_rest.time.iter().enumerate() {
        assert!((x[k] - t * t / 2.0).abs() < 1e-9, "x({t}) = {}", x[k]);
        if t > 1e-3 {
            assert_eq!(y[k], 1.0, "y({t}) with x = {}", x[k]);
        }
    }
    assert_eq!(from_rest.events, 1);
    let reset = simulate(&compile(
        r#"
model A5
  variable x: Real(start = -1)
  variable v: Real(start = 0)
  variable y: Real
equations
  der(x) = v / 1 s
  der(v) = 1 / 1 s
  y = if x > 0 then 1 else -1
  when time >= 0.5 s then
    reinit(x, 0)
    reinit(v, 0)
  end
experiment
  stop = 1.5 s, interval = 0.25 s
end
"#,
    ));
    let (x, y) = (column(&reset, "x"), column(&reset, "y"));
    for (k, &t) in reset.time.iter().enumerate() {
        if t > 0.5 + 1e-3 {
            let exact = (t - 0.5) * (t - 0.5) / 2.0;
            assert!((x[k] - exact).abs() < 1e-9, "x({t}) = {}, exact {exact}", x[k]);
            assert_eq!(y[k], 1.0, "y({t}) with x = {}", x[k]);
        }
    }
    assert_eq!(reset.value_at("y", 1.5), Some(1.0));
}

#[test]
fn relations_on_pre_values_follow_the_event_that_changed_them() {
    // A thermostat between 0 and 1, starting at 0.5 heating at 1/s: it turns at
    // t = 0.5, 1.5, ..., 9.5 s (10 switchings, 5 of them off), a triangle wave
    // with T(10) = 0.5.
    let heated_by_pre = r#"
model H5
  variable T: Real(start = 0.5)
  discrete variable on: Real(start = 1)
  discrete variable n: Real(start = 0)
equations
  der(T) = (if pre(on) > 0.5 then 1 else -1) / 1 s
  when T > 1 then
    on = 0
    n = pre(n) + 1
  elsewhen T < 0 then
    on = 1
  end
experiment
  stop = 10 s, interval = 0.5 s
end
"#;
    let toggled = r#"
model H2
  variable T: Real(start = 0.5)
  discrete variable on: Real(start = 1)
  discrete variable n: Real(start = 0)
equations
  der(T) = (if on > 0.5 then 1 else -1) / 1 s
  when (pre(on) > 0.5 and T > 1) or (pre(on) < 0.5 and T < 0) then
    on = 1 - pre(on)
    n = pre(n) + 1
  end
experiment
  stop = 10 s, interval = 0.5 s
end
"#;
    for (text, switchings) in [(heated_by_pre, 5.0), (toggled, 10.0)] {
        let r = simulate(&compile(text));
        assert_eq!(r.final_value("n"), Some(switchings));
        let t_end = r.final_value("T").unwrap_or_default();
        assert!((t_end - 0.5).abs() < 1e-9, "T(10) = {t_end}");
        for (t, temp) in r.time.iter().zip(column(&r, "T")) {
            assert!((-1e-9..=1.0 + 1e-9).contains(&temp), "T({t}) = {temp} left the band");
        }
    }
}

#[test]
fn a_cycle_faster_than_the_runs_resolution_keeps_its_events() {
    // c ramps from 0 to 1 in 5 us and is reset, for 3 ms: 599 resets (the 600th
    // crossing falls on the ramp's end), whatever the run's length.
    for stop in ["100", "10000"] {
        let model = compile(
            r#"
model Ch1
  parameter P: Time = 5 us
  variable c: Real(start = 0)
  variable T: Real(start = 0)
  discrete variable n: Real(start = 0)
equations
  der(c) = (if time < 3 ms then 1 else 0) / P
  der(T) = (1 - T) / 1000 s
  when c > 1 then
    reinit(c, 0)
    n = pre(n) + 1
  end
experiment
  stop = 10000 s
end
"#,
        );
        let options = SimOptions {
            stop: stop.parse().ok(),
            ..SimOptions::default()
        };
        let r = simulate_with(&model, &options);
        assert_eq!(r.final_value("n"), Some(599.0), "stop {stop} s");
        for (t, c) in r.time.iter().zip(column(&r, "c")) {
            assert!((-1e-9..=1.0 + 1e-6).contains(&c), "c({t}) = {c}, stop {stop} s");
        }
    }
}

#[test]
fn a_when_condition_at_the_start_is_compared_with_its_value_there() {
    // As in Modelica: `time > 0` and `x > 0` (x = sin t) are false at t = 0 and
    // true right after, so they fire at the start; `time >= 0` and `x >= 0` are
    // already true there and do not. `time > 0.5 s` fires once, as `time > 0 s`.
    let timed = simulate(&compile(
        r#"
model I1
  variable x: Real(start = 0)
  discrete variable n: Real(start = 0)
  discrete variable m: Real(start = 0)
  discrete variable k: Real(start = 0)
equations
  der(x) = 1 / 1 s
  when time > 0 s then
    n = pre(n) + 1
  end
  when time >= 0 s then
    m = pre(m) + 1
  end
  when time > 0.5 s then
    k = pre(k) + 1
  end
experiment
  stop = 1 s, interval = 0.25 s
end
"#,
    ));
    assert_eq!(timed.final_value("n"), Some(1.0));
    assert_eq!(timed.final_value("m"), Some(0.0));
    assert_eq!(timed.final_value("k"), Some(1.0));
    assert_eq!(timed.value_at("n", 0.25), Some(1.0));
    // x = sin t: x > 0 becomes true at 0+ and 2 pi; x >= 0 falls at pi and
    // rises at 2 pi.
    let state = simulate(&compile(
        r#"
model W1
  variable x: Real(start = 0)
  discrete variable n: Real(start = 0)
  discrete variable m: Real(start = 0)
equations
  der(x) = cos(time / 1 s) / 1 s
  when x > 0 then
    n = pre(n) + 1
  end
  when x >= 0 then
    m = pre(m) + 1
  end
experiment
  stop = 10 s
end
"#,
    ));
    assert_eq!(state.value_at("n", 1.0), Some(1.0));
    assert_eq!(state.final_value("n"), Some(2.0));
    assert_eq!(state.value_at("m", 6.0), Some(0.0));
    assert_eq!(state.final_value("m"), Some(1.0));
}

#[test]
fn a_branch_guarded_by_its_relation_is_not_evaluated_past_the_crossing() {
    // dp = 0.5 + sin t crosses 0 at 7 pi / 6: the row before that event is at a
    // located root a rounding past the zero, where sqrt(dp) has no value.
    let r = simulate(&compile(
        r#"
model N3
  variable dp: Real(start = 0.5)
  variable q: Real
equations
  der(dp) = cos(time / 1 s) / 1 s
  q = if dp > 0 then sqrt(dp) else -sqrt(-dp)
experiment
  stop = 10 s
end
"#,
    ));
    for (t, q) in r.time.iter().zip(column(&r, "q")) {
        // q |q| = dp, which the root's time error does not magnify near zero.
        let dp = 0.5 + t.sin();
        assert!(
            q.is_finite() && (q * q.abs() - dp).abs() < 1e-4,
            "q({t}) = {q}, dp = {dp}"
        );
    }
    assert_eq!(r.events, 3);
}
