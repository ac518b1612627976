//! User functions, inlined at every call: the algorithm is executed
//! symbolically, each variable holding an expression of the call's arguments,
//! so the result joins the expression DAG (hash-consed, differentiated for the
//! Jacobian like any equation, compiled to native code).
//!
//! - An `if` runs every branch under a guard (its condition and the earlier
//!   conditions' negations): an assignment under guard `g` gives
//!   `if g then new else old`. `return` adds its guard to a "returned" flag that
//!   guards what follows.
//! - A `for` loop needs bounds that are constant at the call (literals or
//!   constant arguments); it is unrolled.
//! - A `while` loop is unrolled while its condition is not constantly false, at
//!   most [`MAX_WHILE_ITERATIONS`] times, each iteration guarded by its
//!   condition; a run that would need more reads NaN from the function's
//!   outputs, which stops it (E0714) rather than giving a wrong number. The
//!   derivative is that of the path taken: forward-mode differentiation of the
//!   body, for free.
//! - Comparisons inside a function are evaluated directly, without events (as
//!   in Modelica); a recursive call is refused (E0224), since inlining it would
//!   not end.

use rustc_hash::FxHashMap as HashMap;

use ehac_dsl::ast::{Expr, FunctionDecl, FunctionVar, Path, Statement, StatementKind, TypeRef};
use ehac_dsl::units::Dim;
use ehac_dsl::{Diagnostic, Span};

use super::{Ctx, Flattener, InstId, Ty};
use crate::expr::ExprId;

/// The most statements one call may execute once its loops are unrolled.
const MAX_INLINED_STATEMENTS: usize = 100_000;
/// The most iterations a `while` loop is unrolled to.
pub const MAX_WHILE_ITERATIONS: usize = 64;
/// The deepest chain of calls inside calls.
const MAX_CALL_DEPTH: usize = 32;

const IN_FUNCTION: &str = "E0223";
const RECURSION: &str = "E0224";
const BODY: &str = "E0225";
const LOOP: &str = "E0226";

#[derive(Clone, Copy, PartialEq)]
enum Role {
    Input,
    Output,
    Local,
    /// A `for` loop's index: read-only.
    Index,
}

#[derive(Clone, Copy)]
struct Value {
    role: Role,
    ty: Ty,
    /// Declared without a type: takes the unit of its argument (an input) or
    /// of the first value assigned to it.
    generic: bool,
    value: Option<ExprId>,
}

/// One call being inlined.
pub(super) struct Frame<'a> {
    decl: &'a FunctionDecl,
    values: HashMap<&'a str, Value>,
    /// Where a `return` was reached.
    returned: ExprId,
    /// Where a `while` needed more than [`MAX_WHILE_ITERATIONS`] iterations.
    overrun: ExprId,
    executed: usize,
}

