//! The lowered program: a straight-line register tape evaluated in one pass, one
//! register per instruction. Parameters are read from slots at run time, never
//! folded in, so a compiled model runs with new parameter values unchanged.

use rustc_hash::FxHashMap as HashMap;

use crate::expr::{CmpOp, ExprId, ExprPool, Func1, Func2, Node};

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Op {
    Y(u32),
    Yp(u32),
    P(u32),
    Time,
    /// IDA's `cj`, the weight of `dF/dy'` in the iteration matrix that a Jacobian
    /// tape assembles.
    Cj,
    Const(f64),
    /// The held value of relation `n` (0 or 1).
    Rel(u32),
    /// Discrete variable `n`, and its value before the current event.
    D(u32),
    Pre(u32),
    Neg(u32),
    Add(u32, u32),
    Sub(u32, u32),
    Mul(u32, u32),
    Div(u32, u32),
    Powi(u32, i32),
    Pow(u32, u32),
    F1(Func1, u32),
    F2(Func2, u32, u32),
    Cmp(CmpOp, u32, u32),
    And(u32, u32),
    Or(u32, u32),
    Not(u32),
    Select(u32, u32, u32),
    /// Table `t` of [`Tape::tables`] at two registers, value or partial derivative.
    Table(u32, u32, u32, u8),
}

impl Op {
    /// The registers this instruction reads.
    pub fn operands(&self) -> impl Iterator<Item = u32> {
        let (regs, n) = match *self {
            Op::Y(_) | Op::Yp(_) | Op::P(_) | Op::Time | Op::Cj | Op::Const(_) | Op::Rel(_) | Op::D(_) | Op::Pre(_) => {
                ([0; 3], 0)
            }
            Op::Neg(a) | Op::Powi(a, _) | Op::F1(_, a) | Op::Not(a) => ([a, 0, 0], 1),
            Op::Add(a, b)
            | Op::Sub(a, b)
            | Op::Mul(a, b)
            | Op::Div(a, b)
            | Op::Pow(a, b)
            | Op::F2(_, a, b)
            | Op::Cmp(_, a, b)
            | Op::And(a, b)
            | Op::Or(a, b)
            | Op::Table(_, a, b, _) => ([a, b, 0], 2),
            Op::Select(c, a, b) => ([c, a, b], 3),
        };
        regs.into_iter().take(n)
    }
}

/// What a tape reads.
#[derive(Clone, Copy)]
pub struct Inputs<'a> {
    pub t: f64,
    pub y: &'a [f64],
    pub yp: &'a [f64],
    pub p: &'a [f64],
    pub relations: &'a [bool],
    pub d: &'a [f64],
    pub pre: &'a [f64],
    /// The `cj` of [`Op::Cj`]; only Jacobian tapes read it.
    pub cj: f64,
}

#[derive(Clone, Debug, Default)]
pub struct Tape {
    pub ops: Vec<Op>,
    /// Registers holding the results, in the order they were asked for.
    pub outputs: Vec<u32>,
    /// The lookup tables the tape reads, copied in so a tape runs on its own.
    pub tables: Vec<crate::table::Table>,
}

impl Tape {
    /// Runs the tape; `regs` must have `ops.len()` entries (see [`Tape::scratch`]).
    #[inline]
    pub fn run(&self, inp: &Inputs, regs: &mut [f64]) {
        // The hot loop of every residual and Jacobian evaluation. With `regs` cut to
        // exactly `ops.len()` and `i` bounded by it, fetching the instruction and
        // writing its register need no bounds check, and the input slices are read
        // out of `inp` once instead of per instruction (about 15% fewer instructions
        // per evaluation, see docs/performance.md).
        let regs = &mut regs[..self.ops.len()];
        let Inputs {
            t,
            y,
            yp,
            p,
            relations,
            d,
            pre,
            cj,
        } = *inp;
        for i in 0..regs.len() {
            let r = |k: u32| regs[k as usize];
            let value = match self.ops[i] {
                Op::Y(k) => y[k as usize],
                Op::Yp(k) => yp[k as usize],
                Op::P(k) => p[k as usize],
                Op::Time => t,
                Op::Cj => cj,
                Op::Const(c) => c,
                Op::Rel(k) => f64::from(u8::from(relations[k as usize])),
                Op::D(k) => d[k as usize],
                Op::Pre(k) => pre[k as usize],
                Op::Neg(a) => -r(a),
                Op::Add(a, b) => r(a) + r(b),
                Op::Sub(a, b) => r(a) - r(b),
                Op::Mul(a, b) => r(a) * r(b),
                Op::Div(a, b) => r(a) / r(b),
                Op::Powi(a, n) => r(a).powi(n),
                Op::Pow(a, b) => r(a).powf(r(b)),
                Op::F1(f, a) => crate::expr::eval_f1(f, r(a)),
                Op::F2(f, a, b) => crate::expr::eval_f2(f, r(a), r(b)),
                Op::Cmp(op, a, b) => f64::from(u8::from(op.apply(r(a), r(b)))),
                Op::And(a, b) => f64::from(u8::from(r(a) != 0.0 && r(b) != 0.0)),
                Op::Or(a, b) => f64::from(u8::from(r(a) != 0.0 || r(b) != 0.0)),
                Op::Not(a) => f64::from(u8::from(r(a) == 0.0)),
                Op::Select(c, a, b) => {
                    if r(c) != 0.0 {
                        r(a)
                    } else {
                        r(b)
                    }
                }
                Op::Table(t, a, b, deriv) => self.tables[t as usize].eval(r(a), r(b), deriv),
            };
            regs[i] = value;
        }
    }

