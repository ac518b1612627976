//! The expression arena shared by every stage after flattening: hash-consed nodes
//! (so equal subexpressions are stored once, which gives common-subexpression
//! elimination for free), simplifying constructors, symbolic differentiation with
//! respect to a variable or to time, and a reference evaluator.

use std::hash::BuildHasher;

use hashbrown::HashTable;
use rustc_hash::{FxBuildHasher, FxHashMap as HashMap};

/// A continuous or discrete unknown of the flat model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct VarId(pub u32);

/// A parameter slot; values live outside the program and may change between runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ParamId(pub u32);

/// An event-generating relation; its boolean value only changes at events.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RelationId(pub u32);

/// A node of the arena.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ExprId(pub u32);

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Func1 {
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    Sinh,
    Cosh,
    Tanh,
    Exp,
    Log,
    Log10,
    Sqrt,
    Abs,
    Sign,
    /// The largest integer not above the argument, evaluated directly; the
    /// front end holds it between events where events are wanted.
    Floor,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Func2 {
    Atan2,
    Min,
    Max,
    /// `gaussian(seed, n)`: the `n`-th standard normal number of stream `seed`, a
    /// pure function so noise is reproducible and needs no generator state.
    Gaussian,
}

impl Func1 {
    /// Every function once, so native code can name one by its position.
    pub const ALL: [Func1; 16] = [
        Func1::Sin,
        Func1::Cos,
        Func1::Tan,
        Func1::Asin,
        Func1::Acos,
        Func1::Atan,
        Func1::Sinh,
        Func1::Cosh,
        Func1::Tanh,
        Func1::Exp,
        Func1::Log,
        Func1::Log10,
        Func1::Sqrt,
        Func1::Abs,
        Func1::Sign,
        Func1::Floor,
    ];
}

impl Func2 {
    pub const ALL: [Func2; 4] = [Func2::Atan2, Func2::Min, Func2::Max, Func2::Gaussian];
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CmpOp {
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
}

impl CmpOp {
    pub fn apply(self, a: f64, b: f64) -> bool {
        match self {
            CmpOp::Lt => a < b,
            CmpOp::Le => a <= b,
            CmpOp::Gt => a > b,
            CmpOp::Ge => a >= b,
            CmpOp::Eq => a == b,
            CmpOp::Ne => a != b,
        }
    }

    pub fn symbol(self) -> &'static str {
        match self {
            CmpOp::Lt => "<",
            CmpOp::Le => "<=",
            CmpOp::Gt => ">",
            CmpOp::Ge => ">=",
            CmpOp::Eq => "==",
            CmpOp::Ne => "<>",
        }
    }
}

/// One arena node. Booleans are numbers: 1 for true, 0 for false.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    /// A constant, stored as bits so nodes hash.
    Const(u64),
    Param(ParamId),
    Var(VarId),
    /// `der(v)`; the structural stage replaces these by derivative variables.
    Der(VarId),
    /// `pre(v)`: the value of a discrete variable before the current event (for a
    /// continuous variable, its left limit, which is its value).
    Pre(VarId),
    Time,
    Neg(ExprId),
    Add(ExprId, ExprId),
    Sub(ExprId, ExprId),
    Mul(ExprId, ExprId),
    Div(ExprId, ExprId),
    /// `a ^ n` with a constant integer exponent.
    Powi(ExprId, i32),
    Pow(ExprId, ExprId),
    F1(Func1, ExprId),
    F2(Func2, ExprId, ExprId),
    /// A comparison evaluated directly (inside `noEvent`, or in parameter code).
    Cmp(CmpOp, ExprId, ExprId),
    /// The held value of an event-generating relation.
    Relation(RelationId),
    And(ExprId, ExprId),
    Or(ExprId, ExprId),
    Not(ExprId),
    /// `if c then a else b`
    Select(ExprId, ExprId, ExprId),
    /// Lookup table `t` at `(a, b)` (`b` repeats `a` for 1-D tables): its value
    /// (`deriv` 0) or a partial derivative (1: along `a`, 2: along `b`).
    Table {
        table: u32,
        a: ExprId,
        b: ExprId,
        deriv: u8,
    },
}

/// The relation behind a [`Node::Relation`]: its zero-crossing function is `lhs - rhs`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Relation {
    pub op: CmpOp,
    pub lhs: ExprId,
    pub rhs: ExprId,
}

/// Values an expression can read while being evaluated outside the lowered program.
pub trait EvalContext {
    fn var(&self, v: VarId) -> f64;
    fn der(&self, v: VarId) -> f64;
    fn param(&self, p: ParamId) -> f64;
    fn time(&self) -> f64;
    fn relation(&self, r: RelationId) -> bool;
}

#[derive(Clone, Debug, Default)]
pub struct ExprPool {
    nodes: Vec<Node>,
    /// Hash-consing: the id of every node, hashed by the node itself, so that a node
    /// is stored once (in `nodes`) and the index takes 4 bytes per node. A large
    /// model has millions of nodes, and a map from node to id was a third of their
    /// memory.
    index: HashTable<ExprId>,
    /// The `Var` node of each variable that has one: variables are the most
    /// frequent lookup, and this one needs no hashing.
    var_nodes: Vec<Option<ExprId>>,
    relations: Vec<Relation>,
    relation_index: HashMap<(CmpOp, ExprId, ExprId), RelationId>,
    /// The relation as first written, before substitutions rebuilt it.
    relation_origin: Vec<RelationId>,
    tables: Vec<crate::table::Table>,
}

