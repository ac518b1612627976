//! `modelDescription.xml` of a Co-Simulation FMU: the variables of
//! [`super::layout`] with causality and variability, units as SI base-unit
//! exponents, parameters' start values, the default experiment and the model
//! structure (every output, and the calculated parameters at initialization).

use std::fmt::Write;

use ehac_dsl::units::Dim;

use super::{Kind, Variable};
use crate::Model;

/// The SI base units in FMI's attribute names, in the order of [`Dim`]'s exponents.
const BASE_UNITS: [&str; 7] = ["m", "kg", "s", "A", "K", "mol", "cd"];

fn escape(text: &str) -> String {
    let mut s = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => s.push_str("&amp;"),
            '<' => s.push_str("&lt;"),
            '>' => s.push_str("&gt;"),
            '"' => s.push_str("&quot;"),
            '\'' => s.push_str("&apos;"),
            c if (c as u32) < 0x20 => {
                let _ = write!(s, "&#{};", c as u32);
            }
            c => s.push(c),
        }
    }
    s
}

/// A unit's name, `None` for a dimensionless quantity.
fn unit_name(dim: Dim) -> Option<String> {
    (dim != Dim::NONE).then(|| dim.to_string())
}

/// A number as XML writes it: shortest round-trip, with an exponent where Rust's
/// `{:?}` gives one (`1e-6`), which FMI's `xs:double` reads.
fn number(v: f64) -> String {
    format!("{v:?}")
}

pub fn write(model: &Model, variables: &[Variable], id: &str, guid: &str) -> String {
    let compiled = model.compiled();
    let values = model.parameter_values();
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let exchange = variables.iter().any(|v| matches!(v.kind, Kind::Derivative { .. }));
    let indicators = compiled.relations.iter().filter(|r| r.root.is_some()).count();
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="2.0" modelName="{}" guid="{}" generationTool="ehac {}" variableNamingConvention="flat" numberOfEventIndicators="{}">"#,
        escape(&compiled.name),
        guid,
        env!("CARGO_PKG_VERSION"),
        if exchange { indicators } else { 0 }
    );
    if exchange {
        let _ = writeln!(
            x,
            r#"  <ModelExchange modelIdentifier="{id}" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false"/>"#
        );
    }
    let _ = writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{id}" canHandleVariableCommunicationStepSize="true" canNotUseMemoryManagementFunctions="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false"/>"#
    );
    let mut units: Vec<Dim> = Vec::new();
    for v in variables {
        if v.dim != Dim::NONE && !units.contains(&v.dim) {
            units.push(v.dim);
        }
    }
    if !units.is_empty() {
        let _ = writeln!(x, "  <UnitDefinitions>");
        for dim in &units {
            let exponents: String = BASE_UNITS
                .iter()
                .zip(dim.0)
                .filter(|(_, e)| *e != 0)
                .map(|(u, e)| format!(r#" {u}="{e}""#))
                .collect();
            let _ = writeln!(
                x,
                r#"    <Unit name="{}"><BaseUnit{exponents}/></Unit>"#,
                escape(&dim.to_string())
            );
        }
        let _ = writeln!(x, "  </UnitDefinitions>");
    }
    let exp = &compiled.experiment;
    let _ = write!(
        x,
        r#"  <DefaultExperiment startTime="{}" stopTime="{}" tolerance="{}""#,
        number(exp.start),
        number(exp.stop),
        number(exp.tolerance)
    );
    if let Some(h) = exp.interval {
        let _ = write!(x, r#" stepSize="{}""#, number(h));
    }
    let _ = writeln!(x, "/>");
    let _ = writeln!(x, "  <ModelVariables>");
    for (vr, v) in variables.iter().enumerate() {
        let mut derivative = None;
        let (attributes, start) = match v.kind {
            Kind::Output { discrete, .. } => {
                let variability = if discrete { "discrete" } else { "continuous" };
                (format!(r#"causality="output" variability="{variability}""#), None)
            }
            Kind::State { .. } => (r#"causality="local" variability="continuous""#.to_string(), None),
            Kind::Derivative { state, .. } => {
                derivative = Some(state + 1);
                (r#"causality="local" variability="continuous""#.to_string(), None)
            }
            Kind::Parameter {
                structural: true,
                index,
                ..
            } => (
                r#"causality="local" variability="constant""#.to_string(),
                Some(values[index]),
            ),
            Kind::Parameter {
                derived: true, tunable, ..
            } => {
                let variability = if tunable { "tunable" } else { "fixed" };
                (
                    format!(r#"causality="calculatedParameter" variability="{variability}""#),
                    None,
                )
            }
            Kind::Parameter { tunable, index, .. } => {
                let variability = if tunable { "tunable" } else { "fixed" };
                (
                    format!(r#"causality="parameter" variability="{variability}""#),
                    Some(values[index]),
                )
            }
        };
        let mut real = String::from("<Real");
        if let Some(state) = derivative {
            let _ = write!(real, r#" derivative="{state}""#);
        }
        if let Some(u) = unit_name(v.dim) {
            let _ = write!(real, r#" unit="{}""#, escape(&u));
        }
        if let Some(s) = start {
            let _ = write!(real, r#" start="{}""#, number(s));
        }
        real.push_str("/>");
        let _ = writeln!(
            x,
            r#"    <ScalarVariable name="{}" valueReference="{vr}" {attributes}>{real}</ScalarVariable>"#,
            escape(&v.name)
        );
    }
    let _ = writeln!(x, "  </ModelVariables>");
    let _ = writeln!(x, "  <ModelStructure>");
    let outputs: Vec<usize> = (0..variables.len())
        .filter(|&k| matches!(variables[k].kind, Kind::Output { .. }))
        .collect();
    let derivatives: Vec<usize> = (0..variables.len())
        .filter(|&k| matches!(variables[k].kind, Kind::Derivative { .. }))
        .collect();
    let initial: Vec<usize> = (0..variables.len())
        .filter(|&k| match variables[k].kind {
            Kind::Output { .. } | Kind::State { .. } | Kind::Derivative { .. } => true,
            Kind::Parameter {
                derived, structural, ..
            } => derived && !structural,
        })
        .collect();
    for (tag, list) in [
        ("Outputs", &outputs),
        ("Derivatives", &derivatives),
        ("InitialUnknowns", &initial),
    ] {
        if list.is_empty() {
            continue;
        }
        let _ = writeln!(x, "    <{tag}>");
        for k in list {
            let _ = writeln!(x, r#"      <Unknown index="{}"/>"#, k + 1);
        }
        let _ = writeln!(x, "    </{tag}>");
    }
    let _ = writeln!(x, "  </ModelStructure>");
    let _ = writeln!(x, "</fmiModelDescription>");
    x
}
