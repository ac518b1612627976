//! Alias elimination: equations `a = b`, `a = -b` and `a = <parameter expression>`
//! (the bulk of what connections produce) are removed and the eliminated variables
//! rewritten in terms of a representative, so the DAE handed to the structural stage
//! is several times smaller than the flat model.

use rustc_hash::FxHashMap as HashMap;

use crate::expr::{DenseMemo, ExprId, ExprPool, Node, VarId};
use crate::flat::{FlatEquation, FlatModel};

/// How a flat variable is computed after alias elimination.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Alias {
    /// Still an unknown.
    Keep,
    /// `sign * rep`, where `rep` is kept.
    Of { sign: f64, rep: VarId },
    /// A function of parameters only.
    Value(ExprId),
}

#[derive(Clone, Debug)]
pub struct Simplified {
    pub flat: FlatModel,
    pub alias: Vec<Alias>,
    /// Equations removed as aliases, for `ehac check`.
    pub removed: usize,
}

/// `c + s * v` for one variable, or `s1 * a + s2 * b` for two, read off a residual.
enum Shape {
    Bind { var: VarId, sign: f64, rest: ExprId },
    Pair { a: VarId, b: VarId, sign: f64 },
}

pub fn eliminate(mut flat: FlatModel) -> Simplified {
    fold_structural(&mut flat);
    let n = flat.vars.len();
    let differentiated = differentiated_vars(&flat);
    let discrete: Vec<bool> = flat.vars.iter().map(|v| v.discrete).collect();
    // Signed union-find: value(v) = sign[v] * value(parent[v]).
    let mut parent: Vec<usize> = (0..n).collect();
    let mut sign = vec![1.0; n];
    let mut bound: Vec<Option<ExprId>> = vec![None; n];
    // Per set root: whether the set holds one of the model's inputs or outputs. Such
    // a set is never bound to a value nor merged with another such set, and its
    // interface variable represents it, so each stays an unknown of its own name.
    let mut pinned = vec![false; n];
    for &v in flat.inputs.iter().chain(&flat.outputs) {
        pinned[v.0 as usize] = true;
    }
    let mut keep = Vec::new();
    let mut removed = 0;
    for eq in std::mem::take(&mut flat.equations) {
        let shape = shape(&mut flat.pool, eq.residual, &discrete);
        let merged = match shape {
            Some(Shape::Pair { a, b, sign: s }) => {
                let (ra, sa) = find(&mut parent, &mut sign, a.0 as usize);
                let (rb, sb) = find(&mut parent, &mut sign, b.0 as usize);
                // a = s * b  =>  sa * A = s * sb * B
                let fixed = |r: usize| bound[r].is_some() || pinned[r];
                if ra == rb || (fixed(ra) && fixed(rb)) {
                    false
                } else {
                    let rel = s * sb * sa;
                    let (child, root) = if pinned[ra] || (!pinned[rb] && prefer(&flat, &differentiated, ra, rb)) {
                        (rb, ra)
                    } else {
                        (ra, rb)
                    };
                    parent[child] = root;
                    sign[child] = rel;
                    pinned[root] |= pinned[child];
                    if let Some(value) = bound[child].take() {
                        // child = rel * root, so root = child / rel = rel * child.
                        let k = flat.pool.constant(rel);
                        bound[root] = Some(flat.pool.mul(k, value));
                    }
                    carry_start(&mut flat, child, root, rel);
                    true
                }
            }
            Some(Shape::Bind { var, sign: s, rest }) => {
                // s * var + rest = 0  =>  var = -rest / s
                let (r, sr) = find(&mut parent, &mut sign, var.0 as usize);
                if bound[r].is_some() || pinned[r] {
                    false
                } else {
                    let k = flat.pool.constant(-1.0 / (s * sr));
                    bound[r] = Some(flat.pool.mul(k, rest));
                    true
                }
            }
            None => false,
        };
        if merged {
            removed += 1;
        } else {
            keep.push(eq);
        }
    }
    let mut alias = vec![Alias::Keep; n];
    for v in 0..n {
        let (r, s) = find(&mut parent, &mut sign, v);
        alias[v] = match bound[r] {
            Some(value) => {
                let k = flat.pool.constant(s);
                Alias::Value(flat.pool.mul(k, value))
            }
            None if r == v => Alias::Keep,
            None => Alias::Of {
                sign: s,
                rep: VarId(r as u32),
            },
        };
    }
    let mut memo = DenseMemo::new(&flat.pool);
    let zero = flat.pool.constant(0.0);
    let mut rewrite = |pool: &mut ExprPool, node: Node| -> Option<ExprId> {
        match node {
            Node::Var(v) => match alias[v.0 as usize] {
                Alias::Keep => None,
                Alias::Of { sign, rep } => {
                    let r = pool.var(rep);
                    Some(if sign < 0.0 { pool.neg(r) } else { r })
                }
                Alias::Value(e) => Some(e),
            },
            Node::Der(v) => match alias[v.0 as usize] {
                Alias::Keep => None,
                Alias::Of { sign, rep } => {
                    let r = pool.der(rep);
                    Some(if sign < 0.0 { pool.neg(r) } else { r })
                }
                Alias::Value(_) => Some(zero),
            },
            // The left limit of an alias is the alias of the left limit.
            Node::Pre(v) => match alias[v.0 as usize] {
                Alias::Keep => None,
                Alias::Of { sign, rep } => {
                    let r = pool.pre(rep);
                    Some(if sign < 0.0 { pool.neg(r) } else { r })
                }
                Alias::Value(e) => Some(e),
            },
            _ => None,
        }
    };
    let mut rewrite_all = |pool: &mut ExprPool, eqs: Vec<FlatEquation>| -> Vec<FlatEquation> {
        eqs.into_iter()
            .map(|eq| FlatEquation {
                residual: pool.substitute(eq.residual, &mut rewrite, &mut memo),
                ..eq
            })
            .collect()
    };
    flat.equations = rewrite_all(&mut flat.pool, keep);
    let initial = std::mem::take(&mut flat.initial_equations);
    flat.initial_equations = rewrite_all(&mut flat.pool, initial);
    for when in &mut flat.whens {
        for branch in &mut when.branches {
            if let crate::flat::Trigger::Condition(c) = branch.trigger {
                branch.trigger = crate::flat::Trigger::Condition(flat.pool.substitute(c, &mut rewrite, &mut memo));
            }
            for (_, value, _) in branch.assignments.iter_mut().chain(branch.reinits.iter_mut()) {
                *value = flat.pool.substitute(*value, &mut rewrite, &mut memo);
            }
        }
    }
    for a in &mut flat.asserts {
        a.condition = flat.pool.substitute(a.condition, &mut rewrite, &mut memo);
    }
    Simplified { flat, alias, removed }
}

