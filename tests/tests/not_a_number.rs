//! Values that are not numbers stop the run with the variable, the equation and the
//! time (issue 14, §2), and the rows computed before come back as a partial result.

use ehac::SimOptions;
use ehac_tests::compile;

fn stopped(text: &str) -> ehac::Error {
    match compile(text).simulate(&SimOptions::default()) {
        Ok(r) => panic!("the run succeeded with {} rows, expected an error", r.time.len()),
        Err(e) => e,
    }
}

#[test]
fn sqrt_of_a_negative_value_stops_the_run_naming_the_variable_and_time() {
    let e = stopped(
        r#"
model M
  variable x: Real(start = 0)
  variable y: Real
equations
  der(x) = 1 / 1 s
  y = sqrt(1 - x)
experiment
  stop = 2 s, interval = 0.1 s
end
"#,
    );
    let text = e.render();
    assert_eq!(e.codes(), ["E0714"], "{text}");
    assert!(text.contains("`y` is NaN at t = 1.1 s"), "{text}");
    assert!(text.contains("test.eham:4:12"), "{text}");
    // The rows up to t = 1 s are kept, all of them numbers, and y = sqrt(1 - t).
    let partial = e.partial.as_deref().expect("the rows before the NaN");
    assert_eq!(partial.time.len(), 11);
    for (t, y) in partial.time.iter().zip(partial.column("y").unwrap_or_default()) {
        assert!((y - (1.0 - t).max(0.0).sqrt()).abs() < 1e-6, "y({t}) = {y}");
    }
}

#[test]
fn zero_divided_by_a_parameter_that_is_zero_is_not_folded_to_zero() {
    let e = stopped(
        r#"
model M
  parameter a: Real = 0
  variable x: Real(start = 0)
  variable y: Real
equations
  der(x) = 1 / 1 s
  y = 0 / a
end
"#,
    );
    assert_eq!(e.codes(), ["E0714"], "{}", e.render());
    assert!(e.render().contains("`y` is NaN at t = 0 s"), "{}", e.render());
    assert!(e.partial.is_none(), "no row is a number");
    // With a != 0 the same model runs, y = 0.
    let mut model = compile(
        r#"
model M
  parameter a: Real = 0
  variable x: Real(start = 0)
  variable y: Real
equations
  der(x) = 1 / 1 s
  y = 0 / a
end
"#,
    );
    model.set("a", 2.0).unwrap_or_else(|e| panic!("{}", e.render()));
    let r = model
        .simulate(&SimOptions::default())
        .unwrap_or_else(|e| panic!("{}", e.render()));
    assert_eq!(r.final_value("y"), Some(0.0));
}

#[test]
fn an_infinite_when_assignment_stops_the_run_at_the_when() {
    let e = stopped(
        r#"
model M
  parameter k: Real = 1
  variable h: Length
  discrete variable u: Real(start = 0)
equations
  h = time * 1 m/s
  when sample(0 s, 0.5 s) then
    u = pre(u) + k / (1 - h / 1 m)
  end
experiment
  stop = 2 s
end
"#,
    );
    let text = e.render();
    assert_eq!(e.codes(), ["E0713"], "{text}");
    assert!(text.contains("`u` becomes inf at t = 1 s"), "{text}");
    assert!(text.contains("test.eham:8:3"), "{text}");
    // u = 1 + 1/(1 - 0.5) = 3 after the tick at 0.5 s, kept in the partial rows.
    let partial = e.partial.as_deref().expect("the rows before t = 1 s");
    assert_eq!(partial.final_value("u"), Some(3.0));
    assert!(*partial.time.last().unwrap_or(&0.0) <= 1.0);
}

#[test]
fn a_residual_that_is_not_a_number_names_its_equation() {
    // x = (1 - t/2)^2 reaches 0 at t = 2 s; past it sqrt(x) has no value.
    let e = stopped(
        r#"
model M
  variable x: Real(start = 1)
equations
  der(x) = -sqrt(x) / 1 s
experiment
  stop = 4 s
end
"#,
    );
    let text = e.render();
    assert_eq!(e.codes(), ["E0703"], "{text}");
    assert!(text.contains("test.eham:5:3"), "{text}");
    assert!(text.contains("evaluates to NaN or infinity"), "{text}");
    let partial = e.partial.as_deref().expect("the rows before t = 2 s");
    for (t, x) in partial.time.iter().zip(partial.column("x").unwrap_or_default()) {
        let exact = (1.0 - t / 2.0).max(0.0).powi(2);
        assert!((x - exact).abs() < 1e-3, "x({t}) = {x}, exact {exact}");
    }
}

#[test]
fn the_first_equation_to_become_not_a_number_is_named() {
    // dp = 0.5 + sin t is negative from t = 7 pi / 6: sqrt(dp) in der(V) fails
    // there, after equations that stay finite.
    let e = stopped(
        r#"
model N7
  variable a: Real(start = 0)
  variable b: Real(start = 0)
  variable dp: Real(start = 0.5)
  variable V: Real(start = 0)
equations
  der(a) = 1 / 1 s
  der(b) = 2 / 1 s
  der(dp) = cos(time / 1 s) / 1 s
  der(V) = sqrt(dp) / 1 s
experiment
  stop = 10 s
end
"#,
    );
    let text = e.render();
    assert_eq!(e.codes(), ["E0703"], "{text}");
    assert!(
        text.contains("test.eham:11:3"),
        "the failing equation is not named:\n{text}"
    );
    let t_neg = 7.0 * std::f64::consts::PI / 6.0;
    let last = e
        .partial
        .as_deref()
        .and_then(|p| p.time.last().copied())
        .unwrap_or_default();
    assert!(
        last <= t_neg && last > t_neg - 0.1,
        "rows up to {last} s, dp < 0 from {t_neg} s"
    );
}