    /// Runs the tape and copies its outputs into `out`.
    #[inline]
    pub fn eval(&self, inp: &Inputs, regs: &mut [f64], out: &mut [f64]) {
        self.run(inp, regs);
        for (o, &k) in out.iter_mut().zip(&self.outputs) {
            *o = regs[k as usize];
        }
    }

    pub fn scratch(&self) -> Vec<f64> {
        vec![0.0; self.ops.len()]
    }

    /// The tape of the outputs `keep` (indices into `outputs`, in that order) and
    /// only the instructions they read: a run recording one variable of a model
    /// with a million does not compute the others. The instructions keep their
    /// order, so the kept outputs get the same bits.
    pub fn restricted(&self, keep: &[usize]) -> Tape {
        let mut live = vec![false; self.ops.len()];
        for &k in keep {
            live[self.outputs[k] as usize] = true;
        }
        for i in (0..self.ops.len()).rev() {
            if live[i] {
                for a in self.ops[i].operands() {
                    live[a as usize] = true;
                }
            }
        }
        let mut new_reg = vec![u32::MAX; self.ops.len()];
        let mut ops = Vec::with_capacity(live.iter().filter(|&&l| l).count());
        for (i, op) in self.ops.iter().enumerate().filter(|&(i, _)| live[i]) {
            let r = |a: u32| new_reg[a as usize];
            let moved = match *op {
                Op::Neg(a) => Op::Neg(r(a)),
                Op::Add(a, b) => Op::Add(r(a), r(b)),
                Op::Sub(a, b) => Op::Sub(r(a), r(b)),
                Op::Mul(a, b) => Op::Mul(r(a), r(b)),
                Op::Div(a, b) => Op::Div(r(a), r(b)),
                Op::Powi(a, n) => Op::Powi(r(a), n),
                Op::Pow(a, b) => Op::Pow(r(a), r(b)),
                Op::F1(f, a) => Op::F1(f, r(a)),
                Op::F2(f, a, b) => Op::F2(f, r(a), r(b)),
                Op::Cmp(c, a, b) => Op::Cmp(c, r(a), r(b)),
                Op::And(a, b) => Op::And(r(a), r(b)),
                Op::Or(a, b) => Op::Or(r(a), r(b)),
                Op::Not(a) => Op::Not(r(a)),
                Op::Select(c, a, b) => Op::Select(r(c), r(a), r(b)),
                Op::Table(t, a, b, d) => Op::Table(t, r(a), r(b), d),
                leaf => leaf,
            };
            new_reg[i] = ops.len() as u32;
            ops.push(moved);
        }
        Tape {
            ops,
            outputs: keep.iter().map(|&k| new_reg[self.outputs[k] as usize]).collect(),
            tables: self.tables.clone(),
        }
    }
}

/// Maps the leaves of arena expressions to tape inputs while lowering.
pub trait Leaves {
    fn leaf(&self, node: Node) -> Op;
}

/// Parameter-only subexpressions lifted out of the tapes that run at every step
/// (`1 / R`, `Ki / Kp`): computed once per run, from the current parameters, into
/// parameter slots after the model's own (see `CompiledModel::tape_parameters`).
#[derive(Clone, Debug, Default)]
pub struct Hoisted {
    /// The first slot after the model's parameters.
    pub base: u32,
    /// The lifted expressions, slot `base + k` holding `roots[k]`.
    pub roots: Vec<Lifted>,
    index: HashMap<Lifted, u32>,
}