impl<'a> Flattener<'a> {
    /// The outputs of `decl` at the arguments `args`, lowered in `scope`.
    pub(super) fn call_function(
        &mut self,
        scope: InstId,
        decl: &'a FunctionDecl,
        args: &'a [Expr],
        span: Span,
        ctx: Ctx,
    ) -> Option<Vec<(ExprId, Ty)>> {
        if let Some(caller) = self.frames.iter().find(|f| std::ptr::eq(f.decl, decl)) {
            let caller = caller.decl.name.span;
            return self.refuse_recursion(decl, span, caller);
        }
        if self.frames.len() >= MAX_CALL_DEPTH {
            return self.fail(span, RECURSION, "calls nested too deeply to inline", "here");
        }
        let name = &decl.name.name;
        if args.len() != decl.inputs.len() {
            let n = decl.inputs.len();
            let message = format!(
                "`{name}` takes {n} argument{}, found {}",
                if n == 1 { "" } else { "s" },
                args.len()
            );
            return self.fail(span, "E0215", &message, "here");
        }
        let mut values = HashMap::default();
        for (input, arg) in decl.inputs.iter().zip(args) {
            let (e, ty) = self.lower(scope, arg, ctx)?;
            let want = match self.declared(input) {
                Some(want) => {
                    let what = format!("an argument of `{name}` and its input");
                    self.unify(ty, want, arg.span, input.name.span, &what)?
                }
                None => ty,
            };
            let value = Value {
                role: Role::Input,
                ty: want,
                generic: false,
                value: Some(e),
            };
            values.insert(input.name.name.as_str(), value);
        }
        for (role, list) in [(Role::Output, &decl.outputs), (Role::Local, &decl.locals)] {
            for v in list {
                let declared = self.declared(v);
                let value = Value {
                    role,
                    ty: declared.unwrap_or(Ty::Num(None)),
                    generic: declared.is_none(),
                    value: None,
                };
                values.insert(v.name.name.as_str(), value);
            }
        }
        let (zero, one) = (self.pool.constant(0.0), self.pool.constant(1.0));
        self.frames.push(Frame {
            decl,
            values,
            returned: zero,
            overrun: zero,
            executed: 0,
        });
        let done = self.execute(scope, &decl.body, one);
        let frame = self.frames.pop()?;
        done?;
        let nan = self.pool.constant(f64::NAN);
        let mut outputs = Vec::new();
        for out in &decl.outputs {
            let v = frame.values[out.name.name.as_str()];
            let Some(value) = v.value else {
                let message = format!("output `{}` of `{name}` is never assigned", out.name.name);
                self.report(
                    Diagnostic::error(BODY, message)
                        .at(out.name.span, "give it a value in the algorithm")
                        .with_label(span, "called here"),
                );
                return None;
            };
            outputs.push((self.pool.select(frame.overrun, nan, value), v.ty));
        }
        Some(outputs)
    }

    fn refuse_recursion<T>(&mut self, decl: &FunctionDecl, span: Span, declared: Span) -> Option<T> {
        self.report(
            Diagnostic::error(RECURSION, format!("`{}` calls itself", decl.name.name))
                .at(span, "a recursive call")
                .with_label(declared, "in this function")
                .with_note("functions are inlined where they are called, so a recursion would never end")
                .with_help("write the recursion as a `for` or `while` loop"),
        );
        None
    }

    /// The declared type of a function's input, output or local variable;
    /// `None` without one.
    fn declared(&mut self, v: &FunctionVar) -> Option<Ty> {
        match &v.ty {
            None => None,
            Some(TypeRef::Quantity(q)) if q.name == "Boolean" => Some(Ty::Bool),
            ty => Some(Ty::Num(Some(self.type_dim(ty.as_ref())))),
        }
    }

