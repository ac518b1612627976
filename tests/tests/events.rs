//! Events and relations whatever the output grid (issue 14, §1): relations that sit
//! at their zero after initialization or an event take the side the trajectory moves
//! into, crossings after a start at zero are found, results do not move with the
//! output interval, every grid point and the stop time are recorded, and event
//! accumulation stops the run naming its `when`.

use ehac::SimOptions;
use ehac_tests::{compile, simulate, simulate_with};

fn run_error(model: &ehac::Model, options: &SimOptions) -> ehac::Error {
    match model.simulate(options) {
        Ok(r) => panic!("the run succeeded with {} rows, expected an error", r.time.len()),
        Err(e) => e,
    }
}

fn value(result: &ehac::SimResult, name: &str, t: f64) -> f64 {
    result
        .value_at(name, t)
        .unwrap_or_else(|| panic!("no output `{name}`; outputs are {:?}", result.names))
}

#[test]
fn a_time_relation_at_zero_at_the_start_takes_the_side_after_it() {
    let model = compile(
        r#"
model M
  variable x: Real(start = 0)
  variable y: Real
equations
  der(x) = 1 / 1 s
  y = if time > 0 s then 1 else -1
experiment
  stop = 1 s, interval = 0.5 s
end
"#,
    );
    let r = simulate(&model);
    for t in [0.5, 1.0] {
        assert_eq!(value(&r, "y", t), 1.0, "y at t = {t}: {:?}", r.column("y"));
    }
}

#[test]
fn a_state_relation_at_zero_at_the_start_takes_the_side_it_moves_into() {
    let model = compile(
        r#"
model M
  variable x: Real(start = 0)
  variable y: Real
equations
  der(x) = 1 / 1 s
  y = if x > 0 then 1 else -1
experiment
  stop = 1 s, interval = 0.5 s
end
"#,
    );
    let r = simulate(&model);
    for t in [0.5, 1.0] {
        assert_eq!(value(&r, "y", t), 1.0, "y at t = {t}: {:?}", r.column("y"));
    }
}

#[test]
fn a_limiter_fed_by_a_falling_ramp_from_zero_holds_its_lower_limit() {
    let model = compile(
        r#"
model M
  ramp = Ramp(height = -1)
  lim = Limiter(uMin = 0)
connections
  connect(ramp.y, lim.u)
experiment
  stop = 1 s, interval = 0.25 s
end
"#,
    );
    let r = simulate(&model);
    for t in [0.25, 0.5, 0.75, 1.0] {
        assert!(
            (value(&r, "ramp.y", t) + t).abs() < 1e-12,
            "the ramp at {t} is {}",
            value(&r, "ramp.y", t)
        );
        assert_eq!(value(&r, "lim.y", t), 0.0, "lim.y at t = {t}");
    }
}

#[test]
fn relations_at_zero_that_decide_their_own_derivative_settle_consistently() {
    // From x = 0 the solution moves up, so both relations hold: der(x) = 2.
    let model = compile(
        r#"
model M
  variable x: Real(start = 0)
equations
  der(x) = ((if x >= 0 then 1 else 0) + (if x > 0 then 1 else 0)) / 1 s
experiment
  stop = 1 s, interval = 0.1 s
end
"#,
    );
    let r = simulate(&model);
    let x1 = r.final_value("x").unwrap_or_default();
    assert!((x1 - 2.0).abs() < 1e-9, "x(1) = {x1}, expected 2");
}

#[test]
fn a_relation_that_starts_at_zero_finds_its_next_crossings() {
    // x = sin(t): x <= 0 becomes true at pi and again at 3 pi.
    let model = compile(
        r#"
model M
  variable x: Real(start = 0)
  discrete variable n: Real(start = 0)
equations
  der(x) = cos(time / 1 s) / 1 s
  when x <= 0 then
    n = pre(n) + 1
  end
experiment
  stop = 10 s, interval = 0.1 s, tolerance = 1e-8
end
"#,
    );
    let r = simulate(&model);
    let pi = std::f64::consts::PI;
    for (t, n) in [
        (3.0, 0.0),
        (pi + 0.05, 1.0),
        (3.0 * pi - 0.05, 1.0),
        (3.0 * pi + 0.05, 2.0),
        (10.0, 2.0),
    ] {
        assert_eq!(value(&r, "n", t), n, "n at t = {t}");
    }
    let first = r
        .time
        .iter()
        .zip(r.column("n").unwrap_or_default())
        .find(|&(_, n)| n > 0.5)
        .map(|(&t, _)| t)
        .unwrap_or_default();
    assert!((first - pi).abs() < 1e-6, "first count at t = {first}, expected pi");
}

