//! Structural analysis of the simplified DAE: structural regularity, index
//! reduction by Pantelides' algorithm with dummy derivatives (Mattsson–Söderlind),
//! and the block-lower-triangular order (Tarjan) in which the lowered program lays
//! out unknowns and residuals.
//!
//! Every `der(x)` becomes a derivative variable linked to `x`. After dummy
//! derivative selection, a link whose derivative is a dummy is cut: the derivative
//! is then an ordinary algebraic unknown. A variable with an intact link to its
//! derivative is a state: IDA integrates it, and its derivative is IDA's `y'`.

use std::sync::Arc;

use rustc_hash::FxHashMap as HashMap;

use ehac_dsl::{Diagnostic, Diagnostics, Span};

use crate::alias::{Alias, Simplified};
use crate::expr::{DenseMemo, ExprId, ExprPool, Memo, Node, VarId};
use crate::flat::{FlatVar, StateSelect};
use crate::graph::{self, Augmenter, Matching, Visited};

/// Differentiating one equation more often than this means the structure is broken.
const MAX_DIFFERENTIATIONS: u32 = 8;

/// Explicit solutions nest at most this deep into one another (see `order`).
const MAX_SUBSTITUTION_DEPTH: u32 = 16;

/// Implicit blocks up to this size are reduced by symbolic elimination; larger
/// ones (big linear networks) would fill in.
const MAX_ELIMINATION_BLOCK: usize = 32;

#[derive(Clone, Debug)]
pub struct SVar {
    pub name: String,
    /// `Some(x)` if this variable is `der(x)`.
    pub integral: Option<VarId>,
    pub derivative: Option<VarId>,
    /// A derivative chosen as dummy: algebraic, its link to `integral` cut.
    pub dummy: bool,
    /// A continuous unknown after alias elimination (not discrete, not an alias).
    pub kept: bool,
    /// Changes only at events; read like a parameter by the continuous equations.
    pub discrete: bool,
    /// The declaration (of the integral, for derivative variables).
    pub span: Span,
}

#[derive(Clone, Debug)]
pub struct SEquation {
    pub residual: ExprId,
    pub span: Span,
    pub origin: Arc<str>,
    /// How often the source equation was differentiated to get this one.
    pub order: u32,
    /// The equation this one is the time derivative of.
    pub derived_from: Option<usize>,
    /// `true` for `der_x = x'` links the structural stage adds itself.
    pub link: bool,
}

/// Where the lowered program reads a variable from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Slot {
    Y(u32),
    Yp(u32),
    /// A discrete variable's value slot.
    D(u32),
}

#[derive(Clone, Debug)]
pub struct Structured {
    pub simplified: Simplified,
    pub vars: Vec<SVar>,
    pub equations: Vec<SEquation>,
    /// IDA unknowns in BLT order: the variable stored in each component.
    pub columns: Vec<VarId>,
    pub differential: Vec<bool>,
    /// Residual rows in BLT order, as indices into `equations`.
    pub rows: Vec<usize>,
    pub slot: Vec<Option<Slot>>,
    /// Sizes of the BLT blocks, in row order.
    pub blocks: Vec<usize>,
    /// Algebraic unknowns solved explicitly and substituted everywhere.
    pub solved: HashMap<VarId, ExprId>,
}

impl Structured {
    pub fn pool(&self) -> &ExprPool {
        &self.simplified.flat.pool
    }

    pub fn dummies(&self) -> impl Iterator<Item = &SVar> {
        self.vars.iter().filter(|v| v.dummy)
    }

    /// Equations Pantelides' algorithm differentiated, with how often.
    pub fn differentiated(&self) -> Vec<(usize, u32)> {
        let mut times: HashMap<usize, u32> = HashMap::default();
        for eq in &self.equations {
            if let Some(mut src) = eq.derived_from {
                while let Some(up) = self.equations[src].derived_from {
                    src = up;
                }
                let t = times.entry(src).or_default();
                *t = (*t).max(eq.order);
            }
        }
        let mut out: Vec<(usize, u32)> = times.into_iter().collect();
        out.sort_unstable();
        out
    }
}

