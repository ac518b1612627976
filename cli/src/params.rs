//! The parameter table at run time: lookup by name, values with units from text,
//! and evaluation of derived parameters after overrides.

use ehac_compiler::expr::{EvalContext, ParamId, RelationId, VarId};
use ehac_compiler::lower::ParamInfo;
use ehac_compiler::CompiledModel;
use ehac_dsl::units;
use ehac_dsl::Diagnostic;

pub fn lookup(model: &CompiledModel, name: &str) -> Result<usize, Diagnostic> {
    let Some(p) = model.param_index(name) else {
        let similar: Vec<&str> = model
            .params
            .iter()
            .map(|p| p.name.as_str())
            .filter(|p| p.ends_with(name.rsplit('.').next().unwrap_or(name)))
            .take(5)
            .collect();
        let mut d = Diagnostic::error("E0602", format!("model `{}` has no parameter `{name}`", model.name));
        if !similar.is_empty() {
            d = d.with_help(format!("parameters with a similar name: {}", similar.join(", ")));
        }
        return Err(d);
    };
    let info = &model.params[p.0 as usize];
    if info.structural {
        return Err(Diagnostic::error("E0603", format!("`{name}` is a structural parameter: changing it needs a new compile"))
            .at(info.span, "declared `structural` here")
            .with_help("change it in the source (or with a modifier) and compile again"));
    }
    Ok(p.0 as usize)
}

/// `2 kOhm`, `2kOhm`, `0.5`: a number with an optional unit, converted to SI.
pub fn parse_value(info: &ParamInfo, text: &str) -> Result<f64, Diagnostic> {
    let text = text.trim();
    let split = text
        .char_indices()
        .find(|&(i, c)| c.is_alphabetic() && !(matches!(c, 'e' | 'E') && number_continues(text, i)) || c == '%')
        .map_or(text.len(), |(i, _)| i);
    let (number, unit) = text.split_at(split);
    let value: f64 = number.trim().parse().map_err(|_| {
        Diagnostic::error("E0604", format!("`{text}` is not a number with an optional unit")).with_help("write e.g. `2.5`, `10 mH` or `2bar`")
    })?;
    let unit = unit.trim();
    if unit.is_empty() {
        return Ok(value);
    }
    let u = units::parse_unit(unit).map_err(|e| Diagnostic::error("E0604", format!("in `{text}`: {}", e.message)))?;
    if u.dim != info.dim {
        return Err(Diagnostic::error("E0604", format!("unit mismatch: `{}` is in {}, `{text}` is in {}", info.name, info.dim, u.dim))
            .at(info.span, format!("declared here, in {}", info.dim)));
    }
    Ok(value * u.scale)
}

/// `true` if the `e` at byte `i` is an exponent (`1e-3`), not the start of a unit.
fn number_continues(text: &str, i: usize) -> bool {
    let before = text[..i].chars().last().is_some_and(|c| c.is_ascii_digit() || c == '.');
    let after = text[i + 1..].chars().next().is_some_and(|c| c.is_ascii_digit() || c == '-' || c == '+');
    before && after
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
            None => model.pool.as_const(model.params[i].default).unwrap_or_else(|| model.pool.eval(model.params[i].default, &Params(&p))),
        };
    }
    p
}

/// Evaluates a start-value expression over parameter values.
pub fn eval(model: &CompiledModel, e: ehac_compiler::expr::ExprId, p: &[f64]) -> f64 {
    model.pool.as_const(e).unwrap_or_else(|| model.pool.eval(e, &Params(p)))
}
