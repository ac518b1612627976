//! A run one step at a time (`Model::start`, `Simulation::advance_to`): the
//! same event loop as a whole run, so events, clocks and `reinit`s inside the
//! steps land where the analytical solutions put them, whatever the step
//! lengths; parameters set between steps take effect from that instant, and
//! those that act only at the start are refused.

use ehac::{SimOptions, Simulation};
use ehac_tests::sampled_pid::{check_pid, PID};
use ehac_tests::{compile, BALL};

const RC: &str = r#"
model RCStep
  source = StepVoltage(V = 5 V, startTime = 1 ms)
  r = Resistor(R = 1 kOhm)
  c = Capacitor(C = 1 uF, v.start = 0 V)
  gnd = Ground()
connections
  connect(source.p, r.p)
  connect(r.n, c.p)
  connect(c.n, source.n, gnd.p)
experiment
  stop = 10 ms, tolerance = 1e-10, interval = 10 us
end
"#;

fn started<'a>(model: &'a ehac::Model, options: &SimOptions) -> Simulation<'a> {
    model
        .start(options)
        .unwrap_or_else(|e| panic!("start failed:\n{}", e.render()))
}

fn advance(sim: &mut Simulation, t: f64) {
    sim.advance_to(t)
        .unwrap_or_else(|e| panic!("advance to {t} failed:\n{}", e.render()));
}

#[test]
fn a_source_voltage_set_between_steps_recharges_the_capacitor_from_that_instant() {
    let model = compile(RC);
    let tau = 1e-3;
    let mut sim = started(&model, &SimOptions::default());
    // Steps of 0.7 ms cut across the source's step at 1 ms.
    let mut t: f64 = 0.0;
    while t < 4e-3 - 1e-12 {
        t = (t + 0.7e-3).min(4e-3);
        advance(&mut sim, t);
        assert_eq!(sim.time(), t);
        let exact = if t < 1e-3 {
            0.0
        } else {
            5.0 * (1.0 - (-(t - 1e-3) / tau).exp())
        };
        let v = sim.value("c.v").expect("c.v is an output");
        assert!((v - exact).abs() < 1e-7, "c.v = {v} at t = {t}, expected {exact}");
    }
    let v4 = 5.0 * (1.0 - (-3.0f64).exp());
    sim.set("source.V", 2.0).unwrap_or_else(|e| panic!("{}", e.render()));
    // The current jumps with the source at once: (2 V - v) / R.
    let i = sim.value("r.i").expect("r.i is an output");
    assert!((i - (2.0 - v4) / 1e3).abs() < 1e-9, "r.i = {i} right after the change");
    while t < 10e-3 - 1e-12 {
        t = (t + 0.9e-3).min(10e-3);
        advance(&mut sim, t);
        let exact = 2.0 + (v4 - 2.0) * (-(t - 4e-3) / tau).exp();
        let v = sim.value("c.v").expect("c.v is an output");
        assert!((v - exact).abs() < 1e-7, "c.v = {v} at t = {t}, expected {exact}");
    }
    // The recorded rows follow the same solution on the output grid.
    let result = sim.result();
    let v = result.value_at("c.v", 7e-3).expect("c.v is recorded");
    let exact = 2.0 + (v4 - 2.0) * (-3.0f64).exp();
    assert!((v - exact).abs() < 1e-7, "recorded c.v = {v} at 7 ms, expected {exact}");
}

#[test]
fn bounces_inside_steps_keep_their_analytical_times_and_a_new_restitution_applies_from_its_change() {
    let model = compile(BALL);
    let (g, h0): (f64, f64) = (9.81, 1.0);
    let v1 = (2.0 * g * h0).sqrt();
    let t1 = (2.0 * h0 / g).sqrt();
    let t2 = t1 + 2.0 * 0.8 * v1 / g;
    let t3 = t2 + 2.0 * 0.5 * 0.8 * v1 / g;
    for solver in ["ida", "dopri5"] {
        let options = SimOptions {
            solver: Some(solver.parse().unwrap_or_else(|e: String| panic!("{e}"))),
            ..SimOptions::default()
        };
        let mut sim = started(&model, &options);
        assert!(sim.is_tunable("e"));
        let mut t: f64 = 0.0;
        // With e = 0.5 the bounces pile up at 1.897 s (E0712): the steps end before.
        while t < 1.7 - 1e-12 {
            t = (t + 0.013).min(1.7);
            advance(&mut sim, t);
            if (t - 0.52).abs() < 0.0065 {
                sim.set("e", 0.5).unwrap_or_else(|e| panic!("{}", e.render()));
            }
        }
        let result = sim.result();
        let v = result.column("v").expect("v is recorded");
        let seen: Vec<(f64, f64, f64)> = (1..result.time.len())
            .filter(|&k| result.time[k] == result.time[k - 1] && v[k - 1] < 0.0 && v[k] > 0.0)
            .map(|k| (result.time[k], v[k - 1], v[k]))
            .collect();
        assert_eq!(seen.len(), 3, "{solver}: bounces {seen:?}");
        for ((t, before, after), (exact, e)) in seen.iter().zip([(t1, 0.8), (t2, 0.5), (t3, 0.5)]) {
            assert!((t - exact).abs() < 1e-8, "{solver}: bounce at {t}, expected {exact}");
            assert!(
                (after + e * before).abs() < 1e-8,
                "{solver}: v {before} -> {after} at {t}, e = {e}"
            );
        }
    }
}