pub fn analyze(mut simplified: Simplified) -> Result<Structured, Diagnostics> {
    let flat = &mut simplified.flat;
    let mut vars: Vec<SVar> = flat
        .vars
        .iter()
        .zip(&simplified.alias)
        .map(|(v, a)| SVar {
            name: v.name.clone(),
            integral: None,
            derivative: None,
            dummy: false,
            kept: *a == Alias::Keep && !v.discrete,
            discrete: v.discrete,
            span: v.span,
        })
        .collect();
    let mut equations: Vec<SEquation> = Vec::with_capacity(flat.equations.len());
    let mut memo = DenseMemo::new(&flat.pool);
    for eq in &flat.equations {
        let mut to_var = |pool: &mut ExprPool, node: Node| match node {
            Node::Der(v) if vars[v.0 as usize].discrete => Some(pool.constant(0.0)),
            Node::Der(v) => Some(pool.var(derivative_var(&mut vars, v))),
            _ => None,
        };
        let residual = flat.pool.substitute(eq.residual, &mut to_var, &mut memo);
        equations.push(SEquation {
            residual,
            span: eq.span,
            origin: eq.origin.clone(),
            order: 0,
            derived_from: None,
            link: false,
        });
    }
    // Derivatives that exist so far appear in the model; the rest index reduction makes.
    let original = vars.len();
    let pool = &mut flat.pool;
    let mut adj: Vec<Vec<usize>> = equations.iter().map(|e| incidence(pool, &vars, e.residual)).collect();
    check_regular(&vars, &equations, &adj)?;
    pantelides(pool, &mut vars, &mut equations, &mut adj)?;
    let keep = state_wish(&flat.vars, &vars, original);
    select_dummies(&mut vars, &equations, &adj, &keep);
    check_state_select(&flat.vars, &vars)?;
    let mut interface = vec![false; vars.len()];
    for &v in flat.inputs.iter().chain(&flat.outputs) {
        interface[v.0 as usize] = true;
    }
    let (columns, differential, slot, rows, blocks, solved) = order(pool, &mut vars, &mut equations, &interface)?;
    Ok(Structured {
        simplified,
        vars,
        equations,
        columns,
        differential,
        rows,
        slot,
        blocks,
        solved,
    })
}

fn derivative_var(vars: &mut Vec<SVar>, v: VarId) -> VarId {
    if let Some(d) = vars[v.0 as usize].derivative {
        return d;
    }
    let d = VarId(vars.len() as u32);
    let name = format!("der({})", vars[v.0 as usize].name);
    let span = vars[v.0 as usize].span;
    vars.push(SVar {
        name,
        integral: Some(v),
        derivative: None,
        dummy: false,
        kept: true,
        discrete: false,
        span,
    });
    vars[v.0 as usize].derivative = Some(d);
    d
}

/// The continuous unknowns an equation reads.
fn incidence(pool: &ExprPool, vars: &[SVar], residual: ExprId) -> Vec<usize> {
    pool.variables(residual)
        .into_iter()
        .map(|(v, _)| v.0 as usize)
        .filter(|&v| vars[v].kept)
        .collect()
}

fn base(vars: &[SVar], mut v: usize) -> usize {
    while let Some(i) = vars[v].integral {
        v = i.0 as usize;
    }
    v
}

/// The DAE is structurally regular if equations can be matched one to one with
/// unknowns, a variable and its derivatives counting as one. Otherwise no index
/// reduction can help, and the report names the equations and variables involved.
fn check_regular(vars: &[SVar], equations: &[SEquation], adj: &[Vec<usize>]) -> Result<(), Diagnostics> {
    let mut diags = Diagnostics::new();
    for (e, cols) in adj.iter().enumerate() {
        if cols.is_empty() {
            // The span is often in a library component shared by many instances:
            // the message says which instance.
            diags.push(
                Diagnostic::error("E0501", format!("this equation{} has no unknowns left", of_instance(&equations[e].origin)))
                    .at(equations[e].span, "after eliminating aliases it only relates constants and parameters")
                    .with_note("it repeats what other equations already say (for example two grounds connected together), so the model is over-determined"),
            );
        }
    }
    if !diags.is_empty() {
        return Err(diags);
    }
    let base_adj: Vec<Vec<usize>> = adj
        .iter()
        .map(|cols| {
            let mut b: Vec<usize> = cols.iter().map(|&c| base(vars, c)).collect();
            b.sort_unstable();
            b.dedup();
            b
        })
        .collect();
    let (m, unmatched) = graph::match_all(&base_adj, vars.len(), &|c| vars[c].kept && vars[c].integral.is_none());
    if unmatched.is_empty() {
        return Ok(());
    }
    // Rows reachable from unmatched rows by alternating paths over-determine the
    // columns they reach.
    let mut rows = unmatched.clone();
    let mut seen_row = vec![false; adj.len()];
    let mut seen_col = vec![false; vars.len()];
    let mut i = 0;
    for &r in &rows {
        seen_row[r] = true;
    }
    let mut cols = Vec::new();
    while i < rows.len() {
        let r = rows[i];
        i += 1;
        for &c in &base_adj[r] {
            if !seen_col[c] {
                seen_col[c] = true;
                cols.push(c);
                if let Some(r2) = m.row_of_col[c] {
                    if !seen_row[r2] {
                        seen_row[r2] = true;
                        rows.push(r2);
                    }
                }
            }
        }
    }
    let names: Vec<&str> = cols.iter().map(|&c| vars[c].name.as_str()).collect();
    let free: Vec<&str> = (0..vars.len())
        .filter(|&c| vars[c].kept && vars[c].integral.is_none() && m.row_of_col[c].is_none())
        .map(|c| vars[c].name.as_str())
        .collect();
    let mut d = Diagnostic::error(
        "E0502",
        format!(
            "structurally singular model: {} equations over-determine {} unknowns",
            rows.len(),
            cols.len()
        ),
    );
    for (k, &r) in rows.iter().take(12).enumerate() {
        let of = of_instance(&equations[r].origin);
        let label = if k == 0 {
            format!("this equation{of} cannot be used to solve for any unknown")
        } else {
            format!("this equation{of} is involved")
        };
        d = if k == 0 {
            d.at(equations[r].span, label)
        } else {
            d.with_label(equations[r].span, label)
        };
    }
    d = d.with_note(format!("over-determined unknowns: {}", names.join(", ")));
    if !free.is_empty() {
        let shown: Vec<&str> = free.iter().take(12).copied().collect();
        d = d.with_note(format!("no equation is left for: {}", shown.join(", ")));
    }
    Err(d.into())
}

