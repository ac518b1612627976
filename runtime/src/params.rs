//! The parameter table at run time: lookup by name, values with units from text,
//! and evaluation of derived parameters after overrides.

use ehac_compiler::expr::{EvalContext, ExprId, Node, ParamId, RelationId, VarId};
use ehac_compiler::library::within_edits;
use ehac_compiler::lower::ParamInfo;
use ehac_compiler::tape::Op;
use ehac_compiler::CompiledModel;
use ehac_dsl::units;
use ehac_dsl::Diagnostic;

pub fn lookup(model: &CompiledModel, name: &str) -> Result<usize, Diagnostic> {
    let Some(p) = model.param_index(name) else {
        let mut d = Diagnostic::error("E0602", format!("model `{}` has no parameter `{name}`", model.name));
        let names = || model.params.iter().map(|p| p.name.as_str());
        let close: Vec<&str> = names().filter(|p| within_edits(p, name, 2)).take(3).collect();
        let last = name.rsplit('.').next().unwrap_or(name);
        let same_last: Vec<&str> = names().filter(|p| p.rsplit('.').next() == Some(last)).take(5).collect();
        if !close.is_empty() {
            d = d.with_help(format!("did you mean {}?", quoted(&close)));
        } else if !same_last.is_empty() {
            d = d.with_help(format!("parameters with a similar name: {}", same_last.join(", ")));
        }
        return Err(d);
    };
    let info = &model.params[p.0 as usize];
    if info.structural {
        return Err(Diagnostic::error(
            "E0603",
            format!("`{name}` is a structural parameter: changing it needs a new compile"),
        )
        .at(info.span, "declared `structural` here")
        .with_help("change it in the source (or with a modifier) and compile again"));
    }
    Ok(p.0 as usize)
}

/// `` `a`, `b` or `c` ``.
fn quoted(names: &[&str]) -> String {
    let quoted: Vec<String> = names.iter().map(|n| format!("`{n}`")).collect();
    match quoted.split_last() {
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        None => String::new(),
    }
}

/// `2 kOhm`, `2kOhm`, `0.5`, `100 1/s`: a number with an optional unit, converted to
/// SI; `true` or `false` for a Boolean parameter.
pub fn parse_value(info: &ParamInfo, text: &str) -> Result<f64, Diagnostic> {
    let text = text.trim();
    match text {
        "true" | "false" if info.boolean => return Ok(f64::from(u8::from(text == "true"))),
        "true" | "false" => {
            return Err(
                Diagnostic::error("E0604", format!("`{}` is not a Boolean parameter", info.name))
                    .at(info.span, "declared here")
                    .with_help("give it a number with an optional unit"),
            )
        }
        _ => {}
    }
    let (value, unit) = split_number(text)
        .map_err(|e| Diagnostic::error("E0604", e).with_help("write e.g. `2.5`, `10 mH`, `2bar` or `100 1/s`"))?;
    if unit.is_empty() {
        return Ok(value);
    }
    let u = units::parse_unit(unit).map_err(|e| Diagnostic::error("E0604", format!("in `{text}`: {}", e.message)))?;
    if u.dim != info.dim {
        return Err(Diagnostic::error(
            "E0604",
            format!(
                "unit mismatch: `{}` is in {}, `{text}` is in {}",
                info.name, info.dim, u.dim
            ),
        )
        .at(info.span, format!("declared here, in {}", info.dim)));
    }
    Ok(value * u.scale)
}

/// A number with an optional unit, in SI, with its dimension (dimensionless when
/// no unit is given).
pub fn quantity(text: &str) -> Result<(f64, units::Dim), String> {
    let text = text.trim();
    let (value, unit) = split_number(text)?;
    if unit.is_empty() {
        return Ok((value, units::Dim::NONE));
    }
    let u = units::parse_unit(unit).map_err(|e| format!("in `{text}`: {}", e.message))?;
    Ok((value * u.scale, u.dim))
}