/// Structural parameters are fixed at compile time: their values are folded into
/// every expression, so `if` on one selects a branch and a zero factor removes a
/// term (`0 * der(q)` leaves `q` algebraic). Run-time parameters stay slots.
fn fold_structural(flat: &mut FlatModel) {
    if !flat.params.iter().any(|p| p.structural) {
        return;
    }
    struct Params<'a>(&'a FlatModel, std::cell::RefCell<Vec<Option<f64>>>);
    impl crate::expr::EvalContext for Params<'_> {
        fn var(&self, _: VarId) -> f64 {
            f64::NAN
        }
        fn der(&self, _: VarId) -> f64 {
            f64::NAN
        }
        fn param(&self, p: crate::expr::ParamId) -> f64 {
            if let Some(v) = self.1.borrow()[p.0 as usize] {
                return v;
            }
            // Structural parameters depend on constants and other parameters'
            // defaults; a cycle was reported by the parameter ordering already.
            self.1.borrow_mut()[p.0 as usize] = Some(f64::NAN);
            let v = self.0.pool.eval(self.0.params[p.0 as usize].value, self);
            self.1.borrow_mut()[p.0 as usize] = Some(v);
            v
        }
        fn time(&self) -> f64 {
            f64::NAN
        }
        fn relation(&self, _: crate::expr::RelationId) -> bool {
            false
        }
    }
    let values: Vec<Option<f64>> = {
        let ctx = Params(flat, std::cell::RefCell::new(vec![None; flat.params.len()]));
        flat.params
            .iter()
            .enumerate()
            .map(|(i, p)| {
                p.structural
                    .then(|| crate::expr::EvalContext::param(&ctx, crate::expr::ParamId(i as u32)))
            })
            .collect()
    };
    let mut memo = HashMap::default();
    let mut fold = |pool: &mut ExprPool, node: Node| match node {
        Node::Param(p) => values[p.0 as usize].map(|v| pool.constant(v)),
        _ => None,
    };
    for eq in flat.equations.iter_mut().chain(flat.initial_equations.iter_mut()) {
        eq.residual = flat.pool.substitute(eq.residual, &mut fold, &mut memo);
    }
    for var in &mut flat.vars {
        if let Some(s) = var.start {
            var.start = Some(flat.pool.substitute(s, &mut fold, &mut memo));
        }
    }
    for param in &mut flat.params {
        param.value = flat.pool.substitute(param.value, &mut fold, &mut memo);
    }
    for when in &mut flat.whens {
        for b in &mut when.branches {
            b.trigger = match b.trigger {
                crate::flat::Trigger::Condition(c) => {
                    crate::flat::Trigger::Condition(flat.pool.substitute(c, &mut fold, &mut memo))
                }
                crate::flat::Trigger::Sample { start, period } => crate::flat::Trigger::Sample {
                    start: flat.pool.substitute(start, &mut fold, &mut memo),
                    period: flat.pool.substitute(period, &mut fold, &mut memo),
                },
            };
            for a in b.assignments.iter_mut().chain(b.reinits.iter_mut()) {
                a.1 = flat.pool.substitute(a.1, &mut fold, &mut memo);
            }
        }
    }
    for a in &mut flat.asserts {
        a.condition = flat.pool.substitute(a.condition, &mut fold, &mut memo);
    }
}