/// ` of `r1`` for an equation of instance `r1`, nothing for the model's own.
fn of_instance(origin: &str) -> String {
    if origin.is_empty() {
        String::new()
    } else {
        format!(" of `{origin}`")
    }
}

/// Pantelides' algorithm: match every equation to a highest-order derivative; where
/// an augmenting path fails, differentiate the equations it visited and move up to
/// the derivatives of the variables it visited.
fn pantelides(
    pool: &mut ExprPool,
    vars: &mut Vec<SVar>,
    equations: &mut Vec<SEquation>,
    adj: &mut Vec<Vec<usize>>,
) -> Result<(), Diagnostics> {
    let mut m = Matching::new(equations.len(), vars.len());
    let mut aug = Augmenter::new(vars.len());
    let mut visited = Visited::default();
    let mut eq_derivative: Vec<Option<usize>> = vec![None; equations.len()];
    let original = equations.len();
    for k in 0..original {
        let mut row = k;
        loop {
            let highest = |c: usize| vars[c].kept && vars[c].derivative.is_none();
            m.grow(equations.len(), vars.len());
            if aug.augment(row, adj, &highest, &mut m, &mut visited) {
                break;
            }
            if let Some(&r) = visited
                .rows
                .iter()
                .find(|&&r| equations[r].order >= MAX_DIFFERENTIATIONS)
            {
                return Err(Diagnostic::error("E0503", "index reduction does not terminate")
                    .at(equations[r].span, format!("differentiated {MAX_DIFFERENTIATIONS} times"))
                    .with_note("the equations involved constrain the same unknowns again and again; check for a missing or repeated equation")
                    .into());
            }
            let cols = visited.cols.clone();
            let rows = visited.rows.clone();
            for &c in &cols {
                derivative_var(vars, VarId(c as u32));
            }
            for &r in &rows {
                if eq_derivative[r].is_none() {
                    let d = differentiate(pool, vars, equations, r);
                    eq_derivative.push(None);
                    eq_derivative[r] = Some(d);
                    adj.push(incidence(pool, vars, equations[d].residual));
                }
            }
            m.grow(equations.len(), vars.len());
            for &c in &cols {
                let dc = vars[c].derivative.map(|d| d.0 as usize);
                let er = m.row_of_col[c].and_then(|r| eq_derivative[r]);
                if let (Some(dc), Some(er)) = (dc, er) {
                    m.row_of_col[dc] = Some(er);
                    m.col_of_row[er] = Some(dc);
                }
            }
            match eq_derivative[row] {
                Some(next) => row = next,
                None => break,
            }
        }
    }
    Ok(())
}

fn differentiate(pool: &mut ExprPool, vars: &mut Vec<SVar>, equations: &mut Vec<SEquation>, r: usize) -> usize {
    let residual = equations[r].residual;
    let mut dv = |pool: &mut ExprPool, v: VarId| {
        if vars[v.0 as usize].discrete {
            return pool.constant(0.0);
        }
        let d = derivative_var(vars, v);
        pool.var(d)
    };
    let derived = pool.time_derivative(residual, &mut dv);
    let src = &equations[r];
    let eq = SEquation {
        residual: derived,
        span: src.span,
        origin: src.origin.clone(),
        order: src.order + 1,
        derived_from: Some(r),
        link: false,
    };
    equations.push(eq);
    equations.len() - 1
}