impl ExprPool {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn node(&self, id: ExprId) -> Node {
        self.nodes[id.0 as usize]
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    pub fn add_table(&mut self, table: crate::table::Table) -> u32 {
        self.tables.push(table);
        self.tables.len() as u32 - 1
    }

    pub fn tables(&self) -> &[crate::table::Table] {
        &self.tables
    }

    pub fn table(&mut self, table: u32, a: ExprId, b: ExprId, deriv: u8) -> ExprId {
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) => {
                let v = self.tables[table as usize].eval(x, y, deriv);
                self.constant(v)
            }
            _ => self.intern(Node::Table { table, a, b, deriv }),
        }
    }

    pub fn relations(&self) -> &[Relation] {
        &self.relations
    }

    pub fn relation(&self, r: RelationId) -> Relation {
        self.relations[r.0 as usize]
    }

    fn intern(&mut self, node: Node) -> ExprId {
        let next = ExprId(self.nodes.len() as u32);
        let nodes = &self.nodes;
        let node_of = |id: &ExprId| &nodes[id.0 as usize];
        let id = *self
            .index
            .entry(
                FxBuildHasher.hash_one(node),
                |id| *node_of(id) == node,
                |id| FxBuildHasher.hash_one(node_of(id)),
            )
            .or_insert(next)
            .get();
        if id == next {
            self.nodes.push(node);
        }
        id
    }

    pub fn constant(&mut self, value: f64) -> ExprId {
        // One zero: -0.0 and 0.0 are the same constant.
        let value = if value == 0.0 { 0.0 } else { value };
        self.intern(Node::Const(value.to_bits()))
    }

    pub fn as_const(&self, id: ExprId) -> Option<f64> {
        match self.node(id) {
            Node::Const(bits) => Some(f64::from_bits(bits)),
            _ => None,
        }
    }

    fn is_const(&self, id: ExprId, value: f64) -> bool {
        self.as_const(id) == Some(value)
    }

    pub fn param(&mut self, p: ParamId) -> ExprId {
        self.intern(Node::Param(p))
    }

    pub fn var(&mut self, v: VarId) -> ExprId {
        let i = v.0 as usize;
        if let Some(&Some(id)) = self.var_nodes.get(i) {
            return id;
        }
        let id = self.intern(Node::Var(v));
        if self.var_nodes.len() <= i {
            self.var_nodes.resize(i + 1, None);
        }
        self.var_nodes[i] = Some(id);
        id
    }

    pub fn der(&mut self, v: VarId) -> ExprId {
        self.intern(Node::Der(v))
    }

    pub fn pre(&mut self, v: VarId) -> ExprId {
        self.intern(Node::Pre(v))
    }

    pub fn time(&mut self) -> ExprId {
        self.intern(Node::Time)
    }

    pub fn neg(&mut self, a: ExprId) -> ExprId {
        match self.node(a) {
            Node::Const(_) => {
                let v = -self.as_const(a).unwrap_or_default();
                self.constant(v)
            }
            Node::Neg(inner) => inner,
            _ => self.intern(Node::Neg(a)),
        }
    }

    pub fn add(&mut self, a: ExprId, b: ExprId) -> ExprId {
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) => self.constant(x + y),
            (Some(x), _) if x == 0.0 => b,
            (_, Some(y)) if y == 0.0 => a,
            _ => match (self.node(a), self.node(b)) {
                (Node::Neg(na), Node::Neg(nb)) => {
                    let sum = self.add(na, nb);
                    self.neg(sum)
                }
                (_, Node::Neg(nb)) => self.sub(a, nb),
                (Node::Neg(na), _) => self.sub(b, na),
                _ => self.intern(Node::Add(a, b)),
            },
        }
    }

    pub fn sub(&mut self, a: ExprId, b: ExprId) -> ExprId {
        if a == b {
            return self.constant(0.0);
        }
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) => self.constant(x - y),
            (Some(x), _) if x == 0.0 => self.neg(b),
            (_, Some(y)) if y == 0.0 => a,
            _ => match (self.node(a), self.node(b)) {
                (Node::Neg(na), Node::Neg(nb)) => self.sub(nb, na),
                (_, Node::Neg(nb)) => self.add(a, nb),
                (Node::Neg(na), _) => {
                    let sum = self.add(na, b);
                    self.neg(sum)
                }
                _ => self.intern(Node::Sub(a, b)),
            },
        }
    }

    pub fn mul(&mut self, a: ExprId, b: ExprId) -> ExprId {
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) => self.constant(x * y),
            (Some(x), _) if x == 0.0 => a,
            (_, Some(y)) if y == 0.0 => b,
            (Some(x), _) if x == 1.0 => b,
            (_, Some(y)) if y == 1.0 => a,
            (Some(x), _) if x == -1.0 => self.neg(b),
            (_, Some(y)) if y == -1.0 => self.neg(a),
            _ => match self.signs(a, b) {
                Some((a, b, negate)) => {
                    let product = self.mul(a, b);
                    self.negate_if(negate, product)
                }
                None => self.intern(Node::Mul(a, b)),
            },
        }
    }

    /// Operands with their negations taken off, and whether the product or quotient
    /// then needs one (`-a * -b = a * b`, `-a / b = -(a / b)`): negations move out
    /// to where `+` and `-` absorb them. `None` if neither operand is negated.
    fn signs(&self, a: ExprId, b: ExprId) -> Option<(ExprId, ExprId, bool)> {
        match (self.node(a), self.node(b)) {
            (Node::Neg(x), Node::Neg(y)) => Some((x, y, false)),
            (Node::Neg(x), _) => Some((x, b, true)),
            (_, Node::Neg(y)) => Some((a, y, true)),
            _ => None,
        }
    }

    fn negate_if(&mut self, negate: bool, e: ExprId) -> ExprId {
        if negate {
            self.neg(e)
        } else {
            e
        }
    }

    pub fn div(&mut self, a: ExprId, b: ExprId) -> ExprId {
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) if y != 0.0 => self.constant(x / y),
            // `0 / b` stays: it is NaN where `b` is 0, which a run must report.
            (_, Some(y)) if y == 1.0 => a,
            (_, Some(y)) if y == -1.0 => self.neg(a),
            _ => match self.signs(a, b) {
                Some((a, b, negate)) => {
                    let quotient = self.div(a, b);
                    self.negate_if(negate, quotient)
                }
                None => self.intern(Node::Div(a, b)),
            },
        }
    }

    pub fn powi(&mut self, a: ExprId, n: i32) -> ExprId {
        match n {
            0 => self.constant(1.0),
            1 => a,
            _ => match self.as_const(a) {
                Some(x) => self.constant(x.powi(n)),
                None => self.intern(Node::Powi(a, n)),
            },
        }
    }

    pub fn pow(&mut self, a: ExprId, b: ExprId) -> ExprId {
        match self.as_const(b) {
            Some(e) if e.fract() == 0.0 && e.abs() < 64.0 => self.powi(a, e as i32),
            Some(e) if e == 0.5 => self.f1(Func1::Sqrt, a),
            _ => match (self.as_const(a), self.as_const(b)) {
                (Some(x), Some(y)) => self.constant(x.powf(y)),
                _ => self.intern(Node::Pow(a, b)),
            },
        }
    }

    pub fn f1(&mut self, f: Func1, a: ExprId) -> ExprId {
        match self.as_const(a) {
            Some(x) => self.constant(eval_f1(f, x)),
            None => self.intern(Node::F1(f, a)),
        }
    }

    pub fn f2(&mut self, f: Func2, a: ExprId, b: ExprId) -> ExprId {
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) => self.constant(eval_f2(f, x, y)),
            _ => self.intern(Node::F2(f, a, b)),
        }
    }

    pub fn cmp(&mut self, op: CmpOp, a: ExprId, b: ExprId) -> ExprId {
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) => self.constant(f64::from(u8::from(op.apply(x, y)))),
            _ => self.intern(Node::Cmp(op, a, b)),
        }
    }

    /// An event-generating relation: the same comparison always gets the same id.
    pub fn relation_node(&mut self, op: CmpOp, lhs: ExprId, rhs: ExprId) -> ExprId {
        let next = RelationId(self.relations.len() as u32);
        let id = *self.relation_index.entry((op, lhs, rhs)).or_insert(next);
        if id == next {
            self.relations.push(Relation { op, lhs, rhs });
            self.relation_origin.push(id);
        }
        self.intern(Node::Relation(id))
    }

    /// The relation `r` was rebuilt from, back to the one the source wrote.
    pub fn relation_origin(&self, r: RelationId) -> RelationId {
        self.relation_origin[r.0 as usize]
    }

    pub fn and(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.intern(Node::And(a, b))
    }

    pub fn or(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.intern(Node::Or(a, b))
    }

    pub fn not(&mut self, a: ExprId) -> ExprId {
        self.intern(Node::Not(a))
    }

    pub fn select(&mut self, c: ExprId, a: ExprId, b: ExprId) -> ExprId {
        if a == b {
            return a;
        }
        match self.as_const(c) {
            Some(x) if x != 0.0 => a,
            Some(_) => b,
            None => self.intern(Node::Select(c, a, b)),
        }
    }

    /// Operands of a node, in order.
    pub fn children(&self, id: ExprId) -> Children {
        let mut out = Children::default();
        match self.node(id) {
            Node::Const(_)
            | Node::Param(_)
            | Node::Var(_)
            | Node::Der(_)
            | Node::Pre(_)
            | Node::Time
            | Node::Relation(_) => {}
            Node::Neg(a) | Node::Powi(a, _) | Node::F1(_, a) | Node::Not(a) => out.push(a),
            Node::Add(a, b)
            | Node::Sub(a, b)
            | Node::Mul(a, b)
            | Node::Div(a, b)
            | Node::Pow(a, b)
            | Node::F2(_, a, b)
            | Node::Cmp(_, a, b)
            | Node::And(a, b)
            | Node::Or(a, b) => {
                out.push(a);
                out.push(b);
            }
            Node::Select(c, a, b) => {
                out.push(c);
                out.push(a);
                out.push(b);
            }
            Node::Table { a, b, .. } => {
                out.push(a);
                if b != a {
                    out.push(b);
                }
            }
        }
        out
    }

    /// Visits every node reachable from `roots` once, children before parents.
    pub fn postorder(&self, roots: &[ExprId], visit: impl FnMut(ExprId)) {
        self.postorder_until(roots, |_| false, visit);
    }

    /// As [`ExprPool::postorder`], but neither visits nor enters the nodes `done`
    /// accepts: the subexpressions a pass has already handled.
    fn postorder_until(&self, roots: &[ExprId], done: impl Fn(ExprId) -> bool, mut visit: impl FnMut(ExprId)) {
        // A set of the nodes seen, not a flag per arena node: traversals of one
        // equation must cost what the equation is, not what the whole model is.
        let mut seen = Seen::new();
        let mut stack: Vec<(ExprId, bool)> = Vec::with_capacity(16);
        stack.extend(roots.iter().rev().map(|&r| (r, false)));
        while let Some((id, expanded)) = stack.pop() {
            if expanded {
                visit(id);
                continue;
            }
            if done(id) || !seen.insert(id) {
                continue;
            }
            stack.push((id, true));
            for &c in self.children(id).as_slice().iter().rev() {
                if !seen.contains(c) {
                    stack.push((c, false));
                }
            }
        }
    }

    /// The nodes reachable from `root`, children before parents.
    pub fn postorder_list(&self, root: ExprId) -> Vec<ExprId> {
        self.postorder_list_until(root, |_| false)
    }

    /// The nodes reachable from `root` without entering those `done` accepts,
    /// children before parents.
    pub fn postorder_list_until(&self, root: ExprId, done: impl Fn(ExprId) -> bool) -> Vec<ExprId> {
        let mut order = Vec::with_capacity(16);
        self.postorder_until(&[root], done, |id| order.push(id));
        order
    }

    /// Variables (and `der` variables, flagged `true`) an expression reads, each once,
    /// sorted. Relations count with their operands.
    pub fn variables(&self, root: ExprId) -> Vec<(VarId, bool)> {
        let mut out = Vec::new();
        let mut roots = vec![root];
        let mut seen_rel = Vec::new();
        while let Some(r) = roots.pop() {
            self.postorder(&[r], |id| match self.node(id) {
                Node::Var(v) => out.push((v, false)),
                Node::Der(v) => out.push((v, true)),
                Node::Relation(rel) if !seen_rel.contains(&rel) => {
                    seen_rel.push(rel);
                    let rel = self.relation(rel);
                    roots.push(rel.lhs);
                    roots.push(rel.rhs);
                }
                _ => {}
            });
        }
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Rewrites variable, `der`, `pre` and parameter leaves through `map`, rebuilding
    /// (and simplifying) every node above a changed leaf. Relations are rebuilt too.
    pub fn substitute(
        &mut self,
        root: ExprId,
        map: &mut dyn FnMut(&mut ExprPool, Node) -> Option<ExprId>,
        memo: &mut impl Memo,
    ) -> ExprId {
        let order = self.postorder_list_until(root, |id| memo.lookup(id).is_some());
        for id in order {
            if memo.lookup(id).is_some() {
                continue;
            }
            let node = self.node(id);
            let get = |memo: &_, e: ExprId| Memo::lookup(memo, e).unwrap_or(e);
            let new = match node {
                Node::Var(_) | Node::Der(_) | Node::Pre(_) | Node::Param(_) => map(self, node).unwrap_or(id),
                Node::Relation(rel) => {
                    let r = self.relation(rel);
                    let lhs = self.substitute(r.lhs, map, memo);
                    let rhs = self.substitute(r.rhs, map, memo);
                    if lhs == r.lhs && rhs == r.rhs {
                        id
                    } else {
                        let fresh = self.relations.len();
                        let new = self.relation_node(r.op, lhs, rhs);
                        if let Node::Relation(nr) = self.node(new) {
                            if nr.0 as usize == fresh {
                                self.relation_origin[fresh] = self.relation_origin[rel.0 as usize];
                            }
                        }
                        new
                    }
                }
                // A node none of whose operands changed is itself: no rebuild, no
                // hash-consing lookup (most of an equation, in most substitutions).
                _ if self.children(id).as_slice().iter().all(|&c| get(memo, c) == c) => id,
                _ => self.rebuild(node, |e| get(memo, e)),
            };
            memo.remember(id, new);
        }
        memo.lookup(root).unwrap_or(root)
    }

    /// Re-creates `node` with its operands mapped, through the simplifying constructors.
    fn rebuild(&mut self, node: Node, f: impl Fn(ExprId) -> ExprId) -> ExprId {
        match node {
            Node::Const(_)
            | Node::Param(_)
            | Node::Var(_)
            | Node::Der(_)
            | Node::Pre(_)
            | Node::Time
            | Node::Relation(_) => self.intern(node),
            Node::Neg(a) => self.neg(f(a)),
            Node::Add(a, b) => self.add(f(a), f(b)),
            Node::Sub(a, b) => self.sub(f(a), f(b)),
            Node::Mul(a, b) => self.mul(f(a), f(b)),
            Node::Div(a, b) => self.div(f(a), f(b)),
            Node::Powi(a, n) => self.powi(f(a), n),
            Node::Pow(a, b) => self.pow(f(a), f(b)),
            Node::F1(g, a) => self.f1(g, f(a)),
            Node::F2(g, a, b) => self.f2(g, f(a), f(b)),
            Node::Cmp(op, a, b) => self.cmp(op, f(a), f(b)),
            Node::And(a, b) => self.and(f(a), f(b)),
            Node::Or(a, b) => self.or(f(a), f(b)),
            Node::Not(a) => self.not(f(a)),
            Node::Select(c, a, b) => self.select(f(c), f(a), f(b)),
            Node::Table { table, a, b, deriv } => self.table(table, f(a), f(b), deriv),
        }
    }

    /// `d root / d leaf` where `leaf` is a `Var` or `Der` node. Relations and
    /// comparisons are piecewise constant, so their derivative is zero. `memo` is
    /// scratch space, cleared first: a caller differentiating many times passes
    /// the same map and allocates it once.
    pub fn diff(&mut self, root: ExprId, leaf: Node, memo: &mut HashMap<ExprId, ExprId>) -> ExprId {
        let order = self.postorder_list(root);
        self.diff_in_order(&order, leaf, memo)
    }

    /// [`ExprPool::diff`] of the last node of `order`, a postorder list of it: a
    /// caller differentiating one root by many leaves walks it once. `memo` holds
    /// only derivatives that are not the constant zero, so the nodes that do not
    /// read `leaf`, most of a residual, cost a lookup of their operands and build
    /// nothing.
    pub fn diff_in_order(&mut self, order: &[ExprId], leaf: Node, memo: &mut HashMap<ExprId, ExprId>) -> ExprId {
        memo.clear();
        let zero = self.constant(0.0);
        let one = self.constant(1.0);
        for &id in order {
            let node = self.node(id);
            let result = match node {
                Node::Var(_) | Node::Der(_) if node == leaf => one,
                Node::Var(_)
                | Node::Der(_)
                | Node::Const(_)
                | Node::Param(_)
                | Node::Pre(_)
                | Node::Time
                | Node::Relation(_)
                | Node::Cmp(..)
                | Node::And(..)
                | Node::Or(..)
                | Node::Not(_) => continue,
                _ if self.zero_preserving(node)
                    && self.children(id).as_slice().iter().all(|e| !memo.contains_key(e)) =>
                {
                    continue
                }
                _ => self.diff_node(node, id, |e| memo.get(&e).copied().unwrap_or(zero)),
            };
            if result != zero {
                memo.insert(id, result);
            }
        }
        order.last().and_then(|root| memo.get(root)).copied().unwrap_or(zero)
    }

    /// `true` if the chain rule gives `node` the constant zero whenever its operands'
    /// derivatives are all zero. Not so for `a ^ b` and `atan2`, whose rules keep a
    /// `0 / a` (NaN where `a` is 0), nor for a product with a constant that is not
    /// finite (`0 * inf` is NaN).
    fn zero_preserving(&self, node: Node) -> bool {
        match node {
            Node::Pow(..) | Node::F2(Func2::Atan2, ..) => false,
            Node::Mul(a, b) => [a, b].iter().all(|&e| self.as_const(e).map_or(true, f64::is_finite)),
            _ => true,
        }
    }

    /// Total time derivative `d root / dt`: every variable `v` contributes
    /// `d root / d v * dv(v)`, where `dv` names the derivative of `v` as an expression.
    pub fn time_derivative(&mut self, root: ExprId, dv: &mut dyn FnMut(&mut ExprPool, VarId) -> ExprId) -> ExprId {
        let order = self.postorder_list(root);
        let zero = self.constant(0.0);
        let one = self.constant(1.0);
        let mut memo: HashMap<ExprId, ExprId> = HashMap::default();
        for id in order {
            let node = self.node(id);
            let result = match node {
                Node::Var(v) => dv(self, v),
                Node::Time => one,
                // `der` leaves are replaced by derivative variables before any time
                // differentiation happens; reaching one is a compiler bug, surfaced
                // as a NaN residual rather than a crash.
                Node::Der(_) => self.constant(f64::NAN),
                Node::Const(_)
                | Node::Param(_)
                | Node::Pre(_)
                | Node::Relation(_)
                | Node::Cmp(..)
                | Node::And(..)
                | Node::Or(..)
                | Node::Not(_) => zero,
                _ => {
                    let memo_ref = &memo;
                    self.diff_node(node, id, |e| memo_ref.get(&e).copied().unwrap_or(zero))
                }
            };
            memo.insert(id, result);
        }
        memo.get(&root).copied().unwrap_or(zero)
    }

    /// The chain rule for one interior node, given the derivatives of its operands.
    fn diff_node(&mut self, node: Node, id: ExprId, d: impl Fn(ExprId) -> ExprId) -> ExprId {
        match node {
            Node::Neg(a) => self.neg(d(a)),
            Node::Add(a, b) => self.add(d(a), d(b)),
            Node::Sub(a, b) => self.sub(d(a), d(b)),
            Node::Mul(a, b) => {
                let l = self.mul(d(a), b);
                let r = self.mul(a, d(b));
                self.add(l, r)
            }
            Node::Div(a, b) => {
                // (a' b - a b') / b^2 written as a'/b - (a/b) b'/b to reuse `id`;
                // a part whose derivative is zero drops out.
                let (da, db) = (d(a), d(b));
                let l = if self.as_const(da) == Some(0.0) {
                    da
                } else {
                    self.div(da, b)
                };
                if self.as_const(db) == Some(0.0) {
                    return l;
                }
                let q = self.mul(id, db);
                let r = self.div(q, b);
                self.sub(l, r)
            }
            Node::Powi(a, n) => {
                let pow = self.powi(a, n - 1);
                let coef = self.constant(f64::from(n));
                let k = self.mul(coef, pow);
                self.mul(k, d(a))
            }
            Node::Pow(a, b) => {
                // d(a^b) = a^b (b' ln a + b a'/a)
                let ln_a = self.f1(Func1::Log, a);
                let t1 = self.mul(d(b), ln_a);
                let ratio = self.div(d(a), a);
                let t2 = self.mul(b, ratio);
                let s = self.add(t1, t2);
                self.mul(id, s)
            }
            Node::F1(f, a) => {
                let da = d(a);
                if self.is_const(da, 0.0) {
                    return da;
                }
                let outer = self.f1_derivative(f, a, id);
                self.mul(outer, da)
            }
            Node::F2(f, a, b) => {
                let (da, db) = (d(a), d(b));
                match f {
                    Func2::Atan2 => {
                        // atan2(a, b)' = (b a' - a b') / (a^2 + b^2)
                        let num_l = self.mul(b, da);
                        let num_r = self.mul(a, db);
                        let num = self.sub(num_l, num_r);
                        let a2 = self.powi(a, 2);
                        let b2 = self.powi(b, 2);
                        let den = self.add(a2, b2);
                        self.div(num, den)
                    }
                    Func2::Min | Func2::Max => {
                        let op = if f == Func2::Min { CmpOp::Lt } else { CmpOp::Gt };
                        let c = self.cmp(op, a, b);
                        self.select(c, da, db)
                    }
                    Func2::Gaussian => self.constant(0.0),
                }
            }
            Node::Select(c, a, b) => {
                let (da, db) = (d(a), d(b));
                self.select(c, da, db)
            }
            // Derivatives of a table's derivative are taken as zero: they only enter
            // Jacobians of differentiated equations, where Newton tolerates it.
            Node::Table { deriv, .. } if deriv != 0 => self.constant(0.0),
            Node::Table { table, a, b, .. } => {
                let ta = self.table(table, a, b, 1);
                let mut out = self.mul(ta, d(a));
                if b != a {
                    let tb = self.table(table, a, b, 2);
                    let part = self.mul(tb, d(b));
                    out = self.add(out, part);
                }
                out
            }
            _ => self.constant(0.0),
        }
    }

    /// `f'(a)` given `a` and the node `f(a)` itself.
    fn f1_derivative(&mut self, f: Func1, a: ExprId, fa: ExprId) -> ExprId {
        let one = self.constant(1.0);
        match f {
            Func1::Sin => self.f1(Func1::Cos, a),
            Func1::Cos => {
                let s = self.f1(Func1::Sin, a);
                self.neg(s)
            }
            Func1::Tan => {
                let t2 = self.powi(fa, 2);
                self.add(one, t2)
            }
            Func1::Asin | Func1::Acos => {
                let a2 = self.powi(a, 2);
                let r = self.sub(one, a2);
                let s = self.f1(Func1::Sqrt, r);
                let inv = self.div(one, s);
                if f == Func1::Asin {
                    inv
                } else {
                    self.neg(inv)
                }
            }
            Func1::Atan => {
                let a2 = self.powi(a, 2);
                let den = self.add(one, a2);
                self.div(one, den)
            }
            Func1::Sinh => self.f1(Func1::Cosh, a),
            Func1::Cosh => self.f1(Func1::Sinh, a),
            Func1::Tanh => {
                let t2 = self.powi(fa, 2);
                self.sub(one, t2)
            }
            Func1::Exp => fa,
            Func1::Log => self.div(one, a),
            Func1::Log10 => {
                let k = self.constant(std::f64::consts::LN_10);
                let den = self.mul(k, a);
                self.div(one, den)
            }
            Func1::Sqrt => {
                let two = self.constant(2.0);
                let den = self.mul(two, fa);
                self.div(one, den)
            }
            Func1::Abs => self.f1(Func1::Sign, a),
            Func1::Sign | Func1::Floor => self.constant(0.0),
        }
    }

    /// Evaluates an expression directly; used for parameters, start values and checks,
    /// never on the simulation's hot path.
    pub fn eval(&self, root: ExprId, ctx: &dyn EvalContext) -> f64 {
        let mut values: HashMap<ExprId, f64> = HashMap::default();
        self.postorder(&[root], |id| {
            let get = |e: ExprId| values.get(&e).copied().unwrap_or(f64::NAN);
            let v = match self.node(id) {
                Node::Const(bits) => f64::from_bits(bits),
                Node::Param(p) => ctx.param(p),
                Node::Var(x) => ctx.var(x),
                Node::Der(x) => ctx.der(x),
                Node::Pre(x) => ctx.var(x),
                Node::Time => ctx.time(),
                Node::Relation(r) => f64::from(u8::from(ctx.relation(r))),
                Node::Table { table, a, b, deriv } => self.tables[table as usize].eval(get(a), get(b), deriv),
                node => apply(node, get),
            };
            values.insert(id, v);
        });
        values.get(&root).copied().unwrap_or(f64::NAN)
    }
}

