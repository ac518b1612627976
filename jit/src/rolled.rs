//! Repeated stretches of a tape, to generate as loops.
//!
//! A model built from many instances of one component lowers to a tape that
//! repeats one pattern per instance: the same operations on inputs whose indices
//! advance by a fixed step from one instance to the next. As straight-line code
//! such a tape grows to megabytes that every call streams from memory; as a loop
//! over the instances it stays a few hundred bytes. This module finds those
//! stretches; the generator emits each as one loop whose body is the pattern.

use ehac_compiler::tape::{Op, Tape};
use rustc_hash::FxHashMap as HashMap;

/// Fewest repetitions worth a loop, and fewest values a loop must cover: shorter
/// stretches stay straight-line code, which is faster while it fits in the caches.
const MIN_COUNT: usize = 4;
const MIN_ROLLED: usize = 2048;
/// Longest pattern looked for, and how many candidate lengths are tried at a
/// position (the distances to the next operations of the same kind).
const MAX_PERIOD: usize = 2048;
const TRIES: usize = 8;

/// Marks a register that is no value (see [`Values`]).
pub const INPUT: u32 = u32::MAX;

/// The tape's values: every operation but the input reads, which the generated
/// code reads again where they are used (an input read that is an output is a value).
pub struct Values {
    /// The tape register of each value.
    pub regs: Vec<u32>,
    /// The value of each tape register, or [`INPUT`].
    pub index: Vec<u32>,
    /// The outputs of each register, `outputs[out_start[r]..out_start[r + 1]]`.
    out_start: Vec<u32>,
    outputs: Vec<u32>,
}

impl Values {
    pub fn new(tape: &Tape) -> Values {
        let n = tape.ops.len();
        let mut count = vec![0u32; n + 1];
        for &r in &tape.outputs {
            count[r as usize + 1] += 1;
        }
        for r in 0..n {
            count[r + 1] += count[r];
        }
        let out_start = count;
        let mut outputs = vec![0u32; tape.outputs.len()];
        let mut fill = out_start.clone();
        for (j, &r) in tape.outputs.iter().enumerate() {
            outputs[fill[r as usize] as usize] = j as u32;
            fill[r as usize] += 1;
        }
        let mut regs = Vec::new();
        let mut index = vec![INPUT; n];
        for (r, op) in tape.ops.iter().enumerate() {
            if input_index(op).is_none() || out_start[r + 1] > out_start[r] {
                index[r] = regs.len() as u32;
                regs.push(r as u32);
            }
        }
        Values {
            regs,
            index,
            out_start,
            outputs,
        }
    }

    pub fn len(&self) -> usize {
        self.regs.len()
    }

    /// The output indices register `r` is copied to.
    pub fn outputs_of(&self, r: u32) -> &[u32] {
        &self.outputs[self.out_start[r as usize] as usize..self.out_start[r as usize + 1] as usize]
    }
}

/// How an input index, a value read or an output index moves from one repetition
/// to the next.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Advance {
    /// An input read or an output, its index advancing by this much.
    By(i64),
    /// A value of the same position in the pattern, one repetition on.
    Moves,
    /// The same value at every repetition.
    Fixed,
}

/// How one position of a pattern advances: its operands (or, for an input read,
/// the input itself), then its outputs.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    pub operands: [Advance; 3],
    pub outputs: Vec<i64>,
}

/// Values `start .. start + period * count`, the same pattern `count` times.
#[derive(Debug)]
pub struct Run {
    pub start: usize,
    pub period: usize,
    pub count: usize,
    pub steps: Vec<Step>,
}

impl Run {
    pub fn end(&self) -> usize {
        self.start + self.period * self.count
    }

    /// Where the first repetition's operand value `v` comes from (an operand that
    /// [`Advance::Moves`]), and so every repetition's.
    pub fn origin(&self, v: usize) -> Origin {
        if v >= self.start {
            Origin::Here(v - self.start)
        } else if v + self.period >= self.start {
            Origin::Before(v + self.period - self.start)
        } else {
            Origin::Earlier
        }
    }
}

/// Where a repetition reads a value of its pattern from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Origin {
    /// Position `j` of the same repetition.
    Here(usize),
    /// Position `j` of the repetition before (for the first: the value a period
    /// before the run).
    Before(usize),
    /// Further back.
    Earlier,
}

/// The index an input read reads (0 for the time and constants), `None` for other
/// operations.
pub fn input_index(op: &Op) -> Option<i64> {
    match *op {
        Op::Y(k) | Op::Yp(k) | Op::P(k) | Op::Rel(k) | Op::D(k) | Op::Pre(k) => Some(i64::from(k)),
        Op::Time | Op::Cj | Op::Const(_) => Some(0),
        _ => None,
    }
}