/// How much each derivative variable's integral should stay a state, lowest first:
/// index reduction makes the lowest admissible ones dummies. In order of weight:
/// `stateSelect = never` / `always`; a start value the user wrote (`fixed = true`
/// above a plain start), since otherwise that start value is silently ignored and the
/// model starts somewhere else; `avoid` / `prefer`; and last whether the derivative
/// appears in the model or only index reduction made it (`der(flange.s)` of a
/// position the model never differentiates): states are then what the model
/// differentiates, the bodies' positions where library elements mark their relative
/// quantities `avoid`.
fn state_wish(flat: &[FlatVar], vars: &[SVar], original: usize) -> Vec<u8> {
    (0..vars.len())
        .map(|d| {
            let hard = |v: &FlatVar| match v.state_select {
                StateSelect::Never => 0,
                StateSelect::Always => 2,
                _ => 1,
            };
            let start = |v: &FlatVar| match v.fixed {
                Some(true) => 2,
                _ => u8::from(v.start.is_some()),
            };
            let soft = |v: &FlatVar| match v.state_select {
                StateSelect::Avoid => 0,
                StateSelect::Prefer => 2,
                _ => 1,
            };
            // The integral of a higher derivative is no declared variable: a default.
            let weight = vars[d]
                .integral
                .and_then(|x| flat.get(x.0 as usize))
                .map_or(10, |v| hard(v) * 9 + start(v) * 3 + soft(v));
            weight * 2 + u8::from(d < original)
        })
        .collect()
}

/// `stateSelect = always` is a demand: a variable that is no state after dummy
/// selection is an error, not a quiet change of what the model integrates.
fn check_state_select(flat: &[FlatVar], vars: &[SVar]) -> Result<(), Diagnostics> {
    let mut diags = Diagnostics::new();
    for (v, var) in flat.iter().enumerate() {
        if var.state_select != StateSelect::Always || !vars[v].kept {
            continue;
        }
        let why = match vars[v].derivative {
            None => "the model never differentiates it, so it cannot be integrated",
            Some(d) if vars[d.0 as usize].dummy => {
                "index reduction had to make it algebraic: a constraint with other variables leaves it no freedom"
            }
            Some(_) => continue,
        };
        diags.push(
            Diagnostic::error(
                "E0510",
                format!("`{}` has `stateSelect = always` but cannot be a state", var.name),
            )
            .at(var.span, why)
            .with_help("use `prefer` to ask for it as a state where possible"),
        );
    }
    if diags.is_empty() {
        Ok(())
    } else {
        Err(diags)
    }
}

/// Mattsson–Söderlind dummy derivatives, structurally: for the highest
/// differentiated equations pick as many of their highest derivatives as there are
/// equations (a matching), make those dummies, and repeat one order lower among
/// the integrals of the chosen ones. A derivative `c` is chosen by the weight of its
/// integral (`keep[c]`, see [`state_wish`]), lowest first; then
/// later-created (higher-order, later-declared) variables, so declared states such
/// as positions stay states.
fn select_dummies(vars: &mut [SVar], equations: &[SEquation], adj: &[Vec<usize>], keep: &[u8]) {
    let has_derivative: Vec<bool> = {
        let mut h = vec![false; equations.len()];
        for eq in equations {
            if let Some(src) = eq.derived_from {
                h[src] = true;
            }
        }
        h
    };
    let mut group: Vec<usize> = (0..equations.len())
        .filter(|&e| equations[e].order >= 1 && !has_derivative[e])
        .collect();
    let mut candidates: Option<Vec<bool>> = None;
    let levels = keep.iter().copied().max().unwrap_or(0);
    while !group.is_empty() {
        let allowed: Vec<bool> = match &candidates {
            None => vars
                .iter()
                .map(|v| v.kept && v.integral.is_some() && v.derivative.is_none())
                .collect(),
            Some(c) => c.clone(),
        };
        let rank = |c: usize| keep[c];
        let local: Vec<Vec<usize>> = group
            .iter()
            .map(|&e| {
                let mut cols: Vec<usize> = adj[e].iter().copied().filter(|&c| allowed[c]).collect();
                cols.sort_unstable_by_key(|&c| (rank(c), std::cmp::Reverse(c)));
                cols
            })
            .collect();
        // The column order alone does not keep heavier variables states: a row
        // may take a light column that another row needed, leaving that row only a
        // heavy one. Matching weight by weight does: augmenting paths never unmatch
        // a column, so a heavier one is used only where no lighter one can be.
        let mut m = Matching::new(local.len(), vars.len());
        let mut aug = Augmenter::new(vars.len());
        let mut visited = Visited::default();
        for level in 0..=levels {
            for row in 0..local.len() {
                if m.col_of_row[row].is_none() {
                    aug.augment(row, &local, &|c| allowed[c] && rank(c) <= level, &mut m, &mut visited);
                }
            }
        }
        let mut next = vec![false; vars.len()];
        for col in m.col_of_row.iter().flatten() {
            vars[*col].dummy = true;
            if let Some(i) = vars[*col].integral {
                if vars[i.0 as usize].integral.is_some() {
                    next[i.0 as usize] = true;
                }
            }
        }
        candidates = Some(next);
        group = group
            .iter()
            .filter_map(|&e| equations[e].derived_from)
            .filter(|&e| equations[e].order >= 1)
            .collect();
    }
}