/// The value of an interior node from its operands' values; shared by the reference
/// evaluator and the lowered program so both agree bit for bit.
pub fn apply(node: Node, get: impl Fn(ExprId) -> f64) -> f64 {
    let truth = |x: f64| x != 0.0;
    let num = |b: bool| f64::from(u8::from(b));
    match node {
        Node::Neg(a) => -get(a),
        Node::Add(a, b) => get(a) + get(b),
        Node::Sub(a, b) => get(a) - get(b),
        Node::Mul(a, b) => get(a) * get(b),
        Node::Div(a, b) => get(a) / get(b),
        Node::Powi(a, n) => get(a).powi(n),
        Node::Pow(a, b) => get(a).powf(get(b)),
        Node::F1(f, a) => eval_f1(f, get(a)),
        Node::F2(f, a, b) => eval_f2(f, get(a), get(b)),
        Node::Cmp(op, a, b) => num(op.apply(get(a), get(b))),
        Node::And(a, b) => num(truth(get(a)) && truth(get(b))),
        Node::Or(a, b) => num(truth(get(a)) || truth(get(b))),
        Node::Not(a) => num(!truth(get(a))),
        Node::Select(c, a, b) => {
            if truth(get(c)) {
                get(a)
            } else {
                get(b)
            }
        }
        Node::Const(_)
        | Node::Param(_)
        | Node::Var(_)
        | Node::Der(_)
        | Node::Pre(_)
        | Node::Time
        | Node::Relation(_)
        | Node::Table { .. } => f64::NAN,
    }
}

