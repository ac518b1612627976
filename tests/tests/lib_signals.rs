//! Signal blocks of the standard library (`signals/`): sources, static blocks,
//! dynamic blocks and controllers against their defining equations and
//! analytical responses.

mod lib_support;

use std::f64::consts::PI;

use lib_support::*;

#[test]
fn sources_constant_step_ramp_sine() {
    let r = run(r#"
model Sources
  c = Constant(k = 2.5)
  st = Step(height = 3, offset = -1, startTime = 0.4 s)
  ra = Ramp(height = 2, duration = 0.5 s, offset = 1, startTime = 0.2 s)
  si = Sine(amplitude = 2, f = 2 Hz, phase = 30 deg, offset = 0.5, startTime = 0.1 s)
experiment
  stop = 1 s, interval = 1 ms, tolerance = 1e-8
end
"#);
    assert!(col(&r, "c.y").iter().all(|&y| y == 2.5), "Constant: y = k everywhere");
    // Step: offset before, offset + height after; the step is one time event.
    assert_eq!(at(&r, "st.y", 0.3999), -1.0);
    assert_eq!(at(&r, "st.y", 0.4), 2.0);
    assert_eq!(last(&r, "st.y"), 2.0);
    // Ramp: 1 until 0.2 s, then 1 + 2 (t - 0.2)/0.5 until 0.7 s, then 3.
    assert_rel("ramp before", at(&r, "ra.y", 0.1), 1.0, 1e-12, 1.0);
    assert_rel("ramp middle", at(&r, "ra.y", 0.45), 1.0 + 2.0 * 0.25 / 0.5, 1e-9, 1.0);
    assert_rel("ramp after", at(&r, "ra.y", 0.9), 3.0, 1e-12, 1.0);
    // Sine: 0.5 before startTime, then 0.5 + 2 sin(2 pi 2 (t - 0.1) + pi/6).
    assert_eq!(at(&r, "si.y", 0.05), 0.5);
    for t in [0.15, 0.3, 0.5, 0.77, 1.0] {
        let exact = 0.5 + 2.0 * (2.0 * PI * 2.0 * (t - 0.1) + PI / 6.0).sin();
        assert_rel(&format!("sine at {t}"), at(&r, "si.y", t), exact, 1e-9, 1.0);
    }
    // Step at 0.4 s, ramp kinks at 0.2 and 0.7 s, sine start at 0.1 s.
    assert_eq!(r.events, 4, "one time event per switching instant");
}

#[test]
fn gain_add_feedback_product() {
    let r = run(r#"
model Math
  s = Sine(amplitude = 2, f = 1 Hz)
  c = Constant(k = 3)
  g = Gain(k = -1.5)
  a = Add(k1 = 2, k2 = -0.5)
  fb = Feedback()
  p = Product()
connections
  connect(s.y, g.u, a.u1, fb.u1, p.u1)
  connect(c.y, a.u2, fb.u2, p.u2)
experiment
  stop = 1 s, interval = 10 ms, tolerance = 1e-10
end
"#);
    // Outputs are interpolated by the integrator: exact to about the tolerance.
    let u = |t: f64| 2.0 * (2.0 * PI * t).sin();
    assert_follows(&r, "g.y", 1.0, 1e-8, |t| -1.5 * u(t));
    assert_follows(&r, "a.y", 1.0, 1e-8, |t| 2.0 * u(t) - 0.5 * 3.0);
    assert_follows(&r, "fb.y", 1.0, 1e-8, |t| u(t) - 3.0);
    assert_follows(&r, "p.y", 1.0, 1e-8, |t| u(t) * 3.0);
}

#[test]
fn limiter_clips_to_its_limits() {
    // A ramp from -2 to 2 over 4 s through a limiter [-0.5, 1].
    let r = run(r#"
model Lim
  ra = Ramp(height = 4, duration = 4 s, offset = -2)
  lim = Limiter(uMax = 1, uMin = -0.5)
  sym = Limiter(uMax = 0.8)
connections
  connect(ra.y, lim.u, sym.u)
experiment
  stop = 4 s, interval = 10 ms
end
"#);
    assert_follows(&r, "lim.y", 1.0, 1e-9, |t| (-2.0 + t).clamp(-0.5, 1.0));
    // uMin defaults to -uMax.
    assert_follows(&r, "sym.y", 1.0, 1e-9, |t| (-2.0 + t).clamp(-0.8, 0.8));
    // Leaving the lower limits (two) and reaching the upper limits (two) are state events.
    assert!(
        r.events >= 4,
        "expected the limits to switch as events, got {} events",
        r.events
    );
}

#[test]
fn first_order_step_response() {
    // T dy/dt + y = k u with u a unit step at 0.1 s: y = k (1 - exp(-(t - 0.1)/T)).
    let r = run(r#"
model Lag
  st = Step(startTime = 0.1 s)
  lp = FirstOrder(k = 2, T = 0.25 s)
connections
  connect(st.y, lp.u)
experiment
  stop = 2 s, interval = 5 ms, tolerance = 1e-10
end
"#);
    let (k, tau) = (2.0, 0.25);
    assert_follows(&r, "lp.y", k, 1e-6, |t| {
        if t < 0.1 {
            0.0
        } else {
            k * (1.0 - (-(t - 0.1) / tau).exp())
        }
    });
    // One time constant after the step: 63.2 % of the final value.
    assert_rel("y(T)", at(&r, "lp.y", 0.35), 2.0 * (1.0 - (-1f64).exp()), 1e-6, 1.0);
}

#[test]
fn first_order_start_value() {
    // No input change: y decays from its start value, y = 3 exp(-t/T).
    let r = run(r#"
model LagStart
  c = Constant(k = 0)
  lp = FirstOrder(T = 0.5 s, y.start = 3)
connections
  connect(c.y, lp.u)
experiment
  stop = 2 s, interval = 10 ms, tolerance = 1e-10
end
"#);
    assert_follows(&r, "lp.y", 3.0, 1e-6, |t| 3.0 * (-t / 0.5).exp());
}

#[test]
fn integrator_integrates() {
    // dy/dt = k u with u = 0.5 + sin(2 pi t), k = 4 1/s, y(0) = 1:
    // y = 1 + 4 (0.5 t + (1 - cos(2 pi t)) / (2 pi)).
    let r = run(r#"
model Int
  s = Sine(amplitude = 1, f = 1 Hz, offset = 0.5)
  i = Integrator(k = 4, y.start = 1)
connections
  connect(s.y, i.u)
experiment
  stop = 2 s, interval = 10 ms, tolerance = 1e-10
end
"#);
    assert_follows(&r, "i.y", 1.0, 1e-6, |t| {
        1.0 + 4.0 * (0.5 * t + (1.0 - (2.0 * PI * t).cos()) / (2.0 * PI))
    });
}

#[test]
fn pi_controls_a_first_order_plant() {
    // Plant K/(1 + s tau), PI k (1 + 1/(s T)) with T = tau: the loop is kK/(s tau),
    // so the closed loop is first order with time constant tau/(kK):
    // y = 1 - exp(-t kK/tau) for a unit step of the reference at t = 0.
    let r = run(r#"
model PILoop
  ref = Step(height = 1)
  fb = Feedback()
  pi = PI(k = 4, T = 0.5 s, yMax = 100)
  plant = FirstOrder(k = 2, T = 0.5 s)
connections
  connect(ref.y, fb.u1)
  connect(plant.y, fb.u2)
  connect(fb.y, pi.u)
  connect(pi.y, plant.u)
experiment
  stop = 1.5 s, interval = 1 ms, tolerance = 1e-10
end
"#);
    let tc = 0.5 / (4.0 * 2.0);
    assert_follows(&r, "plant.y", 1.0, 1e-6, |t| 1.0 - (-t / tc).exp());
    // The controller output: u = k (e + 1/T int e) = (1 - y)/K + y/K... written out:
    // u = tau/K dy/dt + y/K = (1/K)(tau/tc exp(-t/tc) + 1 - exp(-t/tc)).
    assert_follows(&r, "pi.y", 1.0, 1e-5, |t| {
        let e = (-t / tc).exp();
        (0.5 / tc * e + 1.0 - e) / 2.0
    });
    // No steady-state error: the integral part holds the plant input 1/K.
    assert_rel("final plant output", last(&r, "plant.y"), 1.0, 1e-6, 1.0);
    assert_rel("final integral part k x", 4.0 * last(&r, "pi.x"), 0.5, 1e-5, 1.0);
}

#[test]
fn pi_anti_windup_bounds_the_integral() {
    // Constant error u = 1, k = 1, T = 1 s, yMax = 2, Ni = 0.9:
    // unsaturated v = 1 + t until v = 2 at t = 1 s; then y = 2 and the integral obeys
    // T dx/dt = 1 + (2 - (1 + x))/Ni, so x = 1.9 - 0.9 exp(-(t - 1)/0.9), v -> 2.9.
    let r = run(r#"
model Windup
  e = Constant(k = 1)
  pi = PI(k = 1, T = 1 s, yMax = 2)
connections
  connect(e.y, pi.u)
experiment
  stop = 6 s, interval = 5 ms, tolerance = 1e-10
end
"#);
    let x = |t: f64| {
        if t < 1.0 {
            t
        } else {
            1.9 - 0.9 * (-(t - 1.0) / 0.9).exp()
        }
    };
    assert_follows(&r, "pi.x", 1.0, 1e-6, x);
    assert_follows(&r, "pi.y", 1.0, 1e-6, |t| (1.0 + x(t)).min(2.0));
    assert_rel(
        "bounded unlimited output",
        last(&r, "pi.v"),
        2.9 - 0.9 * (-5f64 / 0.9).exp(),
        1e-6,
        1.0,
    );
    // yMin defaults to -yMax: a negative error saturates at -2.
    let mut m = compile(
        r#"
model WindupNeg
  e = Constant(k = -3)
  pi = PI(k = 1, T = 1 s, yMax = 2)
connections
  connect(e.y, pi.u)
experiment
  stop = 1 s, interval = 10 ms
end
"#,
    );
    let r = simulate(&m);
    assert_rel("saturated at yMin = -yMax", last(&r, "pi.y"), -2.0, 1e-12, 1.0);
    set(&mut m, "pi.yMin", -10.0);
    let r = simulate(&m);
    assert_rel(
        "unsaturated after widening yMin",
        last(&r, "pi.y"),
        -3.0 * (1.0 + 1.0),
        1e-6,
        1.0,
    );
}

#[test]
fn pid_parts_on_a_ramp_error() {
    // Error u = a t: P = k a t, I = k a t^2/(2 Ti), filtered D = k a Td (1 - exp(-t/Tf))
    // with Tf = Td/Nd.
    let r = run(r#"
model PIDRamp
  e = Ramp(height = 3, duration = 3 s)
  pid = PID(k = 2, Ti = 0.5 s, Td = 0.2 s, Nd = 5, yMax = 1000)
connections
  connect(e.y, pid.u)
experiment
  stop = 2 s, interval = 5 ms, tolerance = 1e-10
end
"#);
    let (a, k, ti, td, tf) = (1.0, 2.0, 0.5, 0.2, 0.2 / 5.0);
    let exact = |t: f64| k * (a * t + a * t * t / (2.0 * ti) + a * td * (1.0 - (-t / tf).exp()));
    assert_follows(&r, "pid.y", exact(2.0), 1e-6, exact);
    assert_follows(&r, "pid.d", a * td, 1e-6, |t| a * td * (1.0 - (-t / tf).exp()));
}

const PID_DEFAULTS: &str = r#"
model PIDDefaults
  e = Constant(k = 0)
  pid = PID(yMax = 1)
connections
  connect(e.y, pid.u)
experiment
  stop = 0.1 s
end
"#;

#[test]
fn pid_derived_filter_time_constant() {
    let m = compile(PID_DEFAULTS);
    // Td = 0.1 s and Nd = 10 by default: Tf = Td/Nd = 10 ms.
    assert_rel("Tf", param(&m, "pid.Tf"), 0.01, 1e-12, 1.0);
}

#[test]
fn pid_controls_an_integrator_plant_with_saturation() {
    // Plant dy/dt = u (Integrator, k = 1), PID with the output limited to [-2, 2].
    // Saturated right after the reference step, the plant ramps at the limit rate;
    // the loop settles at the reference.
    let loop_with = |ni: f64| {
        let mut m = compile(
            r#"
model PIDLoop
  ref = Step(height = 1, startTime = 0.1 s)
  fb = Feedback()
  pid = PID(k = 5, Ti = 1 s, Td = 0.05 s, Nd = 10, yMax = 2)
  plant = Integrator(k = 1)
connections
  connect(ref.y, fb.u1)
  connect(plant.y, fb.u2)
  connect(fb.y, pid.u)
  connect(pid.y, plant.u)
experiment
  stop = 5 s, interval = 2 ms, tolerance = 1e-8
end
"#,
        );
        set(&mut m, "pid.Ni", ni);
        simulate(&m)
    };
    let r = loop_with(0.9);
    let y = col(&r, "pid.y");
    assert!(
        y.iter().all(|&u| (-2.0 - 1e-9..=2.0 + 1e-9).contains(&u)),
        "controller output leaves [-2, 2]"
    );
    assert_rel("saturated after the step", at(&r, "pid.y", 0.2), 2.0, 1e-12, 1.0);
    assert_rel("plant during saturation", at(&r, "plant.y", 0.3), 2.0 * 0.2, 1e-6, 1.0);
    assert_rel("settled", last(&r, "plant.y"), 1.0, 1e-3, 1.0);
    // Overshoot against the anti-windup tracking time Ni Ti: the faster the integral
    // is pulled back during saturation, the smaller the overshoot; with tracking
    // practically off (Ni = 1e6) the integral winds up.
    let peak = |r: &ehac::SimResult| col(r, "plant.y").into_iter().fold(f64::MIN, f64::max) - 1.0;
    let (fast, default, off) = (peak(&loop_with(0.05)), peak(&r), peak(&loop_with(1e6)));
    println!("overshoot: Ni = 0.05: {fast:.4}, Ni = 0.9: {default:.4}, Ni = 1e6: {off:.4}");
    assert!(
        fast < default && default < off,
        "overshoot does not fall with faster tracking: {fast}, {default}, {off}"
    );
    assert!(fast < 1e-3, "fast tracking still overshoots by {fast}");
}

#[test]
fn zero_order_hold_samples_and_holds() {
    // A ramp u = t sampled every 0.1 s: y = 0.1 floor(t/0.1) between samples.
    let r = run(r#"
model Hold
  ra = Ramp(height = 1, duration = 1 s)
  zoh = ZeroOrderHold(Ts = 0.1 s)
connections
  connect(ra.y, zoh.u)
experiment
  stop = 1 s, interval = 10 ms, tolerance = 1e-10
end
"#);
    for t in [0.05, 0.15, 0.43, 0.77, 0.99] {
        let held = (t / 0.1f64).floor() * 0.1;
        assert_rel(&format!("held value at {t}"), at(&r, "zoh.y", t), held, 1e-9, 1.0);
    }
}