type Ordering = (
    Vec<VarId>,
    Vec<bool>,
    Vec<Option<Slot>>,
    Vec<usize>,
    Vec<usize>,
    HashMap<VarId, ExprId>,
);

/// Assigns IDA components, adds link equations for states whose derivative is
/// itself a state, and orders rows and columns block-lower-triangular.
/// `interface` marks the model's inputs and outputs (by variable), which stay
/// unknowns: no explicit solution replaces them.
fn order(
    pool: &mut ExprPool,
    vars: &mut Vec<SVar>,
    equations: &mut Vec<SEquation>,
    interface: &[bool],
) -> Result<Ordering, Diagnostics> {
    let intact = |v: &SVar| v.integral.is_some() && !v.dummy;
    let is_state = |v: &SVar| v.derivative.is_some_and(|d| !vars[d.0 as usize].dummy);
    let mut column_var: Vec<VarId> = Vec::new();
    let mut col_of_var: Vec<Option<usize>> = vec![None; vars.len()];
    for (i, v) in vars.iter().enumerate() {
        if v.kept && !(intact(v) && !is_state(v)) {
            col_of_var[i] = Some(column_var.len());
            column_var.push(VarId(i as u32));
        }
    }
    for (i, v) in vars.iter().enumerate() {
        if v.kept && intact(v) && is_state(v) {
            let x = v.integral.map(|x| x.0).unwrap_or_default();
            let own = pool.var(VarId(i as u32));
            let der = pool.der(VarId(x));
            let residual = pool.sub(own, der);
            let span = vars[x as usize].span;
            equations.push(SEquation {
                residual,
                span,
                origin: vars[x as usize].name.as_str().into(),
                order: 0,
                derived_from: None,
                link: true,
            });
        }
    }
    // Where each variable lives: its own column, or the y' of its integral's column.
    let column_of = |v: usize| -> Option<usize> {
        match col_of_var[v] {
            Some(c) => Some(c),
            None if vars[v].kept && intact(&vars[v]) => vars[v].integral.and_then(|x| col_of_var[x.0 as usize]),
            None => None,
        }
    };
    // The index-1 system keeps every equation: the originals and their derivatives.
    // A state's value is known to the algebraic solve; only its derivative is an
    // unknown there, so only derivative references count for matching and BLT.
    let unknown_ref = |v: usize, is_der: bool| -> Option<usize> {
        let by_value = col_of_var[v].is_some() && !is_der;
        if by_value && is_state(&vars[v]) {
            return None;
        }
        if is_der {
            return col_of_var[v];
        }
        column_of(v)
    };
    let adj: Vec<Vec<usize>> = equations
        .iter()
        .map(|eq| {
            let mut cols: Vec<usize> = pool
                .variables(eq.residual)
                .into_iter()
                .filter_map(|(v, d)| unknown_ref(v.0 as usize, d))
                .collect();
            cols.sort_unstable();
            cols.dedup();
            cols
        })
        .collect();
    let n = column_var.len();
    if adj.len() != n {
        return Err(Diagnostic::error(
            "E0504",
            format!(
                "after index reduction the system has {} equations for {n} unknowns",
                adj.len()
            ),
        )
        .with_note("this is a limitation of the structural analysis for this model; please report it")
        .into());
    }
    let (m, unmatched) = graph::match_all(&adj, n, &|_| true);
    if let Some(&r) = unmatched.first() {
        let eq = &equations[r];
        return Err(
            Diagnostic::error("E0504", "the index-reduced system is structurally singular")
                .at(eq.span, "no unknown is left for this equation")
                .into(),
        );
    }
    // Row r depends on the rows matched to the columns it reads.
    let succ: Vec<Vec<usize>> = adj
        .iter()
        .enumerate()
        .map(|(r, cols)| {
            cols.iter()
                .filter_map(|&c| m.row_of_col[c])
                .filter(|&r2| r2 != r)
                .collect()
        })
        .collect();
    let comps = graph::tarjan(&succ);
    substitute_explicit_derivatives(pool, vars, equations, &comps, &m, &column_var, &col_of_var);
    // Blocks of one equation solving an algebraic unknown linearly, with a constant
    // coefficient, are solved explicitly and substituted away; inside small implicit
    // blocks, unknowns some equation gives linearly are eliminated the same way
    // (`0 = a - b`, `f = -m a`). IDA then only sees states and what is truly implicit.
    let mut col_of_row = m.col_of_row.clone();
    let mut solved_rows = vec![false; n];
    // Each solution with the row it came from, where that row could stay instead.
    let mut raw: Vec<(VarId, ExprId, Option<usize>)> = Vec::new();
    for comp in &comps {
        if let [r] = comp[..] {
            let v = column_var[col_of_row[r].unwrap_or_default()];
            if equations[r].link || is_state(&vars[v.0 as usize]) || interface[v.0 as usize] {
                continue;
            }
            if let Some(solution) = linear_solution(pool, equations[r].residual, v) {
                raw.push((v, solution, Some(r)));
                solved_rows[r] = true;
            }
        } else if comp.len() <= MAX_ELIMINATION_BLOCK {
            let algebraic = |v: VarId| {
                col_of_var[v.0 as usize].is_some_and(|c| column_var[c] == v)
                    && !is_state(&vars[v.0 as usize])
                    && !interface[v.0 as usize]
            };
            let mut eliminated = eliminate_in_block(pool, equations, comp, &mut col_of_row, &column_var, &algebraic);
            for &(r, _) in &eliminated {
                solved_rows[r] = true;
            }
            // Later eliminations never read earlier ones: resolving them last-first
            // lets one memo serve every substitution below.
            eliminated.reverse();
            raw.extend(eliminated.into_iter().map(|(_, (v, solution))| (v, solution, None)));
        }
    }
    // Resolve solutions in BLT order: each refers only to unknowns solved before it
    // or never solved, so one memo serves every substitution. A chain of solutions
    // (`x_i = x_(i-1) + s_i`) would nest into sums as long as the chain. Where
    // only outputs read it, the output tape computes it in order, one addition per
    // link (shared registers). Where IDA's rows read it, past
    // MAX_SUBSTITUTION_DEPTH links the variable stays an algebraic unknown with its
    // own short row, and the chain starts anew from it: no residual or Jacobian
    // entry grows with the model.
    let reads: Vec<Vec<(VarId, bool)>> = raw.iter().map(|&(_, e, _)| pool.variables(e)).collect();
    let mut by_rows = vec![false; vars.len()];
    for comp in &comps {
        for &r in comp.iter().filter(|&&r| !solved_rows[r]) {
            for (u, _) in pool.variables(equations[r].residual) {
                by_rows[u.0 as usize] = true;
            }
        }
    }
    for (k, &(v, _, _)) in raw.iter().enumerate().rev() {
        if by_rows[v.0 as usize] {
            for &(u, _) in &reads[k] {
                by_rows[u.0 as usize] = true;
            }
        }
    }
    let mut solved: HashMap<VarId, ExprId> = HashMap::default();
    let mut depth = vec![0u32; vars.len()];
    let mut memo = DenseMemo::new(pool);
    for ((v, expr, row), reads) in raw.into_iter().zip(reads) {
        let d = 1 + reads.iter().map(|&(u, _)| depth[u.0 as usize]).max().unwrap_or(0);
        let cut = d > MAX_SUBSTITUTION_DEPTH && by_rows[v.0 as usize];
        if let Some(r) = row.filter(|_| cut) {
            solved_rows[r] = false;
            continue;
        }
        depth[v.0 as usize] = d;
        let resolved = substitute_solved(pool, &solved, &mut memo, expr);
        solved.insert(v, resolved);
    }
    let mut rows = Vec::with_capacity(n);
    let mut columns = Vec::with_capacity(n);
    let mut blocks = Vec::with_capacity(comps.len());
    let mut new_col = vec![usize::MAX; n];
    for comp in &comps {
        let kept: Vec<usize> = comp.iter().copied().filter(|&r| !solved_rows[r]).collect();
        if kept.is_empty() {
            continue;
        }
        blocks.push(kept.len());
        for r in kept {
            let c = col_of_row[r].unwrap_or_default();
            new_col[c] = columns.len();
            equations[r].residual = substitute_solved(pool, &solved, &mut memo, equations[r].residual);
            rows.push(r);
            columns.push(column_var[c]);
        }
    }
    let mut slot = vec![None; vars.len()];
    for v in 0..vars.len() {
        if let Some(c) = col_of_var[v].filter(|&c| new_col[c] != usize::MAX) {
            slot[v] = Some(Slot::Y(new_col[c] as u32));
        } else if let Some(c) = column_of(v).filter(|&c| new_col[c] != usize::MAX) {
            slot[v] = Some(Slot::Yp(new_col[c] as u32));
        }
    }
    if columns.is_empty() {
        // Everything is known or explicit; IDA still needs one unknown, so a
        // placeholder `0 = z` carries the run.
        let span = equations
            .first()
            .map(|e| e.span)
            .unwrap_or(Span::new(ehac_dsl::FileId(0), 0, 0));
        let z = VarId(vars.len() as u32);
        vars.push(SVar {
            name: "(no unknowns)".into(),
            integral: None,
            derivative: None,
            dummy: false,
            kept: true,
            discrete: false,
            span,
        });
        let residual = pool.var(z);
        equations.push(SEquation {
            residual,
            span,
            origin: "".into(),
            order: 0,
            derived_from: None,
            link: true,
        });
        rows.push(equations.len() - 1);
        columns.push(z);
        blocks.push(1);
        slot.push(Some(Slot::Y(0)));
    }
    let mut discrete = 0;
    for (v, var) in vars.iter().enumerate() {
        if var.discrete {
            slot[v] = Some(Slot::D(discrete));
            discrete += 1;
        }
    }
    let differential = columns
        .iter()
        .map(|&v| vars[v.0 as usize].derivative.is_some_and(|d| !vars[d.0 as usize].dummy))
        .collect();
    Ok((columns, differential, slot, rows, blocks, solved))
}

