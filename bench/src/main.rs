//! `ehac-bench`: ehac against hand-written `DaeSystem` baselines.
//!
//! ```text
//! cargo run --release -p ehac-bench                 # full run (RC ladder N = 10 .. 100 000, EHA)
//! cargo run --release -p ehac-bench -- --quick      # CI size (N = 10 .. 1 000, fewer repetitions)
//! cargo run --release -p ehac-bench -- --sizes 10,1000 --no-eha
//! cargo run --release -p ehac-bench -- --callgrind  # adds instruction counts per evaluation (valgrind)
//! cargo run --release -p ehac-bench -- --solvers    # only the solvers' size series (`solvers.rs`)
//! ```
//! Every measurement of one size runs in child processes of this binary (the same
//! executable with `--child ...`), so peak memory (`VmHWM`) is per size and per
//! implementation. Three implementations: `ehac` (the default, native code),
//! `interp` (ehac compiled with `CompileOptions::interpreter`, the tape
//! interpreter) and `hand` (the hand-written `DaeSystem`); each of ehac's is timed
//! in alternation with `hand` inside one child, so load from other processes hits
//! both alike; figures are medians. See docs/performance.md.

mod chain;
mod compiled;
mod eha;
mod eha_hand;
mod measure;
mod rc;
mod solvers;
mod stages;
mod topology;

use std::process::Command;

use ehac_solver::{DaeSystem, Ida, SolverStats};

use measure::{evaluation_rates, keep, simulation_rounds, time, vm_kib, AtPoint, Report};

/// The allocator of the `ehac` command line, so compile times are what it sees.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("--child") {
        let mut r = Report::default();
        if let Err(e) = child(&args[1..], &mut r) {
            r.set("error", e.replace('\n', " | "));
        }
        r.emit();
        return;
    }
    if args.iter().any(|a| a == "--help" || a == "-h") {
        println!("usage: ehac-bench [--quick] [--sizes 10,100,...] [--no-eha] [--no-rc] [--no-chain] [--topologies translational,rotational,tree,line,grid] [--callgrind] [--solvers] [--timeout SECONDS_PER_CHILD]");
        return;
    }
    let quick = args.iter().any(|a| a == "--quick");
    if let Some(t) = args
        .iter()
        .position(|a| a == "--timeout")
        .and_then(|i| args.get(i + 1))
        .and_then(|t| t.parse().ok())
    {
        TIMEOUT.store(t, std::sync::atomic::Ordering::Relaxed);
    } else if quick {
        TIMEOUT.store(300, std::sync::atomic::Ordering::Relaxed);
    }
    let sizes: Vec<usize> = match args.iter().position(|a| a == "--sizes") {
        Some(i) => args
            .get(i + 1)
            .map(|s| {
                s.split(',')
                    .filter_map(|x| x.trim().replace('_', "").parse().ok())
                    .collect()
            })
            .unwrap_or_default(),
        None if quick => vec![10, 100, 1000],
        None => vec![10, 100, 1000, 10_000, 100_000],
    };
    if args.iter().any(|a| a == "--solvers") {
        solvers::run(&sizes, |n| if quick || n >= 10_000 { 1 } else { 3 });
        return;
    }
    let options = ParentOptions {
        quick,
        callgrind: args.iter().any(|a| a == "--callgrind"),
        rc: !args.iter().any(|a| a == "--no-rc"),
        eha: !args.iter().any(|a| a == "--no-eha"),
        chain: !args.iter().any(|a| a == "--no-chain"),
        topologies: match args.iter().position(|a| a == "--topologies") {
            Some(i) => match args
                .get(i + 1)
                .map_or(Ok(Vec::new()), |s| s.split(',').map(chain::Kind::parse).collect())
            {
                Ok(kinds) => kinds,
                Err(e) => {
                    eprintln!("ehac-bench: {e}");
                    std::process::exit(2);
                }
            },
            None => chain::Kind::ALL.to_vec(),
        },
    };
    parent(&sizes, &options);
}

struct ParentOptions {
    quick: bool,
    callgrind: bool,
    rc: bool,
    eha: bool,
    chain: bool,
    /// The topologies the chain section runs.
    topologies: Vec<chain::Kind>,
}

/// Repetitions (compile, simulation) for a ladder of `n` stages.
fn reps_for(n: usize, quick: bool) -> usize {
    match n {
        _ if quick => 3,
        0..=1000 => 7,
        1001..=10_000 => 5,
        _ => 3,
    }
}

/// Seconds a child may run before it is killed and its measurement reported as
/// missing (`--timeout`; a compile that grows quadratically must not hang the run).
static TIMEOUT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1200);

