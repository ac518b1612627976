//! Floating subnets: across variables (potentials, pressures, positions) whose
//! level nothing fixes. A circuit without a `Ground` is structurally regular, yet
//! adding one constant to all its node potentials changes no equation, so its
//! Jacobian is singular and initialization fails far from the cause. This pass
//! finds such sets at compile time and names their nodes.
//!
//! A subnet is a set of across variables of the same kind that equations relate
//! directly (`v = p.v - n.v`, a connection `a.v = b.v`). It floats when every
//! equation reading it is unchanged by a common shift of its variables. That is
//! tested by evaluation: at a point of small integers and the same point shifted by
//! 2^20, where sums and differences of such numbers are exact, an equation that
//! reads the subnet only through differences gives the same bits; one that reads
//! a level (`p.v = 0`, a conductance to ground) does not. A subnet whose variables
//! are differentiated (a mass's position is a state, its start value the level),
//! fixed at the start, or read by a `when` is anchored and not tested. A test that
//! cannot decide (NaN) counts as anchored: the pass may miss a floating subnet,
//! never reject a model that has a reference.

use rustc_hash::FxHashMap as HashMap;

use ehac_dsl::{Diagnostic, Diagnostics};

use crate::expr::{EvalContext, ExprId, ExprPool, ParamId, RelationId, VarId};
use crate::flat::{FlatEquation, FlatModel, FlatNode, FlatVar, FlatWhen, Trigger};
use crate::flatten::UnionFind;

/// Errors for the floating subnets of a flat model.
pub(crate) fn check(flat: &FlatModel) -> Diagnostics {
    floating(
        &flat.pool,
        &flat.vars,
        &flat.nodes,
        &flat.equations,
        &flat.initial_equations,
        &flat.whens,
    )
}

const SHIFT: f64 = 1_048_576.0;

/// Values of small integers for every variable, derivative and parameter, with
/// the variables of one subnet shifted.
struct Point<'a> {
    seed: u64,
    shifted: Option<(&'a [usize], usize)>,
}

fn small(seed: u64, k: u64) -> f64 {
    let h = (seed ^ k).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    (1 + (h >> 59)) as f64
}

impl EvalContext for Point<'_> {
    fn var(&self, v: VarId) -> f64 {
        let base = small(self.seed, u64::from(v.0));
        match self.shifted {
            Some((subnet, id)) if subnet.get(v.0 as usize) == Some(&id) => base + SHIFT,
            _ => base,
        }
    }
    fn der(&self, v: VarId) -> f64 {
        small(self.seed ^ 0x5555, u64::from(v.0))
    }
    fn param(&self, p: ParamId) -> f64 {
        small(self.seed ^ 0xaaaa, u64::from(p.0))
    }
    fn time(&self) -> f64 {
        0.5
    }
    fn relation(&self, _: RelationId) -> bool {
        false
    }
}

