//! The built-ins beyond plain functions: `assert`, `terminate`, `initial()`,
//! `der` of an expression, `sign` with events, the integer functions (`floor`,
//! `ceil`, `div`, `mod`, `rem`) held between events, and doc strings on
//! equations, against analytical values.

use ehac::{CompileOptions, SimOptions};
use ehac_tests::{compile, compile_error, max_error, simulate, simulate_with};

/// A unit ramp `x = t` from 0 to `stop`, with `extra` declarations and equations.
fn ramp(declarations: &str, equations: &str, stop: f64) -> String {
    format!(
        "model T\n  variable x: Real(start = 0, fixed = true)\n{declarations}\nequations\n  der(x) = 1 1/s\n{equations}\nexperiment\n  stop = {stop} s, interval = 0.05 s, tolerance = 1e-8\nend\n"
    )
}

#[test]
fn a_failed_assert_stops_the_run_with_its_message_time_and_the_rows_so_far() {
    let m = compile(&ramp("", "  assert(x < 0.75, \"x must stay below 0.75\")", 1.0));
    let e = m
        .simulate(&SimOptions::default())
        .expect_err("the assertion fails at t = 0.75 s");
    assert_eq!(e.codes(), ["E0721"]);
    let text = e.render();
    assert!(text.contains("x must stay below 0.75"), "{text}");
    assert!(text.contains("test.eham:6:3"), "{text}");
    // The time it first fails, located inside the step that saw it fail.
    let d = &e.diagnostics.0[0];
    let t: f64 = d.message["assertion failed at t = ".len()..]
        .split(' ')
        .next()
        .and_then(|t| t.parse().ok())
        .expect("a time in the message");
    assert!((t - 0.75).abs() < 1e-9, "failed at {t}");
    // The rows before the failure are kept, every one still satisfying it.
    let partial = e.partial.expect("rows recorded before the failure");
    let x = partial.column("x").expect("x");
    assert!(partial.time.last().is_some_and(|&last| (0.7..0.75).contains(&last)));
    assert!(x.iter().all(|&x| x < 0.75));
}

#[test]
fn an_assert_that_holds_changes_nothing_and_one_false_at_the_start_fails_there() {
    let plain = simulate(&compile(&ramp("  variable y: Real", "  y = x^2", 1.0)));
    let checked = simulate(&compile(&ramp(
        "  variable y: Real",
        "  y = x^2\n  assert(y <= 1, \"y stays within 1\")",
        1.0,
    )));
    assert_eq!(plain.time, checked.time);
    assert_eq!(plain.rows, checked.rows);
    let e = compile(&ramp("", "  assert(x > 0, \"x must be positive\")", 1.0))
        .simulate(&SimOptions::default())
        .expect_err("false at the start");
    assert!(e.render().contains("assertion failed at t = 0 s: x must be positive"));
}

#[test]
fn terminate_ends_the_run_successfully_at_a_time_event_and_at_a_located_crossing() {
    // x = cos t, v = -sin t.
    let oscillator = |when: &str| {
        format!(
            "model T\n  variable x: Real(start = 1)\n  variable v: Real(start = 0)\nequations\n  der(x) = v * 1 1/s\n  der(v) = -x * 1 1/s\n  when {when} then\n    terminate(\"stopped\")\n  end\nexperiment\n  stop = 10 s, interval = 0.1 s, tolerance = 1e-9\nend\n"
        )
    };
    let r = simulate(&compile(&oscillator("time > 2 s")));
    let end = r.terminated.clone().expect("terminated");
    assert_eq!((end.time, end.message.as_str()), (2.0, "stopped"));
    assert_eq!(r.time.last(), Some(&2.0));
    assert!((r.final_value("x").unwrap() - 2f64.cos()).abs() < 1e-6);
    let r = simulate(&compile(&oscillator("x < 0")));
    let end = r.terminated.expect("terminated");
    assert!((end.time - std::f64::consts::FRAC_PI_2).abs() < 1e-6, "at {}", end.time);
    assert!((r.time.last().unwrap() - end.time).abs() < 1e-12);
    // Without a `terminate` nothing ends early.
    assert!(simulate(&compile(&ramp("", "", 1.0))).terminated.is_none());
}