const ROBERTSON2: &str = r#"
model M
  variable y1: Real(start = 1)
  variable y2: Real(start = 0)
equations
  der(y1) = -0.04 * y1 / 1 s
  der(y2) = (0.04 * y1 - 3e7 * y2^2) / 1 s
experiment
  stop = 4e8 s, interval = 4e8 s
end
"#;

#[test]
fn initialization_and_results_do_not_depend_on_the_output_interval() {
    let model = compile(ROBERTSON2);
    let with = |interval: Option<f64>, times: Option<Vec<f64>>, atol: Option<f64>| SimOptions {
        interval,
        times,
        atol,
        ..SimOptions::default()
    };
    // At the default tolerances y2 falls below the absolute tolerance and the run
    // may fail; whatever happens, it happens for every output grid alike.
    let outcome = |r: Result<ehac::SimResult, ehac::Error>| match r {
        Ok(r) => format!("{:?} after {} steps", r.final_value("y2"), r.stats.steps),
        Err(e) => e.render(),
    };
    let coarse = outcome(model.simulate(&with(None, None, None)));
    let fine = outcome(model.simulate(&with(Some(1e8), None, None)));
    assert_eq!(coarse, fine);
    assert!(!coarse.contains("E0704"), "{coarse}");
    // With an absolute tolerance that resolves y2, the run succeeds, taking the
    // same steps whatever the output times.
    let runs: Vec<ehac::SimResult> = [
        with(None, None, Some(1e-12)),
        with(Some(1e8), None, Some(1e-12)),
        with(None, Some(vec![100.0, 1e3, 4e8]), Some(1e-12)),
    ]
    .iter()
    .map(|o| simulate_with(&model, o))
    .collect();
    assert_eq!(runs[0].time, vec![0.0, 4e8]);
    assert_eq!(runs[1].time.len(), 5);
    for r in &runs[1..] {
        assert_eq!(r.stats.steps, runs[0].stats.steps);
        assert_eq!(r.final_value("y2"), runs[0].final_value("y2"));
    }
    // y1 = exp(-0.04 t); y2 follows its quasi-steady state sqrt(0.04 y1 / 3e7)
    // (the fast rate 6e7 y2 is 300 /s against 0.04 /s).
    let at_100 = &runs[2];
    let y1 = (-4.0f64).exp();
    let y2 = (0.04 * y1 / 3e7).sqrt();
    assert!(
        (value(at_100, "y1", 100.0) - y1).abs() < 1e-5 * y1,
        "y1(100) = {}",
        value(at_100, "y1", 100.0)
    );
    assert!(
        (value(at_100, "y2", 100.0) - y2).abs() < 1e-3 * y2,
        "y2(100) = {}",
        value(at_100, "y2", 100.0)
    );
}

#[test]
fn every_grid_point_and_the_stop_time_are_recorded() {
    let model = compile(
        r#"
model M
  variable x: Real(start = 0)
equations
  der(x) = 1 / 1 s
experiment
  stop = 1 s, interval = 0.3 s
end
"#,
    );
    let r = simulate(&model);
    let expected = [0.0, 0.3, 0.6, 0.9, 1.0];
    assert_eq!(r.time.len(), expected.len(), "times {:?}", r.time);
    for (t, e) in r.time.iter().zip(expected) {
        assert!((t - e).abs() < 1e-12, "times {:?}", r.time);
    }
    for (t, x) in r.time.iter().zip(r.column("x").unwrap_or_default()) {
        assert!((x - t).abs() < 1e-9, "x({t}) = {x}");
    }
}

#[test]
fn results_are_recorded_at_the_requested_times() {
    let model = compile(
        r#"
model M
  variable x: Real(start = 1)
equations
  der(x) = -x / 1 s
experiment
  stop = 1 s
end
"#,
    );
    let r = simulate_with(
        &model,
        &SimOptions {
            times: Some(vec![0.1, 0.4, 0.75]),
            tolerance: Some(1e-10),
            ..SimOptions::default()
        },
    );
    assert_eq!(r.time, vec![0.1, 0.4, 0.75]);
    for (t, x) in r.time.iter().zip(r.column("x").unwrap_or_default()) {
        assert!((x - (-t).exp()).abs() < 1e-8, "x({t}) = {x}");
    }
}

