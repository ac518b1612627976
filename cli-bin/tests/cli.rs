//! The `ehac` binary end to end: bad input gives a located, coded message and a
//! non-zero exit (never a panic); `run`, `check` and `flatten` succeed on the example;
//! `optimize` runs a small study and reports study-file errors with file:line:col.

use std::path::{Path, PathBuf};
use std::process::Command;

/// A fresh directory under the system temp dir, removed when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new(test: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("ehac-cli-{}-{test}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("cannot create {}: {e}", dir.display()));
        Scratch(dir)
    }

    fn write(&self, name: &str, text: &str) -> &Self {
        std::fs::write(self.0.join(name), text).unwrap_or_else(|e| panic!("cannot write {name}: {e}"));
        self
    }

    fn entries(&self) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(&self.0)
            .map(|d| {
                d.filter_map(|e| e.ok())
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .collect()
            })
            .unwrap_or_default();
        names.sort();
        names
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

struct Output {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

/// Runs `ehac` in `dir`, so messages name files relative to it (`bad.eham:5:12`).
fn ehac(dir: &Path, args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_ehac"))
        .args(args)
        .current_dir(dir)
        .env_remove("EHAC_LIBRARY_PATH")
        .output()
        .unwrap_or_else(|e| panic!("cannot run ehac: {e}"));
    Output {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

fn example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/rc.eham")
}

/// A failure, not a crash: non-zero exit code, the error code, no panic.
fn assert_failed(out: &Output, code: &str) {
    let all = format!(
        "exit code {:?}\n--- stdout\n{}--- stderr\n{}",
        out.code, out.stdout, out.stderr
    );
    assert!(
        matches!(out.code, Some(c) if c != 0),
        "expected a non-zero exit code:\n{all}"
    );
    assert!(
        out.stderr.contains(&format!("error[{code}]")),
        "expected error {code}:\n{all}"
    );
    assert!(
        !out.stderr.contains("panicked") && !out.stderr.contains("RUST_BACKTRACE"),
        "ehac panicked:\n{all}"
    );
}

/// `assert_failed`, and the message points into the source: `file:line:col` and
/// a caret line under that excerpt.
fn assert_located(out: &Output, code: &str, location: &str) {
    assert_failed(out, code);
    let Some(at) = out.stderr.find(location) else {
        panic!("expected the location `{location}` in:\n{}", out.stderr);
    };
    assert!(
        out.stderr[at..].lines().any(|l| l.contains('^')),
        "expected a caret line after `{location}`:\n{}",
        out.stderr
    );
}

fn check(test: &str, text: &str) -> Output {
    let dir = Scratch::new(test);
    dir.write("bad.eham", text);
    ehac(&dir.0, &["check", "bad.eham"])
}

#[test]
fn syntax_error() {
    let out = check(
        "syntax",
        "model Bad\n  r = Resistor(R = 1 kOhm)\n  gnd = Ground()\nequations\n  r.v = 2 * * 3\nend\n",
    );
    assert_located(&out, "E0101", "bad.eham:5:13");
    assert!(out.stderr.contains("`*`"), "{}", out.stderr);
}

#[test]
fn unknown_component() {
    let out = check(
        "component",
        "model Bad\n  r = Resistr(R = 1 kOhm)\n  gnd = Ground()\nconnections\n  connect(r.p, gnd.p)\nend\n",
    );
    assert_located(&out, "E0202", "bad.eham:2:7");
    assert!(
        out.stderr.contains("`Resistr`") && out.stderr.contains("Resistor"),
        "{}",
        out.stderr
    );
}

#[test]
fn a_component_containing_itself_is_an_error_not_a_stack_overflow() {
    let out = check(
        "cycle",
        "component A\n  b = B()\nend\ncomponent B\n  a = A()\nend\nmodel Bad\n  a = A()\nend\n",
    );
    assert_located(&out, "E0213", "bad.eham:5:7");
    assert!(
        out.stderr.contains("`A` contains an instance of itself"),
        "{}",
        out.stderr
    );
}

#[test]
fn a_component_extending_itself_is_an_error() {
    let out = check(
        "extends-cycle",
        "component A\n  extends B\nend\ncomponent B\n  extends A\nend\nmodel Bad\n  a = A()\nend\n",
    );
    assert_located(&out, "E0212", "bad.eham:5:11");
    assert!(out.stderr.contains("extends itself"), "{}", out.stderr);
}

#[test]
fn unknown_node() {
    let out = check(
        "node",
        "model Bad\n  r = Resistor(R = 1 kOhm)\n  gnd = Ground()\nconnections\n  connect(r.p, gnd.q)\n  connect(r.n, gnd.p)\nend\n",
    );
    assert_located(&out, "E0209", "bad.eham:5:16");
    assert!(out.stderr.contains("`gnd.q`"), "{}", out.stderr);
}

#[test]
fn unknown_variable() {
    let out = check(
        "variable",
        "model Bad\n  variable x: Voltage\nequations\n  x = y + 1 V\nend\n",
    );
    assert_located(&out, "E0201", "bad.eham:4:7");
    assert!(out.stderr.contains("`y`"), "{}", out.stderr);
}

#[test]
fn unit_mismatch_in_an_equation() {
    let out = check(
        "unit",
        "model Bad\n  variable x: Voltage\n  variable i: Current\nequations\n  x = 1 V\n  i = x + 1 A\nend\n",
    );
    assert_located(&out, "E0301", "bad.eham:6:7");
    assert!(out.stderr.contains('V') && out.stderr.contains('A'), "{}", out.stderr);
}

#[test]
fn over_determined_component() {
    let out = check(
        "over",
        "component Extra\n  extends OnePort\n  parameter R: Resistance = 1 Ohm\nequations\n  v = R * i\n  i = 1 A\nend\n\
         model Over\n  x = Extra()\n  r = Resistor(R = 1 kOhm)\n  gnd = Ground()\nconnections\n  connect(x.p, r.p)\n  connect(x.n, r.n, gnd.p)\nend\n",
    );
    assert_located(&out, "E0401", "bad.eham:9:3");
    assert!(out.stderr.contains("over-determined"), "{}", out.stderr);
    assert!(
        out.stderr.contains("`x` (Extra)"),
        "the message names the instance:\n{}",
        out.stderr
    );
}

#[test]
fn under_determined_component() {
    let out = check(
        "under",
        "component Half\n  node p, n: Electrical\n  variable v: Voltage\n  variable i: Current\nequations\n  v = p.v - n.v\n  i = p.i\nend\n\
         model Under\n  h = Half()\n  r = Resistor(R = 1 kOhm)\n  gnd = Ground()\nconnections\n  connect(h.p, r.p)\n  connect(h.n, r.n, gnd.p)\nend\n",
    );
    assert_located(&out, "E0401", "bad.eham:10:3");
    assert!(out.stderr.contains("under-determined"), "{}", out.stderr);
    assert!(
        out.stderr.contains("`h` (Half)"),
        "the message names the instance:\n{}",
        out.stderr
    );
}

#[test]
fn over_determined_by_two_grounds_names_the_instance() {
    // Balanced per component, but the grounds fix both pins of the source: its
    // equation `v = p.v - n.v` is left with nothing to solve for.
    let out = check(
        "grounds",
        "model Over\n  source = ConstantVoltage(V = 1 V)\n  r = Resistor(R = 1 kOhm)\n  gnd = Ground()\n  gnd2 = Ground()\n\
         connections\n  connect(source.p, r.p, gnd2.p)\n  connect(r.n, source.n, gnd.p)\nend\n",
    );
    assert_located(&out, "E0501", "std/Electrical/analog.eham:");
    assert!(
        out.stderr.contains("`source`"),
        "the message names the instance:\n{}",
        out.stderr
    );
}

#[test]
fn over_determined_by_parallel_sources_names_the_instances() {
    let out = check(
        "sources",
        "model Over\n  source = ConstantVoltage(V = 1 V)\n  src2 = ConstantVoltage(V = 2 V)\n  r = Resistor(R = 1 kOhm)\n  gnd = Ground()\n\
         connections\n  connect(source.p, r.p, src2.p)\n  connect(r.n, source.n, gnd.p, src2.n)\nend\n",
    );
    assert_located(&out, "E0502", "std/Electrical/analog.eham:");
    assert!(
        out.stderr.contains("`source`") && out.stderr.contains("`src2`"),
        "the message names the instances:\n{}",
        out.stderr
    );
}

#[test]
fn unreadable_file() {
    let dir = Scratch::new("unreadable");
    let out = ehac(&dir.0, &["run", "missing.eham"]);
    assert_failed(&out, "E0001");
    assert!(out.stderr.contains("missing.eham"), "{}", out.stderr);
    // A directory is not a model file either.
    std::fs::create_dir_all(dir.0.join("adir.eham")).unwrap_or_else(|e| panic!("{e}"));
    let out = ehac(&dir.0, &["check", "adir.eham"]);
    assert_failed(&out, "E0001");
    assert!(
        dir.entries().iter().all(|e| e == "adir.eham"),
        "nothing written: {:?}",
        dir.entries()
    );
}

#[test]
fn param_flag_without_equals() {
    let dir = Scratch::new("param-eq");
    let out = ehac(
        &dir.0,
        &[
            "run",
            &example().display().to_string(),
            "--param",
            "r.R",
            "--out",
            "rc.csv",
        ],
    );
    assert_failed(&out, "E0604");
    assert!(
        out.stderr.contains("r.R") && out.stderr.contains("NAME=VALUE"),
        "{}",
        out.stderr
    );
    assert!(dir.entries().is_empty(), "nothing written: {:?}", dir.entries());
}

#[test]
fn param_flag_unknown_parameter() {
    let dir = Scratch::new("param-unknown");
    let out = ehac(
        &dir.0,
        &[
            "run",
            &example().display().to_string(),
            "--param",
            "r.X=3",
            "--out",
            "rc.csv",
        ],
    );
    assert_failed(&out, "E0602");
    assert!(out.stderr.contains("`r.X`"), "{}", out.stderr);
    assert!(dir.entries().is_empty(), "nothing written: {:?}", dir.entries());
}

#[test]
fn param_flag_wrong_unit() {
    let dir = Scratch::new("param-unit");
    let out = ehac(
        &dir.0,
        &[
            "run",
            &example().display().to_string(),
            "--param",
            "r.R=3V",
            "--out",
            "rc.csv",
        ],
    );
    // Points at the declaration of the parameter, which says what unit it takes.
    assert_located(&out, "E0604", "analog.eham:");
    assert!(
        out.stderr.contains("`r.R`") && out.stderr.contains("Ohm"),
        "{}",
        out.stderr
    );
    assert!(dir.entries().is_empty(), "nothing written: {:?}", dir.entries());
}

#[test]
fn unwritable_output_is_an_error_not_a_panic() {
    let dir = Scratch::new("unwritable");
    let out = ehac(
        &dir.0,
        &["run", &example().display().to_string(), "--out", "no/such/dir/rc.csv"],
    );
    assert!(matches!(out.code, Some(c) if c != 0), "{}", out.stderr);
    assert!(out.stderr.contains("no/such/dir/rc.csv"), "{}", out.stderr);
    assert!(!out.stderr.contains("panicked"), "{}", out.stderr);
}

#[test]
fn run_writes_the_selected_columns() {
    let dir = Scratch::new("run");
    let out = ehac(
        &dir.0,
        &[
            "run",
            &example().display().to_string(),
            "--out",
            "rc.csv",
            "--vars",
            "c.v",
        ],
    );
    assert_eq!(
        out.code,
        Some(0),
        "--- stdout\n{}--- stderr\n{}",
        out.stdout,
        out.stderr
    );
    assert!(
        out.stdout.contains("RCStep") && out.stdout.contains("c.v"),
        "summary:\n{}",
        out.stdout
    );
    // Only the result: the temporary file was renamed, not left beside it.
    assert_eq!(dir.entries(), ["rc.csv"]);
    let csv = std::fs::read_to_string(dir.0.join("rc.csv")).unwrap_or_default();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("time [s],c.v [V]"));
    let rows: Vec<(f64, f64)> = lines
        .map(|l| {
            let (t, v) = l
                .split_once(',')
                .unwrap_or_else(|| panic!("row `{l}` has not two columns"));
            (
                t.parse().unwrap_or_else(|_| panic!("bad time in `{l}`")),
                v.parse().unwrap_or_else(|_| panic!("bad value in `{l}`")),
            )
        })
        .collect();
    // 10 ms at 10 us: 1001 sample times, plus the row before the step at 1 ms.
    assert_eq!(rows.len(), 1002);
    assert_eq!(rows[0], (0.0, 0.0));
    assert!(rows.windows(2).all(|w| w[1].0 >= w[0].0), "times are ordered");
    let (t_end, v_end) = rows[rows.len() - 1];
    assert!((t_end - 10e-3).abs() < 1e-15, "last time {t_end}");
    let exact = 5.0 * (1.0 - (-9.0_f64).exp());
    assert!(
        (v_end - exact).abs() < 1e-5,
        "c.v at 10 ms is {v_end}, expected {exact}"
    );
}

#[test]
fn run_with_param_changes_the_result() {
    let dir = Scratch::new("run-param");
    let out = ehac(
        &dir.0,
        &[
            "run",
            &example().display().to_string(),
            "--out",
            "rc.csv",
            "--vars",
            "c.v",
            "--param",
            "r.R=9kOhm",
            "--stop",
            "10ms",
        ],
    );
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    let csv = std::fs::read_to_string(dir.0.join("rc.csv")).unwrap_or_default();
    let last = csv.lines().last().unwrap_or_default();
    let v: f64 = last.split(',').nth(1).and_then(|v| v.parse().ok()).unwrap_or(f64::NAN);
    // tau = 9 ms: one time constant after the step.
    let exact = 5.0 * (1.0 - (-1.0_f64).exp());
    assert!((v - exact).abs() < 1e-5, "c.v at 10 ms is {v}, expected {exact}");
}

#[test]
fn times_in_scientific_notation() {
    // `1e-3` is a number, not 1 with the unit `e-3`.
    let dir = Scratch::new("scientific");
    let out = ehac(
        &dir.0,
        &[
            "run",
            &example().display().to_string(),
            "--out",
            "rc.csv",
            "--vars",
            "c.v",
            "--stop",
            "2e-3",
            "--interval",
            "1e-4",
        ],
    );
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    let csv = std::fs::read_to_string(dir.0.join("rc.csv")).unwrap_or_default();
    // 21 sample times to 2 ms, plus the row before the step at 1 ms.
    assert_eq!(csv.lines().count(), 1 + 22, "{csv}");
    let last = csv.lines().last().unwrap_or_default();
    assert!(last.starts_with("2e-3,"), "last row `{last}`");
    let out = ehac(
        &dir.0,
        &[
            "run",
            &example().display().to_string(),
            "--out",
            "rc.csv",
            "--stop",
            "2.5E+0ms",
        ],
    );
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    assert!(out.stdout.contains("t = 0.0025 s"), "{}", out.stdout);
}

#[test]
fn check_prints_the_structure() {
    let dir = Scratch::new("check");
    let out = ehac(&dir.0, &["check", &example().display().to_string()]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    for expected in [
        "model RCStep",
        "states:",
        "  c.v",
        "algebraic:",
        "parameters:",
        "r.R [Ohm]",
        "index reduction: none needed",
    ] {
        assert!(
            out.stdout.contains(expected),
            "`{expected}` missing from:\n{}",
            out.stdout
        );
    }
    assert!(out.stderr.is_empty(), "{}", out.stderr);
}

#[test]
fn flatten_prints_the_flat_equations() {
    let dir = Scratch::new("flatten");
    let out = ehac(&dir.0, &["flatten", &example().display().to_string()]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    for expected in [
        "model RCStep",
        "parameter r.R [Ohm] = 1000",
        "variable c.v [V] (start = 0)",
        "equations",
        "der(c.v)",
        "end RCStep",
    ] {
        assert!(
            out.stdout.contains(expected),
            "`{expected}` missing from:\n{}",
            out.stdout
        );
    }
}

#[test]
fn doc_lists_components_with_nodes_and_parameters() {
    let out = ehac(&std::env::temp_dir(), &["doc", "Resistor"]);
    assert_eq!(out.code, Some(0));
    let text = &out.stdout;
    assert!(text.contains("### `Resistor` (component)"), "{text}");
    assert!(
        text.contains("- node `p`: Electrical"),
        "inherited nodes are listed: {text}"
    );
    assert!(text.contains("- parameter `R`: Resistance = `1 Ohm`"), "{text}");
    // Every library component is documented.
    let all = ehac(&std::env::temp_dir(), &["doc"]);
    let all = &all.stdout;
    for name in ["Capacitor", "Inertia", "Mass", "Pipe", "DiscretePID", "PMSM"] {
        assert!(all.contains(&format!("### `{name}`")), "`{name}` missing from ehac doc");
    }
}

/// A short study of `examples/pid_loop.eham` with known Ku and Tu.
fn pid_study(extra: &str) -> String {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/pid_loop.eham");
    format!(
        "model = \"{}\"\nstop = 20.0\n{extra}[step]\ntime = 1.0\nto = 1.0\n[signals]\noutput = \"y\"\ncontrol = \"u\"\n[[parameter]]\nname = \"Kp\"\nrole = \"kp\"\n[[parameter]]\nname = \"Ki\"\nrole = \"ki\"\n[ziegler_nichols]\nku = 3.0\ntu = 2.2214\n[pso]\npopulation = 4\ngenerations = 2\n",
        model.display()
    )
}

#[test]
fn optimize_writes_the_table_and_the_plot() {
    let dir = Scratch::new("optimize");
    dir.write("pid.toml", &pid_study(""));
    let out = ehac(&dir.0, &["optimize", "pid.toml", "--threads", "2"]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    assert!(
        out.stdout.contains("| Ziegler–Nichols | 1.8 | 1.6206 |"),
        "{}",
        out.stdout
    );
    assert!(out.stdout.contains("| overshoot |"), "{}", out.stdout);
    let mut written: Vec<String> = std::fs::read_dir(dir.0.join("pid-results"))
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    written.sort();
    assert_eq!(
        written,
        ["checkpoint.toml", "results.csv", "results.md", "step-responses.svg"]
    );
    // Resuming the finished study simulates only the table's rows.
    let again = ehac(&dir.0, &["optimize", "pid.toml", "--resume"]);
    assert!(again.stdout.contains("4 simulations"), "{}", again.stdout);
}

#[test]
fn optimize_points_at_study_errors() {
    let dir = Scratch::new("optimize-errors");
    dir.write("typo.toml", &pid_study("stopp = 1.0\n"));
    let out = ehac(&dir.0, &["optimize", "typo.toml"]);
    assert_eq!(out.code, Some(2), "{}", out.stderr);
    assert!(
        out.stderr.starts_with("error: typo.toml:3:1: unknown field `stopp`"),
        "{}",
        out.stderr
    );
    dir.write("param.toml", &pid_study("").replace("name = \"Ki\"", "name = \"Kx\""));
    let out = ehac(&dir.0, &["optimize", "param.toml"]);
    assert!(
        out.stderr
            .contains("param.toml:13:8: model `PidLoop` has no parameter `Kx`"),
        "{}",
        out.stderr
    );
}

#[test]
fn a_run_that_stops_early_writes_its_rows_to_a_partial_file_and_fails() {
    let dir = Scratch::new("partial");
    dir.write(
        "nan.eham",
        "model M\n  variable x: Real(start = 0)\n  variable y: Real\nequations\n  der(x) = 1 / 1 s\n  y = sqrt(1 - x)\nexperiment\n  stop = 2 s, interval = 0.1 s\nend\n",
    );
    let out = ehac(&dir.0, &["run", "nan.eham", "-o", "out.csv"]);
    assert_eq!(out.code, Some(1), "{}", out.stderr);
    assert!(out.stderr.contains("E0714"), "{}", out.stderr);
    assert!(out.stderr.contains("out.partial.csv"), "{}", out.stderr);
    assert_eq!(dir.entries(), ["nan.eham", "out.partial.csv"]);
    let rows = std::fs::read_to_string(dir.0.join("out.partial.csv")).unwrap_or_default();
    assert_eq!(
        rows.lines().count(),
        12,
        "a header and the rows for t = 0 .. 1 s:\n{rows}"
    );
}

#[test]
fn run_records_at_the_given_times_with_the_given_absolute_tolerance() {
    let dir = Scratch::new("times");
    dir.write(
        "decay.eham",
        "model M\n  variable x: Real(start = 1, nominal = 1e-3)\nequations\n  der(x) = -x / 1 s\nexperiment\n  stop = 1 s\nend\n",
    );
    dir.write("times.txt", "0.1\n0.4\n750 ms\n");
    for times in ["0.1,0.4,750ms", "times.txt"] {
        let out = ehac(
            &dir.0,
            &["run", "decay.eham", "--times", times, "--atol", "1e-9", "-o", "out.csv"],
        );
        assert_eq!(out.code, Some(0), "{}", out.stderr);
        let text = std::fs::read_to_string(dir.0.join("out.csv")).unwrap_or_default();
        let rows: Vec<Vec<f64>> = text
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect())
            .collect();
        assert_eq!(
            rows.iter().map(|r| r[0]).collect::<Vec<_>>(),
            [0.1, 0.4, 0.75],
            "{text}"
        );
        for r in &rows {
            assert!((r[1] - (-r[0]).exp()).abs() < 1e-5, "x({}) = {}", r[0], r[1]);
        }
    }
    let bad = ehac(&dir.0, &["run", "decay.eham", "--times", "0.5,0.2"]);
    assert_eq!(bad.code, Some(1), "{}", bad.stderr);
    assert!(bad.stderr.contains("E0701"), "{}", bad.stderr);
}

/// An RC low-pass driven through its declared input: the pole at -1/RC, and the
/// corner of the Bode table at 1/(2 pi RC) with -3.01 dB and -45 degrees.
const RC_LOWPASS: &str = "model LowPass
  input u: Voltage
  output vc: Voltage
  source = VoltageSource()
  r = Resistor(R = 1 kOhm)
  c = Capacitor(C = 1 uF, v.start = 0 V)
  gnd = Ground()
equations
  u = 1 V
  vc = c.v
connections
  connect(u, source.v_ref)
  connect(source.p, r.p)
  connect(r.n, c.p)
  connect(c.n, source.n, gnd.p)
experiment
  stop = 10 ms
end
";

#[test]
fn linearize_prints_the_pole_and_the_bode_table_and_plots_it() {
    let dir = Scratch::new("linearize");
    dir.write("lowpass.eham", RC_LOWPASS);
    let out = ehac(
        &dir.0,
        &["linearize", "lowpass.eham", "--at", "2ms", "--bode", "bode.svg"],
    );
    assert_eq!(
        out.code,
        Some(0),
        "--- stdout\n{}--- stderr\n{}",
        out.stdout,
        out.stderr
    );
    assert!(out.stdout.contains("linearized at t = 0.002 s"), "{}", out.stdout);
    assert!(out.stdout.contains("-1.000000e3"), "the pole -1/RC:\n{}", out.stdout);
    let corner = out
        .stdout
        .lines()
        .find(|l| l.trim_start().starts_with("1.591549e2"))
        .unwrap_or_else(|| panic!("no row at the corner frequency:\n{}", out.stdout));
    assert!(corner.contains("-3.0103") && corner.contains("-45.0000"), "{corner}");
    let svg = std::fs::read_to_string(dir.0.join("bode.svg")).unwrap_or_default();
    assert!(
        svg.starts_with("<svg") && svg.contains("phase [deg]"),
        "an SVG Bode plot"
    );
}

#[test]
fn linearize_refuses_a_bad_time_and_an_unknown_output() {
    let dir = Scratch::new("linearize-bad");
    dir.write("lowpass.eham", RC_LOWPASS);
    let out = ehac(&dir.0, &["linearize", "lowpass.eham", "--at=-1s"]);
    assert_failed(&out, "E0750");
    let out = ehac(
        &dir.0,
        &["linearize", "lowpass.eham", "--at", "1ms", "--output", "nothing"],
    );
    assert!(matches!(out.code, Some(c) if c != 0), "{}", out.stderr);
    assert!(
        out.stderr.contains("no output `nothing`; the outputs are vc"),
        "{}",
        out.stderr
    );
}

/// The chain example at N = 10: the structural `--param` compiles the model
/// again (said on stderr), and `x_end` is the position of the tenth mass.
#[test]
fn a_structural_param_flag_compiles_again() {
    let dir = Scratch::new("structural-param");
    let chain = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scaling/chain.eham");
    let chain = chain.to_string_lossy();
    let out = ehac(
        &dir.0,
        &[
            "run",
            &chain,
            "--param",
            "N=10",
            "--vars",
            "x_end",
            "--out",
            "chain.csv",
        ],
    );
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    assert!(
        out.stderr.contains("again with the structural parameter N = 10"),
        "{}",
        out.stderr
    );
    let csv = std::fs::read_to_string(dir.0.join("chain.csv")).expect("results");
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("time [s],x_end [m]"));
    assert_eq!(lines.count(), 1001, "1 s every 1 ms");
    let check = ehac(&dir.0, &["check", &chain, "--param", "N=3"]);
    assert_eq!(check.code, Some(0), "{}", check.stderr);
    assert!(check.stdout.contains("6 unknowns (6 states"), "{}", check.stdout);
    let bad = ehac(&dir.0, &["check", &chain, "--param", "N=2.5"]);
    assert_failed(&bad, "E0247");
}

/// A structural Boolean from the command line: `--param flag=false` compiles the
/// divider again without its conditional resistor, 10 V over 1 kΩ + 1 kΩ gives 5 V
/// (3.33 V with it); `true`/`false` are refused for a parameter that is no Boolean.
#[test]
fn a_structural_boolean_param_flag_compiles_the_conditional_part_away() {
    let dir = Scratch::new("structural-boolean");
    dir.write(
        "divider.eham",
        "model Divider
  structural parameter flag: Boolean = true
  src = ConstantVoltage(V = 10 V)
  r1 = Resistor(R = 1 kOhm)
  r2 = Resistor(R = 1 kOhm)
  r3 = Resistor(R = 1 kOhm) if flag
  gnd = Ground()
  variable vout: Voltage
equations
  vout = r2.p.v
connections
  connect(src.p, r1.p)
  connect(r1.n, r2.p, r3.p)
  connect(r2.n, r3.n, src.n, gnd.p)
experiment
  stop = 1 ms, interval = 1 ms
end
",
    );
    for (flag, expected) in [("false", 5.0), ("true", 10.0 / 3.0)] {
        let arg = format!("flag={flag}");
        let out = ehac(
            &dir.0,
            &[
                "run",
                "divider.eham",
                "--param",
                &arg,
                "--vars",
                "vout",
                "--out",
                "d.csv",
            ],
        );
        assert_eq!(out.code, Some(0), "{}", out.stderr);
        let csv = std::fs::read_to_string(dir.0.join("d.csv")).expect("results");
        let last: f64 = csv
            .lines()
            .last()
            .and_then(|l| l.split(',').nth(1))
            .and_then(|v| v.parse().ok())
            .expect("a value");
        assert!((last - expected).abs() < 1e-9, "flag={flag}: vout = {last}");
    }
    let bad = ehac(&dir.0, &["run", "divider.eham", "--param", "r1.R=true"]);
    assert_failed(&bad, "E0604");
}

/// A reader that stops early (`ehac run rc.eham | head -1`) closes stdout under
/// the summary: the run still ends normally, never with a panic.
#[test]
fn a_closed_stdout_is_not_a_panic() {
    let dir = Scratch::new("closed-stdout");
    let rc = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/rc.eham");
    let mut child = Command::new(env!("CARGO_BIN_EXE_ehac"))
        .args(["run", &rc.to_string_lossy(), "--out", "rc.csv"])
        .current_dir(&dir.0)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("ehac runs");
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("ehac ends");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}