#[test]
fn initial_is_true_during_initialization_and_fires_when_initial_once() {
    let text = ramp(
        "  variable z: Real\n  discrete variable k: Real(start = 0)\n  discrete variable seen: Real(start = 0)\n  discrete variable count: Real(start = 0)",
        "  z = if initial() then 5 else 7\n  when initial() then\n    k = 2 * x + 3\n    seen = z\n    count = pre(count) + 1\n  end",
        1.0,
    );
    let r = simulate(&compile(&text));
    // The branch read the initialized point, where `initial()` held: z was 5.
    assert!(r.column("seen").unwrap().iter().all(|&s| s == 5.0));
    assert!(r.column("k").unwrap().iter().all(|&k| k == 3.0));
    assert!(r.column("count").unwrap().iter().all(|&c| c == 1.0));
    // After the initial event it is false: every recorded row reads 7.
    assert!(r.column("z").unwrap().iter().all(|&z| z == 7.0));
    // The flag is the compiler's own variable, not a result column.
    assert!(!r.names.iter().any(|n| n.contains("initial")));
}

#[test]
fn der_of_an_expression_is_its_total_time_derivative() {
    // x = t: der(x^2 + sin(t)) = 2 t + cos t; der(k x) with a parameter k.
    let r = simulate(&compile(&ramp(
        "  parameter k: Real = 3\n  variable y: [1/s]\n  variable w: [1/s]",
        "  y = der(x^2 + sin(time / 1 s))\n  w = der(k * x)",
        2.0,
    )));
    let (e, t) = max_error(&r, "y", 1.0, |t| 2.0 * t + t.cos());
    assert!(e < 1e-6, "y off by {e} at {t}");
    let (e, _) = max_error(&r, "w", 1.0, |_| 3.0);
    assert!(e < 1e-9);
}

#[test]
fn der_of_an_expression_can_define_a_state() {
    // der(x + y) = -x with y = x: 2 der(x) = -x, x = exp(-t/2).
    let text = "model T\n  variable x: Real(start = 1, fixed = true)\n  variable y: Real\nequations\n  der(x + y) = -x * 1 1/s\n  y = x\nexperiment\n  stop = 2 s, tolerance = 1e-9\nend\n";
    let r = simulate(&compile(text));
    let (e, t) = max_error(&r, "x", 1.0, |t| (-t / 2.0).exp());
    assert!(e < 1e-6, "x off by {e} at {t}");
}

/// Rows at `t` (the before and after rows of an event), their values of `name`.
fn around(r: &ehac::SimResult, name: &str, t: f64, within: f64) -> Vec<f64> {
    let col = r.column(name).unwrap();
    r.time
        .iter()
        .zip(col)
        .filter(|(&s, _)| (s - t).abs() < within)
        .map(|(_, v)| v)
        .collect()
}

