//! Units and dimensions: SI scales of the units in docs/language.md, errors with
//! offsets, dimension arithmetic and printing, and the quantity table.

use ehac_dsl::units::{parse_unit, quantity, quantity_names, Dim, Unit, UnitError};
use std::f64::consts::PI;

/// Exponents of m, kg, s, A, K, mol, cd.
fn dim(e: [i8; 7]) -> Dim {
    Dim(e)
}

const M: Dim = Dim([1, 0, 0, 0, 0, 0, 0]);
const KG: Dim = Dim([0, 1, 0, 0, 0, 0, 0]);
const S: Dim = Dim([0, 0, 1, 0, 0, 0, 0]);
const A: Dim = Dim([0, 0, 0, 1, 0, 0, 0]);

fn unit(text: &str) -> Unit {
    parse_unit(text).unwrap_or_else(|e| panic!("`{text}` should be a unit: {e:?}"))
}

fn error(text: &str) -> UnitError {
    match parse_unit(text) {
        Ok(u) => panic!("`{text}` should not be a unit, got {u:?}"),
        Err(e) => e,
    }
}

fn assert_unit(text: &str, scale: f64, dim: Dim) {
    let u = unit(text);
    assert_eq!(u.scale, scale, "scale of `{text}`");
    assert_eq!(u.dim, dim, "dimension of `{text}`");
}

#[test]
fn examples_of_the_brief_have_exact_si_values() {
    assert_unit("kg*mm^2", 1e-6, KG.mul(M.powi(2)));
    assert_unit("N/mm", 1000.0, unit("N").dim.div(M));
    assert_unit("1/s", 1.0, S.powi(-1));
    assert_unit("1/s^2", 1.0, S.powi(-2));
    assert_unit("m^-1", 1.0, M.powi(-1));
    assert_unit("kg", 1.0, KG);
    assert_unit("g", 1e-3, KG);
}

#[test]
fn operators_are_left_associative() {
    // (V/A)*s, not V/(A*s)
    let ohm_second = unit("Ohm").dim.mul(S);
    assert_unit("V/A*s", 1.0, ohm_second);
    assert_unit("m/s/s", 1.0, M.div(S.powi(2)));
}

#[test]
fn prefixes() {
    let volt = unit("V").dim;
    assert_unit("kOhm", 1e3, unit("Ohm").dim);
    assert_unit("MOhm", 1e6, unit("Ohm").dim);
    assert_unit("mV", 1e-3, volt);
    assert_unit("uF", 1e-6, unit("F").dim);
    assert_unit("µF", 1e-6, unit("F").dim);
    assert_unit("μF", 1e-6, unit("F").dim); // Greek mu as well as the micro sign
    assert_unit("nF", 1e-9, unit("F").dim);
    assert_unit("pF", 1e-12, unit("F").dim);
    assert_unit("mH", 1e-3, unit("H").dim);
    assert_unit("mm", 1e-3, M);
    assert_unit("cm", 1e-2, M);
    assert_unit("dm", 1e-1, M);
    assert_unit("dam", 10.0, M);
    assert_unit("hPa", 100.0, unit("Pa").dim);
    assert_unit("MPa", 1e6, unit("Pa").dim);
    assert_unit("GHz", 1e9, S.powi(-1));
    assert_unit("ms", 1e-3, S);
    assert_unit("us", 1e-6, S);
    assert_unit("mA", 1e-3, A);
    assert_unit("kN", 1e3, unit("N").dim);
    assert_unit("mmol", 1e-3, Dim([0, 0, 0, 0, 0, 1, 0]));
    assert_unit("mcd", 1e-3, Dim([0, 0, 0, 0, 0, 0, 1]));
    assert_unit("Mg", 1e3, KG);
    assert_unit("kΩ", 1e3, unit("Ohm").dim);
    assert_unit("mbar", 100.0, unit("Pa").dim);
    assert_unit("Tm", 1e12, M);
    assert_unit("fs", 1e-15, S);
    assert_unit("as", 1e-18, S);
}

