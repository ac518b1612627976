//! User functions: typed inputs and outputs checked at every call, algorithms
//! with `if`, `for`, `while` and `return` inlined into the equations (so the
//! Jacobian differentiates them), several outputs, and the errors.

use ehac_tests::{compile, compile_error, max_error, simulate};

const DIODE: &str = "function diode \"Shockley's law, continued linearly above 40 thermal voltages\"
  input v: Voltage
  input Is: Current
  input Vt: Voltage
  output i: Current
  variable x: Real
algorithm
  x := v / Vt
  if x > 40 then
    i := Is * exp(40) * (1 + x - 40)
    return
  end
  i := Is * (exp(x) - 1)
end
";

/// The diode law as the test computes it.
fn diode(v: f64) -> f64 {
    let x = v / 0.025;
    if x > 40.0 {
        1e-9 * 40f64.exp() * (1.0 + x - 40.0)
    } else {
        1e-9 * (x.exp() - 1.0)
    }
}

#[test]
fn a_function_inside_a_component_solves_an_implicit_circuit() {
    // A ramp source through 1 kOhm into two such diodes in series: the diode
    // voltage solves 2 v_d + R i(v_d) = V(t), an implicit equation Newton solves
    // with the derivative of the inlined body.
    let text = format!(
        "{DIODE}
component Diode
  extends OnePort
  parameter Is: Current = 1 nA
equations
  i = diode(v, Is, 25 mV)
end

component RampSource
  extends OnePort
equations
  v = 2 V * time / 1 s
end

model Clamp
  src = RampSource()
  r = Resistor(R = 1 kOhm)
  d1 = Diode()
  d2 = Diode()
  gnd = Ground()
connections
  connect(src.p, r.p)
  connect(r.n, d1.p)
  connect(d1.n, d2.p)
  connect(d2.n, src.n, gnd.p)
experiment
  stop = 1 s, interval = 0.05 s, tolerance = 1e-9
end
"
    );
    let r = simulate(&compile(&text));
    let solve = |source: f64| {
        let (mut lo, mut hi) = (0.0, source.max(0.0) / 2.0);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if 2.0 * mid + 1e3 * diode(mid) > source {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        lo
    };
    let (e, t) = max_error(&r, "d1.v", 1.0, |t| solve(2.0 * t));
    assert!(e < 1e-7, "d1.v off by {e} V at {t}");
    let (e, t) = max_error(&r, "d2.i", 1e-3, |t| diode(solve(2.0 * t)));
    assert!(e < 1e-6, "d2.i off by {e} mA at {t}");
}

#[test]
fn several_outputs_loops_and_nested_calls() {
    let text = "function powers
  input x: Real
  input n: Real
  output sum: Real
  output last: Real
algorithm
  sum := 0
  last := 1
  for k in 1:n loop
    last := last * x
    sum := sum + last
  end
end

function cube
  input x: Real
  output y: Real
  variable s: Real
algorithm
  y := powers(x, 3) - powers(x, 2)
end

model T
  variable x: Real(start = 0, fixed = true)
  variable s: Real
  variable p: Real
  variable c: Real
equations
  der(x) = 1 1/s
  (s, p) = powers(x, 4)
  c = cube(x)
experiment
  stop = 2 s, interval = 0.1 s, tolerance = 1e-10
end
";
    let r = simulate(&compile(text));
    let (e, _) = max_error(&r, "s", 1.0, |t| t + t * t + t.powi(3) + t.powi(4));
    assert!(e < 1e-8, "s off by {e}");
    let (e, _) = max_error(&r, "p", 1.0, |t| t.powi(4));
    assert!(e < 1e-8, "p off by {e}");
    let (e, _) = max_error(&r, "c", 1.0, |t| t.powi(3));
    assert!(e < 1e-8, "c off by {e}");
}

const NEWTON: &str = "function root \"the square root by Newton's method\"
  input a: Real
  output r: Real
  variable last: Real
algorithm
  r := max(a, 1)
  last := 0
  while abs(r - last) > 1e-15 * r loop
    last := r
    r := 0.5 * (r + a / r)
  end
end
";

#[test]
fn a_while_loop_runs_until_its_condition_fails_and_its_derivative_is_the_paths() {
    // y = root(x) solved for x: der(y) = 1 / (2 root(x)) ... here x = y^2 given y.
    let text = format!(
        "{NEWTON}
model T
  variable y: Real(start = 1, fixed = true)
  variable x: Real(start = 1)
  variable q: Real
equations
  der(y) = 1 1/s
  root(x) = y
  q = root(2 + time / 1 s)
experiment
  stop = 2 s, interval = 0.1 s, tolerance = 1e-10
end
"
    );
    let r = simulate(&compile(&text));
    let (e, _) = max_error(&r, "q", 1.0, |t| (2.0 + t).sqrt());
    assert!(e < 1e-14, "q off by {e}");
    // x solves root(x) = 1 + t through the Jacobian of the unrolled iterations.
    let (e, t) = max_error(&r, "x", 1.0, |t| (1.0 + t).powi(2));
    assert!(e < 1e-7, "x off by {e} at {t}");
}

#[test]
fn a_while_loop_that_needs_more_iterations_than_unrolled_stops_the_run() {
    let text = "function halvings
  input a: Real
  output n: Real
  variable r: Real
algorithm
  r := a
  n := 0
  while r > 1 loop
    r := r / 2
    n := n + 1
  end
end

model T
  variable x: Real(start = 1, fixed = true)
  variable n: Real
equations
  der(x) = x * 1 1/s
  n = halvings(2^(x * 20))
experiment
  stop = 5 s, interval = 0.1 s
end
";
    let m = compile(text);
    let e = m
        .simulate(&Default::default())
        .expect_err("n is NaN beyond 64 halvings");
    assert!(
        e.codes().iter().any(|c| ["E0714", "E0703"].contains(c)),
        "{}",
        e.render()
    );
    let partial = e.partial.expect("rows before");
    // Up to 64 halvings the count is exact: ceil(20 x) with x = e^t.
    for (&t, &n) in partial.time.iter().zip(&partial.column("n").unwrap()) {
        assert_eq!(n, (20.0 * t.exp()).ceil(), "at {t}");
    }
}

#[test]
fn function_errors() {
    let model = |functions: &str, equation: &str| {
        format!("{functions}\nmodel T\n  variable y: Real\n  variable v: Voltage\nequations\n  v = 1 V\n  {equation}\nend\n")
    };
    let simple = "function f\n  input a: Real\n  output b: Real\nalgorithm\n  b := 2 * a\nend\n";
    let cases = [
        (
            "function f\n  input a: Real\n  output b: Real\nalgorithm\n  b := f(a)\nend\n".to_string(),
            "y = f(1)",
            "E0224",
            "`f` calls itself",
        ),
        (simple.to_string(), "y = f(v)", "E0301", "unit mismatch"),
        (simple.to_string(), "y = f(1, 2)", "E0215", "`f` takes 1 argument, found 2"),
        (simple.to_string(), "y = g(1)", "E0217", "did you mean `f`?"),
        (simple.to_string(), "(y, v) = f(1)", "E0215", "`f` has 1 output, the equation names 2"),
        (
            "function f\n  input a: Real\n  output b: Real\nalgorithm\n  a := 1\nend\n".to_string(),
            "y = f(1)",
            "E0225",
            "`a` is an input and cannot be assigned",
        ),
        (
            "function f\n  input a: Real\n  output b: Real\n  output c: Real\nalgorithm\n  b := a\nend\n".to_string(),
            "y = f(1)",
            "E0225",
            "output `c` of `f` is never assigned",
        ),
        (
            "function f\n  input a: Real\n  output b: Real\nalgorithm\n  b := a * y\nend\n".to_string(),
            "y = f(1)",
            "E0225",
            "unknown name `y` in function `f`",
        ),
        (
            "function f\n  input a: Real\n  output b: Real\nalgorithm\n  b := der(a)\nend\n".to_string(),
            "y = f(1)",
            "E0223",
            "`der` cannot be used inside function `f`",
        ),
        (
            "function f\n  input a: Real\n  output b: Real\nalgorithm\n  b := 0\n  for k in 1:a loop\n    b := b + k\n  end\nend\n".to_string(),
            "y = f(time / 1 s)",
            "E0226",
            "the bounds of a `for` loop must be constant where the function is called",
        ),
        (
            "function f\n  input a: Real\n  output b: Real\nalgorithm\n  b := a\n  while true loop\n    b := b + 1\n  end\nend\n".to_string(),
            "y = f(1)",
            "E0226",
            "runs more than 64 times",
        ),
        (
            "function f\n  input a: Voltage\n  output b: Real\nalgorithm\n  b := a\nend\n".to_string(),
            "y = f(v)",
            "E0301",
            "the two sides of this assignment",
        ),
    ];
    for (functions, equation, code, message) in cases {
        let e = compile_error(&model(&functions, equation));
        assert_eq!(e.codes()[0], code, "{}", e.render());
        assert!(e.render().contains(message), "{}", e.render());
    }
}

#[test]
fn comparisons_inside_functions_make_no_events() {
    let text = format!(
        "{DIODE}
model T
  variable i: Current
equations
  i = diode(2 V * time / 1 s, 1 nA, 25 mV)
experiment
  stop = 1 s, interval = 0.1 s
end
"
    );
    let r = simulate(&compile(&text));
    assert_eq!(r.events, 0);
    let (e, _) = max_error(&r, "i", 1.0, |t| diode(2.0 * t));
    assert!(e < 1e-9);
}

#[test]
fn the_library_functions_against_their_formulas() {
    // x sweeps from -2 to 2.
    let text = "model T
  variable x: Real(start = -2, fixed = true)
  variable lim: Real
  variable dz: Real
  variable line: Real
  variable step: Real
  variable volts: Voltage
equations
  der(x) = 4 1/s
  lim = limit(x, -1, 1, 0.2)
  dz = deadZone(x, -0.5, 0.5)
  line = interpolate(x, 0, 1, 2, 5)
  step = smoothStep(x, -1, 1)
  volts = limit(x * 1 V, -1 V, 1 V, 0.2 V)
experiment
  stop = 1 s, interval = 0.01 s, tolerance = 1e-10
end
";
    let r = simulate(&compile(text));
    let limit = |u: f64| {
        let (lo, hi, w) = (-1.0, 1.0, 0.2);
        if u > hi + w {
            hi
        } else if u > hi - w {
            u - (u - hi + w).powi(2) / (4.0 * w)
        } else if u < lo - w {
            lo
        } else if u < lo + w {
            u + (lo + w - u).powi(2) / (4.0 * w)
        } else {
            u
        }
    };
    let x = |t: f64| 4.0 * t - 2.0;
    let smooth = |t: f64| {
        let s = ((x(t) + 1.0) / 2.0).clamp(0.0, 1.0);
        s * s * (3.0 - 2.0 * s)
    };
    let dead = |t: f64| {
        let u = x(t);
        if u > 0.5 {
            u - 0.5
        } else if u < -0.5 {
            u + 0.5
        } else {
            0.0
        }
    };
    let checks: [(&str, &dyn Fn(f64) -> f64); 5] = [
        ("lim", &|t| limit(x(t))),
        ("dz", &dead),
        ("line", &|t| 1.0 + 2.0 * x(t)),
        ("step", &smooth),
        ("volts", &|t| limit(x(t))),
    ];
    for (name, exact) in checks {
        let (e, t) = max_error(&r, name, 1.0, exact);
        assert!(e < 1e-8, "{name} off by {e} at {t}");
    }
    // The smooth limit has a continuous slope: its steepest change between
    // rows is the ramp's own.
    let lim = r.column("lim").unwrap();
    let worst = lim.windows(2).map(|w| (w[1] - w[0]).abs()).fold(0.0, f64::max);
    assert!(worst <= 0.04 + 1e-9, "{worst}");
    let e = compile_error(&text.replace("limit(x * 1 V, -1 V, 1 V, 0.2 V)", "limit(x * 1 V, -1 V, 1 A, 0.2 V)"));
    assert_eq!(e.codes()[0], "E0301", "{}", e.render());
}

#[test]
fn the_rectifier_example_follows_its_diode_law() {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/rectifier.eham");
    let m = ehac::Model::compile_file(&path, &Default::default()).unwrap_or_else(|e| panic!("{}", e.render()));
    let r = simulate(&m);
    // Where a diode conducts, its drop is the law's inverse at its current,
    // v = nVt ln(1 + i / Is), to a millivolt (rows between steps are
    // interpolated, each unknown on its own).
    for d in ["d1", "d2", "d3", "d4"] {
        let (v, i) = (
            r.column(&format!("{d}.v")).unwrap(),
            r.column(&format!("{d}.i")).unwrap(),
        );
        let mut conducting = 0;
        for (v, i) in v.iter().zip(&i).filter(|(_, &i)| i > 1e-3) {
            let drop = 0.04 * (1.0 + (i - 1e-8 * v) / 1e-9).ln();
            assert!((v - drop).abs() < 1e-3, "{d}: {v} V at {i} A, the law says {drop} V");
            conducting += 1;
        }
        assert!(conducting > 50, "{d} conducts in {conducting} rows");
    }
    // In the steady state the capacitor peaks at the source's 10 V less two
    // diode drops, each nVt ln(i / Is) at a few mA: between 0.55 V and 0.75 V.
    let late: Vec<f64> = r
        .time
        .iter()
        .zip(r.column("c.v").unwrap())
        .filter(|(&t, _)| t > 0.06)
        .map(|(_, v)| v)
        .collect();
    let peak = late.iter().copied().fold(f64::MIN, f64::max);
    assert!((10.0 - 2.0 * 0.75..10.0 - 2.0 * 0.55).contains(&peak), "peak {peak} V");
    // Between peaks the load discharges it: the ripple is about the drop of
    // an RC discharge over a half period, 8.7 V * 10 ms / 0.1 s.
    let trough = late.iter().copied().fold(f64::MAX, f64::min);
    assert!((0.4..0.9).contains(&(peak - trough)), "ripple {} V", peak - trough);
}