#[test]
fn mod_div_and_rem_hold_their_value_between_events_located_at_each_jump() {
    let r = simulate(&compile(&ramp(
        "  variable m: Real\n  variable d: Real\n  variable q: Real",
        "  m = mod(x, 0.3)\n  d = div(x - 0.5, 0.3)\n  q = rem(x - 0.5, 0.3)",
        1.0,
    )));
    // Modelica's definitions, between jumps.
    let t = &r.time;
    let (m, d, q) = (r.column("m").unwrap(), r.column("d").unwrap(), r.column("q").unwrap());
    for k in 0..t.len() {
        let near_jump = [0.3, 0.6, 0.9, 0.2, 0.8].iter().any(|j| (t[k] - j).abs() < 1e-6);
        if near_jump {
            continue;
        }
        let (x, y) = (t[k], t[k] - 0.5);
        let exact_d = (y / 0.3).trunc();
        assert!((m[k] - (x - (x / 0.3).floor() * 0.3)).abs() < 1e-7, "mod at {}", t[k]);
        assert_eq!(d[k], exact_d, "div at {}", t[k]);
        assert!((q[k] - (y - exact_d * 0.3)).abs() < 1e-7, "rem at {}", t[k]);
    }
    // Each jump is an event: a row before it and one after, at the same time.
    for (jump, before, after) in [(0.3, 0.3, 0.0), (0.6, 0.3, 0.0), (0.9, 0.3, 0.0)] {
        let rows = around(&r, "m", jump, 1e-7);
        assert_eq!(rows.len(), 2, "rows at {jump}: {rows:?}");
        assert!(
            (rows[0] - before).abs() < 1e-6 && (rows[1] - after).abs() < 1e-6,
            "{rows:?}"
        );
    }
    // div truncates toward zero: -1 up to t = 0.2, 0 to 0.8, then 1.
    assert_eq!(around(&r, "d", 0.2, 1e-7), [-1.0, 0.0]);
    assert_eq!(around(&r, "d", 0.8, 1e-7), [0.0, 1.0]);
}

#[test]
fn integer_functions_of_parameters_are_evaluated_directly() {
    let r = simulate(&compile(&ramp(
        "  parameter a: Real = -7\n  parameter b: Real = 3\n  variable m: Real\n  variable d: Real\n  variable q: Real\n  variable c: Real",
        "  m = mod(a, b)\n  d = div(a, b)\n  q = rem(a, b)\n  c = ceil(a / 2) + floor(a / 2)",
        0.1,
    )));
    // mod(-7, 3) = 2, div(-7, 3) = -2, rem(-7, 3) = -1, ceil(-3.5) + floor(-3.5) = -7.
    for (name, value) in [("m", 2.0), ("d", -2.0), ("q", -1.0), ("c", -7.0)] {
        assert_eq!(r.final_value(name), Some(value), "{name}");
    }
    assert_eq!(r.events, 0);
}

#[test]
fn sign_switches_at_a_located_crossing_and_abs_is_continuous_without_events() {
    let text = "model T\n  variable x: Real(start = 1)\n  variable v: Real(start = 0)\n  variable s: Real\n  variable a: Real\nequations\n  der(x) = v * 1 1/s\n  der(v) = -x * 1 1/s\n  s = sign(x)\n  a = abs(x)\nexperiment\n  stop = 3 s, interval = 0.1 s, tolerance = 1e-9\nend\n";
    let r = simulate(&compile(text));
    // One event, at x = cos t = 0: t = pi / 2, with sign 1 before and -1 after.
    assert_eq!(r.events, 1);
    let pi_2 = std::f64::consts::FRAC_PI_2;
    let k = r
        .time
        .iter()
        .position(|&t| (t - pi_2).abs() < 1e-6)
        .expect("a row at pi / 2");
    assert_eq!(r.time[k], r.time[k + 1]);
    let s = r.column("s").unwrap();
    assert_eq!((s[k], s[k + 1]), (1.0, -1.0));
    let (e, _) = max_error(&r, "a", 1.0, |t: f64| t.cos().abs());
    assert!(e < 1e-6);
    // Inside `noEvent` sign generates none.
    let r = simulate(&compile(&text.replace("sign(x)", "noEvent(sign(x))")));
    assert_eq!(r.events, 0);
}

#[test]
fn builtin_errors_name_the_argument() {
    let cases = [
        (
            "  variable y: Real",
            "  y = floor(x * 1 s)",
            "E0301",
            "`floor` needs a dimensionless argument",
        ),
        (
            "  variable y: [1/s]",
            "  y = der(der(x) * 1 s + x)",
            "E0216",
            "`der` of an expression that reads a derivative",
        ),
        (
            "  parameter p: Boolean = initial()",
            "",
            "E0207",
            "a parameter cannot depend on `initial()`",
        ),
        (
            "",
            "  assert(x, \"not a condition\")",
            "E0303",
            "an `assert` needs a condition",
        ),
        (
            "",
            "  terminate(\"too early\")",
            "E0101",
            "`terminate` is only allowed inside `when`",
        ),
        ("  variable y: Real", "  y = mod(x, 2 s)", "E0301", "unit mismatch"),
    ];
    for (declarations, equations, code, message) in cases {
        let e = compile_error(&ramp(declarations, equations, 1.0));
        assert_eq!(e.codes()[0], code, "{}", e.render());
        assert!(e.render().contains(message), "{}", e.render());
    }
}