pub(crate) fn run_child(args: &[String]) -> Report {
    use std::io::Read;
    let exe = std::env::current_exe().unwrap_or_else(|_| "ehac-bench".into());
    let limit = std::time::Duration::from_secs(TIMEOUT.load(std::sync::atomic::Ordering::Relaxed));
    let start = std::time::Instant::now();
    eprint!("  [child] {} ...", args.join(" "));
    let mut r = Report::default();
    let spawned = Command::new(exe)
        .arg("--child")
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn();
    let mut child = match spawned {
        Ok(c) => c,
        Err(e) => {
            r.set("error", e);
            return r;
        }
    };
    let pipe = |p: Option<Box<dyn Read + Send>>| {
        std::thread::spawn(move || {
            let mut s = String::new();
            if let Some(mut p) = p {
                let _ = p.read_to_string(&mut s);
            }
            s
        })
    };
    let out = pipe(child.stdout.take().map(|p| Box::new(p) as Box<dyn Read + Send>));
    let err = pipe(child.stderr.take().map(|p| Box::new(p) as Box<dyn Read + Send>));
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break Some(status),
            Ok(None) if start.elapsed() > limit => {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            Ok(None) => std::thread::sleep(std::time::Duration::from_millis(50)),
            Err(_) => break None,
        }
    };
    let (out, err) = (out.join().unwrap_or_default(), err.join().unwrap_or_default());
    r = Report::parse(&out);
    match status {
        Some(s) if s.success() => {}
        Some(s) => r.set(
            "error",
            format!("child exited with {s}: {}", err.lines().last().unwrap_or("")),
        ),
        None => r.set("error", format!("timed out after {} s (--timeout)", limit.as_secs())),
    }
    eprintln!(" {:.1} s", start.elapsed().as_secs_f64());
    r
}

/// Instructions per call from two callgrind runs with different call counts.
fn callgrind_per_call(args: &[&str], few: usize, many: usize) -> Option<f64> {
    let exe = std::env::current_exe().ok()?;
    let count = |iters: usize| -> Option<f64> {
        let out = Command::new("valgrind")
            .args(["--tool=callgrind", "--callgrind-out-file=/dev/null"])
            .arg(&exe)
            .arg("--child")
            .args(args)
            .arg(iters.to_string())
            .output()
            .ok()?;
        let err = String::from_utf8_lossy(&out.stderr);
        let line = err.lines().find(|l| l.contains("Collected :"))?;
        line.rsplit(':').next()?.trim().replace(',', "").parse().ok()
    };
    let (a, b) = (count(few)?, count(many)?);
    Some((b - a) / (many - few) as f64)
}

/// The implementations every figure is measured for, as the children name them.
const IMPLEMENTATIONS: [&str; 3] = ["ehac", "interp", "hand"];

fn parent(sizes: &[usize], o: &ParentOptions) {
    println!("ehac-bench: ehac against hand-written DaeSystem code, one run on this machine");
    println!(
        "  cores: {}, build: release; times are medians of repeated runs (other processes may load the machine)",
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );
    println!("  IDA settings for all: rtol = experiment tolerance, atol = rtol * 1e-2, Auto linear solver (dense <= 40 unknowns, KLU above), as ehac_runtime passes them");
    if o.rc && !sizes.is_empty() {
        let mut rows: Vec<(usize, Report)> = Vec::new();
        for &n in sizes {
            eprintln!("RC ladder N = {n}");
            let reps = reps_for(n, o.quick).to_string();
            let ns = n.to_string();
            let mut r = run_child(&["rc-time".into(), ns.clone(), reps]);
            let stages = run_child(&["rc-stages".into(), ns.clone()]);
            for (k, v) in stages.0 {
                r.set(&format!("stage.{k}"), v);
            }
            for which in IMPLEMENTATIONS {
                let m = run_child(&["rc-mem".into(), which.into(), ns.clone()]);
                r.set(&format!("mem.{which}.hwm_kib"), m.s("hwm_kib"));
                r.set(&format!("mem.{which}.base_kib"), m.s("base_kib"));
                if let Some(e) = m.0.get("error") {
                    r.set(&format!("error.mem.{which}"), e);
                }
            }
            if o.callgrind && n <= 1000 {
                for which in IMPLEMENTATIONS {
                    for kind in ["res", "jac"] {
                        if let Some(ir) = callgrind_per_call(&["eval", "rc", which, &ns, kind], 200, 2200) {
                            r.set(&format!("ir.{which}.{kind}"), ir);
                        }
                    }
                }
            }
            rows.push((n, r));
        }
        print_rc(&rows, o.callgrind);
    }
    if o.chain && !sizes.is_empty() {
        for &kind in &o.topologies {
            chain::run(kind, sizes, |n| reps_for(n, o.quick));
        }
    }
    if o.eha {
        eprintln!("EHA inertia step");
        let reps = if o.quick { "3" } else { "7" };
        let mut r = run_child(&["eha-time".into(), reps.into()]);
        let stages = run_child(&["eha-stages".into()]);
        for (k, v) in stages.0 {
            r.set(&format!("stage.{k}"), v);
        }
        for which in IMPLEMENTATIONS {
            let m = run_child(&["eha-mem".into(), which.into()]);
            r.set(&format!("mem.{which}.hwm_kib"), m.s("hwm_kib"));
            if let Some(e) = m.0.get("error") {
                r.set(&format!("error.mem.{which}"), e);
            }
        }
        if o.callgrind {
            for which in IMPLEMENTATIONS {
                for kind in ["res", "jac"] {
                    if let Some(ir) = callgrind_per_call(&["eval", "eha", which, "0", kind], 1000, 21000) {
                        r.set(&format!("ir.{which}.{kind}"), ir);
                    }
                }
            }
        }
        print_eha(&r, o.callgrind);
    }
}

