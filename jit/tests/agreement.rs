//! Native code must compute exactly what the interpreter computes: random tapes
//! over every operation, evaluated both ways on random inputs, agree bit for bit
//! (NaN with NaN), including tapes long enough to be split into chunks.

use ehac_compiler::expr::{CmpOp, Func1, Func2};
use ehac_compiler::table::{Method, Table};
use ehac_compiler::tape::{Inputs, Op, Tape};
use ehac_jit::{NativeTape, CHUNK};

/// A small deterministic generator (SplitMix64), so failures reproduce.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> u32 {
        (self.next() % n as u64) as u32
    }
    fn real(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

const CMP: [CmpOp; 6] = [CmpOp::Lt, CmpOp::Le, CmpOp::Gt, CmpOp::Ge, CmpOp::Eq, CmpOp::Ne];
const N_IN: u32 = 4;

fn tables() -> Vec<Table> {
    let one = Table::new_1d(
        Method::Akima,
        vec![-2.0, -0.5, 0.0, 1.0, 3.0],
        vec![1.0, -1.0, 0.5, 2.0, 0.0],
    );
    let two = Table::new_2d(
        Method::Linear,
        vec![-1.0, 0.0, 2.0],
        vec![-3.0, 1.0],
        vec![0.0, 1.0, 2.0, -1.0, 4.0, 0.5],
    );
    vec![one.expect("1-D table"), two.expect("2-D table")]
}

fn random_tape(rng: &mut Rng, len: usize, outputs: usize) -> Tape {
    let mut ops = Vec::with_capacity(len);
    for i in 0..len {
        let leaf = i < 8 || rng.below(4) == 0;
        let mut r = || rng.below(i.max(1));
        let op = if leaf {
            match r() % 9 {
                0 => Op::Y(r() % N_IN),
                1 => Op::Yp(r() % N_IN),
                2 => Op::P(r() % N_IN),
                3 => Op::Time,
                7 => Op::Cj,
                4 => Op::Rel(r() % N_IN),
                5 => Op::D(r() % N_IN),
                6 => Op::Pre(r() % N_IN),
                _ => Op::Const([0.0, -0.0, 1.5, -2.25, 1e-300, f64::INFINITY][r() as usize % 6]),
            }
        } else {
            let (a, b, c) = (r(), r(), r());
            match rng.below(17) {
                0 => Op::Neg(a),
                1 => Op::Add(a, b),
                2 => Op::Sub(a, b),
                3 => Op::Mul(a, b),
                4 => Op::Div(a, b),
                5 => Op::Powi(a, [-70, -3, -1, 0, 1, 2, 3, 5, 7, 70][rng.below(10) as usize]),
                6 => Op::Pow(a, b),
                7 | 8 => Op::F1(Func1::ALL[rng.below(Func1::ALL.len()) as usize], a),
                9 => Op::F2(Func2::ALL[rng.below(Func2::ALL.len()) as usize], a, b),
                10 => Op::Cmp(CMP[rng.below(6) as usize], a, b),
                11 => Op::And(a, b),
                12 => Op::Or(a, b),
                13 => Op::Not(a),
                14 => Op::Select(a, b, c),
                _ => Op::Table(rng.below(2), a, b, rng.below(3) as u8),
            }
        };
        ops.push(op);
    }
    let outputs = (0..outputs).map(|_| rng.below(len)).collect();
    Tape {
        ops,
        outputs,
        tables: tables(),
    }
}

fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

fn check(tape: &Tape, rng: &mut Rng, rounds: usize) -> NativeTape {
    check_inputs(tape, rng, rounds, N_IN)
}

/// As [`check`], with `inputs` values of each kind.
fn check_inputs(tape: &Tape, rng: &mut Rng, rounds: usize, inputs: u32) -> NativeTape {
    let native = NativeTape::compile(tape).expect("this host has a Cranelift backend");
    let mut regs = tape.scratch();
    let mut spill = native.scratch();
    let n = tape.outputs.len();
    let (mut expected, mut got) = (vec![0.0; n], vec![0.0; n]);
    for _ in 0..rounds {
        let vec4 = |rng: &mut Rng| -> Vec<f64> { (0..inputs).map(|_| rng.real(-3.0, 3.0)).collect() };
        let (y, yp, p, d, pre) = (vec4(rng), vec4(rng), vec4(rng), vec4(rng), vec4(rng));
        let relations: Vec<bool> = (0..inputs).map(|_| rng.below(2) == 1).collect();
        let inp = Inputs {
            t: rng.real(0.0, 2.0),
            y: &y,
            yp: &yp,
            p: &p,
            relations: &relations,
            d: &d,
            pre: &pre,
            cj: rng.real(0.0, 1e4),
        };
        tape.eval(&inp, &mut regs, &mut expected);
        native.eval(&inp, &mut spill, &mut got);
        for (j, (e, g)) in expected.iter().zip(&got).enumerate() {
            let k = tape.outputs[j] as usize;
            assert!(
                same(*e, *g),
                "output {j} (register {k}, {:?}): interpreter {e:e}, native {g:e}",
                tape.ops[k]
            );
        }
    }
    native
}

#[test]
fn short_tapes_agree_bit_for_bit() {
    let mut rng = Rng(7);
    for _ in 0..40 {
        let tape = random_tape(&mut rng, 200, 30);
        check(&tape, &mut rng, 20);
    }
}

#[test]
fn tapes_split_into_chunks_agree_bit_for_bit() {
    let mut rng = Rng(11);
    let tape = random_tape(&mut rng, 3 * CHUNK + 17, 500);
    check(&tape, &mut rng, 5);
}

/// A tape as many instances of one component lower to: a random prefix, then one
/// random pattern of `period` operations repeated `count` times, each repetition
/// reading inputs `stride` further on, values of its own, of the repetition
/// before and of the prefix, and writing outputs; then a random suffix reading any
/// of it.
fn repeated_tape(rng: &mut Rng, period: usize, count: usize) -> (Tape, u32) {
    let prefix = 40;
    let mut tape = random_tape(rng, prefix, 0);
    // Each pattern position: an input read (kind, first index, stride), or an
    // operation whose operands are positions back from it (in this repetition,
    // the one before or the one before that) or fixed prefix registers.
    enum Operand {
        Back(usize),
        Prefix(u32),
    }
    let mut pattern: Vec<(Op, Vec<Operand>)> = Vec::with_capacity(period);
    let mut strides = Vec::with_capacity(period);
    for j in 0..period {
        let stride = rng.below(3);
        strides.push(stride);
        if j < 3 || rng.below(3) == 0 {
            let k = rng.below(N_IN as usize);
            let read = [
                Op::Y(k),
                Op::Yp(k),
                Op::P(k),
                Op::Rel(k),
                Op::D(k),
                Op::Pre(k),
                Op::Const(0.5),
                Op::Cj,
            ];
            pattern.push((read[rng.below(read.len()) as usize], Vec::new()));
            continue;
        }
        let op = match rng.below(8) {
            0 => Op::Add(0, 0),
            1 => Op::Sub(0, 0),
            2 => Op::Mul(0, 0),
            3 => Op::Div(0, 0),
            4 => Op::F1(Func1::Tanh, 0),
            5 => Op::Select(0, 0, 0),
            6 => Op::Cmp(CmpOp::Lt, 0, 0),
            _ => Op::Table(1, 0, 0, rng.below(3) as u8),
        };
        let operands = op
            .operands()
            .map(|_| match rng.below(7) {
                0 => Operand::Prefix(rng.below(prefix)),
                1 => Operand::Back(j + 1 + rng.below(period - 1) as usize),
                2 => Operand::Back(j + period + 1 + rng.below(period - 1) as usize),
                _ => Operand::Back(1 + rng.below(j) as usize),
            })
            .collect();
        pattern.push((op, operands));
    }
    let mut outputs = Vec::new();
    for s in 0..count {
        for (j, (op, operands)) in pattern.iter().enumerate() {
            let here = tape.ops.len() as u32;
            let advance = |k: u32| k + s as u32 * strides[j];
            let mut regs = operands.iter().map(|o| match *o {
                Operand::Back(d) => here.saturating_sub(d as u32),
                Operand::Prefix(r) => r,
            });
            let mut reg = || regs.next().unwrap_or(0);
            tape.ops.push(match *op {
                Op::Y(k) => Op::Y(advance(k)),
                Op::Yp(k) => Op::Yp(advance(k)),
                Op::P(k) => Op::P(advance(k)),
                Op::Rel(k) => Op::Rel(advance(k)),
                Op::D(k) => Op::D(advance(k)),
                Op::Pre(k) => Op::Pre(advance(k)),
                Op::Add(..) => Op::Add(reg(), reg()),
                Op::Sub(..) => Op::Sub(reg(), reg()),
                Op::Mul(..) => Op::Mul(reg(), reg()),
                Op::Div(..) => Op::Div(reg(), reg()),
                Op::F1(f, _) => Op::F1(f, reg()),
                Op::Select(..) => Op::Select(reg(), reg(), reg()),
                Op::Cmp(c, ..) => Op::Cmp(c, reg(), reg()),
                Op::Table(t, _, _, d) => Op::Table(t, reg(), reg(), d),
                other => other,
            });
            if j % 3 == 0 {
                outputs.push(here);
            }
        }
    }
    // The suffix reads anything, and mostly the last repetition, as the boundary
    // of a chain of components does.
    let len = tape.ops.len() as u32;
    for _ in 0..30 {
        let last = len - 1 - rng.below(period);
        tape.ops.push(Op::Add(last, rng.below(len as usize)));
    }
    outputs.extend(len..len + 30);
    tape.outputs = outputs;
    (tape, N_IN + 2 * count as u32)
}

#[test]
fn repeated_stretches_run_as_loops_and_agree_bit_for_bit() {
    let mut rng = Rng(5);
    for (period, count) in [(9, 600), (23, 200), (64, 80)] {
        let (tape, inputs) = repeated_tape(&mut rng, period, count);
        let native = check_inputs(&tape, &mut rng, 5, inputs);
        assert_eq!(native.loops(), 1, "period {period}, {count} repetitions: one loop");
    }
    // Too few repetitions for a loop stay straight-line code, and so do random
    // tapes, which repeat nothing long enough.
    let (tape, inputs) = repeated_tape(&mut rng, 8, 150);
    assert_eq!(check_inputs(&tape, &mut rng, 3, inputs).loops(), 0);
    let tape = random_tape(&mut rng, 3 * CHUNK, 100);
    assert_eq!(check(&tape, &mut rng, 2).loops(), 0);
}

#[test]
fn an_empty_tape_evaluates_to_nothing() {
    let tape = Tape::default();
    let native = NativeTape::compile(&tape).expect("backend");
    let inp = Inputs {
        t: 0.0,
        y: &[],
        yp: &[],
        p: &[],
        relations: &[],
        d: &[],
        pre: &[],
        cj: 0.0,
    };
    native.eval(&inp, &mut [], &mut []);
    assert_eq!(native.outputs(), 0);
}

#[test]
fn paired_table_partials_agree_bit_for_bit() {
    // A 2-D lookup differentiated both ways at one point, as a Jacobian tape has it
    // (computed natively by one call), plus a value and a lone partial elsewhere.
    let mut rng = Rng(3);
    let mut tape = random_tape(&mut rng, 60, 0);
    let (a, b) = (20u32, 41u32);
    let base = tape.ops.len() as u32;
    tape.ops.extend([
        Op::Table(1, a, b, 1),
        Op::Mul(base, 7),
        Op::Table(1, a, b, 2),
        Op::Table(1, b, a, 2),
        Op::Table(1, a, b, 0),
    ]);
    tape.outputs = (0..30)
        .map(|_| rng.below(tape.ops.len()))
        .chain(base..base + 5)
        .collect();
    check(&tape, &mut rng, 5);
}