#[test]
fn ehac_doc_lists_documented_equations() {
    let dir = std::env::temp_dir().join(format!("ehac-builtins-doc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("law.eham"),
        "component Law \"a documented law\"\n  variable u: Real\n  variable i: Real\nequations\n  u = 2 * i \"Ohm's law at 2 Ohm\"\n  i = 1\nend\n",
    )
    .unwrap();
    let options = CompileOptions {
        libraries: vec![dir.clone()],
        ..CompileOptions::default()
    };
    let doc = ehac::library_doc(&options, "Law").expect("doc");
    std::fs::remove_dir_all(&dir).ok();
    assert!(doc.contains("- equation `u = 2 * i` — Ohm's law at 2 Ohm"), "{doc}");
    assert!(!doc.contains("`i = 1`"), "{doc}");
    // Functions are listed with their signature.
    let doc = ehac::library_doc(&CompileOptions::default(), "limit").expect("doc");
    assert!(doc.contains("### `limit` (function)"), "{doc}");
    assert!(doc.contains("- input `u`: any unit"), "{doc}");
}

#[test]
fn hidden_values_are_recorded_when_named() {
    let m = compile(&ramp("  variable m: Real", "  m = mod(x, 0.3)", 0.5));
    let all = simulate(&m);
    assert_eq!(all.names, ["x", "m"]);
    let options = SimOptions {
        outputs: vec!["floor#1".into()],
        ..SimOptions::default()
    };
    let held = simulate_with(&m, &options);
    assert_eq!(held.final_value("floor#1"), Some(1.0));
}

/// Integer functions of a falling and a rising exponential, against their values
/// computed directly at every row: a crossing the root finder locates exactly on
/// an integer, and an argument that starts on one and falls (`7 e^-t` from 7, and
/// `2.5 (1 - e^-t)` from 0 through `ceil`), move the held value on, at tight and
/// loose tolerances alike.
#[test]
fn integer_functions_follow_arguments_that_start_or_land_on_an_integer() {
    let text = "model Exits
  variable x: Real(start = 1, fixed = true)
  variable f: Real
  variable i: Real
  variable c: Real
  variable d: Real
equations
  der(x) = -x / 1 s
  f = floor(2.5 * x)
  i = integer(7 * x)
  c = ceil(2.5 * (1 - x))
  d = div(-7 * x, 3)
experiment
  stop = 2 s, interval = 0.01 s
end
";
    for tolerance in [1e-4, 1e-6, 1e-9] {
        let options = SimOptions {
            tolerance: Some(tolerance),
            ..SimOptions::default()
        };
        let r = simulate_with(&compile(text), &options);
        let x = r.column("x").unwrap();
        for (name, exact) in [
            ("f", &(|x: f64| (2.5 * x).floor()) as &dyn Fn(f64) -> f64),
            ("i", &|x: f64| (7.0 * x).floor()),
            ("c", &|x: f64| (2.5 * (1.0 - x)).ceil()),
            ("d", &|x: f64| (-7.0 * x / 3.0).trunc()),
        ] {
            let v = r.column(name).unwrap();
            for k in 1..r.time.len() {
                // Rows at a jump (before and after it) may hold either value.
                if (exact(x[k]) - exact(x[k] * (1.0 + 1e-6))).abs() > 0.0 || r.time[k] == r.time[k - 1] {
                    continue;
                }
                assert_eq!(v[k], exact(x[k]), "{name} at t = {} (tolerance {tolerance})", r.time[k]);
            }
        }
    }
}