/// Where an equation gives a state's derivative explicitly from values (`v = der(s)`),
/// every other equation reads that expression instead of the derivative. The
/// system is the same, but IDA's Newton iteration then sees `tanh(v / v_th)` rather
/// than `tanh(der(s) / v_th)`: a derivative is `cj` times a value change, so a steep
/// function of it becomes ever steeper as the step shrinks, and Newton fails.
fn substitute_explicit_derivatives(
    pool: &mut ExprPool,
    vars: &[SVar],
    equations: &mut [SEquation],
    comps: &[Vec<usize>],
    m: &Matching,
    column_var: &[VarId],
    col_of_var: &[Option<usize>],
) {
    let pure_derivative = |v: usize| vars[v].integral.is_some() && !vars[v].dummy && col_of_var[v].is_none();
    let mut defined: HashMap<VarId, ExprId> = HashMap::default();
    let mut defining = vec![false; equations.len()];
    for comp in comps {
        let [r] = comp[..] else { continue };
        let x = column_var[m.col_of_row[r].unwrap_or_default()];
        let Some(dx) = vars[x.0 as usize].derivative.filter(|d| pure_derivative(d.0 as usize)) else {
            continue;
        };
        if equations[r].link {
            continue;
        }
        let residual = equations[r].residual;
        let a = pool.diff(residual, Node::Var(dx), &mut HashMap::default());
        if pool.as_const(a).is_some_and(|k| k == 0.0 || !k.is_finite()) || !parameters_only(pool, a) {
            continue;
        }
        let zero = pool.constant(0.0);
        let mut at_zero = |_: &mut ExprPool, node: Node| (node == Node::Var(dx)).then_some(zero);
        let b = pool.substitute(residual, &mut at_zero, &mut HashMap::default());
        let reads_derivatives = pool
            .variables(b)
            .iter()
            .any(|&(v, is_der)| is_der || pure_derivative(v.0 as usize));
        if reads_derivatives {
            continue;
        }
        let minus_b = pool.neg(b);
        defined.insert(dx, pool.div(minus_b, a));
        defining[r] = true;
    }
    if defined.is_empty() {
        return;
    }
    let mut memo = DenseMemo::new(pool);
    for (r, eq) in equations.iter_mut().enumerate() {
        if !defining[r] {
            eq.residual = substitute_solved(pool, &defined, &mut memo, eq.residual);
        }
    }
}

