//! Timing, memory and the line protocol between the parent and its child processes.

use std::collections::BTreeMap;
use std::hint::black_box;
use std::time::Instant;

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
