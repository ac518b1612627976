//! Timing, memory and the line protocol between the parent and its child processes.

use std::collections::BTreeMap;
use std::hint::black_box;
use std::time::Instant;

use ehac_solver::DaeSystem;

/// A value of `/proc/self/status` in KiB (`VmHWM`, `VmRSS`); 0 where unavailable.
pub fn vm_kib(key: &str) -> u64 {
    let Ok(status) = std::fs::read_to_string("/proc/self/status") else {
        return 0;
    };
    status
        .lines()
        .find_map(|l| l.strip_prefix(key).and_then(|r| r.strip_prefix(':')))
        .and_then(|r| r.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

pub fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

/// Seconds of one call.
pub fn time<T>(f: impl FnOnce() -> T) -> (f64, T) {
    let start = Instant::now();
    let out = f();
    (start.elapsed().as_secs_f64(), out)
}

/// Two rates measured in alternation (A B A B ...), so that load from other
/// processes hits both alike; returns the median rate of each and the median of
/// the per-round ratios `a / b` of the times (so `> 1` means `a` is slower).
pub fn rate_pair(mut a: impl FnMut(), mut b: impl FnMut(), batch_secs: f64, reps: usize) -> (f64, f64, f64) {
    let calibrate = |f: &mut dyn FnMut()| {
        let mut batch = 1usize;
        loop {
            let (t, ()) = time(|| (0..batch).for_each(|_| f()));
            if t >= batch_secs || batch >= 1 << 30 {
                return batch;
            }
            let grow = if t > 0.0 {
                (batch_secs / t * 1.2).min(100.0)
            } else {
                100.0
            };
            batch = ((batch as f64 * grow).ceil() as usize).max(batch + 1);
        }
    };
    let (na, nb) = (calibrate(&mut a), calibrate(&mut b));
    let (mut ra, mut rb, mut ratio) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..reps {
        let (ta, ()) = time(|| (0..na).for_each(|_| a()));
        let (tb, ()) = time(|| (0..nb).for_each(|_| b()));
        ra.push(na as f64 / ta);
        rb.push(nb as f64 / tb);
        ratio.push((ta / na as f64) / (tb / nb as f64));
    }
    (median(ra), median(rb), median(ratio))
}

/// Keeps a value alive and opaque to the optimizer.
pub fn keep<T>(x: T) -> T {
    black_box(x)
}

/// Key/value lines a child prints (`@key=value`) and the parent parses.
#[derive(Default, Debug, Clone)]
pub struct Report(pub BTreeMap<String, String>);

impl Report {
    pub fn set(&mut self, key: &str, value: impl ToString) {
        self.0.insert(key.to_string(), value.to_string());
    }

    pub fn emit(&self) {
        for (k, v) in &self.0 {
            println!("@{k}={v}");
        }
    }

    pub fn parse(text: &str) -> Report {
        let mut r = Report::default();
        for line in text.lines() {
            if let Some((k, v)) = line.strip_prefix('@').and_then(|l| l.split_once('=')) {
                r.0.insert(k.to_string(), v.to_string());
            }
        }
        r
    }

    pub fn f(&self, key: &str) -> f64 {
        self.0.get(key).and_then(|v| v.parse().ok()).unwrap_or(f64::NAN)
    }

    pub fn s(&self, key: &str) -> &str {
        self.0.get(key).map_or("?", String::as_str)
    }
}

/// A system and the point it is evaluated at.
pub struct AtPoint<'a> {
    pub sys: &'a mut dyn DaeSystem,
    pub t: f64,
    pub y: &'a [f64],
    pub yp: &'a [f64],
}

/// Residual and Jacobian evaluations per second of each of `ours` (by key: `ehac`,
/// `interp`), each timed in alternation with `hand`: sets `res.{key}`, `res.hand`
/// (from the `ehac` pair), the ratio to hand `res.ratio` for `ehac` and
/// `res.ratio.{key}` for the others, and the same for `jac`.
pub fn evaluation_rates(r: &mut Report, ours: Vec<(&str, AtPoint)>, hand: AtPoint, cj: f64, batch: f64, rounds: usize) {
    let mut fh = vec![0.0; hand.y.len()];
    let mut jh = vec![0.0; hand.sys.jacobian_sparsity().nnz()];
    for (key, at) in ours {
        let mut f = vec![0.0; at.y.len()];
        let mut j = vec![0.0; at.sys.jacobian_sparsity().nnz()];
        let ratio_key = |kind: &str| match key {
            "ehac" => format!("{kind}.ratio"),
            other => format!("{kind}.ratio.{other}"),
        };
        let (a, b, ratio) = rate_pair(
            || {
                at.sys.residual(at.t, at.y, at.yp, &mut f);
                keep(&f);
            },
            || {
                hand.sys.residual(hand.t, hand.y, hand.yp, &mut fh);
                keep(&fh);
            },
            batch,
            rounds,
        );
        r.set(&format!("res.{key}"), a);
        r.set(&ratio_key("res"), ratio);
        let hand_res = b;
        let (a, b, ratio) = rate_pair(
            || {
                at.sys.jacobian(at.t, at.y, at.yp, cj, &mut j);
                keep(&j);
            },
            || {
                hand.sys.jacobian(hand.t, hand.y, hand.yp, cj, &mut jh);
                keep(&jh);
            },
            batch,
            rounds,
        );
        r.set(&format!("jac.{key}"), a);
        r.set(&ratio_key("jac"), ratio);
        if key == "ehac" {
            r.set("res.hand", hand_res);
            r.set("jac.hand", b);
        }
    }
}

/// Whole simulations of ehac (native code), interp and the hand-written code in
/// turn, `reps` rounds: sets the medians `sim.ehac`, `sim.interp`, `sim.hand` and
/// the medians of the per-round ratios to hand `sim.ratio`, `sim.ratio.interp`.
/// Returns the last round's three results.
pub fn simulation_rounds<H>(
    r: &mut Report,
    reps: usize,
    model: &ehac::Model,
    interp: &ehac::Model,
    options: &ehac::SimOptions,
    mut hand: impl FnMut() -> Result<H, String>,
) -> Result<(ehac::SimResult, ehac::SimResult, H), String> {
    let (mut t_e, mut t_i, mut t_h) = (Vec::new(), Vec::new(), Vec::new());
    let (mut ratios, mut ratios_i) = (Vec::new(), Vec::new());
    let mut last = None;
    for _ in 0..reps {
        let (a, res_e) = time(|| model.simulate(options));
        let res_e = res_e.map_err(|e| e.render())?;
        let (b, res_i) = time(|| interp.simulate(options));
        let res_i = res_i.map_err(|e| e.render())?;
        let (c, res_h) = time(&mut hand);
        let res_h = res_h?;
        t_e.push(a);
        t_i.push(b);
        t_h.push(c);
        ratios.push(a / c);
        ratios_i.push(b / c);
        last = Some((res_e, res_i, res_h));
    }
    r.set("sim.ehac", median(t_e));
    r.set("sim.interp", median(t_i));
    r.set("sim.hand", median(t_h));
    r.set("sim.ratio", median(ratios));
    r.set("sim.ratio.interp", median(ratios_i));
    last.ok_or_else(|| "no repetitions".to_string())
}