/// `Some(-b / a)` if `residual = a v + b` with `a` a nonzero constant or parameter
/// expression and `b` free of `v`. A parameter set to zero in `a` is a degenerate
/// model and fails at run time.
fn linear_solution(pool: &mut ExprPool, residual: ExprId, v: VarId) -> Option<ExprId> {
    // `v - e` or `e - v`, as most equations of a flat model read (`v = p.v - n.v`,
    // `i = C * der(v)`): the solution is `e` itself, which is what the general way
    // below gives too, at the cost of a derivative and a substitution.
    let explicit = match pool.node(residual) {
        Node::Sub(a, e) if pool.node(a) == Node::Var(v) => Some(e),
        Node::Sub(e, b) if pool.node(b) == Node::Var(v) => Some(e),
        _ => None,
    };
    if let Some(e) = explicit.filter(|&e| pool.variables(e).iter().all(|&(u, _)| u != v)) {
        return Some(e);
    }
    let a = pool.diff(residual, Node::Var(v), &mut HashMap::default());
    if pool.as_const(a).is_some_and(|k| k == 0.0 || !k.is_finite()) || !parameters_only(pool, a) {
        return None;
    }
    let zero = pool.constant(0.0);
    let mut at_zero = |_: &mut ExprPool, node: Node| (node == Node::Var(v)).then_some(zero);
    let b = pool.substitute(residual, &mut at_zero, &mut HashMap::default());
    // `v` may still sit in a relation or a `pre`, where the derivative does not see it.
    if pool.variables(b).iter().any(|&(u, _)| u == v) {
        return None;
    }
    let minus_b = pool.neg(b);
    Some(pool.div(minus_b, a))
}