fn mib(kib: f64) -> String {
    if kib.is_finite() {
        format!("{:.1}", kib / 1024.0)
    } else {
        "?".into()
    }
}

fn rate_text(x: f64) -> String {
    if !x.is_finite() {
        "?".into()
    } else if x >= 1e6 {
        format!("{:.2}M", x / 1e6)
    } else if x >= 1e3 {
        format!("{:.1}k", x / 1e3)
    } else {
        format!("{x:.1}")
    }
}

fn ms(s: f64) -> String {
    if !s.is_finite() {
        "?".into()
    } else if s < 0.01 {
        format!("{:.3}", s * 1e3)
    } else {
        format!("{:.1}", s * 1e3)
    }
}

/// Log-log slope of `y` over `n` between neighbours: 1 is linear growth.
fn slope(n0: usize, y0: f64, n1: usize, y1: f64) -> String {
    let s = (y1 / y0).log10() / (n1 as f64 / n0 as f64).log10();
    if s.is_finite() {
        format!("{s:.2}")
    } else {
        "-".into()
    }
}

pub(crate) fn print_errors(label: &str, r: &Report) {
    for (k, v) in &r.0 {
        if k.starts_with("error") || k.ends_with(".error") {
            println!("  ERROR ({label}) {k}: {v}");
        }
    }
}