pub fn eval_f1(f: Func1, x: f64) -> f64 {
    match f {
        Func1::Sin => x.sin(),
        Func1::Cos => x.cos(),
        Func1::Tan => x.tan(),
        Func1::Asin => x.asin(),
        Func1::Acos => x.acos(),
        Func1::Atan => x.atan(),
        Func1::Sinh => x.sinh(),
        Func1::Cosh => x.cosh(),
        Func1::Tanh => x.tanh(),
        Func1::Exp => x.exp(),
        Func1::Log => x.ln(),
        Func1::Log10 => x.log10(),
        Func1::Sqrt => x.sqrt(),
        Func1::Abs => x.abs(),
        Func1::Floor => x.floor(),
        Func1::Sign => {
            if x > 0.0 {
                1.0
            } else if x < 0.0 {
                -1.0
            } else {
                0.0
            }
        }
    }
}

pub fn eval_f2(f: Func2, x: f64, y: f64) -> f64 {
    match f {
        Func2::Atan2 => x.atan2(y),
        Func2::Min => x.min(y),
        Func2::Max => x.max(y),
        Func2::Gaussian => gaussian(x, y),
    }
}

/// What [`ExprPool::substitute`] remembers of the nodes it has rewritten: a hash
/// map for a few expressions, a [`DenseMemo`] for a pass over a whole model.
pub trait Memo {
    fn lookup(&self, id: ExprId) -> Option<ExprId>;
    fn remember(&mut self, id: ExprId, new: ExprId);
}