#[test]
fn exact_match_wins_over_prefix_reading() {
    assert_unit("min", 60.0, S); // not milli-inch
    assert_unit("h", 3600.0, S); // hour, not hecto
    assert_unit("T", 1.0, unit("Wb").dim.div(M.powi(2))); // tesla, not tera
    assert_unit("Pa", 1.0, dim([-1, 1, -2, 0, 0, 0, 0])); // pascal, not peta-year
    assert_unit("cd", 1.0, Dim([0, 0, 0, 0, 0, 0, 1])); // candela, not centi-day
    assert_unit("mol", 1.0, Dim([0, 0, 0, 0, 0, 1, 0]));
    assert_unit("deg", PI / 180.0, Dim::NONE);
    assert_unit("percent", 1e-2, Dim::NONE);
}

#[test]
fn named_units() {
    assert_unit("V", 1.0, dim([2, 1, -3, -1, 0, 0, 0]));
    assert_unit("Ohm", 1.0, dim([2, 1, -3, -2, 0, 0, 0]));
    assert_unit("Ω", 1.0, dim([2, 1, -3, -2, 0, 0, 0]));
    assert_unit("\u{2126}", 1.0, dim([2, 1, -3, -2, 0, 0, 0]));
    assert_unit("S", 1.0, unit("Ohm").dim.powi(-1));
    assert_unit("A*s", 1.0, unit("C").dim);
    assert_unit("V*A", 1.0, unit("W").dim);
    assert_unit("N*m", 1.0, unit("J").dim);
    assert_unit("J/s", 1.0, unit("W").dim);
    assert_unit("V*s", 1.0, unit("Wb").dim);
    assert_unit("Wb/A", 1.0, unit("H").dim);
    assert_unit("C/V", 1.0, unit("F").dim);
    assert_unit("Hz", 1.0, S.powi(-1));
    assert_unit("rad", 1.0, Dim::NONE);
    assert_unit("sr", 1.0, Dim::NONE);
    assert_unit("K", 1.0, Dim([0, 0, 0, 0, 1, 0, 0]));
    assert_unit("bar", 1e5, unit("Pa").dim);
    assert_unit("L", 1e-3, M.powi(3));
    assert_unit("l", 1e-3, M.powi(3));
    assert_unit("mL", 1e-6, M.powi(3));
    assert_unit("1", 1.0, Dim::NONE);
}

#[test]
fn rpm_is_radians_per_second() {
    assert_unit("rpm", 2.0 * PI / 60.0, S.powi(-1));
    let u = unit("V/rpm");
    assert!((u.scale - 60.0 / (2.0 * PI)).abs() < 1e-12, "{u:?}");
    assert_eq!(u.dim, unit("V*s").dim);
}

#[test]
fn unknown_units_report_the_atom() {
    let e = error("kgg");
    assert_eq!((e.message.as_str(), e.offset, e.len), ("unknown unit `kgg`", 0, 3));
    let e = error("N/kgg");
    assert_eq!((e.message.as_str(), e.offset, e.len), ("unknown unit `kgg`", 2, 3));
    let e = error("kmin"); // min takes no prefix
    assert_eq!((e.offset, e.len), (0, 4));
    let e = error("Nm"); // N*m must be written with `*`; `Nm` is no unit
    assert_eq!(e.message, "unknown unit `Nm`");
    let e = error("m*µx");
    assert_eq!((e.offset, e.len), (2, 3), "byte offsets, µ is two bytes");
}

#[test]
fn malformed_units_report_the_position() {
    let e = error("");
    assert_eq!((e.offset, e.len), (0, 0));
    let e = error("m^");
    assert_eq!(e.offset, 2);
    assert!(e.message.starts_with("expected an integer exponent"), "{}", e.message);
    let e = error("m^999");
    assert_eq!((e.offset, e.len), (2, 3));
    let e = error("m**s");
    assert_eq!((e.offset, e.len), (2, 1));
    let e = error("m s");
    assert_eq!((e.offset, e.len), (1, 1));
    let e = error("2/s");
    assert_eq!((e.offset, e.len), (0, 1));
    let e = error("m/é");
    assert_eq!((e.offset, e.len), (2, 2));
}

#[test]
fn dimension_arithmetic() {
    let v = unit("m/s").dim;
    assert_eq!(v.mul(S), M);
    assert_eq!(M.div(M), Dim::NONE);
    assert!(M.div(M).is_none());
    assert!(!M.is_none());
    assert_eq!(M.powi(3).powi(-1), M.powi(-3));
    assert_eq!(M.powi(2).mul(S.powi(-4)).sqrt(), Some(M.div(S.powi(2))));
    assert_eq!(M.sqrt(), None);
    assert_eq!(Dim::NONE.sqrt(), Some(Dim::NONE));
    // Saturating, never overflowing.
    assert_eq!(M.powi(1000), Dim([127, 0, 0, 0, 0, 0, 0]));
}