#[test]
fn the_bouncing_ball_stops_at_its_accumulation_point_naming_the_when() {
    let model = compile(
        r#"
model BouncingBall
  parameter g: Acceleration = 9.81 m/s^2
  parameter e: Real = 0.8
  variable h: Length(start = 1 m)
  variable v: Velocity(start = 0 m/s)
equations
  der(h) = v
  der(v) = -g
  when h < 0 then
    reinit(v, -e * pre(v))
  end
experiment
  stop = 10 s, interval = 10 ms
end
"#,
    );
    let e = run_error(&model, &SimOptions::default());
    let text = e.render();
    assert_eq!(e.codes(), ["E0712"], "{text}");
    assert!(text.contains("when h < 0"), "the `when` is not shown:\n{text}");
    // The accumulation point: t_inf = t1 (1 + 2 e / (1 - e)) with t1 = sqrt(2 h0 / g).
    let t1 = (2.0f64 / 9.81).sqrt();
    let t_inf = t1 * (1.0 + 2.0 * 0.8 / 0.2);
    let partial = e.partial.as_deref().expect("the rows computed before the error");
    let last = *partial.time.last().unwrap_or(&0.0);
    assert!(
        last < t_inf && last > t_inf - 0.05,
        "last row at {last}, accumulation at {t_inf}"
    );
    let h_min = partial
        .column("h")
        .unwrap_or_default()
        .into_iter()
        .fold(f64::INFINITY, f64::min);
    assert!(h_min > -1e-6, "the ball fell through the floor to h = {h_min}");
}

#[test]
fn a_stick_slip_body_breaks_loose_in_the_direction_it_slid_before() {
    // Pushed by F = 3 N + 4 N sin(2 pi t) against f_c = 5 N, the body starting at
    // 1 m/s slides forward, stops, and breaks loose forward again when F rises
    // through 5 N (t = k + 1/12 s).
    let model = compile(
        r#"
model StickSlip
  m = Mass(m = 1 kg)
  fr = TranslationalStickSlip(f_c = 5 N, v_rel.start = 1 m/s, stuck.start = 0)
  wall = TranslationalFixed()
  push = ForceSource()
equations
  push.f_ref = 3 N + 4 N * sin(2 * pi * 1 Hz * time)
connections
  connect(wall.flange, fr.flange_a)
  connect(fr.flange_b, m.flange_a, push.flange)
experiment
  stop = 3 s, interval = 1 ms
end
"#,
    );
    let r = simulate(&model);
    let w = 2.0 * std::f64::consts::PI;
    // While sliding forward from (ta, va): v = va - 2 (t - ta) - 4/w (cos wt - cos w ta).
    let sliding = |ta: f64, va: f64, t: f64| va - 2.0 * (t - ta) - 4.0 / w * ((w * t).cos() - (w * ta).cos());
    let stop_after = |ta: f64, va: f64| {
        let (mut a, mut b) = (ta + 0.34, ta + 1.0);
        for _ in 0..80 {
            let m = 0.5 * (a + b);
            if sliding(ta, va, m) > 0.0 {
                a = m;
            } else {
                b = m;
            }
        }
        a
    };
    let mut phases = vec![(0.0, 1.0, stop_after(0.0, 1.0))];
    for k in 1..3 {
        let ta = k as f64 + 1.0 / 12.0;
        phases.push((ta, 0.0, stop_after(ta, 0.0)));
    }
    let exact = |t: f64| {
        phases
            .iter()
            .find(|&&(ta, _, tb)| t >= ta && t <= tb)
            .map_or(0.0, |&(ta, va, _)| sliding(ta, va, t))
    };
    let v = r.column("m.v").unwrap_or_default();
    for (&t, &v) in r.time.iter().zip(&v) {
        assert!((v - exact(t)).abs() < 2e-3, "v({t}) = {v}, exact {}", exact(t));
        assert!(v > -1e-6, "the body never slides backwards (v({t}) = {v})");
    }
    for &(ta, _, _) in &phases[1..] {
        assert!(value(&r, "fr.stuck", ta - 0.01) > 0.5, "stuck before {ta}");
        assert!(value(&r, "fr.stuck", ta + 0.01) < 0.5, "sliding after {ta}");
    }
}