/// What a lifted slot holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Lifted {
    Value(ExprId),
    /// `1 / e`: a division by a parameter expression becomes a multiplication by
    /// its reciprocal, as a hand-written model keeps conductances instead of
    /// resistances (within a rounding of the quotient; a division costs several
    /// multiplications).
    Reciprocal(ExprId),
}

impl Hoisted {
    pub fn new(base: u32) -> Self {
        Hoisted {
            base,
            ..Hoisted::default()
        }
    }

    fn slot(&mut self, e: Lifted) -> u32 {
        let next = self.base + self.roots.len() as u32;
        let slot = *self.index.entry(e).or_insert(next);
        if slot == next {
            self.roots.push(e);
        }
        slot
    }
}

/// Lowers arena expressions to one tape; shared subexpressions become one register.
pub struct TapeBuilder<'a> {
    pool: &'a ExprPool,
    leaves: &'a dyn Leaves,
    tape: Tape,
    reg: HashMap<ExprId, u32>,
    /// Pool table index to tape table index.
    table_index: HashMap<u32, u32>,
    /// Where parameter-only subexpressions go instead of this tape, if anywhere.
    hoisted: Option<&'a mut Hoisted>,
    /// Nodes found parameter-only, emitted only when a step-dependent node reads them.
    params_only: rustc_hash::FxHashSet<ExprId>,
    /// Registers of lifted reciprocals, by divisor.
    reciprocal: HashMap<ExprId, u32>,
}

impl<'a> TapeBuilder<'a> {
    pub fn new(pool: &'a ExprPool, leaves: &'a dyn Leaves) -> Self {
        TapeBuilder {
            pool,
            leaves,
            tape: Tape::default(),
            reg: HashMap::default(),
            table_index: HashMap::default(),
            hoisted: None,
            params_only: rustc_hash::FxHashSet::default(),
            reciprocal: HashMap::default(),
        }
    }

    /// A builder that lifts parameter-only subexpressions into `hoisted`.
    pub fn hoisting(pool: &'a ExprPool, leaves: &'a dyn Leaves, hoisted: &'a mut Hoisted) -> Self {
        TapeBuilder {
            hoisted: Some(hoisted),
            ..TapeBuilder::new(pool, leaves)
        }
    }

    /// Adds `root` as the next output and returns its output index.
    pub fn output(&mut self, root: ExprId) -> usize {
        let r = self.lower(root);
        self.tape.outputs.push(r);
        self.tape.outputs.len() - 1
    }

    /// Emits `root` without making it an output and returns its register.
    pub fn register(&mut self, root: ExprId) -> u32 {
        self.lower(root)
    }

    /// Adds the iteration-matrix entry `dF/dy + cj dF/dy'` as the next output, from
    /// the registers of its parts (`None`: zero).
    pub fn output_matrix_entry(&mut self, dy: Option<u32>, dyp: Option<u32>) -> usize {
        let mut op = |op: Op| {
            self.tape.ops.push(op);
            self.tape.ops.len() as u32 - 1
        };
        let r = match (dy, dyp) {
            (Some(dy), None) => dy,
            (dy, Some(dyp)) => {
                let cj = op(Op::Cj);
                let scaled = op(Op::Mul(cj, dyp));
                match dy {
                    Some(dy) => op(Op::Add(dy, scaled)),
                    None => scaled,
                }
            }
            (None, None) => op(Op::Const(0.0)),
        };
        self.tape.outputs.push(r);
        self.tape.outputs.len() - 1
    }

    /// Adds what a lifted slot holds as the next output.
    pub fn output_lifted(&mut self, lifted: Lifted) -> usize {
        let r = match lifted {
            Lifted::Value(e) => self.lower(e),
            Lifted::Reciprocal(e) => {
                let divisor = self.lower(e);
                let one = self.tape.ops.len() as u32;
                self.tape.ops.extend([Op::Const(1.0), Op::Div(one, divisor)]);
                one + 1
            }
        };
        self.tape.outputs.push(r);
        self.tape.outputs.len() - 1
    }