#[test]
fn a_clock_ticks_inside_steps_that_do_not_divide_its_period() {
    let model = compile(PID);
    let mut sim = started(&model, &SimOptions::default());
    let mut t: f64 = 0.0;
    while t < 20e-3 - 1e-12 {
        t = (t + 0.37e-3).min(20e-3);
        advance(&mut sim, t);
    }
    check_pid(&sim.result(), "stepped", 1e-7);
}

#[test]
fn parameters_that_act_at_the_start_and_steps_back_in_time_are_refused() {
    let model = compile(PID);
    let mut sim = started(&model, &SimOptions::default());
    advance(&mut sim, 1e-3);
    assert!(!sim.is_tunable("pid.Ts"));
    let e = sim
        .set("pid.Ts", 1e-3)
        .expect_err("a clock's period cannot change in a run");
    assert_eq!(e.codes(), ["E0720"]);
    assert!(
        e.render().contains("`pid.Ts` cannot change during a run"),
        "{}",
        e.render()
    );
    let e = sim.advance_to(0.5e-3).expect_err("no step back in time");
    assert_eq!(e.codes(), ["E0701"]);
    let e = sim.advance_to(30e-3).expect_err("no step past the stop time");
    assert_eq!(e.codes(), ["E0701"]);
    // The refusals left the run where it was.
    advance(&mut sim, 20e-3);
    check_pid(&sim.result(), "after refusals", 1e-7);
}

/// The value, or a panic with the rendered error.
fn ok<T>(result: Result<T, ehac::Error>) -> T {
    result.unwrap_or_else(|e| panic!("{}", e.render()))
}

/// Integrates a run from `Model::exchange` to `stop` with classical Runge–Kutta
/// steps of `h`, stopping at its time events and handling its state events as
/// an FMI importer does: an event where a zero-crossing function changes sign
/// within a step, located by bisection.
fn integrate_as_importer(sim: &mut Simulation, stop: f64, h: f64) {
    let (_, mut next) = ok(sim.event());
    let mut t = sim.time();
    while t < stop - 1e-15 {
        let end = next.map_or(stop, |te| te.min(stop)).min(t + h);
        let x0 = ok(sim.continuous_states());
        let g0 = ok(sim.event_indicators());
        let step = |sim: &mut Simulation, dt: f64| -> Vec<f64> {
            let f = |sim: &mut Simulation, s: f64, x: &[f64]| {
                ok(sim.set_continuous(Some(t + s), Some(x)));
                ok(sim.derivatives())
            };
            let k1 = f(sim, 0.0, &x0);
            let x1: Vec<f64> = x0.iter().zip(&k1).map(|(x, k)| x + 0.5 * dt * k).collect();
            let k2 = f(sim, 0.5 * dt, &x1);
            let x2: Vec<f64> = x0.iter().zip(&k2).map(|(x, k)| x + 0.5 * dt * k).collect();
            let k3 = f(sim, 0.5 * dt, &x2);
            let x3: Vec<f64> = x0.iter().zip(&k3).map(|(x, k)| x + dt * k).collect();
            let k4 = f(sim, dt, &x3);
            let x: Vec<f64> = (0..x0.len())
                .map(|i| x0[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
                .collect();
            ok(sim.set_continuous(Some(t + dt), Some(&x)));
            x
        };
        step(sim, end - t);
        let crossed = |g: &[f64]| g.iter().zip(&g0).any(|(a, b)| a * b < 0.0);
        let mut reached = end;
        if crossed(&ok(sim.event_indicators())) {
            // The crossing's time, to a rounding: the right end of the bracket.
            let (mut lo, mut hi) = (0.0, end - t);
            while hi - lo > 1e-14 * t.abs().max(1.0) {
                let mid = 0.5 * (lo + hi);
                step(sim, mid);
                if crossed(&ok(sim.event_indicators())) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            step(sim, hi);
            reached = t + hi;
        }
        t = reached;
        ok(sim.completed_step());
        next = ok(sim.event()).1;
    }
}

#[test]
fn an_importer_integrating_the_states_meets_the_time_events_and_the_bounces() {
    let model = compile(RC);
    let mut sim = model
        .exchange(&SimOptions::default())
        .unwrap_or_else(|e| panic!("{}", e.render()));
    integrate_as_importer(&mut sim, 6e-3, 2e-6);
    let exact = 5.0 * (1.0 - (-5.0f64).exp());
    let v = sim.value("c.v").expect("c.v is an output");
    assert!((v - exact).abs() < 1e-8, "c.v = {v}, expected {exact}");

    let model = compile(BALL);
    let mut sim = model
        .exchange(&SimOptions::default())
        .unwrap_or_else(|e| panic!("{}", e.render()));
    let (g, v1): (f64, f64) = (9.81, (2.0f64 * 9.81).sqrt());
    let t1 = (2.0 / g).sqrt();
    // Just after the second bounce: rising at 0.64 v1, less what gravity took since.
    let t2 = t1 + 2.0 * 0.8 * v1 / g;
    integrate_as_importer(&mut sim, t2 + 0.01, 1e-3);
    let v = sim.value("v").expect("v is an output");
    let exact = 0.64 * v1 - g * 0.01;
    assert!(
        (v - exact).abs() < 1e-6,
        "v = {v} after the second bounce, expected {exact}"
    );
    // A run with a solver of its own takes no states from outside.
    let mut own = started(&model, &SimOptions::default());
    assert_eq!(own.continuous_states().err().map(|e| e.codes()), Some(vec!["E0701"]));
}