/// A six-diode three-phase bridge (sine sources behind line inductances, a DC
/// link of two capacitors with a grounded midpoint, a 500 A current-source load),
/// after the rectifier example of the Modelica Standard Library; `DIODE` is the
/// diode's formulation.
const RECTIFIER: &str = r#"
model Rectifier
  parameter Vpk: Voltage = 325 V
  parameter LS: Inductance = 60 uH
  parameter CDC: Capacitance = 15 mF
  va = SineVoltage(V = Vpk, f = 50 Hz)
  vb = SineVoltage(V = Vpk, f = 50 Hz, phase = -2*pi/3)
  vc = SineVoltage(V = Vpk, f = 50 Hz, phase = 2*pi/3)
  la = Inductor(L = LS)
  lb = Inductor(L = LS)
  lc = Inductor(L = LS)
  d1 = DIODE
  d2 = DIODE
  d3 = DIODE
  d4 = DIODE
  d5 = DIODE
  d6 = DIODE
  c1 = Capacitor(C = CDC)
  c2 = Capacitor(C = CDC)
  load = ConstantCurrent(I = 500 A)
  star = Ground
  mid = Ground
connections
  connect(va.n, vb.n, vc.n, star.p)
  connect(va.p, la.p)
  connect(vb.p, lb.p)
  connect(vc.p, lc.p)
  connect(la.n, d1.p, d4.n)
  connect(lb.n, d2.p, d5.n)
  connect(lc.n, d3.p, d6.n)
  connect(d1.n, d2.n, d3.n, c1.p, load.p)
  connect(d4.p, d5.p, d6.p, c2.n, load.n)
  connect(c1.n, c2.p, mid.p)
experiment
  stop = 0.2 s, interval = 0.1 ms
end

component PwlDiode "a continuous piecewise-linear diode law written as a conditional"
  extends OnePort
  parameter Ron: Resistance = 1e-5 Ohm
  parameter Goff: Conductance = 1e-5 S
  parameter Vknee: Voltage = 0 V
equations
  i = if v < Vknee then Goff * v else Goff * Vknee + (v - Vknee) / Ron
end

component CurveDiode "the same law through a curve parameter s, as the MSL ideal diode"
  extends OnePort
  parameter Ron: Resistance = 1e-5 Ohm
  parameter Goff: Conductance = 1e-5 S
  parameter Vknee: Voltage = 0 V
  variable s: Real(start = 0)
equations
  v = (if s < 0 then s * 1 V else s * Ron * 1 A) + Vknee
  i = (if s < 0 then s * Goff * 1 V else s * 1 A) + Goff * Vknee
end
"#;

#[test]
fn a_rectifier_with_a_conditional_diode_law_matches_the_curve_parameter_form() {
    let conditional = compile(&RECTIFIER.replace("= DIODE", "= PwlDiode"));
    let curve = compile(&RECTIFIER.replace("= DIODE", "= CurveDiode"));
    let diodes = ["d1", "d2", "d3", "d4", "d5", "d6"];
    for tolerance in [None, Some(1e-4), Some(1e-8)] {
        let options = SimOptions {
            tolerance,
            ..SimOptions::default()
        };
        let a = simulate_with(&conditional, &options);
        let b = simulate_with(&curve, &options);
        // A conducting diode drops Ron i (below 0.1 V at these currents); a
        // blocking one is never forward-biased between events (the row after a
        // turn-off may show the nanosecond the off branch takes to reverse it).
        let at_event: Vec<bool> = (0..a.time.len())
            .map(|k| (k > 0 && a.time[k - 1] == a.time[k]) || a.time.get(k + 1) == Some(&a.time[k]))
            .collect();
        for d in diodes {
            let v = a.column(&format!("{d}.v")).unwrap_or_default();
            for (k, &v) in v.iter().enumerate().filter(|&(k, _)| !at_event[k]) {
                assert!(
                    v < 0.1,
                    "{d} forward-biased to {v} V at t = {} s ({tolerance:?})",
                    a.time[k]
                );
            }
        }
        // The two formulations are one law: the same currents and voltages.
        let band = match tolerance {
            Some(t) if t > 1e-5 => 5.0,
            _ => 0.05,
        };
        for name in ["la.i", "lb.i", "lc.i", "c1.v", "c2.v"] {
            let (x, y) = (
                a.final_value(name).unwrap_or_default(),
                b.final_value(name).unwrap_or_default(),
            );
            assert!(
                (x - y).abs() < band,
                "{name}: {x} with the conditional law, {y} with the curve parameter ({tolerance:?})"
            );
        }
    }
}

