//! Hybrid behaviour: state events with `reinit`, sampled controllers, several
//! clocks, lookup tables, seeded noise and chattering detection.

use ehac_tests::sampled_pid::{check_pid, PID};
use ehac_tests::{compile, simulate, BALL};

/// Times at which two consecutive output rows share a time stamp: the events.
fn event_times(result: &ehac::SimResult) -> Vec<f64> {
    result.time.windows(2).filter(|w| w[0] == w[1]).map(|w| w[0]).collect()
}

#[test]
fn bouncing_ball_bounces_at_the_analytical_times() {
    let result = simulate(&compile(BALL));
    let (g, e, h0): (f64, f64, f64) = (9.81, 0.8, 1.0);
    // First impact after falling h0; then flights of 2 v_k / g with v_k = e^k v_1.
    let v1 = (2.0 * g * h0).sqrt();
    let mut expected = vec![(2.0 * h0 / g).sqrt()];
    for k in 1..6 {
        let last = expected[k - 1];
        expected.push(last + 2.0 * e.powi(k as i32) * v1 / g);
    }
    let expected: Vec<f64> = expected.into_iter().filter(|&t| t < 3.0).collect();
    let seen = event_times(&result);
    assert_eq!(seen.len(), expected.len(), "bounces at {seen:?}, expected {expected:?}");
    for (s, x) in seen.iter().zip(&expected) {
        assert!((s - x).abs() < 1e-8, "bounce at {s}, expected {x}");
    }
    // Each bounce reverses and scales the velocity.
    let v = result.column("v").unwrap_or_default();
    let k = result.time.iter().position(|&t| t == seen[0]).unwrap_or_default();
    assert!(
        (v[k + 1] + e * v[k]).abs() < 1e-9,
        "v before {} after {}",
        v[k],
        v[k + 1]
    );
}

#[test]
fn discrete_pid_output_equals_the_hand_computed_recursion() {
    let model = compile(PID);
    check_pid(&simulate(&model), "IDA", 1e-7);
}

const CLOCKS: &str = r#"
model TwoClocks "a 2 kHz and a 16 kHz counter"
  discrete variable slow: Real(start = 0)
  discrete variable fast: Real(start = 0)
  discrete variable fastAtSlow: Real(start = 0)
  variable x: Real(start = 0)
equations
  der(x) = 1
  when sample(0, 0.5 ms) then
    slow = pre(slow) + 1
    fastAtSlow = fast
  end
  when sample(0, 62.5 us) then
    fast = pre(fast) + 1
  end
experiment
  stop = 10 ms, tolerance = 1e-8, interval = 1 ms
end
"#;

#[test]
fn two_clocks_tick_at_their_own_instants() {
    let result = simulate(&compile(CLOCKS));
    // Ticks at 0, Ts, 2 Ts, ... up to and including 10 ms.
    assert_eq!(result.final_value("slow"), Some(21.0));
    assert_eq!(result.final_value("fast"), Some(161.0));
    // Events are exactly at multiples of 62.5 us (the 2 kHz ones coincide with them).
    let events = event_times(&result);
    assert_eq!(events.len(), 160, "one event per fast tick after the start");
    for (k, t) in events.iter().enumerate() {
        assert!((t - (k + 1) as f64 * 62.5e-6).abs() < 1e-15, "event {k} at {t}");
    }
    // The slow clock saw the fast counter of the same instant or the one before it,
    // depending on order: at 10 ms fast counted 161 and slow ran after it.
    let seen = result.final_value("fastAtSlow").unwrap_or_default();
    assert!(seen == 160.0 || seen == 161.0, "slow clock read fast = {seen}");
}

#[test]
fn akima_table_in_a_model_matches_known_values() {
    let model = compile(
        r#"
model Lookup
  table sq([1]) -> [1] = akima [0, 0; 1, 1; 2, 4; 3, 9; 4, 16]
  table flat([s]) -> [1] = akima [0, 0; 1, 0; 2, 0; 3, 1; 4, 1; 5, 1]
  variable a: Real
  variable b: Real
equations
  a = sq(2)
  b = flat(time + 2.25 s)
experiment
  stop = 1 s, interval = 0.25 s
end
"#,
    );
    let result = simulate(&model);
    // At a node the table returns the node's value.
    assert_eq!(result.final_value("a"), Some(4.0));
    // Between two flat-sloped nodes Akima is the cubic 3t^2 - 2t^3 (t = 0.25 at time 0).
    let b0 = result.value_at("b", 0.0).unwrap_or_default();
    assert!((b0 - (3.0 * 0.0625 - 2.0 * 0.015625)).abs() < 1e-12, "b(0) = {b0}");
    assert!((result.value_at("b", 0.25).unwrap_or_default() - 0.5).abs() < 1e-12);
}

const NOISE: &str = r#"
model Noisy
  n = NoiseSource(sigma = 0.5, Ts = 1 ms, seed = 7)
  variable x: [s](start = 0 s)
equations
  der(x) = n.y
experiment
  stop = 2 s, tolerance = 1e-6, interval = 1 ms
end
"#;

#[test]
fn seeded_noise_is_reproducible_and_has_its_standard_deviation() {
    let mut model = compile(NOISE);
    let a = simulate(&model).column("n.y").unwrap_or_default();
    let b = simulate(&model).column("n.y").unwrap_or_default();
    assert_eq!(a, b, "same seed, same sequence");
    model.set("n.seed", 8.0).unwrap_or_else(|e| panic!("{}", e.render()));
    let c = simulate(&model).column("n.y").unwrap_or_default();
    assert_ne!(a, c, "another seed, another sequence");
    // Held values, one per sample: statistics of 2000 draws.
    let samples: Vec<f64> = a.iter().skip(1).step_by(3).copied().collect();
    let mean = samples.iter().sum::<f64>() / samples.len() as f64;
    let std = (samples.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / samples.len() as f64).sqrt();
    assert!(mean.abs() < 0.05, "mean {mean}");
    assert!((std - 0.5).abs() < 0.05, "standard deviation {std}");
}

#[test]
fn chattering_is_reported_with_the_condition() {
    let model = compile(
        r#"
model Chatter "a sliding mode: no consistent state on either side of x = 0"
  variable x: Real(start = 1)
equations
  der(x) = if x > 0 then -1 else 1
experiment
  stop = 2 s
end
"#,
    );
    let err = model
        .simulate(&Default::default())
        .err()
        .expect("chattering must be an error");
    let text = err.render();
    assert!(text.contains("chattering"), "{text}");
    assert!(text.contains("test.eham:5:"), "the condition's line is named: {text}");
}