/// What two operations must share to be one position of a pattern: the operation
/// and its immediates (the bits of a constant, the function, the table), not the
/// registers or input indices.
fn kind(op: &Op) -> (u8, u64) {
    match *op {
        Op::Y(_) => (0, 0),
        Op::Yp(_) => (1, 0),
        Op::P(_) => (2, 0),
        Op::Time => (3, 0),
        Op::Const(c) => (4, c.to_bits()),
        Op::Rel(_) => (5, 0),
        Op::D(_) => (6, 0),
        Op::Pre(_) => (7, 0),
        Op::Neg(_) => (8, 0),
        Op::Add(..) => (9, 0),
        Op::Sub(..) => (10, 0),
        Op::Mul(..) => (11, 0),
        Op::Div(..) => (12, 0),
        Op::Powi(_, n) => (13, u64::from(n as u32)),
        Op::Pow(..) => (14, 0),
        Op::F1(f, _) => (15, f as u64),
        Op::F2(f, ..) => (16, f as u64),
        Op::Cmp(c, ..) => (17, c as u64),
        Op::And(..) => (18, 0),
        Op::Or(..) => (19, 0),
        Op::Not(_) => (20, 0),
        Op::Select(..) => (21, 0),
        Op::Table(t, _, _, d) => (22, u64::from(t) << 8 | u64::from(d)),
        Op::Cj => (23, 0),
    }
}

/// Finds the repeated stretches of a tape's values, in order, not overlapping.
pub fn runs(tape: &Tape, values: &Values) -> Vec<Run> {
    let n = values.len();
    if n < MIN_ROLLED {
        return Vec::new();
    }
    let op = |c: usize| &tape.ops[values.regs[c] as usize];
    // The next value of the same kind within MAX_PERIOD: candidate pattern lengths.
    let mut next = vec![usize::MAX; n];
    let mut last: HashMap<(u8, u64), usize> = HashMap::default();
    for c in (0..n).rev() {
        let k = kind(op(c));
        if let Some(&d) = last.get(&k) {
            if d - c <= MAX_PERIOD {
                next[c] = d;
            }
        }
        last.insert(k, c);
    }
    let mut runs = Vec::new();
    let mut c = 0;
    while c + MIN_ROLLED <= n {
        let mut candidate = next[c];
        let mut found = None;
        // A pattern that repeats, but not long enough, repeats no longer from any
        // later start before the end of its match: the search goes on from there
        // (not looking for patterns of other lengths starting in between), so a
        // stretch of short repetitions is scanned once, not once per start.
        let mut reached = c + 1;
        for _ in 0..TRIES {
            if candidate == usize::MAX {
                break;
            }
            match run_at(tape, values, c, candidate - c) {
                Ok(run) => {
                    found = Some(run);
                    break;
                }
                Err(end) => reached = reached.max(end),
            }
            candidate = next[candidate];
        }
        match found {
            Some(run) => {
                c = run.end();
                runs.push(run);
            }
            None => c = reached,
        }
    }
    runs
}

/// The longest run of the pattern `start .. start + period` from `start`, if long
/// enough to roll; otherwise where its repetition ends.
fn run_at(tape: &Tape, values: &Values, start: usize, period: usize) -> Result<Run, usize> {
    let n = values.len();
    let mut steps: Vec<Step> = Vec::with_capacity(period);
    let mut k = start;
    while k + period < n {
        let Some(step) = advance(tape, values, k, k + period, period) else {
            break;
        };
        let j = k - start;
        if j < period {
            steps.push(step);
        } else if steps[j % period] != step {
            break;
        }
        k += 1;
    }
    // Repetition s is whole when each of its values matched the one a period before.
    let count = (k - start) / period + 1;
    if count >= MIN_COUNT && count * period >= MIN_ROLLED {
        Ok(Run {
            start,
            period,
            count,
            steps,
        })
    } else {
        Err(k)
    }
}

/// How value `a` becomes value `b`, one period on; `None` if they differ in kind.
fn advance(tape: &Tape, values: &Values, a: usize, b: usize, period: usize) -> Option<Step> {
    let (ra, rb) = (values.regs[a], values.regs[b]);
    let (oa, ob) = (&tape.ops[ra as usize], &tape.ops[rb as usize]);
    if kind(oa) != kind(ob) {
        return None;
    }
    let mut operands = [Advance::Fixed; 3];
    if let (Some(ia), Some(ib)) = (input_index(oa), input_index(ob)) {
        operands[0] = Advance::By(ib - ia);
    } else {
        for (slot, (x, y)) in oa.operands().zip(ob.operands()).enumerate() {
            let (vx, vy) = (values.index[x as usize], values.index[y as usize]);
            operands[slot] = match (vx, vy) {
                (INPUT, INPUT) => {
                    let (ix, iy) = (&tape.ops[x as usize], &tape.ops[y as usize]);
                    if kind(ix) != kind(iy) {
                        return None;
                    }
                    Advance::By(input_index(iy)? - input_index(ix)?)
                }
                (INPUT, _) | (_, INPUT) => return None,
                (vx, vy) if vy as usize == vx as usize + period => Advance::Moves,
                (vx, vy) if vx == vy => Advance::Fixed,
                _ => return None,
            };
        }
    }
    let (outs_a, outs_b) = (values.outputs_of(ra), values.outputs_of(rb));
    if outs_a.len() != outs_b.len() {
        return None;
    }
    let outputs = outs_a
        .iter()
        .zip(outs_b)
        .map(|(&x, &y)| i64::from(y) - i64::from(x))
        .collect();
    Some(Step { operands, outputs })
}