#[test]
fn a_clutch_breaks_loose_forward_when_its_speed_is_held_at_exactly_zero() {
    // Stuck, the relative speed is exactly zero and so is the zero function of
    // `w_rel > 0`; it breaks loose at t = 2 s with zero acceleration, so only the
    // second derivative says which way: forward, w = (t - 2)^2 / 2.
    let model = compile(
        r#"
model M
  j = Inertia(J = 1 kg*m^2)
  c = Clutch(tau_c = 2 N*m)
  ground = RotationalFixed
  drive = TorqueSource
equations
  drive.tau_ref = 1 N*m/s * time
connections
  connect(ground.flange, c.flange_a)
  connect(c.flange_b, j.flange_a, drive.flange)
experiment
  stop = 4 s
end

component Clutch "dry clutch: stuck until the torque exceeds tau_c, then sliding against tau_c"
  extends RotationalCompliant
  parameter tau_c: Torque = 2 N*m
  variable w_rel: AngularVelocity(start = 0 rad/s)
  variable a_rel: AngularAcceleration
  discrete variable stuck: Real(start = 1)
equations
  w_rel = der(phi_rel)
  a_rel = der(w_rel)
  0 = if stuck > 0.5 then a_rel * 1 kg*m^2 else tau - (if w_rel > 0 rad/s then tau_c else -tau_c)
  when (if stuck > 0.5 then abs(tau) else 0 N*m) > tau_c then
    stuck = 0
  end
end
"#,
    );
    for interval in [None, Some(1e-3), Some(0.5)] {
        let r = simulate_with(
            &model,
            &SimOptions {
                interval,
                ..SimOptions::default()
            },
        );
        for (&t, w) in r.time.iter().zip(r.column("j.w").unwrap_or_default()) {
            let exact = if t <= 2.0 { 0.0 } else { (t - 2.0).powi(2) / 2.0 };
            assert!(
                (w - exact).abs() < 1e-5,
                "w({t}) = {w}, exact {exact} (interval {interval:?})"
            );
        }
        let tau = r.final_value("c.tau").unwrap_or_default();
        assert!((tau - 2.0).abs() < 1e-6, "sliding forward against +tau_c, not {tau}");
    }
}

#[test]
fn nominal_scales_the_absolute_tolerance_of_a_small_variable() {
    // x = 1e-6 exp(-t): at the default absolute tolerance (1e-8) x is barely
    // resolved; `nominal = 1e-6` makes its absolute tolerance 1e-14.
    let text = |attrs: &str| {
        format!("model M\n  variable x: Real({attrs})\nequations\n  der(x) = -x / 1 s\nexperiment\n  stop = 5 s\nend\n")
    };
    let error = |attrs: &str| {
        let r = simulate(&compile(&text(attrs)));
        r.time
            .iter()
            .zip(r.column("x").unwrap_or_default())
            .map(|(t, x)| (x - 1e-6 * (-t).exp()).abs() / (1e-6 * (-t).exp()))
            .fold(0.0, f64::max)
    };
    let (plain, scaled) = (error("start = 1e-6"), error("start = 1e-6, nominal = 1e-6"));
    assert!(scaled < 1e-4, "relative error {scaled} with nominal");
    assert!(
        plain > 10.0 * scaled,
        "relative error {plain} without nominal, {scaled} with"
    );
}

#[test]
fn an_interrupted_run_returns_the_rows_it_has() {
    let model = compile(
        "model M\n  variable x: Real(start = 1)\nequations\n  der(x) = -x / 1 s\nexperiment\n  stop = 1 s\nend\n",
    );
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(true));
    let e = run_error(
        &model,
        &SimOptions {
            interrupt: Some(flag),
            ..SimOptions::default()
        },
    );
    assert_eq!(e.codes(), [ehac::INTERRUPTED], "{}", e.render());
    let partial = e.partial.as_deref().expect("the first row");
    assert_eq!(partial.time, vec![0.0]);
    assert_eq!(partial.final_value("x"), Some(1.0));
}

