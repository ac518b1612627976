//! Readable text dumps of the IRs, for `ehac flatten` and `ehac check`.

use std::fmt::Write;

use crate::expr::{ExprId, ExprPool, Node};
use crate::flat::FlatModel;
use crate::lower::CompiledModel;

/// Writes an expression in infix form with names for variables and parameters.
pub fn expr(pool: &ExprPool, e: ExprId, var: &dyn Fn(u32) -> String, param: &dyn Fn(u32) -> String) -> String {
    let mut out = String::new();
    write_expr(pool, e, var, param, &mut out, 0);
    out
}

/// The longest text of one expression: printed as a tree, a DAG that shares its
/// subexpressions (an inlined loop) would be exponentially long.
const MAX_EXPR_TEXT: usize = 4096;

fn write_expr(
    pool: &ExprPool,
    e: ExprId,
    var: &dyn Fn(u32) -> String,
    param: &dyn Fn(u32) -> String,
    out: &mut String,
    parent: u8,
) {
    if out.len() >= MAX_EXPR_TEXT {
        if !out.ends_with('…') {
            out.push('…');
        }
        return;
    }
    let prec = |n: Node| match n {
        Node::Add(..) | Node::Sub(..) => 1,
        Node::Mul(..) | Node::Div(..) => 2,
        Node::Neg(_) => 3,
        Node::Powi(..) | Node::Pow(..) => 4,
        Node::Or(..) => 0,
        Node::And(..) => 0,
        // `if` binds loosest of all: as an operand it needs parentheses.
        Node::Select(..) => 0,
        _ => 5,
    };
    let node = pool.node(e);
    let p = prec(node);
    let paren = p < parent;
    if paren {
        out.push('(');
    }
    let sub = |x: ExprId, level: u8, out: &mut String| write_expr(pool, x, var, param, out, level);
    match node {
        Node::Const(bits) => {
            let _ = write!(out, "{}", f64::from_bits(bits));
        }
        Node::Param(q) => out.push_str(&param(q.0)),
        Node::Var(v) => out.push_str(&var(v.0)),
        Node::Der(v) => {
            let _ = write!(out, "der({})", var(v.0));
        }
        Node::Pre(v) => {
            let _ = write!(out, "pre({})", var(v.0));
        }
        Node::Time => out.push_str("time"),
        Node::Neg(a) => {
            out.push('-');
            sub(a, 3, out);
        }
        Node::Add(a, b) | Node::Sub(a, b) | Node::Mul(a, b) | Node::Div(a, b) => {
            let sym = match node {
                Node::Add(..) => " + ",
                Node::Sub(..) => " - ",
                Node::Mul(..) => " * ",
                _ => " / ",
            };
            sub(a, p, out);
            out.push_str(sym);
            // Right operands of - and / bind tighter to keep the meaning.
            let right = if matches!(node, Node::Sub(..) | Node::Div(..)) {
                p + 1
            } else {
                p
            };
            sub(b, right, out);
        }
        Node::Powi(a, n) => {
            sub(a, 5, out);
            let _ = write!(out, "^{n}");
        }
        Node::Pow(a, b) => {
            sub(a, 5, out);
            out.push('^');
            sub(b, 5, out);
        }
        Node::F1(f, a) => {
            let _ = write!(out, "{}(", format!("{f:?}").to_lowercase());
            sub(a, 0, out);
            out.push(')');
        }
        Node::F2(f, a, b) => {
            let _ = write!(out, "{}(", format!("{f:?}").to_lowercase());
            sub(a, 0, out);
            out.push_str(", ");
            sub(b, 0, out);
            out.push(')');
        }
        Node::Cmp(op, a, b) => {
            out.push_str("noEvent(");
            sub(a, 1, out);
            let _ = write!(out, " {} ", op.symbol());
            sub(b, 1, out);
            out.push(')');
        }
        Node::Relation(r) => {
            let rel = pool.relation(r);
            sub(rel.lhs, 1, out);
            let _ = write!(out, " {} ", rel.op.symbol());
            sub(rel.rhs, 1, out);
        }
        Node::And(a, b) | Node::Or(a, b) => {
            sub(a, 1, out);
            out.push_str(if matches!(node, Node::And(..)) { " and " } else { " or " });
            sub(b, 1, out);
        }
        Node::Not(a) => {
            out.push_str("not ");
            sub(a, 5, out);
        }
        Node::Table { table, a, b, deriv } => {
            let _ = write!(out, "table{table}");
            if deriv > 0 {
                let _ = write!(out, "'{deriv}");
            }
            out.push('(');
            sub(a, 0, out);
            if b != a {
                out.push_str(", ");
                sub(b, 0, out);
            }
            out.push(')');
        }
        Node::Select(c, a, b) => {
            out.push_str("if ");
            sub(c, 0, out);
            out.push_str(" then ");
            sub(a, 0, out);
            out.push_str(" else ");
            sub(b, 0, out);
        }
    }
    if paren {
        out.push(')');
    }
}