    fn frame(&mut self) -> &mut Frame<'a> {
        self.frames.last_mut().expect("inside a function call")
    }

    /// A name read inside a function: its inputs, outputs, locals, loop indices
    /// and `pi`; nothing of the model (a function is pure).
    pub(super) fn function_path(&mut self, path: &Path) -> Option<(ExprId, Ty)> {
        let frame = self.frames.last()?;
        let name = &path.parts[0].name;
        let fname = frame.decl.name.name.clone();
        match frame.values.get(name.as_str()).copied() {
            Some(Value { value: Some(e), ty, .. }) if path.parts.len() == 1 => Some((e, ty)),
            Some(_) if path.parts.len() == 1 => {
                let message = format!("`{name}` is read before it is assigned");
                self.fail(path.span, BODY, &message, &format!("no value yet in `{fname}`"))
            }
            None if path.parts.len() == 1 && name == "pi" => {
                Some((self.pool.constant(std::f64::consts::PI), Ty::Num(Some(Dim::NONE))))
            }
            _ => {
                let mut known: Vec<&str> = frame.values.keys().copied().collect();
                known.sort_unstable();
                self.report(
                    Diagnostic::error(BODY, format!("unknown name `{}` in function `{fname}`", path.dotted()))
                        .at(path.span, "not an input, output or variable of the function")
                        .with_help(format!(
                            "a function reads only its own names ({}); pass anything else as an input",
                            known.join(", ")
                        )),
                );
                None
            }
        }
    }

    /// Built-ins that need a model around them are refused inside a function.
    pub(super) fn refuse_in_function<T>(&mut self, name: &str, span: Span) -> Option<T> {
        let fname = self.frames.last().map(|f| f.decl.name.name.clone()).unwrap_or_default();
        let message = format!("`{name}` cannot be used inside function `{fname}`");
        self.fail(
            span,
            IN_FUNCTION,
            &message,
            "a function only computes outputs from its inputs",
        )
    }

    fn execute(&mut self, scope: InstId, body: &'a [Statement], guard: ExprId) -> Option<()> {
        for stmt in body {
            let returned = self.frame().returned;
            let not_returned = self.negate(returned);
            let g = self.all(guard, not_returned);
            if self.pool.as_const(g) == Some(0.0) {
                return Some(());
            }
            self.frame().executed += 1;
            if self.frame().executed > MAX_INLINED_STATEMENTS {
                let message = format!("more than {MAX_INLINED_STATEMENTS} statements to inline in one call");
                return self.fail(stmt.span, LOOP, &message, "this loop runs too often");
            }
            match &stmt.kind {
                StatementKind::Assign { target, value } => self.assign(scope, target, value, g)?,
                StatementKind::If { branches, otherwise } => {
                    let mut taken = self.pool.constant(0.0);
                    for (condition, statements) in branches {
                        let c = self.condition(scope, condition)?;
                        let untaken = self.negate(taken);
                        let here = self.all(c, untaken);
                        let branch_guard = self.all(g, here);
                        self.execute(scope, statements, branch_guard)?;
                        taken = self.any(taken, c);
                    }
                    let untaken = self.negate(taken);
                    let else_guard = self.all(g, untaken);
                    self.execute(scope, otherwise, else_guard)?;
                }
                StatementKind::For {
                    index,
                    first,
                    last,
                    body,
                } => self.unroll_for(scope, index, (first, last), body, g)?,
                StatementKind::While { condition, body } => self.unroll_while(scope, condition, body, g, stmt.span)?,
                StatementKind::Return => {
                    let returned = self.frame().returned;
                    self.frame().returned = self.any(returned, g);
                }
            }
        }
        Some(())
    }

    fn function_ctx() -> Ctx {
        Ctx {
            params_only: false,
            no_event: true,
        }
    }

    fn condition(&mut self, scope: InstId, e: &'a Expr) -> Option<ExprId> {
        let (c, ty) = self.lower(scope, e, Self::function_ctx())?;
        if ty != Ty::Bool {
            return self.fail(
                e.span,
                "E0303",
                "a condition must be a comparison or boolean",
                "a number here",
            );
        }
        Some(c)
    }

    fn assign(&mut self, scope: InstId, target: &ehac_dsl::ast::Ident, value: &'a Expr, g: ExprId) -> Option<()> {
        let Some(slot) = self.frame().values.get(target.name.as_str()).copied() else {
            let fname = self.frame().decl.name.name.clone();
            let message = format!("unknown name `{}` in function `{fname}`", target.name);
            return self.fail(target.span, BODY, &message, "declare it as an `output` or a `variable`");
        };
        if matches!(slot.role, Role::Input | Role::Index) {
            let what = if slot.role == Role::Input {
                "an input"
            } else {
                "a loop index"
            };
            let message = format!("`{}` is {what} and cannot be assigned", target.name);
            return self.fail(target.span, BODY, &message, "assign a local `variable` instead");
        }
        let (v, ty) = self.lower(scope, value, Self::function_ctx())?;
        let common = self.unify(ty, slot.ty, value.span, target.span, "the two sides of this assignment")?;
        let old = match slot.value {
            Some(old) => old,
            None => self.pool.constant(f64::NAN),
        };
        let new = self.pool.select(g, v, old);
        if let Some(s) = self.frame().values.get_mut(target.name.as_str()) {
            s.value = Some(new);
            if s.generic {
                s.ty = common;
            }
        }
        Some(())
    }

    fn unroll_for(
        &mut self,
        scope: InstId,
        index: &'a ehac_dsl::ast::Ident,
        (first, last): (&'a Expr, &'a Expr),
        body: &'a [Statement],
        g: ExprId,
    ) -> Option<()> {
        let mut bounds = [0.0; 2];
        for (k, e) in [first, last].into_iter().enumerate() {
            let (b, ty) = self.lower(scope, e, Self::function_ctx())?;
            let Some(b) = self.pool.as_const(b).filter(|b| b.is_finite() && ty != Ty::Bool) else {
                return self.fail(
                    e.span,
                    LOOP,
                    "the bounds of a `for` loop must be constant where the function is called",
                    "not a constant here",
                );
            };
            bounds[k] = b;
        }
        let name = index.name.as_str();
        if self.frame().values.contains_key(name) {
            let message = format!("the loop index `{name}` hides a name of the function");
            return self.fail(index.span, BODY, &message, "choose another name");
        }
        let trips = (bounds[1] - bounds[0]).floor() + 1.0;
        if trips > MAX_INLINED_STATEMENTS as f64 {
            let message = format!("a loop of {trips} iterations is too long to inline");
            return self.fail(index.span, LOOP, &message, "this loop");
        }
        for k in 0..trips.max(0.0) as usize {
            let i = self.pool.constant(bounds[0] + k as f64);
            let value = Value {
                role: Role::Index,
                ty: Ty::Num(Some(Dim::NONE)),
                generic: false,
                value: Some(i),
            };
            self.frame().values.insert(name, value);
            let done = self.execute(scope, body, g);
            if done.is_none() {
                self.frame().values.remove(name);
                return None;
            }
        }
        self.frame().values.remove(name);
        Some(())
    }

    fn unroll_while(
        &mut self,
        scope: InstId,
        condition: &'a Expr,
        body: &'a [Statement],
        g: ExprId,
        span: Span,
    ) -> Option<()> {
        for _ in 0..MAX_WHILE_ITERATIONS {
            let c = self.condition(scope, condition)?;
            let active = self.all(g, c);
            if self.pool.as_const(active) == Some(0.0) {
                return Some(());
            }
            self.execute(scope, body, active)?;
        }
        let c = self.condition(scope, condition)?;
        let returned = self.frame().returned;
        let not_returned = self.negate(returned);
        let live = self.all(g, not_returned);
        let still = self.all(live, c);
        if self.pool.as_const(still) == Some(1.0) {
            let message = format!("this `while` loop runs more than {MAX_WHILE_ITERATIONS} times for every input");
            return self.fail(span, LOOP, &message, "its condition stays true");
        }
        let overrun = self.frame().overrun;
        self.frame().overrun = self.any(overrun, still);
        Some(())
    }

    /// `a and b`, folded where either is constant.
    fn all(&mut self, a: ExprId, b: ExprId) -> ExprId {
        match (self.pool.as_const(a), self.pool.as_const(b)) {
            (Some(x), _) if x != 0.0 => b,
            (_, Some(y)) if y != 0.0 => a,
            (Some(_), _) => a,
            (_, Some(_)) => b,
            _ if a == b => a,
            _ => self.pool.and(a, b),
        }
    }

    /// `a or b`, folded where either is constant.
    fn any(&mut self, a: ExprId, b: ExprId) -> ExprId {
        match (self.pool.as_const(a), self.pool.as_const(b)) {
            (Some(x), _) if x != 0.0 => a,
            (_, Some(y)) if y != 0.0 => b,
            (Some(_), _) => b,
            (_, Some(_)) => a,
            _ if a == b => a,
            _ => self.pool.or(a, b),
        }
    }

    fn negate(&mut self, a: ExprId) -> ExprId {
        match self.pool.as_const(a) {
            Some(x) => self.pool.constant(f64::from(u8::from(x == 0.0))),
            None => self.pool.not(a),
        }
    }
}