/// Errors for the subnets nothing anchors, each naming its nodes.
fn floating(
    pool: &ExprPool,
    vars: &[FlatVar],
    nodes: &[FlatNode],
    equations: &[FlatEquation],
    initial: &[FlatEquation],
    whens: &[FlatWhen],
) -> Diagnostics {
    const NONE: usize = usize::MAX;
    // The across quantity of each variable (node's domain slot), NONE for others.
    let mut quantity = vec![NONE; vars.len()];
    for node in nodes {
        for (k, v) in node.across.iter().enumerate() {
            quantity[v.0 as usize] = k;
        }
    }
    let mut sets = UnionFind::new(vars.len());
    let mut anchored = vec![false; vars.len()];
    let reads: Vec<Vec<(VarId, bool)>> = equations
        .iter()
        .chain(initial)
        .map(|e| pool.variables(e.residual))
        .collect();
    for read in &reads {
        let across: Vec<usize> = read
            .iter()
            .filter(|(v, _)| quantity[v.0 as usize] != NONE)
            .map(|(v, _)| v.0 as usize)
            .collect();
        for pair in across.windows(2) {
            if quantity[pair[0]] == quantity[pair[1]] {
                sets.union(pair[0], pair[1]);
            }
        }
        for &(v, der) in read {
            if der {
                anchored[v.0 as usize] = true;
            }
        }
    }
    for (i, v) in vars.iter().enumerate() {
        anchored[i] |= v.fixed == Some(true);
    }
    for branch in whens.iter().flat_map(|w| &w.branches) {
        for a in branch.assignments.iter().chain(&branch.reinits) {
            anchored[a.0 .0 as usize] = true;
        }
        let mut roots: Vec<ExprId> = branch.assignments.iter().chain(&branch.reinits).map(|a| a.1).collect();
        match branch.trigger {
            Trigger::Condition(c) => roots.push(c),
            Trigger::Sample { start, period } => roots.extend([start, period]),
        }
        for r in roots {
            for (v, _) in pool.variables(r) {
                anchored[v.0 as usize] = true;
            }
        }
    }
    // Subnet of each across variable (its root), and whether one is anchored.
    let subnet: Vec<usize> = (0..vars.len())
        .map(|i| if quantity[i] == NONE { NONE } else { sets.find(i) })
        .collect();
    let mut anchor = vec![false; vars.len()];
    for i in 0..vars.len() {
        if subnet[i] != NONE && anchored[i] {
            anchor[subnet[i]] = true;
        }
    }
    let (mut base, mut shifted) = (Vec::new(), Vec::new());
    for (e, read) in equations.iter().chain(initial).zip(&reads) {
        let mut touched: Vec<usize> = read
            .iter()
            .map(|(v, _)| subnet[v.0 as usize])
            .filter(|&s| s != NONE)
            .collect();
        touched.sort_unstable();
        touched.dedup();
        for s in touched {
            if anchor[s] {
                continue;
            }
            base.clear();
            shifted.clear();
            for seed in [1, 2] {
                base.push(pool.eval(e.residual, &Point { seed, shifted: None }));
                shifted.push(pool.eval(
                    e.residual,
                    &Point {
                        seed,
                        shifted: Some((&subnet, s)),
                    },
                ));
            }
            let invariant = base
                .iter()
                .zip(&shifted)
                .all(|(a, b)| a.to_bits() == b.to_bits() && !a.is_nan());
            if !invariant {
                anchor[s] = true;
            }
        }
    }
    let mut members: HashMap<usize, Vec<&FlatNode>> = HashMap::default();
    let mut order = Vec::new();
    for node in nodes {
        let Some(&v) = node.across.first() else { continue };
        let s = subnet[v.0 as usize];
        if !anchor[s] {
            members.entry(s).or_insert_with(|| {
                order.push(s);
                Vec::new()
            });
            if let Some(list) = members.get_mut(&s) {
                list.push(node);
            }
        }
    }
    let mut out = Diagnostics::new();
    for s in order {
        let list = &members[&s];
        let names: Vec<String> = list
            .iter()
            .take(8)
            .map(|n| node_name(&vars[n.across[0].0 as usize].name))
            .collect();
        let more = if list.len() > 8 {
            format!(" and {} more", list.len() - 8)
        } else {
            String::new()
        };
        out.push(
            Diagnostic::error(
                "E0232",
                format!(
                    "nothing fixes the level of `{}` at these nodes: {}{more}",
                    across_name(&vars[s].name),
                    names.join(", ")
                ),
            )
            .at(list[0].span, "a node of this part floats")
            .with_note("every equation reads these nodes only through differences, so any common offset solves them")
            .with_help("connect a reference to one of them (a `Ground`, a fixed flange, a tank)"),
        );
    }
    out
}

/// `r.p` of `r.p.v`.
fn node_name(var: &str) -> String {
    var.rsplit_once('.').map_or(var, |(node, _)| node).to_string()
}

/// `v` of `r.p.v`.
fn across_name(var: &str) -> &str {
    var.rsplit_once('.').map_or(var, |(_, a)| a)
}
