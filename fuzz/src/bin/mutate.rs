//! A fuzzing driver that needs only a stable compiler: mutates a seed corpus of
//! `.eham` files (bytes flipped, ranges dropped or doubled, lines swapped, tokens
//! inserted, two seeds spliced) and runs each mutant through [`ehac_fuzz::run`].
//! A panic, or an input that runs longer than the watchdog allows, is written to
//! `artifacts/` and ends the run with a non-zero status.
//!
//! `cargo run --release --bin mutate -- [--seconds N] [--seed S] DIR...`

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Tokens that reach the corners of the language: limits, units, keywords.
const TOKENS: &[&str] = &[
    "1e308",
    "1e400",
    "-1",
    "0",
    "0.0",
    "1e-320",
    "nan",
    "inf",
    "*10",
    "/0",
    " s",
    " ms",
    " V",
    " kg*m^2",
    "der(",
    "pre(",
    "sample(0, 1e-9 s)",
    "connect(",
    ")",
    "(",
    ",",
    ";",
    "=",
    "==",
    "^",
    "if ",
    " then ",
    " else ",
    "when ",
    "end\n",
    "equations\n",
    "connections\n",
    "experiment\n",
    "initial equations\n",
    "model M\n",
    "component C\n",
    "extends ",
    "node p: Electrical\n",
    "parameter ",
    "variable ",
    "structural ",
    "input ",
    "output ",
    "table t([1]) -> [1] = linear [0, 0; 1, 1]\n",
    "fixed = true",
    "start = ",
    "stop = ",
    "interval = ",
    "reinit(",
    "noEvent(",
    "time",
    "abs(",
    "sqrt(",
    "exp(",
    "\u{feff}",
    "\"",
    "//",
    "/*",
    "*/",
];

/// xorshift64*: small, deterministic, good enough for choosing mutations.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next() % n as u64) as usize
        }
    }
}

fn seeds(dirs: &[PathBuf]) -> Vec<Vec<u8>> {
    let mut files = Vec::new();
    let mut pending: Vec<PathBuf> = dirs.to_vec();
    while let Some(d) = pending.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else { continue };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                pending.push(p);
            } else if p.extension().is_some_and(|e| e == "eham") {
                files.push(p);
            }
        }
    }
    files.sort();
    files
        .iter()
        .filter_map(|f| std::fs::read(f).ok())
        .filter(|b| b.len() <= 64 * 1024)
        .collect()
}

fn mutate(rng: &mut Rng, seeds: &[Vec<u8>]) -> Vec<u8> {
    let mut data = seeds[rng.below(seeds.len())].clone();
    for _ in 0..1 + rng.below(4) {
        let len = data.len();
        let at = rng.below(len + 1);
        match rng.below(7) {
            0 if len > 0 => data[at.min(len - 1)] ^= 1 << rng.below(8),
            1 => {
                let end = (at + 1 + rng.below(16)).min(len);
                data.drain(at..end);
            }
            2 => {
                let end = (at + 1 + rng.below(64)).min(len);
                let piece = data[at..end].to_vec();
                data.splice(at..at, piece);
            }
            3 => {
                let t = TOKENS[rng.below(TOKENS.len())].as_bytes();
                data.splice(at..at, t.iter().copied());
            }
            4 => {
                let mut lines: Vec<Vec<u8>> = data.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect();
                let (a, b) = (rng.below(lines.len()), rng.below(lines.len()));
                lines.swap(a, b);
                data = lines.join(&b'\n');
            }
            5 => {
                let other = &seeds[rng.below(seeds.len())];
                let from = rng.below(other.len() + 1);
                data.truncate(at);
                data.extend_from_slice(&other[from..]);
            }
            _ => {
                // A digit run replaced by a large or tiny number.
                if let Some(p) = data[at.min(len)..].iter().position(u8::is_ascii_digit) {
                    let p = at + p;
                    let n = ["1e300", "0", "1e-300", "99999999999"][rng.below(4)].as_bytes();
                    data.splice(p..p + 1, n.iter().copied());
                }
            }
        }
    }
    data
}

fn save(dir: &Path, kind: &str, n: u64, data: &[u8]) -> PathBuf {
    let _ = std::fs::create_dir_all(dir);
    let path = dir.join(format!("{kind}-{n}.eham"));
    let _ = std::fs::write(&path, data);
    path
}

fn main() {
    let mut args = std::env::args().skip(1);
    let (mut seconds, mut seed, mut dirs) = (60.0_f64, 1_u64, Vec::new());
    while let Some(a) = args.next() {
        match a.as_str() {
            "--seconds" => seconds = args.next().and_then(|v| v.parse().ok()).unwrap_or(seconds),
            "--seed" => seed = args.next().and_then(|v| v.parse().ok()).unwrap_or(seed),
            _ => dirs.push(PathBuf::from(a)),
        }
    }
    let seeds = seeds(&dirs);
    assert!(!seeds.is_empty(), "no .eham seeds under {dirs:?}");
    let artifacts = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("artifacts");
    // The input under way, for the watchdog.
    let current: Arc<Mutex<(Vec<u8>, Instant)>> = Arc::new(Mutex::new((Vec::new(), Instant::now())));
    let count = Arc::new(AtomicU64::new(0));
    {
        let (current, artifacts, count) = (current.clone(), artifacts.clone(), count.clone());
        std::thread::spawn(move || loop {
            std::thread::sleep(Duration::from_secs(1));
            let Ok((data, started)) = current.lock().map(|c| c.clone()) else {
                continue;
            };
            if started.elapsed() > Duration::from_secs(20) {
                let path = save(&artifacts, "slow", count.load(Ordering::Relaxed), &data);
                eprintln!("an input ran for more than 20 s: {}", path.display());
                std::process::exit(3);
            }
        });
    }
    std::panic::set_hook(Box::new(|_| {}));
    let mut rng = Rng(seed.max(1).wrapping_mul(0x9e37_79b9_7f4a_7c15));
    let started = Instant::now();
    let mut panics = 0;
    while started.elapsed().as_secs_f64() < seconds {
        let data = mutate(&mut rng, &seeds);
        if let Ok(mut c) = current.lock() {
            *c = (data.clone(), Instant::now());
        }
        let n = count.fetch_add(1, Ordering::Relaxed);
        if std::panic::catch_unwind(|| ehac_fuzz::run(&data)).is_err() {
            let path = save(&artifacts, "panic", n, &data);
            eprintln!("panic on input {n}: {}", path.display());
            panics += 1;
        }
    }
    let n = count.load(Ordering::Relaxed);
    println!(
        "{n} executions in {:.0} s from {} seeds, {panics} panics",
        started.elapsed().as_secs_f64(),
        seeds.len()
    );
    if panics > 0 {
        std::process::exit(1);
    }
}