    /// Emits `root` and what it reads, returning its register.
    fn lower(&mut self, root: ExprId) -> u32 {
        let order = self
            .pool
            .postorder_list_until(root, |id| self.reg.contains_key(&id) || self.params_only.contains(&id));
        for id in order {
            if self.reg.contains_key(&id) || self.params_only.contains(&id) {
                continue;
            }
            if self.hoisted.is_some() && self.is_parameter_only(id) {
                self.params_only.insert(id);
                continue;
            }
            match self.pool.node(id) {
                Node::Div(a, b) if self.params_only.contains(&b) => {
                    let a = self.materialize(a);
                    let inverse = self.reciprocal(b);
                    self.push(id, Op::Mul(a, inverse));
                }
                _ => {
                    for &c in self.pool.children(id).as_slice() {
                        self.materialize(c);
                    }
                    self.emit(id);
                }
            }
        }
        self.materialize(root)
    }

    /// A parameter, a constant, or an operation on nodes already found parameter-only.
    fn is_parameter_only(&self, id: ExprId) -> bool {
        match self.pool.node(id) {
            Node::Param(_) | Node::Const(_) => true,
            Node::Var(_) | Node::Der(_) | Node::Pre(_) | Node::Time | Node::Relation(_) => false,
            _ => self
                .pool
                .children(id)
                .as_slice()
                .iter()
                .all(|c| self.params_only.contains(c)),
        }
    }

    /// The register of `e`, emitting it now if it was held back as parameter-only.
    /// Leaves are read as themselves. Sums, differences and negations are formed
    /// here from their terms, and `1 / e` and `-1 / e` from the reciprocal of `e`:
    /// their terms are what other equations share (one conductance is read by the
    /// residual and by three Jacobian entries of an RC stage), so the tapes read
    /// one slot per conductance instead of one per combination of them. Anything
    /// else parameter-only is read from its lifted slot.
    fn materialize(&mut self, e: ExprId) -> u32 {
        if let Some(&r) = self.reg.get(&e) {
            return r;
        }
        if self.hoisted.is_none() || matches!(self.pool.node(e), Node::Param(_) | Node::Const(_)) {
            return self.emit(e);
        }
        // Iterative, since a sum of parameters can be arbitrarily long.
        let mut stack = vec![(e, false)];
        while let Some((id, terms_done)) = stack.pop() {
            if self.reg.contains_key(&id) {
                continue;
            }
            match self.pool.node(id) {
                Node::Param(_) | Node::Const(_) => {
                    self.emit(id);
                }
                Node::Neg(_) | Node::Add(..) | Node::Sub(..) if terms_done => {
                    self.emit(id);
                }
                Node::Neg(_) | Node::Add(..) | Node::Sub(..) => {
                    stack.push((id, true));
                    stack.extend(self.pool.children(id).as_slice().iter().map(|&c| (c, false)));
                }
                Node::Div(a, b) if matches!(self.pool.as_const(a), Some(c) if c.abs() == 1.0) => {
                    let inverse = self.reciprocal(b);
                    if self.pool.as_const(a) == Some(1.0) {
                        self.reg.insert(id, inverse);
                    } else {
                        self.push(id, Op::Neg(inverse));
                    }
                }
                _ => {
                    let slot = self.hoisted.as_deref_mut().map_or(0, |h| h.slot(Lifted::Value(id)));
                    self.push(id, Op::P(slot));
                }
            }
        }
        self.reg[&e]
    }

    /// The register of the lifted `1 / e`, `e` parameter-only.
    fn reciprocal(&mut self, e: ExprId) -> u32 {
        if let Some(&r) = self.reciprocal.get(&e) {
            return r;
        }
        let slot = match self.hoisted.as_deref_mut() {
            Some(hoisted) => hoisted.slot(Lifted::Reciprocal(e)),
            None => unreachable!("only a hoisting builder finds nodes parameter-only"),
        };
        let r = self.tape.ops.len() as u32;
        self.tape.ops.push(Op::P(slot));
        self.reciprocal.insert(e, r);
        r
    }