fn print_rc(rows: &[(usize, Report)], callgrind: bool) {
    println!();
    println!("== 1. RC ladder: ehac (native code) and interp (ehac on the tape interpreter) vs hand-written (ratio = ehac / hand, ratio i = interp / hand; > 1: slower than hand) ==");
    println!("   model: ConstantVoltage 1 V, N x (Resistor 1 kOhm, Capacitor 1 uF); stop {} ms, interval {} us, tolerance {:e}", rc::STOP * 1e3, rc::INTERVAL * 1e6, rc::TOLERANCE);
    for (n, r) in rows {
        print_errors(&format!("N = {n}"), r);
    }
    println!();
    println!("-- system after compilation --");
    println!(
        "{:>7} {:>9} {:>8} {:>8} {:>7} {:>10} {:>10} {:>7}",
        "N", "flat eqs", "unknowns", "states", "nnz", "res ops", "jac ops", "solver"
    );
    for (n, r) in rows {
        println!(
            "{:>7} {:>9} {:>8} {:>8} {:>7} {:>10} {:>10} {:>7}",
            n,
            r.s("stage.flat_equations"),
            r.s("unknowns"),
            r.s("states"),
            r.s("nnz"),
            r.s("residual_ops"),
            r.s("jacobian_ops"),
            if r.f("unknowns") > 40.0 { "KLU" } else { "dense" }
        );
    }
    println!();
    println!("-- evaluation on a fixed state (t = STOP/10), calls per second; ns/unk, ns/nnz: ehac --");
    println!(
        "{:>7} {:>10} {:>10} {:>10} {:>6} {:>7} {:>10} {:>10} {:>10} {:>6} {:>7} {:>7} {:>7}",
        "N",
        "res ehac",
        "res interp",
        "res hand",
        "ratio",
        "ratio i",
        "jac ehac",
        "jac interp",
        "jac hand",
        "ratio",
        "ratio i",
        "ns/unk",
        "ns/nnz"
    );
    for (n, r) in rows {
        println!(
            "{:>7} {:>10} {:>10} {:>10} {:>6.2} {:>7.2} {:>10} {:>10} {:>10} {:>6.2} {:>7.2} {:>7.2} {:>7.2}",
            n,
            rate_text(r.f("res.ehac")),
            rate_text(r.f("res.interp")),
            rate_text(r.f("res.hand")),
            r.f("res.ratio"),
            r.f("res.ratio.interp"),
            rate_text(r.f("jac.ehac")),
            rate_text(r.f("jac.interp")),
            rate_text(r.f("jac.hand")),
            r.f("jac.ratio"),
            r.f("jac.ratio.interp"),
            1e9 / r.f("res.ehac") / *n as f64,
            1e9 / r.f("jac.ehac") / r.f("nnz"),
        );
    }
    if callgrind {
        println!();
        println!("-- instructions per evaluation (valgrind --tool=callgrind, difference of two call counts) --");
        println!(
            "{:>7} {:>10} {:>10} {:>10} {:>6} {:>7} {:>10} {:>10} {:>10} {:>6} {:>7}",
            "N",
            "res ehac",
            "res interp",
            "res hand",
            "ratio",
            "ratio i",
            "jac ehac",
            "jac interp",
            "jac hand",
            "ratio",
            "ratio i"
        );
        for (n, r) in rows.iter().filter(|(_, r)| r.0.contains_key("ir.ehac.res")) {
            let ir = |w: &str, k: &str| r.f(&format!("ir.{w}.{k}"));
            println!(
                "{:>7} {:>10.0} {:>10.0} {:>10.0} {:>6.2} {:>7.2} {:>10.0} {:>10.0} {:>10.0} {:>6.2} {:>7.2}",
                n,
                ir("ehac", "res"),
                ir("interp", "res"),
                ir("hand", "res"),
                ir("ehac", "res") / ir("hand", "res"),
                ir("interp", "res") / ir("hand", "res"),
                ir("ehac", "jac"),
                ir("interp", "jac"),
                ir("hand", "jac"),
                ir("ehac", "jac") / ir("hand", "jac"),
                ir("interp", "jac") / ir("hand", "jac"),
            );
        }
    }
    println!();
    println!("-- whole simulation (ehac, interp: Model::simulate incl. initialization and output tape; hand: Ida directly) --");
    println!(
        "{:>7} {:>10} {:>11} {:>10} {:>6} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>10}",
        "N",
        "ehac [ms]",
        "interp [ms]",
        "hand [ms]",
        "ratio",
        "ratio i",
        "steps",
        "res",
        "jac",
        "steps h",
        "res h",
        "jac h",
        "max |dv|"
    );
    for (n, r) in rows {
        println!(
            "{:>7} {:>10} {:>11} {:>10} {:>6.2} {:>7.2} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>10.1e}",
            n,
            ms(r.f("sim.ehac")),
            ms(r.f("sim.interp")),
            ms(r.f("sim.hand")),
            r.f("sim.ratio"),
            r.f("sim.ratio.interp"),
            r.s("ehac.steps"),
            r.s("ehac.residual_evals"),
            r.s("ehac.jacobian_evals"),
            r.s("hand.steps"),
            r.s("hand.residual_evals"),
            r.s("hand.jacobian_evals"),
            r.f("final_deviation"),
        );
    }
    println!(
        "   {}",
        identical_text(rows.iter().map(|(n, r)| (format!("N = {n}"), r)))
    );
    println!();
    println!("-- compile time (Model::compile_str with native code and for the interpreter; JIT = the difference, median per round) and memory (peak RSS VmHWM of a child that compiles and simulates once; base: before compiling) --");
    println!(
        "{:>7} {:>13} {:>11} {:>9} {:>9} {:>9} {:>9} {:>10} {:>9} {:>9} {:>9}",
        "N",
        "compile [ms]",
        "interp [ms]",
        "JIT [ms]",
        "ms/stage",
        "ehac MiB",
        "ehac base",
        "interp MiB",
        "hand MiB",
        "hand base",
        "KiB/stage"
    );
    for (n, r) in rows {
        let net = r.f("mem.ehac.hwm_kib") - r.f("mem.ehac.base_kib");
        println!(
            "{:>7} {:>13} {:>11} {:>9} {:>9.4} {:>9} {:>9} {:>10} {:>9} {:>9} {:>9.2}",
            n,
            ms(r.f("compile")),
            ms(r.f("compile.interp")),
            ms(r.f("jit")),
            r.f("compile") * 1e3 / *n as f64,
            mib(r.f("mem.ehac.hwm_kib")),
            mib(r.f("mem.ehac.base_kib")),
            mib(r.f("mem.interp.hwm_kib")),
            mib(r.f("mem.hand.hwm_kib")),
            mib(r.f("mem.hand.base_kib")),
            net / *n as f64,
        );
    }
    println!();
    println!("-- compiler stages [ms] (one compilation, library built by the bench: parse = stdlib + model text; Model:: = compile for the interpreter, no JIT) --");
    println!(
        "{:>7} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "N", "parse", "flatten", "alias", "structure", "lower", "sum", "Model::"
    );
    for (n, r) in rows {
        println!(
            "{:>7} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}",
            n,
            ms(r.f("stage.parse")),
            ms(r.f("stage.flatten")),
            ms(r.f("stage.alias")),
            ms(r.f("stage.structure")),
            ms(r.f("stage.lower")),
            ms(r.f("stage.total")),
            ms(r.f("compile.interp")),
        );
    }
    if rows.len() > 1 {
        print_growth(rows);
    }
}