#[test]
fn a_root_that_switches_nothing_keeps_the_output_rows_before_it() {
    // x = 1 - cos t - 0.05 t² from rest: x > 0 touches and leaves zero at the
    // start; the restart after a root that switches nothing must not lose the
    // interpolated rows before it.
    let model = compile(
        r#"
model G1
  variable x: Real(start = 0)
  variable v: Real(start = 0)
  variable y: Real
equations
  der(x) = v / 1 s
  der(v) = (cos(time / 1 s) - 0.1) / 1 s
  y = if x > 0 then 1 else -1
experiment
  stop = 10 s, interval = 0.01 s
end
"#,
    );
    let r = simulate(&model);
    for t in [1.0, 4.55, 6.0, 10.0] {
        let exact = 1.0 - f64::cos(t) - 0.05 * t * t;
        let x = value(&r, "x", t);
        assert!((x - exact).abs() < 1e-4, "x({t}) = {x}, exact {exact}");
        assert_eq!(value(&r, "y", t), if exact > 0.0 { 1.0 } else { -1.0 }, "y({t})");
    }
}

#[test]
fn a_sample_tick_at_the_start_a_rounding_off_the_grid_fires() {
    // 2.1 / 0.3 is 7.000000000000001: the tick at 2.1 s is still a tick.
    let model = compile(
        r#"
model K2
  variable x: Real(start = 0)
  discrete variable k: Real(start = 0)
  discrete variable first: Real(start = -1)
equations
  der(x) = 1 / 1 s
  when sample(0 s, 0.3 s) then
    k = pre(k) + 1
    first = if pre(first) < 0 then time / 1 s else pre(first)
  end
experiment
  start = 2.1 s, stop = 3 s, interval = 0.1 s
end
"#,
    );
    let r = simulate(&model);
    assert_eq!(r.final_value("k"), Some(4.0));
    assert_eq!(r.final_value("first"), Some(2.1));
}

#[test]
fn a_long_run_succeeds_whatever_its_output_times() {
    // An oscillator over 2e4 s takes about 3e5 steps: only steps that make no
    // progress end a run, not the number between two output times.
    let model = compile(
        r#"
model S1
  variable x: Real(start = 1)
  variable v: Real(start = 0)
equations
  der(x) = v / 1 s
  der(v) = -x / 1 s
experiment
  stop = 20000 s
end
"#,
    );
    for options in [
        SimOptions::default(),
        SimOptions {
            interval: Some(20000.0),
            ..SimOptions::default()
        },
        SimOptions {
            times: Some(vec![10000.0, 20000.0]),
            ..SimOptions::default()
        },
    ] {
        let r = simulate_with(&model, &options);
        let x = r.final_value("x").unwrap_or(f64::NAN);
        assert!(
            (x - 20000f64.cos()).abs() < 0.05,
            "x(2e4) = {x}, exact {}",
            20000f64.cos()
        );
        assert_eq!(r.time.last(), Some(&20000.0));
    }
}

#[test]
fn a_crossing_a_rounding_after_a_time_event_shows_in_that_events_row() {
    // x = t - 0.5 crosses 0 a rounding after the time event `time >= 0.5 s`: the
    // row after the event at 0.5 s already has n = 1 and y = 1.
    let model = compile(
        r#"
model C1
  variable x: Real(start = -0.5)
  variable y: Real
  discrete variable n: Real(start = 0)
equations
  der(x) = 1 / 1 s
  y = if time >= 0.5 s then 1 else 0
  when x > 0 then
    n = pre(n) + 1
  end
experiment
  stop = 1 s, interval = 0.25 s
end
"#,
    );
    let r = simulate(&model);
    let at_half: Vec<usize> = (0..r.time.len()).filter(|&k| (r.time[k] - 0.5).abs() < 1e-12).collect();
    let (n, y) = (r.column("n").unwrap_or_default(), r.column("y").unwrap_or_default());
    let (&first, &last) = (
        at_half.first().expect("rows at 0.5 s"),
        at_half.last().expect("rows at 0.5 s"),
    );
    assert_eq!((n[first], y[first]), (0.0, 0.0), "before the event");
    assert_eq!((n[last], y[last]), (1.0, 1.0), "after the event");
    assert_eq!(r.final_value("n"), Some(1.0));
}