impl Memo for HashMap<ExprId, ExprId> {
    fn lookup(&self, id: ExprId) -> Option<ExprId> {
        self.get(&id).copied()
    }

    fn remember(&mut self, id: ExprId, new: ExprId) {
        self.insert(id, new);
    }
}

/// A memo indexed by node, for substitutions over every equation of a model: a
/// hash map of millions of entries misses the cache at every lookup. Create one
/// per whole-model pass, never per expression (it is as large as the arena).
pub struct DenseMemo(Vec<u32>);

impl DenseMemo {
    const ABSENT: u32 = u32::MAX;

    pub fn new(pool: &ExprPool) -> Self {
        DenseMemo(vec![Self::ABSENT; pool.len()])
    }
}

impl Memo for DenseMemo {
    fn lookup(&self, id: ExprId) -> Option<ExprId> {
        self.0
            .get(id.0 as usize)
            .copied()
            .filter(|&v| v != Self::ABSENT)
            .map(ExprId)
    }

    fn remember(&mut self, id: ExprId, new: ExprId) {
        let i = id.0 as usize;
        if i >= self.0.len() {
            self.0.resize(i + 1, Self::ABSENT);
        }
        self.0[i] = new.0;
    }
}

/// The nodes one traversal has seen: a short list searched linearly while the
/// expression is small, as most equations are, and a hash set beyond that.
struct Seen {
    few: [ExprId; Seen::FEW],
    len: usize,
    many: rustc_hash::FxHashSet<ExprId>,
}