/// Whether every interpreter run matched its native run (`compiled::compare_runs`).
fn identical_text<'a>(runs: impl IntoIterator<Item = (String, &'a Report)>) -> String {
    let differ: Vec<String> = runs
        .into_iter()
        .filter(|(_, r)| r.s("interp.identical") != "true")
        .map(|(label, r)| format!("{label} ({})", r.s("interp.identical")))
        .collect();
    if differ.is_empty() {
        "interp: the same steps, calls and output bits as ehac".into()
    } else {
        format!(
            "INTERP DIFFERS from ehac (steps, calls or output bits): {}",
            differ.join(", ")
        )
    }
}

fn print_growth(rows: &[(usize, Report)]) {
    println!();
    println!("-- growth: log-log slope between neighbouring N (1.00 = linear, > 1.15 flagged super-linear) --");
    let names = [
        "parse",
        "flatten",
        "alias",
        "structure",
        "lower",
        "compile",
        "jit",
        "sim",
        "memory",
    ];
    let keys = [
        "stage.parse",
        "stage.flatten",
        "stage.alias",
        "stage.structure",
        "stage.lower",
        "compile",
        "jit",
        "sim.ehac",
    ];
    let mut header = format!("{:>15}", "N");
    for name in names {
        header.push_str(&format!(" {name:>9}"));
    }
    println!("{header}");
    let mut flagged = Vec::new();
    for w in rows.windows(2) {
        let ((n0, a), (n1, b)) = (&w[0], &w[1]);
        let mut cells: Vec<String> = keys.iter().map(|k| slope(*n0, a.f(k), *n1, b.f(k))).collect();
        let net = |r: &Report| r.f("mem.ehac.hwm_kib") - r.f("mem.ehac.base_kib");
        cells.push(slope(*n0, net(a), *n1, net(b)));
        if *n0 >= 1000 {
            for (c, name) in cells.iter().zip(names) {
                if c.parse::<f64>().is_ok_and(|s| s > 1.15) {
                    flagged.push(format!("{name} between N = {n0} and {n1} (slope {c})"));
                }
            }
        }
        let mut line = format!("{:>15}", format!("{n0}->{n1}"));
        for c in &cells {
            line.push_str(&format!(" {c:>9}"));
        }
        println!("{line}");
    }
    if flagged.is_empty() {
        println!("   no super-linear growth from N = 1000 on");
    } else {
        for f in flagged {
            println!("   SUPER-LINEAR: {f}");
        }
    }
}

