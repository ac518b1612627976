//! Conditional instances: `d = Damper() if useDamper` exists only where its
//! condition holds. The condition is evaluated while instantiating, from
//! structural parameters only (`Model::set` refuses those), so the instance tree is
//! fixed once compiled. An absent part's connections are dropped; any other
//! reference to it is an error (`E0262`).
//!
//! Codes: `E0260` a condition that is not Boolean, `E0261` one that reads anything
//! but literals and structural parameters, or reads itself.

use ehac_dsl::ast::{BinaryOp, Expr, ExprKind, UnaryOp};

use super::{Flattener, InstId, Member};

/// Structural parameters defined through each other nest at most this deep; deeper
/// is a parameter whose value reads itself.
const MAX_DEPTH: usize = 64;

#[derive(Clone, Copy, PartialEq)]
enum Value {
    Bool(bool),
    Num(f64),
}

impl<'a> Flattener<'a> {
    /// Whether the condition `cond`, written in instance `scope`, holds; `None`
    /// when it cannot be evaluated (reported).
    pub(super) fn condition_holds(&mut self, scope: InstId, cond: &'a Expr) -> Option<bool> {
        match self.condition_value(scope, cond, 0)? {
            Value::Bool(b) => Some(b),
            Value::Num(_) => self.fail(
                cond.span,
                "E0260",
                "the condition of a conditional part must be Boolean",
                "a number",
            ),
        }
    }

    fn condition_value(&mut self, scope: InstId, e: &'a Expr, depth: usize) -> Option<Value> {
        if depth > MAX_DEPTH {
            return self.fail(
                e.span,
                "E0261",
                "this condition reads itself through its parameters",
                "evaluated again here",
            );
        }
        let num = |this: &mut Self, e: &'a Expr| match this.condition_value(scope, e, depth + 1)? {
            Value::Num(x) => Some(x),
            Value::Bool(_) => this.fail(e.span, "E0260", "expected a number here", "a Boolean"),
        };
        let boolean = |this: &mut Self, e: &'a Expr| match this.condition_value(scope, e, depth + 1)? {
            Value::Bool(b) => Some(b),
            Value::Num(_) => this.fail(e.span, "E0260", "expected a Boolean here", "a number"),
        };
        match &e.kind {
            ExprKind::Bool(b) => Some(Value::Bool(*b)),
            ExprKind::Number { value, unit: None } => Some(Value::Num(*value)),
            ExprKind::Path(p) if p.parts.len() == 1 => self.condition_param(scope, e, &p.parts[0], depth),
            ExprKind::Unary {
                op: UnaryOp::Not,
                operand,
            } => Some(Value::Bool(!boolean(self, operand)?)),
            ExprKind::Unary {
                op: UnaryOp::Neg,
                operand,
            } => Some(Value::Num(-num(self, operand)?)),
            ExprKind::Binary { op, lhs, rhs } => {
                use BinaryOp::*;
                Some(match op {
                    And => Value::Bool(boolean(self, lhs)? & boolean(self, rhs)?),
                    Or => Value::Bool(boolean(self, lhs)? | boolean(self, rhs)?),
                    Eq | Ne => {
                        let (a, b) = (
                            self.condition_value(scope, lhs, depth + 1)?,
                            self.condition_value(scope, rhs, depth + 1)?,
                        );
                        if matches!(
                            (a, b),
                            (Value::Bool(_), Value::Num(_)) | (Value::Num(_), Value::Bool(_))
                        ) {
                            return self.fail(e.span, "E0260", "cannot compare a Boolean with a number", "here");
                        }
                        Value::Bool((a == b) == (*op == Eq))
                    }
                    Lt | Le | Gt | Ge => {
                        let (a, b) = (num(self, lhs)?, num(self, rhs)?);
                        Value::Bool(match op {
                            Lt => a < b,
                            Le => a <= b,
                            Gt => a > b,
                            _ => a >= b,
                        })
                    }
                    Add => Value::Num(num(self, lhs)? + num(self, rhs)?),
                    Sub => Value::Num(num(self, lhs)? - num(self, rhs)?),
                    Mul => Value::Num(num(self, lhs)? * num(self, rhs)?),
                    Div => Value::Num(num(self, lhs)? / num(self, rhs)?),
                    Pow => Value::Num(num(self, lhs)?.powf(num(self, rhs)?)),
                })
            }
            ExprKind::If { branches, otherwise } => {
                for (cond, then) in branches {
                    if boolean(self, cond)? {
                        return self.condition_value(scope, then, depth + 1);
                    }
                }
                self.condition_value(scope, otherwise, depth + 1)
            }
            _ => self.fail(
                e.span,
                "E0261",
                "a condition reads only literals and structural parameters",
                "not known when compiling",
            ),
        }
    }

    /// The value of the structural parameter `name` of instance `scope`.
    fn condition_param(
        &mut self,
        scope: InstId,
        e: &'a Expr,
        name: &ehac_dsl::ast::Ident,
        depth: usize,
    ) -> Option<Value> {
        match self.inst(scope).members.get(&name.name) {
            Some(Member::Param(p)) => {
                if let Some(&(expr, at)) = self.structural_sources.get(&p) {
                    return self.condition_value(at, expr, depth + 1);
                }
                if self.params[p.0 as usize].structural {
                    // Without a value: reported where it was declared.
                    return None;
                }
                let d = ehac_dsl::Diagnostic::error("E0261", format!("`{}` is not a structural parameter", name.name))
                    .at(e.span, "read by this condition")
                    .with_label(self.params[p.0 as usize].span, "declared here")
                    .with_help(format!(
                        "a condition fixes the model's structure: declare `structural parameter {}`",
                        name.name
                    ));
                self.report(d);
                None
            }
            Some(Member::Broken) => None,
            None => {
                let help = self.member_help(scope);
                let d = ehac_dsl::Diagnostic::error(
                    "E0201",
                    format!("unknown name `{}` in `{}`", name.name, self.inst(scope).decl.name.name),
                )
                .at(name.span, "not declared above this point")
                .with_help(help)
                .with_note("a condition reads the parameters declared before the parts that depend on it");
                self.report(d);
                None
            }
            Some(_) => self.fail(
                e.span,
                "E0261",
                "a condition reads only literals and structural parameters",
                "not a parameter",
            ),
        }
    }
}