    /// Emits `id`, whose operands all have registers.
    fn emit(&mut self, id: ExprId) -> u32 {
        let node = self.pool.node(id);
        let g = |e: ExprId| self.reg.get(&e).copied().unwrap_or(0);
        let op = match node {
            Node::Const(bits) => Op::Const(f64::from_bits(bits)),
            Node::Param(_) | Node::Var(_) | Node::Der(_) | Node::Pre(_) | Node::Time | Node::Relation(_) => {
                self.leaves.leaf(node)
            }
            Node::Neg(a) => Op::Neg(g(a)),
            Node::Add(a, b) => Op::Add(g(a), g(b)),
            Node::Sub(a, b) => Op::Sub(g(a), g(b)),
            Node::Mul(a, b) => Op::Mul(g(a), g(b)),
            Node::Div(a, b) => Op::Div(g(a), g(b)),
            Node::Powi(a, n) => Op::Powi(g(a), n),
            Node::Pow(a, b) => Op::Pow(g(a), g(b)),
            Node::F1(f, a) => Op::F1(f, g(a)),
            Node::F2(f, a, b) => Op::F2(f, g(a), g(b)),
            Node::Cmp(op, a, b) => Op::Cmp(op, g(a), g(b)),
            Node::And(a, b) => Op::And(g(a), g(b)),
            Node::Or(a, b) => Op::Or(g(a), g(b)),
            Node::Not(a) => Op::Not(g(a)),
            Node::Select(c, a, b) => Op::Select(g(c), g(a), g(b)),
            Node::Table { table, a, b, deriv } => {
                let next = self.tape.tables.len() as u32;
                let local = *self.table_index.entry(table).or_insert(next);
                if local == next {
                    self.tape.tables.push(self.pool.tables()[table as usize].clone());
                }
                Op::Table(local, g(a), g(b), deriv)
            }
        };
        self.push(id, op)
    }

    fn push(&mut self, id: ExprId, op: Op) -> u32 {
        let r = self.tape.ops.len() as u32;
        self.reg.insert(id, r);
        self.tape.ops.push(op);
        r
    }