impl Seen {
    const FEW: usize = 32;

    /// The short list lives inline: traversals run millions of times on a large
    /// model, and most never outgrow it.
    fn new() -> Self {
        Seen {
            few: [ExprId(0); Self::FEW],
            len: 0,
            many: rustc_hash::FxHashSet::default(),
        }
    }

    /// `true` if `id` was not seen before.
    fn insert(&mut self, id: ExprId) -> bool {
        if self.many.is_empty() {
            if self.few[..self.len].contains(&id) {
                return false;
            }
            if self.len < Self::FEW {
                self.few[self.len] = id;
                self.len += 1;
                return true;
            }
            self.many.extend(self.few);
        }
        self.many.insert(id)
    }

    fn contains(&self, id: ExprId) -> bool {
        if self.many.is_empty() {
            self.few[..self.len].contains(&id)
        } else {
            self.many.contains(&id)
        }
    }
}

/// A standard normal number from a stream seed and an index: SplitMix64 hashing of
/// both gives two uniform numbers, Box–Muller turns them into a normal one.
pub fn gaussian(seed: f64, index: f64) -> f64 {
    let mix = |mut z: u64| {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    let key = mix((seed as i64 as u64) ^ mix(index as i64 as u64));
    let unit = |bits: u64| ((bits >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
    let (u1, u2) = (unit(key), unit(mix(key)));
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Operands of one node without allocating.
#[derive(Default, Clone, Copy)]
pub struct Children {
    items: [ExprId; 3],
    len: usize,
}

impl Children {
    fn push(&mut self, e: ExprId) {
        self.items[self.len] = e;
        self.len += 1;
    }

    pub fn as_slice(&self) -> &[ExprId] {
        &self.items[..self.len]
    }
}

impl Default for ExprId {
    fn default() -> Self {
        ExprId(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn negations_fold_into_sums_and_out_of_products() {
        let mut pool = ExprPool::new();
        let (a, b) = (pool.var(VarId(0)), pool.param(ParamId(0)));
        let (na, nb) = (pool.neg(a), pool.neg(b));
        // The connection convention's `-(-(x) / -R)` is `-(x / R)`: one negation left.
        let quotient = pool.div(na, nb);
        let flipped = pool.neg(quotient);
        let plain = pool.div(a, b);
        let expected = pool.neg(plain);
        assert_eq!(flipped, expected);
        // ... which a sum absorbs: `c + -(x / R)` is `c - x / R`.
        let c = pool.var(VarId(1));
        let sum = pool.add(c, flipped);
        assert_eq!(pool.node(sum), Node::Sub(c, plain));
        let product = pool.mul(na, nb);
        assert_eq!(pool.node(product), Node::Mul(a, b));
        let difference = pool.add(na, b);
        assert_eq!(pool.node(difference), Node::Sub(b, a));
        let both = pool.sub(na, nb);
        assert_eq!(pool.node(both), Node::Sub(b, a));
    }

    /// Variables `x_k` at `values[k]`, no parameters or derivatives.
    struct At(Vec<f64>);

    impl EvalContext for At {
        fn var(&self, v: VarId) -> f64 {
            self.0[v.0 as usize]
        }
        fn der(&self, _: VarId) -> f64 {
            f64::NAN
        }
        fn param(&self, _: ParamId) -> f64 {
            f64::NAN
        }
        fn time(&self) -> f64 {
            0.0
        }
        fn relation(&self, _: RelationId) -> bool {
            false
        }
    }

    #[test]
    fn derivatives_skip_what_does_not_read_the_leaf_but_keep_its_nans() {
        let mut pool = ExprPool::new();
        let [x, y, z, w] = [0, 1, 2, 3].map(|k| pool.var(VarId(k)));
        let leaf = Node::Var(VarId(0));
        let mut memo = HashMap::default();
        // d/dx (x y + sin z + w / z) is y itself: the other terms build nothing.
        let xy = pool.mul(x, y);
        let s = pool.f1(Func1::Sin, z);
        let q = pool.div(w, z);
        let t = pool.add(xy, s);
        let f = pool.add(t, q);
        let _ = (pool.constant(0.0), pool.constant(1.0));
        let before = pool.len();
        assert_eq!(pool.diff(f, leaf, &mut memo), y);
        assert_eq!(pool.len(), before);
        // d/dx (x + z^w) and d/dx (x + inf * y) are NaN where the chain rule of the
        // other term reads 0 / z (z = 0) or 0 * inf, as they always were.
        let at = At(vec![2.0, 3.0, 0.0, 1.5]);
        let p = pool.pow(z, w);
        let f = pool.add(x, p);
        let d = pool.diff(f, leaf, &mut memo);
        assert!(pool.eval(d, &at).is_nan());
        assert_eq!(pool.eval(d, &At(vec![2.0, 3.0, 4.0, 1.5])), 1.0);
        let inf = pool.constant(f64::INFINITY);
        let g = pool.mul(inf, y);
        let f = pool.add(x, g);
        let d = pool.diff(f, leaf, &mut memo);
        assert!(pool.eval(d, &at).is_nan());
    }
}