fn print_eha(r: &Report, callgrind: bool) {
    println!();
    println!("== 2. EHA inertia-load step (examples/eha/inertia.eham, 0.5 s, tolerance 1e-6) ==");
    print_errors("EHA", r);
    println!(
        "   ehac: {} unknowns ({} states), {} Jacobian nonzeros, residual tape {} ops, Jacobian tape {} ops, native code",
        r.s("unknowns"),
        r.s("states"),
        r.s("nnz"),
        r.s("residual_ops"),
        r.s("jacobian_ops"),
    );
    println!("   interp: the same compiled model on the tape interpreter (CompileOptions::interpreter)");
    println!(
        "   hand: the same physics by hand, piston and load one rigid body, derived parameters computed once, pump map value and both partials in one pass: {} unknowns ({} states), {} nonzeros",
        r.s("hand.unknowns"),
        r.s("hand.states"),
        r.s("hand.nnz")
    );
    println!(
        "   compile: {} ms with native code, {} ms for the interpreter, JIT {} ms (Model::compile_file, medians); stages: parse {} flatten {} alias {} structure {} lower {} ms",
        ms(r.f("compile")),
        ms(r.f("compile.interp")),
        ms(r.f("jit")),
        ms(r.f("stage.parse")),
        ms(r.f("stage.flatten")),
        ms(r.f("stage.alias")),
        ms(r.f("stage.structure")),
        ms(r.f("stage.lower"))
    );
    println!(
        "{:>22} {:>12} {:>12} {:>11} {:>12} {:>12}",
        "", "ehac", "hand", "ehac/hand", "interp", "interp/hand"
    );
    let line = |label: &str, a: String, b: String, ratio: f64, c: String, ratio_i: f64| {
        let ri = if ratio_i.is_finite() {
            format!("{ratio_i:.2}")
        } else {
            "-".into()
        };
        println!("{label:>22} {a:>12} {b:>12} {ratio:>11.2} {c:>12} {ri:>12}");
    };
    // Rates: the ratios are per-round medians of each timed in alternation with hand.
    for (label, k) in [("residual evals/s", "res"), ("Jacobian evals/s", "jac")] {
        let v = |w: &str| r.f(&format!("{k}.{w}"));
        line(
            label,
            rate_text(v("ehac")),
            rate_text(v("hand")),
            v("ratio"),
            rate_text(v("interp")),
            v("ratio.interp"),
        );
    }
    if callgrind {
        let ir = |w: &str, k: &str| r.f(&format!("ir.{w}.{k}"));
        for (label, k) in [("instr./residual", "res"), ("instr./Jacobian", "jac")] {
            line(
                label,
                format!("{:.0}", ir("ehac", k)),
                format!("{:.0}", ir("hand", k)),
                ir("ehac", k) / ir("hand", k),
                format!("{:.0}", ir("interp", k)),
                ir("interp", k) / ir("hand", k),
            );
        }
    }
    line(
        "simulation [ms]",
        ms(r.f("sim.ehac")),
        ms(r.f("sim.hand")),
        r.f("sim.ratio"),
        ms(r.f("sim.interp")),
        r.f("sim.ratio.interp"),
    );
    for key in [
        "steps",
        "residual_evals",
        "jacobian_evals",
        "root_evals",
        "events",
        "rows",
    ] {
        let v = |w: &str| r.f(&format!("{w}.{key}"));
        line(
            key,
            r.s(&format!("ehac.{key}")).to_string(),
            r.s(&format!("hand.{key}")).to_string(),
            v("ehac") / v("hand"),
            r.s(&format!("interp.{key}")).to_string(),
            v("interp") / v("hand"),
        );
    }
    line(
        "pump map eval [ns]",
        format!("{:.0}", r.f("table.ehac_ns")),
        format!("{:.0}", r.f("table.hand_ns")),
        r.f("table.ehac_ns") / r.f("table.hand_ns"),
        "".into(),
        f64::NAN,
    );
    let m = |w: &str| r.f(&format!("mem.{w}.hwm_kib"));
    line(
        "peak memory [MiB]",
        mib(m("ehac")),
        mib(m("hand")),
        m("ehac") / m("hand"),
        mib(m("interp")),
        m("interp") / m("hand"),
    );
    println!(
        "   ehac against hand up to t = {} s, largest deviation relative to the signal's peak (checked: at most {:.0e}): {}",
        eha::AGREE_UNTIL,
        eha::AGREE_TOL,
        r.s("agreement.window")
    );
    println!(
        "   the same for ehac against itself at a tenfold tighter tolerance (what the tolerance determines): {}",
        r.s("agreement.tolerance_window")
    );
    println!(
        "   over the whole run (the limit cycle's phase is not determined, see bench/src/eha.rs): hand {}; ehac at the tighter tolerance {}",
        r.s("trajectory_deviation"),
        r.s("trajectory_deviation.tolerance")
    );
    println!("   final values at t = 0.5 s: {}", r.s("agreement"));
    println!("   {}", identical_text([("EHA".to_string(), r)]));
}

// ---------------------------------------------------------------------------------
// Children

fn arg<T: std::str::FromStr>(args: &[String], i: usize) -> Result<T, String> {
    args.get(i)
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| format!("argument {i} missing or malformed: {args:?}"))
}

fn child(args: &[String], r: &mut Report) -> Result<(), String> {
    match args.first().map(String::as_str) {
        Some("rc-time") => rc_time(arg(args, 1)?, arg(args, 2)?, r),
        Some("rc-stages") => {
            let n: usize = arg(args, 1)?;
            let (t, text) = time(|| rc::eham(n));
            r.set("generate", t);
            stages::run_text("rc.eham", &text, None, r)
        }
        Some("rc-mem") => rc_mem(args.get(1).map_or("", String::as_str), arg(args, 2)?, r),
        Some("eha-time") => eha::time_child(arg(args, 1)?, r),
        Some("chain-stages") => {
            let text = chain::eham(chain::Kind::parse(&arg::<String>(args, 1)?)?, arg(args, 2)?);
            stages::run_text("chain.eham", &text, None, r)
        }
        // The model text itself, for `ehac check` and `/usr/bin/time` by hand.
        Some("chain-eham") => {
            print!(
                "{}",
                chain::eham(chain::Kind::parse(&arg::<String>(args, 1)?)?, arg(args, 2)?)
            );
            Ok(())
        }
        Some("chain-time") => chain::time_child(
            chain::Kind::parse(&arg::<String>(args, 1)?)?,
            arg(args, 2)?,
            arg(args, 3)?,
            r,
        ),
        Some("chain-mem") => chain::mem_child(
            chain::Kind::parse(&arg::<String>(args, 1)?)?,
            args.get(2).map_or("", String::as_str),
            arg(args, 3)?,
            r,
        ),
        Some("solvers-time") => solvers::time_child(&arg::<String>(args, 1)?, arg(args, 2)?, arg(args, 3)?, r),
        Some("eha-stages") => {
            let path = eha::model_path();
            let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            stages::run_text(&path.display().to_string(), &text, Some(&eha::library_dir()), r)
        }
        Some("eha-mem") => eha::mem_child(args.get(1).map_or("", String::as_str), r),
        Some("eval") => eval_child(args, r),
        Some("eha-check") => {
            for t in [0.001, 0.0015, 0.002, 0.003, 0.005, 0.01, 0.05, 0.1, 0.25] {
                let (dev, row, col, fd, an) = eha_hand::check_jacobian(t)?;
                r.set(
                    &format!("jacobian_fd_deviation_t{t}"),
                    format!("{dev:.2e} at ({row}, {col}): differences {fd:.6e}, analytic {an:.6e}"),
                );
            }
            Ok(())
        }
        other => Err(format!("unknown child job {other:?}")),
    }
}