#[test]
fn dimensions_print_readably() {
    let show = |text: &str| unit(text).dim.to_string();
    assert_eq!(show("V"), "V");
    assert_eq!(show("Ohm"), "Ohm");
    assert_eq!(show("N"), "N");
    assert_eq!(show("Pa"), "Pa");
    assert_eq!(show("J"), "J");
    assert_eq!(show("W"), "W");
    assert_eq!(show("F"), "F");
    assert_eq!(show("H"), "H");
    assert_eq!(show("C"), "C");
    assert_eq!(show("S"), "S");
    assert_eq!(show("Wb"), "Wb");
    assert_eq!(show("A"), "A");
    assert_eq!(show("Hz"), "1/s");
    assert_eq!(show("1"), "1");
    assert_eq!(show("kg*m^2"), "kg*m^2");
    assert_eq!(show("m/s^2"), "m/s^2");
    assert_eq!(show("kg*m^2/s"), "kg*m^2/s");
    assert_eq!(show("1/m/s^2"), "1/(m*s^2)");
    assert_eq!(show("m^3/s/Pa"), "m^4*s/kg");
    assert_eq!(show("kg/m^4"), "kg/m^4");
}

#[test]
fn quantities_have_the_expected_dimensions() {
    let q = |name: &str| quantity(name).unwrap_or_else(|| panic!("no quantity {name}"));
    let cases = [
        ("Real", "1"),
        ("Integer", "1"),
        ("Boolean", "1"),
        ("Angle", "rad"),
        ("Length", "m"),
        ("Position", "m"),
        ("Distance", "m"),
        ("Velocity", "m/s"),
        ("Acceleration", "m/s^2"),
        ("Mass", "kg"),
        ("Force", "N"),
        ("Time", "s"),
        ("Frequency", "Hz"),
        ("AngularVelocity", "rad/s"),
        ("AngularAcceleration", "rad/s^2"),
        ("Torque", "N*m"),
        ("Inertia", "kg*m^2"),
        ("Energy", "J"),
        ("Power", "W"),
        ("Voltage", "V"),
        ("Current", "A"),
        ("Resistance", "Ohm"),
        ("Conductance", "S"),
        ("Capacitance", "F"),
        ("Inductance", "H"),
        ("MagneticFlux", "Wb"),
        ("MagneticFluxDensity", "T"),
        ("Charge", "C"),
        ("ElectricalTorqueConstant", "N*m/A"),
        ("Pressure", "Pa"),
        ("PressureDifference", "bar"),
        ("VolumeFlowRate", "m^3/s"),
        ("Volume", "L"),
        ("Area", "m^2"),
        ("Density", "kg/m^3"),
        ("BulkModulus", "Pa"),
        ("DynamicViscosity", "Pa*s"),
        ("KinematicViscosity", "m^2/s"),
        ("TranslationalSpringConstant", "N/m"),
        ("TranslationalDampingConstant", "N*s/m"),
        ("RotationalSpringConstant", "N*m/rad"),
        ("RotationalDampingConstant", "N*m*s/rad"),
        ("Displacement", "m^3/rad"),
        ("Temperature", "K"),
        ("HeatFlowRate", "W"),
        ("ThermalConductance", "W/K"),
        ("Inertance", "kg/m^4"),
        ("HydraulicConductance", "m^3/s/Pa"),
        ("HydraulicResistance", "Pa*s/m^3"),
        ("HydraulicCapacitance", "m^3/Pa"),
        ("MassFlowRate", "kg/s"),
    ];
    for (name, unit_text) in cases {
        assert_eq!(
            q(name),
            unit(unit_text).dim,
            "{name} should have the dimension of {unit_text}"
        );
    }
    assert_eq!(quantity("Voltag"), None);
}

#[test]
fn quantity_names_are_unique_and_resolve() {
    let names: Vec<&str> = quantity_names().collect();
    assert!(names.len() > 50);
    for (i, name) in names.iter().enumerate() {
        assert!(quantity(name).is_some());
        assert!(!names[..i].contains(name), "duplicate quantity {name}");
    }
}