    pub fn finish(self) -> Tape {
        self.tape
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::{apply, ParamId, VarId};

    struct Direct;
    impl Leaves for Direct {
        fn leaf(&self, node: Node) -> Op {
            match node {
                Node::Var(v) => Op::Y(v.0),
                Node::Param(p) => Op::P(p.0),
                _ => Op::Time,
            }
        }
    }

    /// Inputs with only `y` and `p`.
    fn at<'a>(y: &'a [f64], p: &'a [f64]) -> Inputs<'a> {
        Inputs {
            t: 0.0,
            y,
            yp: &[],
            p,
            relations: &[],
            d: &[],
            pre: &[],
            cj: 0.0,
        }
    }

    /// The tape of `roots`, its parameter-only subexpressions lifted into the
    /// slots after two parameters.
    fn hoisting_tape(pool: &ExprPool, roots: &[ExprId]) -> (Tape, Hoisted) {
        let mut hoisted = Hoisted::new(2);
        let mut b = TapeBuilder::hoisting(pool, &Direct, &mut hoisted);
        for &root in roots {
            b.output(root);
        }
        let tape = b.finish();
        (tape, hoisted)
    }

    #[test]
    fn tape_matches_reference_evaluation() {
        let mut pool = ExprPool::new();
        let x = pool.var(VarId(0));
        let k = pool.param(ParamId(0));
        let s = pool.f1(Func1::Sin, x);
        let m = pool.mul(k, s);
        let e = pool.powi(m, 3);
        let two = pool.constant(2.0);
        let root = pool.sub(e, two);
        let mut b = TapeBuilder::new(&pool, &Direct);
        b.output(root);
        let tape = b.finish();
        let inp = at(&[0.7], &[1.3]);
        let mut regs = tape.scratch();
        let mut out = [0.0];
        tape.eval(&inp, &mut regs, &mut out);
        let expected = (1.3 * 0.7f64.sin()).powi(3) - 2.0;
        assert_eq!(out[0], expected);
        assert_eq!(apply(Node::Add(root, root), |_| 1.0), 2.0);
    }

    #[test]
    fn a_restricted_tape_computes_only_the_kept_outputs() {
        // A chain x1 = y0 + y1, x2 = x1 + y2, x3 = x2 + y3 and an unrelated sin(y4):
        // keeping x2 keeps its two additions and three reads, nothing of x3 or sin.
        let mut pool = ExprPool::new();
        let y: Vec<ExprId> = (0..5).map(|i| pool.var(VarId(i))).collect();
        let x1 = pool.add(y[0], y[1]);
        let x2 = pool.add(x1, y[2]);
        let x3 = pool.add(x2, y[3]);
        let other = pool.f1(Func1::Sin, y[4]);
        let mut b = TapeBuilder::new(&pool, &Direct);
        for root in [x1, x2, x3, other] {
            b.output(root);
        }
        let tape = b.finish();
        let values = [0.5, 1.25, -2.0, 3.0, 0.3];
        let inp = at(&values, &[]);
        let mut full = [0.0; 4];
        tape.eval(&inp, &mut tape.scratch(), &mut full);
        let kept = tape.restricted(&[1, 0]);
        assert_eq!(kept.ops.len(), 5, "{:?}", kept.ops);
        let mut out = [0.0; 2];
        kept.eval(&inp, &mut kept.scratch(), &mut out);
        assert_eq!(out, [full[1], full[0]]);
        assert_eq!(out, [0.5 + 1.25 - 2.0, 0.5 + 1.25]);
    }

    #[test]
    fn parameter_only_subexpressions_are_lifted_into_slots() {
        let mut pool = ExprPool::new();
        let x = pool.var(VarId(0));
        let (ki, kp) = (pool.param(ParamId(0)), pool.param(ParamId(1)));
        let ratio = pool.div(ki, kp);
        let root = pool.mul(ratio, x);
        let (tape, hoisted) = hoisting_tape(&pool, &[root, kp]);
        // `Ki / Kp` became slot 2; the tape multiplies it with x and reads Kp itself.
        assert_eq!(hoisted.roots, vec![Lifted::Value(ratio)]);
        assert_eq!(tape.ops, vec![Op::Y(0), Op::P(2), Op::Mul(1, 0), Op::P(1)]);
    }

    #[test]
    fn sums_of_parameter_terms_are_formed_from_shared_slots() {
        // An RC stage's diagonal `1/R1 - (-1/R2)` and off-diagonal `-1/R2`, next to
        // the residual's `x / R2`: every one reads the two reciprocal slots.
        let mut pool = ExprPool::new();
        let x = pool.var(VarId(0));
        let (r1, r2) = (pool.param(ParamId(0)), pool.param(ParamId(1)));
        let (one, minus_one) = (pool.constant(1.0), pool.constant(-1.0));
        let g1 = pool.div(one, r1);
        let minus_g2 = pool.div(minus_one, r2);
        let diagonal = pool.sub(g1, minus_g2);
        let current = pool.div(x, r2);
        let (tape, hoisted) = hoisting_tape(&pool, &[current, diagonal, minus_g2]);
        assert_eq!(hoisted.roots, vec![Lifted::Reciprocal(r2), Lifted::Reciprocal(r1)]);
        let (r1, r2) = (250.0, 4e3);
        let p = [r1, r2, 1.0 / r2, 1.0 / r1];
        let inp = at(&[3.0], &p);
        let mut out = [0.0; 3];
        tape.eval(&inp, &mut tape.scratch(), &mut out);
        assert_eq!(out, [3.0 * (1.0 / r2), 1.0 / r1 - -1.0 / r2, -1.0 / r2]);
    }

    #[test]
    fn divisions_by_parameter_expressions_multiply_by_a_lifted_reciprocal() {
        let mut pool = ExprPool::new();
        let (x, y) = (pool.var(VarId(0)), pool.var(VarId(1)));
        let (r, c) = (pool.param(ParamId(0)), pool.param(ParamId(1)));
        let rc = pool.mul(r, c);
        let (i, tau) = (pool.div(x, r), pool.div(y, rc));
        let root = pool.add(i, tau);
        let (tape, hoisted) = hoisting_tape(&pool, &[root]);
        assert_eq!(hoisted.roots, vec![Lifted::Reciprocal(r), Lifted::Reciprocal(rc)]);
        assert!(!tape.ops.iter().any(|op| matches!(op, Op::Div(..))), "{:?}", tape.ops);
        // The slots hold 1 / R and 1 / (R C), from the parameters.
        let mut d = TapeBuilder::new(&pool, &Direct);
        for &l in &hoisted.roots {
            d.output_lifted(l);
        }
        let derived = d.finish();
        let p = [250.0, 4e-3];
        let no_state = at(&[], &p);
        let mut slots = [p[0], p[1], 0.0, 0.0];
        derived.eval(&no_state, &mut derived.scratch(), &mut slots[2..]);
        assert_eq!(slots[2..], [1.0 / 250.0, 1.0 / (250.0 * 4e-3)]);
        let inp = Inputs {
            y: &[2.0, 3.0],
            p: &slots,
            ..no_state
        };
        let mut out = [0.0];
        tape.eval(&inp, &mut tape.scratch(), &mut out);
        assert!((out[0] - (2.0 / 250.0 + 3.0 / 1.0)).abs() < 1e-15);
    }
}