/// The flat DAE: parameters, variables with units and start values, equations.
pub fn flat(model: &FlatModel) -> String {
    let var = |v: u32| model.vars[v as usize].name.clone();
    let param = |p: u32| model.params[p as usize].name.clone();
    let mut out = String::new();
    let _ = writeln!(out, "model {}", model.name);
    let _ = writeln!(
        out,
        "  // {} parameters, {} variables, {} equations",
        model.params.len(),
        model.vars.len(),
        model.equations.len()
    );
    for p in &model.params {
        let kind = if p.structural {
            "structural parameter"
        } else {
            "parameter"
        };
        let _ = writeln!(
            out,
            "  {kind} {} [{}] = {}",
            p.name,
            p.dim,
            expr(&model.pool, p.value, &var, &param)
        );
    }
    for v in &model.vars {
        let start = v
            .start
            .map(|s| format!(" (start = {})", expr(&model.pool, s, &var, &param)))
            .unwrap_or_default();
        let _ = writeln!(out, "  variable {} [{}]{start}", v.name, v.dim);
    }
    let _ = writeln!(out, "equations");
    for eq in &model.equations {
        let _ = writeln!(out, "  0 = {}", expr(&model.pool, eq.residual, &var, &param));
    }
    if !model.initial_equations.is_empty() {
        let _ = writeln!(out, "initial equations");
        for eq in &model.initial_equations {
            let _ = writeln!(out, "  0 = {}", expr(&model.pool, eq.residual, &var, &param));
        }
    }
    let _ = writeln!(out, "end {}", model.name);
    out
}

/// The structural summary of a compiled model.
pub fn summary(model: &CompiledModel) -> String {
    let r = &model.report;
    let mut out = String::new();
    let _ = writeln!(out, "model {}", model.name);
    let _ = writeln!(
        out,
        "  flat: {} equations, {} variables, {} parameters",
        r.flat_equations,
        r.flat_variables,
        model.params.len()
    );
    let _ = writeln!(out, "  alias elimination removed {} equations", r.aliases_removed);
    let _ = writeln!(
        out,
        "  DAE: {} unknowns ({} states, {} algebraic), {} Jacobian nonzeros",
        model.size(),
        r.states.len(),
        r.algebraic.len(),
        model.jac_entries.len()
    );
    let _ = writeln!(out, "  BLT: {} blocks, largest {}", r.blocks, r.largest_block);
    if r.differentiated.is_empty() {
        let _ = writeln!(out, "  index reduction: none needed (index 1)");
    } else {
        let _ = writeln!(
            out,
            "  index reduction: differentiated {} equations; dummy derivatives: {}",
            r.differentiated.len(),
            r.dummy_derivatives.join(", ")
        );
        for (_, origin, times) in &r.differentiated {
            let what = if origin.is_empty() { "the model" } else { origin };
            let _ = writeln!(
                out,
                "    an equation of `{what}` differentiated {times} time{}",
                if *times == 1 { "" } else { "s" }
            );
        }
    }
    let _ = writeln!(out, "states:");
    for s in &r.states {
        let _ = writeln!(out, "  {s}");
    }
    let _ = writeln!(out, "algebraic:");
    for a in &r.algebraic {
        let _ = writeln!(out, "  {a}");
    }
    let _ = writeln!(out, "equations (the DAE IDA solves, in BLT order):");
    for e in &r.equations {
        let _ = writeln!(out, "  0 = {e}");
    }
    let _ = writeln!(out, "parameters:");
    for p in &model.params {
        let kind = if p.structural { " (structural)" } else { "" };
        let _ = writeln!(out, "  {} [{}]{kind}", p.name, p.dim);
    }
    out
}