/// Gaussian elimination on the symbolic level inside one implicit block: while some
/// row gives an algebraic unknown of the block linearly, that row solves it and the
/// other rows of the block read the solution. The pivot is a nonzero constant or
/// parameter, so what remains is as regular as the block was. Returns the rows used,
/// with the unknowns they solve, in elimination order; a later solution never reads
/// an earlier one. The matching is repaired so every remaining row keeps a column.
fn eliminate_in_block(
    pool: &mut ExprPool,
    equations: &mut [SEquation],
    comp: &[usize],
    col_of_row: &mut [Option<usize>],
    column_var: &[VarId],
    algebraic: &dyn Fn(VarId) -> bool,
) -> Vec<(usize, (VarId, ExprId))> {
    let mut active: Vec<usize> = comp.iter().copied().filter(|&r| !equations[r].link).collect();
    let mut out = Vec::new();
    'search: loop {
        for (i, &r) in active.iter().enumerate() {
            let residual = equations[r].residual;
            let candidates: Vec<VarId> = pool
                .variables(residual)
                .into_iter()
                .filter(|&(v, is_der)| !is_der && algebraic(v))
                .map(|(v, _)| v)
                .filter(|&v| {
                    comp.iter()
                        .any(|&r2| col_of_row[r2].is_some_and(|c| column_var[c] == v))
                })
                .collect();
            for v in candidates {
                let Some(solution) = linear_solution(pool, residual, v) else {
                    continue;
                };
                active.remove(i);
                let mut by_solution = |_: &mut ExprPool, node: Node| (node == Node::Var(v)).then_some(solution);
                let mut memo = HashMap::default();
                for &r2 in comp.iter().filter(|&&r2| r2 != r && col_of_row[r2].is_some()) {
                    equations[r2].residual = pool.substitute(equations[r2].residual, &mut by_solution, &mut memo);
                }
                // The row that held v's column takes over the column of the row used.
                let freed = col_of_row[r];
                if let Some(&holder) = comp
                    .iter()
                    .find(|&&r2| col_of_row[r2].is_some_and(|c| column_var[c] == v))
                {
                    col_of_row[holder] = freed;
                }
                col_of_row[r] = None;
                out.push((r, (v, solution)));
                continue 'search;
            }
        }
        return out;
    }
}

/// `true` if `e` reads only constants and parameters.
fn parameters_only(pool: &ExprPool, e: ExprId) -> bool {
    let mut ok = true;
    pool.postorder(&[e], |id| {
        if matches!(
            pool.node(id),
            Node::Var(_) | Node::Der(_) | Node::Pre(_) | Node::Time | Node::Relation(_) | Node::Table { .. }
        ) {
            ok = false;
        }
    });
    ok
}

/// Replaces explicitly solved unknowns by their solutions.
pub fn substitute_solved(
    pool: &mut ExprPool,
    solved: &HashMap<VarId, ExprId>,
    memo: &mut impl Memo,
    e: ExprId,
) -> ExprId {
    if solved.is_empty() {
        return e;
    }
    let mut map = |_: &mut ExprPool, node: Node| match node {
        Node::Var(v) | Node::Pre(v) => solved.get(&v).copied(),
        _ => None,
    };
    pool.substitute(e, &mut map, memo)
}