/// The longest leading number of `text` and the (trimmed) rest: `100 1/s` is
/// `(100, "1/s")`, `2kOhm` is `(2, "kOhm")`, `1e-3` is `(0.001, "")`. Only finite
/// numbers written with digits count, as in a model: `1e400` is too large, `inf`
/// and `NaN` are no numbers.
pub fn split_number(text: &str) -> Result<(f64, &str), String> {
    let number_end = text.find(char::is_whitespace).unwrap_or(text.len());
    let not_a_number = || format!("`{text}` is not a number with an optional unit");
    if !text.starts_with(|c: char| c.is_ascii_digit() || matches!(c, '-' | '+' | '.')) {
        return Err(not_a_number());
    }
    let (value, rest) = (1..=number_end)
        .rev()
        .filter(|&i| text.is_char_boundary(i))
        .find_map(|i| text[..i].parse::<f64>().ok().map(|v| (v, text[i..].trim())))
        .ok_or_else(not_a_number)?;
    if !value.is_finite() {
        return Err(format!("`{text}`: number too large (at most {:e})", f64::MAX));
    }
    Ok((value, rest))
}

struct Params<'a>(&'a [f64]);

impl EvalContext for Params<'_> {
    fn var(&self, _: VarId) -> f64 {
        f64::NAN
    }
    fn der(&self, _: VarId) -> f64 {
        f64::NAN
    }
    fn param(&self, p: ParamId) -> f64 {
        self.0[p.0 as usize]
    }
    fn time(&self) -> f64 {
        f64::NAN
    }
    fn relation(&self, _: RelationId) -> bool {
        false
    }
}

/// Every parameter's value: overrides first, then defaults in dependency order.
pub fn values(model: &CompiledModel, overrides: &[Option<f64>]) -> Vec<f64> {
    let mut p = vec![f64::NAN; model.params.len()];
    for &id in &model.param_order {
        let i = id.0 as usize;
        p[i] = match overrides[i] {
            Some(v) => v,
            None => model
                .pool
                .as_const(model.params[i].default)
                .unwrap_or_else(|| model.pool.eval(model.params[i].default, &Params(&p))),
        };
    }
    p
}

/// Evaluates a start-value expression over parameter values.
pub fn eval(model: &CompiledModel, e: ExprId, p: &[f64]) -> f64 {
    model.pool.as_const(e).unwrap_or_else(|| model.pool.eval(e, &Params(p)))
}

/// Which parameters a run can take new values of between its steps: not the
/// structural ones, and not those that act only when the run starts (a clock's
/// start or period, a start or nominal value, an initial equation), nor the
/// parameters their defaults are computed from.
pub fn tunable(model: &CompiledModel) -> Vec<bool> {
    let n = model.params.len();
    let mut fixed: Vec<bool> = model.params.iter().map(|p| p.structural).collect();
    let mut roots: Vec<ExprId> = model.clocks.iter().flat_map(|c| [c.start, c.period]).collect();
    roots.extend(model.start.iter().filter_map(|(s, _)| *s));
    roots.extend(model.nominal.iter().flatten());
    roots.extend(model.discrete.iter().filter_map(|(_, s)| *s));
    let mark = |fixed: &mut Vec<bool>, roots: &[ExprId]| {
        model.pool.postorder(roots, |e| {
            if let Node::Param(p) = model.pool.node(e) {
                fixed[p.0 as usize] = true;
            }
        });
    };
    mark(&mut fixed, &roots);
    for op in &model.initial.ops {
        if let Op::P(k) = *op {
            if (k as usize) < n {
                fixed[k as usize] = true;
            }
        }
    }
    // Dependents come after what they read in `param_order`: walking it backwards
    // passes a fixed parameter's fixedness to its dependencies.
    for &id in model.param_order.iter().rev() {
        if fixed[id.0 as usize] {
            mark(&mut fixed, &[model.params[id.0 as usize].default]);
        }
    }
    fixed.iter().map(|f| !f).collect()
}