pub(crate) fn stats_into(r: &mut Report, prefix: &str, s: &SolverStats) {
    r.set(&format!("{prefix}.steps"), s.steps);
    r.set(&format!("{prefix}.residual_evals"), s.residual_evals);
    r.set(&format!("{prefix}.jacobian_evals"), s.jacobian_evals);
    r.set(&format!("{prefix}.root_evals"), s.root_evals);
    r.set(&format!("{prefix}.error_test_failures"), s.error_test_failures);
    r.set(&format!("{prefix}.nonlinear_conv_failures"), s.nonlinear_conv_failures);
}

/// Integrates `sys` from its start to `t_fix` (no event handling) and returns the
/// integrator holding it, for evaluation loops at a realistic state.
fn at_fixed_state<S: DaeSystem>(
    sys: S,
    y0: &[f64],
    yp0: &[f64],
    rtol: f64,
    t_first: f64,
    t_fix: f64,
) -> Result<Ida<S>, String> {
    let mut ida = Ida::new(sys, 0.0, y0, yp0, &rc::ida_options(rtol)).map_err(|e| e.to_string())?;
    ida.calc_ic(t_first).map_err(|e| e.to_string())?;
    ida.step_to(t_fix).map_err(|e| e.to_string())?;
    Ok(ida)
}

fn rc_outputs(n: usize) -> Vec<String> {
    vec!["c1.v".into(), format!("c{n}.v")]
}

fn rc_compile(text: &str, interpreter: bool) -> Result<ehac::Model, String> {
    let options = ehac::CompileOptions {
        interpreter,
        ..Default::default()
    };
    ehac::Model::compile_str("rc.eham", text, &options).map_err(|e| e.render())
}

/// ehac's system integrated from its start to `t_fix`.
fn rc_fixed_state(model: &ehac::Model, t_first: f64, t_fix: f64) -> Result<Ida<ehac::System<'_>>, String> {
    let sys = model.system();
    let (y0, yp0) = sys.start();
    at_fixed_state(sys, &y0, &yp0, rc::TOLERANCE, t_first, t_fix)
}

fn rc_hand_fixed_state(n: usize, t_first: f64, t_fix: f64) -> Result<Ida<rc::Ladder>, String> {
    at_fixed_state(
        rc::Ladder::new(n),
        &vec![0.0; n],
        &vec![0.0; n],
        rc::TOLERANCE,
        t_first,
        t_fix,
    )
}