fn find(parent: &mut [usize], sign: &mut [f64], v: usize) -> (usize, f64) {
    let mut path = Vec::new();
    let mut x = v;
    while parent[x] != x {
        path.push(x);
        x = parent[x];
    }
    // Compress, from the node nearest the root down, so each sign is relative to the root.
    for &p in path.iter().rev() {
        let up = parent[p];
        if up != x {
            sign[p] *= sign[up];
        }
        parent[p] = x;
    }
    (x, if v == x { 1.0 } else { sign[v] })
}

/// `true` if `a` should represent the merged set rather than `b`: a differentiated
/// variable first, then one with a start value, then the shorter (declared) name.
fn prefer(flat: &FlatModel, differentiated: &[bool], a: usize, b: usize) -> bool {
    let key = |v: usize| {
        let var = &flat.vars[v];
        (
            !differentiated[v],
            var.start.is_none(),
            var.name.matches('.').count(),
            var.name.len(),
            v,
        )
    };
    key(a) < key(b)
}

/// The set's representative takes over a start value and a nominal it lacks, and the
/// `stateSelect` wishes of both.
fn carry_start(flat: &mut FlatModel, child: usize, root: usize, rel: f64) {
    flat.vars[root].state_select = flat.vars[root].state_select.merge(flat.vars[child].state_select);
    // A nominal magnitude carries over whatever the sign (runs take its absolute value).
    if flat.vars[root].nominal.is_none() {
        flat.vars[root].nominal = flat.vars[child].nominal;
    }
    if flat.vars[root].start.is_none() {
        if let Some(start) = flat.vars[child].start {
            let k = flat.pool.constant(rel);
            flat.vars[root].start = Some(flat.pool.mul(k, start));
            flat.vars[root].start_span = flat.vars[child].start_span;
            flat.vars[root].fixed = flat.vars[root].fixed.or(flat.vars[child].fixed);
        }
    }
}

fn differentiated_vars(flat: &FlatModel) -> Vec<bool> {
    let mut out = vec![false; flat.vars.len()];
    for eq in flat.equations.iter().chain(&flat.initial_equations) {
        for (v, is_der) in flat.pool.variables(eq.residual) {
            if is_der {
                out[v.0 as usize] = true;
            }
        }
    }
    out
}

/// Recognises `±a ± b`, `±a + rest` with `rest` free of continuous unknowns (time and
/// relations excluded; parameters and discrete variables allowed), and plain `a`.
fn shape(pool: &mut ExprPool, residual: ExprId, discrete: &[bool]) -> Option<Shape> {
    let signed_var = |pool: &ExprPool, e: ExprId| match pool.node(e) {
        Node::Var(v) if !discrete[v.0 as usize] => Some((v, 1.0)),
        Node::Neg(inner) => match pool.node(inner) {
            Node::Var(v) if !discrete[v.0 as usize] => Some((v, -1.0)),
            _ => None,
        },
        _ => None,
    };
    let is_known = |pool: &ExprPool, e: ExprId| {
        let mut ok = true;
        pool.postorder(&[e], |id| match pool.node(id) {
            Node::Var(v) if discrete[v.0 as usize] => {}
            Node::Var(_) | Node::Der(_) | Node::Time | Node::Relation(_) => ok = false,
            _ => {}
        });
        ok
    };
    if let Some((v, s)) = signed_var(pool, residual) {
        let zero = pool.constant(0.0);
        return Some(Shape::Bind {
            var: v,
            sign: s,
            rest: zero,
        });
    }
    let (a, b, minus) = match pool.node(residual) {
        Node::Add(a, b) => (a, b, false),
        Node::Sub(a, b) => (a, b, true),
        _ => return None,
    };
    let sb_factor = if minus { -1.0 } else { 1.0 };
    match (signed_var(pool, a), signed_var(pool, b)) {
        (Some((va, sa)), Some((vb, sb))) if va != vb => {
            // sa*va + f*sb*vb = 0  =>  va = -(f*sb/sa) vb
            Some(Shape::Pair {
                a: va,
                b: vb,
                sign: -(sb_factor * sb) / sa,
            })
        }
        (Some((va, sa)), None) if is_known(pool, b) => {
            let rest = if minus { pool.neg(b) } else { b };
            Some(Shape::Bind {
                var: va,
                sign: sa,
                rest,
            })
        }
        (None, Some((vb, sb))) if is_known(pool, a) => Some(Shape::Bind {
            var: vb,
            sign: sb_factor * sb,
            rest: a,
        }),
        _ => None,
    }
}
