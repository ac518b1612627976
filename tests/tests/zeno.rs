//! Event accumulation (Zeno behaviour) is found per `when` branch, at any
//! restitution and tolerance, and finite sequences of ever closer events that a
//! model ends itself, or whose intervals shrink slowly, run to the end.

use ehac::SimOptions;
use ehac_tests::{compile, simulate};

const BALL: &str = r#"
model Ball
  parameter e: Real = 0.8
  variable h: Length(start = 1 m)
  variable v: Velocity(start = 0 m/s)
  discrete variable apexes: Real(start = 0)
equations
  der(h) = v
  der(v) = -9.81 m/s^2
  when h < 0 m then
    reinit(v, -e * pre(v))
  end
  when v < 0 m/s then
    apexes = pre(apexes) + 1
  end
experiment
  stop = 20 s
end
"#;

#[test]
fn a_bouncing_ball_stops_at_its_accumulation_point_at_any_restitution_and_tolerance() {
    // t_inf = t1 (1 + 2 e / (1 - e)) with t1 = sqrt(2 h0 / g); a second `when`
    // firing between the impacts (the apexes) must not hide the accumulation.
    let t1 = (2.0f64 / 9.81).sqrt();
    for e in [0.1, 0.3, 0.5, 0.8, 0.95] {
        let model = compile(&BALL.replace("e: Real = 0.8", &format!("e: Real = {e}")));
        for tolerance in [1e-3, 1e-6, 1e-9] {
            let options = SimOptions {
                tolerance: Some(tolerance),
                ..SimOptions::default()
            };
            let err = match model.simulate(&options) {
                Ok(r) => panic!(
                    "e = {e}, tolerance {tolerance}: ran to the end, h = {:?}",
                    r.final_value("h")
                ),
                Err(err) => err,
            };
            let text = err.render();
            assert_eq!(err.codes(), ["E0712"], "e = {e}, tolerance {tolerance}\n{text}");
            // The impacts and the apexes between them both accumulate.
            assert!(
                text.contains("when h < 0 m") || text.contains("when v < 0 m/s"),
                "no `when` is named:\n{text}"
            );
            let t_inf = t1 * (1.0 + 2.0 * e / (1.0 - e));
            let partial = err.partial.as_deref().expect("the rows before the accumulation point");
            let last = partial.time.last().copied().unwrap_or_default();
            assert!(
                last < t_inf + 1e-6 && last > t_inf - 1e-3,
                "e = {e}, tolerance {tolerance}: last row at {last}, accumulation at {t_inf}"
            );
            let h_min = partial
                .column("h")
                .unwrap_or_default()
                .into_iter()
                .fold(f64::INFINITY, f64::min);
            assert!(
                h_min > -1e-6,
                "e = {e}, tolerance {tolerance}: the ball fell through the floor to h = {h_min}"
            );
        }
    }
}

#[test]
fn a_reinit_onto_a_boundary_the_state_keeps_crossing_is_an_error() {
    // x falls at 1/s and is put back to 0 when it goes below: x < 0 again at once,
    // the `when` cannot fire again, and x would fall on unchecked.
    let err = match compile(
        r#"
model Q1
  variable x: Real(start = 0.5)
  discrete variable n: Real(start = 0)
equations
  der(x) = -1 / 1 s
  when x < 0 then
    reinit(x, 0)
    n = pre(n) + 1
  end
experiment
  stop = 1 s, interval = 0.25 s
end
"#,
    )
    .simulate(&SimOptions::default())
    {
        Ok(r) => panic!("ran to the end with x = {:?}", r.final_value("x")),
        Err(err) => err,
    };
    let text = err.render();
    assert_eq!(err.codes(), ["E0712"], "{text}");
    assert!(text.contains("when x < 0"), "{text}");
    let partial = err.partial.as_deref().expect("the rows before t = 0.5 s");
    for (t, x) in partial.time.iter().zip(partial.column("x").unwrap_or_default()) {
        assert!((x - (0.5 - t).max(0.0)).abs() < 1e-6, "x({t}) = {x}");
    }
}

#[test]
fn a_ball_with_a_rest_threshold_comes_to_rest() {
    // Impacts until the rebound speed, sqrt(2 g h0) e^k, falls below 0.01 m/s:
    // k = 28 rebounds and the 29th impact at rest, near t_inf = 4.0637 s.
    let r = simulate(&compile(
        r#"
model Ball
  parameter e: Real = 0.8
  variable h: Length(start = 1 m)
  variable v: Velocity(start = 0 m/s)
  discrete variable rest: Real(start = 0)
  discrete variable n: Real(start = 0)
equations
  der(h) = v
  der(v) = if rest > 0.5 then 0 m/s^2 else -9.81 m/s^2
  when h < 0 m then
    reinit(v, if -pre(v) < 0.01 m/s then 0 m/s else -e * pre(v))
    rest = if -pre(v) < 0.01 m/s then 1 else 0
    n = pre(n) + 1
  end
experiment
  stop = 5 s
end
"#,
    ));
    let v0 = (2.0f64 * 9.81).sqrt();
    let rebounds = (0..).take_while(|&k| v0 * 0.8f64.powi(k) >= 0.01).count();
    assert_eq!(r.final_value("n"), Some(rebounds as f64 + 1.0));
    assert_eq!(r.final_value("rest"), Some(1.0));
    let h = r.final_value("h").unwrap_or(f64::NAN);
    assert!(h.abs() < 1e-9, "h(5) = {h}");
}

#[test]
fn slowly_shrinking_intervals_between_events_are_not_an_accumulation() {
    // A shaft at w = 10 t: s = sin(phi) with phi = 5 t^2 crosses 0.5 upwards once
    // per turn, 319 times by phi(20 s) = 2000 rad.
    let shaft = simulate(&compile(
        r#"
model Z2
  variable phi: Real(start = 0)
  variable w: Real(start = 0)
  variable s: Real(start = 0)
  discrete variable n: Real(start = 0)
equations
  der(phi) = w / 1 s
  der(w) = 10 / 1 s
  der(s) = cos(phi) * w / 1 s
  when s > 0.5 then
    n = pre(n) + 1
  end
experiment
  stop = 20 s
end
"#,
    ));
    let turns = ((2000.0 - std::f64::consts::PI / 6.0) / (2.0 * std::f64::consts::PI)).floor() + 1.0;
    assert_eq!(turns, 319.0);
    assert_eq!(shaft.final_value("n"), Some(turns));
    // A 2 kHz sawtooth reset by a clock, against a threshold rising to 0.9 with
    // 5 ms: crossed once per period, 1000 times in 0.5 s.
    let sawtooth = simulate(&compile(
        r#"
model P1
  parameter P: Time = 0.5 ms
  parameter tau: Time = 5 ms
  variable c: Real(start = 0)
  variable d: Real
  discrete variable n: Real(start = 0)
equations
  der(c) = 1 / P
  d = 0.9 - 0.8 * exp(-time / tau)
  when sample(0 s, P) then
    reinit(c, 0)
  end
  when c > d then
    n = pre(n) + 1
  end
experiment
  stop = 0.5 s
end
"#,
    ));
    assert_eq!(sawtooth.final_value("n"), Some(1000.0));
}