fn rc_time(n: usize, reps: usize, r: &mut Report) -> Result<(), String> {
    let text = rc::eham(n);
    // A single compile each way for the largest sizes: it is the slowest part of the run.
    let compile_reps = if n >= 100_000 { 1 } else { reps };
    let (model, interp) = compiled::compile_both(compile_reps, |i| rc_compile(&text, i), r)?;
    compiled::report_sizes(&model, r);
    let compiled = model.compiled();

    // All at the state of t = STOP / 10; the interpreter at ehac's (the same bits).
    let t_fix = rc::STOP / 10.0;
    let t_first = rc::INTERVAL.min(rc::STOP);
    let mut ida_e = rc_fixed_state(&model, t_first, t_fix)?;
    let mut ida_h = rc_hand_fixed_state(n, t_first, t_fix)?;
    let (ye, ype) = (ida_e.y().to_vec(), ida_e.yp().to_vec());
    let (yh, yph) = (ida_h.y().to_vec(), ida_h.yp().to_vec());
    // The same physical state: ehac's column `ck.v` against the hand-written v_k.
    // The hand-written code is timed at ehac's state, so both compute on the same
    // numbers: far down the ladder the voltages are subnormal, where arithmetic is
    // a hundred times slower, and the two runs' states differ there in how many.
    let mut state_dev: f64 = 0.0;
    let (mut yh_at, mut yph_at) = (yh.clone(), yph.clone());
    for (k, name) in compiled.column_names.iter().enumerate() {
        if let Some(j) = name
            .strip_prefix('c')
            .and_then(|s| s.strip_suffix(".v"))
            .and_then(|s| s.parse::<usize>().ok())
        {
            state_dev = state_dev.max((ye[k] - yh[j - 1]).abs());
            yh_at[j - 1] = ye[k];
            yph_at[j - 1] = ype[k];
        }
    }
    r.set("state_deviation", state_dev);
    {
        let mut si = interp.system();
        let (se, sh) = (ida_e.system_mut(), ida_h.system_mut());
        evaluation_rates(
            r,
            vec![
                (
                    "ehac",
                    AtPoint {
                        sys: se,
                        t: t_fix,
                        y: &ye,
                        yp: &ype,
                    },
                ),
                (
                    "interp",
                    AtPoint {
                        sys: &mut si,
                        t: t_fix,
                        y: &ye,
                        yp: &ype,
                    },
                ),
            ],
            AtPoint {
                sys: sh,
                t: t_fix,
                y: &yh_at,
                yp: &yph_at,
            },
            1.0 / 1e-5,
            0.05,
            9,
        );
    }
    drop(ida_e);
    drop(ida_h);

    // Whole simulations, the three in turn; ratios to hand per round.
    let options = ehac::SimOptions {
        outputs: rc_outputs(n),
        ..Default::default()
    };
    let (res_e, res_i, res_h) = simulation_rounds(r, reps, &model, &interp, &options, || rc::simulate_hand(n))?;
    compiled::compare_runs(&res_e, &res_i, r);
    stats_into(r, "ehac", &res_e.stats);
    r.set("ehac.events", res_e.events);
    stats_into(r, "hand", &res_h.stats);
    r.set("hand.events", 0);
    let last_h = res_h.rows.last().copied().unwrap_or([f64::NAN; 2]);
    let v1 = res_e.final_value("c1.v").unwrap_or(f64::NAN);
    let vn = res_e.final_value(&format!("c{n}.v")).unwrap_or(f64::NAN);
    r.set("final_deviation", (v1 - last_h[0]).abs().max((vn - last_h[1]).abs()));
    r.set("final_v1", v1);
    Ok(())
}

/// `rc-mem ehac|interp|hand N`: one compilation (for ehac) and one simulation.
fn rc_mem(which: &str, n: usize, r: &mut Report) -> Result<(), String> {
    r.set("base_kib", vm_kib("VmHWM"));
    match which {
        "ehac" | "interp" => {
            let text = rc::eham(n);
            let model = rc_compile(&text, which == "interp")?;
            drop(text);
            r.set("after_compile_kib", vm_kib("VmHWM"));
            let res = model
                .simulate(&ehac::SimOptions {
                    outputs: rc_outputs(n),
                    ..Default::default()
                })
                .map_err(|e| e.render())?;
            keep(&res);
        }
        "hand" => {
            let res = rc::simulate_hand(n)?;
            keep(&res.rows);
        }
        other => return Err(format!("rc-mem: unknown `{other}`")),
    }
    r.set("hwm_kib", vm_kib("VmHWM"));
    Ok(())
}

/// `iters` residual (`kind` = `res`) or Jacobian (`jac`) evaluations at the
/// integrator's current state.
pub(crate) fn eval_loop<S: DaeSystem>(ida: &mut Ida<S>, kind: &str, cj: f64, iters: usize) {
    let (t, y, yp) = (ida.t(), ida.y().to_vec(), ida.yp().to_vec());
    let sys = ida.system_mut();
    let mut f = vec![0.0; y.len()];
    let mut j = vec![0.0; sys.jacobian_sparsity().nnz()];
    for _ in 0..iters {
        if kind == "jac" {
            sys.jacobian(t, &y, &yp, cj, &mut j);
            keep(&j);
        } else {
            sys.residual(t, &y, &yp, &mut f);
            keep(&f);
        }
    }
}

/// `eval rc|eha ehac|interp|hand N res|jac ITERS`: exactly ITERS evaluations at
/// the fixed state, for instruction counting under callgrind.
fn eval_child(args: &[String], r: &mut Report) -> Result<(), String> {
    let (problem, which, kind) = (
        args.get(1).map_or("", String::as_str),
        args.get(2).map_or("", String::as_str),
        args.get(4).map_or("", String::as_str),
    );
    let n: usize = arg(args, 3)?;
    let iters: usize = arg(args, 5)?;
    let (t_first, t_fix) = (rc::INTERVAL, rc::STOP / 10.0);
    match (problem, which) {
        ("rc", "ehac" | "interp") => {
            let model = rc_compile(&rc::eham(n), which == "interp")?;
            eval_loop(&mut rc_fixed_state(&model, t_first, t_fix)?, kind, 1e5, iters);
        }
        ("rc", "hand") => eval_loop(&mut rc_hand_fixed_state(n, t_first, t_fix)?, kind, 1e5, iters),
        ("eha", _) => eha::eval_child(which, kind, iters)?,
        _ => return Err(format!("eval: unknown {problem} {which}")),
    }
    r.set("iters", iters);
    Ok(())
}
