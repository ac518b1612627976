//! SI units and dimensions: unit text (`kg*mm^2`, `N/mm`, `1/s`, `kOhm`) to a scale
//! factor to SI and a dimension; named quantities (`Voltage`) to dimensions.
//!
//! A unit is unit atoms joined by `*` and `/` (left associative, so `V/A*s` is
//! `(V/A)*s`), each with an optional integer exponent, optionally starting with `1/`.
//! An atom is an SI prefix followed by a prefixable unit, or a unit on its own; an
//! exact match wins over a prefix reading (`min` is minutes, `Pa` pascal).

use std::f64::consts::PI;
use std::fmt;

/// A physical dimension: exponents of m, kg, s, A, K, mol, cd.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Dim(pub [i8; 7]);

/// Shorthand for the tables below, in the order m, kg, s, A, K, mol, cd.
const fn dim(m: i8, kg: i8, s: i8, a: i8, k: i8, mol: i8, cd: i8) -> Dim {
    Dim([m, kg, s, a, k, mol, cd])
}

/// Saturates instead of overflowing: absurd exponents stay absurd but never panic.
fn clamp_i8(x: i32) -> i8 {
    x.clamp(i8::MIN as i32, i8::MAX as i32) as i8
}

impl Dim {
    pub const NONE: Dim = Dim([0; 7]);

    pub fn mul(self, o: Dim) -> Dim {
        self.zip(o, |a, b| clamp_i8(a as i32 + b as i32))
    }

    pub fn div(self, o: Dim) -> Dim {
        self.zip(o, |a, b| clamp_i8(a as i32 - b as i32))
    }

    pub fn powi(self, n: i32) -> Dim {
        Dim(self.0.map(|e| clamp_i8((e as i32).saturating_mul(n))))
    }

    /// The square root, `None` if an exponent is odd (`sqrt(m)` has no dimension).
    pub fn sqrt(self) -> Option<Dim> {
        if self.0.iter().any(|e| e % 2 != 0) {
            return None;
        }
        Some(Dim(self.0.map(|e| e / 2)))
    }

    pub fn is_none(self) -> bool {
        self == Dim::NONE
    }

    fn zip(self, o: Dim, f: impl Fn(i8, i8) -> i8) -> Dim {
        let mut out = [0; 7];
        for (i, slot) in out.iter_mut().enumerate() {
            *slot = f(self.0[i], o.0[i]);
        }
        Dim(out)
    }
}

/// Dimensions printed by their SI name rather than as a product of base units.
const NAMED_DIMS: &[(Dim, &str)] = &[
    (dim(2, 1, -3, -1, 0, 0, 0), "V"),
    (dim(2, 1, -3, -2, 0, 0, 0), "Ohm"),
    (dim(1, 1, -2, 0, 0, 0, 0), "N"),
    (dim(-1, 1, -2, 0, 0, 0, 0), "Pa"),
    (dim(2, 1, -2, 0, 0, 0, 0), "J"),
    (dim(2, 1, -3, 0, 0, 0, 0), "W"),
    (dim(-2, -1, 4, 2, 0, 0, 0), "F"),
    (dim(2, 1, -2, -2, 0, 0, 0), "H"),
    (dim(0, 0, 1, 1, 0, 0, 0), "C"),
    (dim(-2, -1, 3, 2, 0, 0, 0), "S"),
    (dim(2, 1, -2, -1, 0, 0, 0), "Wb"),
    (dim(0, 1, -2, -1, 0, 0, 0), "T"),
];

/// Base unit symbols in the order they are printed (mass first: `kg*m^2/s^2`),
/// with their index in [`Dim`].
const PRINT_ORDER: [(usize, &str); 7] = [(1, "kg"), (0, "m"), (2, "s"), (3, "A"), (4, "K"), (5, "mol"), (6, "cd")];

impl fmt::Display for Dim {
    /// `V`, `kg*m^2`, `m/s^2`, `1/s`, `kg/(m*s^2)`; dimensionless is `1`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some((_, name)) = NAMED_DIMS.iter().find(|(d, _)| d == self) {
            return f.write_str(name);
        }
        let factors = |sign: i8| -> Vec<String> {
            PRINT_ORDER
                .iter()
                .filter(|(i, _)| self.0[*i].signum() == sign)
                .map(|(i, sym)| match self.0[*i].unsigned_abs() {
                    1 => sym.to_string(),
                    e => format!("{sym}^{e}"),
                })
                .collect()
        };
        let (num, den) = (factors(1), factors(-1));
        let num = if num.is_empty() { "1".to_string() } else { num.join("*") };
        match den.as_slice() {
            [] => f.write_str(&num),
            [one] => write!(f, "{num}/{one}"),
            many => write!(f, "{num}/({})", many.join("*")),
        }
    }
}

/// A unit: `value_SI = value * scale`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Unit {
    pub scale: f64,
    pub dim: Dim,
}

/// Why a unit text is not a unit; `offset`/`len` are bytes inside the unit text.
#[derive(Clone, Debug, PartialEq)]
pub struct UnitError {
    pub message: String,
    pub offset: usize,
    pub len: usize,
}

/// A scale kept as `factor * 10^exp10` while a unit is combined, so decimal prefixes
/// stay exact: `kg*mm^2` is exactly `1e-6`, not `1e3 * 1e-3 * 1e-3 * 1e-3`.
#[derive(Clone, Copy, Debug)]
struct Scaled {
    factor: f64,
    exp10: i32,
    dim: Dim,
}

impl Scaled {
    const ONE: Scaled = Scaled {
        factor: 1.0,
        exp10: 0,
        dim: Dim::NONE,
    };

    const fn unit(factor: f64, exp10: i32, dim: Dim) -> Scaled {
        Scaled { factor, exp10, dim }
    }

    fn mul(self, o: Scaled) -> Scaled {
        Scaled {
            factor: self.factor * o.factor,
            exp10: self.exp10.saturating_add(o.exp10),
            dim: self.dim.mul(o.dim),
        }
    }

    fn div(self, o: Scaled) -> Scaled {
        Scaled {
            factor: self.factor / o.factor,
            exp10: self.exp10.saturating_sub(o.exp10),
            dim: self.dim.div(o.dim),
        }
    }

    fn powi(self, n: i32) -> Scaled {
        Scaled {
            factor: self.factor.powi(n),
            exp10: self.exp10.saturating_mul(n),
            dim: self.dim.powi(n),
        }
    }

    fn to_unit(self) -> Unit {
        Unit {
            scale: self.factor * pow10(self.exp10),
            dim: self.dim,
        }
    }
}

/// `10^e`, correctly rounded for the exponents prefixes produce (`|e| <= 22`).
fn pow10(e: i32) -> f64 {
    if e >= 0 {
        10f64.powi(e)
    } else {
        1.0 / 10f64.powi(e.saturating_neg())
    }
}

/// SI prefixes and their decimal exponents; `da` first so it wins over `d`.
const PREFIXES: &[(&str, i32)] = &[
    ("da", 1),
    ("Y", 24),
    ("Z", 21),
    ("E", 18),
    ("P", 15),
    ("T", 12),
    ("G", 9),
    ("M", 6),
    ("k", 3),
    ("h", 2),
    ("d", -1),
    ("c", -2),
    ("m", -3),
    ("u", -6),
    ("µ", -6),
    ("μ", -6),
    ("n", -9),
    ("p", -12),
    ("f", -15),
    ("a", -18),
];

const VOLT: Dim = dim(2, 1, -3, -1, 0, 0, 0);
const OHM: Dim = dim(2, 1, -3, -2, 0, 0, 0);

/// Units that take a prefix.
const PREFIXABLE: &[(&str, Scaled)] = &[
    ("m", Scaled::unit(1.0, 0, dim(1, 0, 0, 0, 0, 0, 0))),
    ("g", Scaled::unit(1.0, -3, dim(0, 1, 0, 0, 0, 0, 0))),
    ("s", Scaled::unit(1.0, 0, dim(0, 0, 1, 0, 0, 0, 0))),
    ("A", Scaled::unit(1.0, 0, dim(0, 0, 0, 1, 0, 0, 0))),
    ("K", Scaled::unit(1.0, 0, dim(0, 0, 0, 0, 1, 0, 0))),
    ("mol", Scaled::unit(1.0, 0, dim(0, 0, 0, 0, 0, 1, 0))),
    ("cd", Scaled::unit(1.0, 0, dim(0, 0, 0, 0, 0, 0, 1))),
    ("N", Scaled::unit(1.0, 0, dim(1, 1, -2, 0, 0, 0, 0))),
    ("Pa", Scaled::unit(1.0, 0, dim(-1, 1, -2, 0, 0, 0, 0))),
    ("bar", Scaled::unit(1.0, 5, dim(-1, 1, -2, 0, 0, 0, 0))),
    ("J", Scaled::unit(1.0, 0, dim(2, 1, -2, 0, 0, 0, 0))),
    ("W", Scaled::unit(1.0, 0, dim(2, 1, -3, 0, 0, 0, 0))),
    ("V", Scaled::unit(1.0, 0, VOLT)),
    ("Ohm", Scaled::unit(1.0, 0, OHM)),
    ("Ω", Scaled::unit(1.0, 0, OHM)),
    ("\u{2126}", Scaled::unit(1.0, 0, OHM)), // the ohm sign, which looks the same
    ("S", Scaled::unit(1.0, 0, dim(-2, -1, 3, 2, 0, 0, 0))),
    ("F", Scaled::unit(1.0, 0, dim(-2, -1, 4, 2, 0, 0, 0))),
    ("H", Scaled::unit(1.0, 0, dim(2, 1, -2, -2, 0, 0, 0))),
    ("Wb", Scaled::unit(1.0, 0, dim(2, 1, -2, -1, 0, 0, 0))),
    ("T", Scaled::unit(1.0, 0, dim(0, 1, -2, -1, 0, 0, 0))),
    ("Hz", Scaled::unit(1.0, 0, dim(0, 0, -1, 0, 0, 0, 0))),
    ("rad", Scaled::unit(1.0, 0, Dim::NONE)),
    ("sr", Scaled::unit(1.0, 0, Dim::NONE)),
    ("C", Scaled::unit(1.0, 0, dim(0, 0, 1, 1, 0, 0, 0))),
    ("L", Scaled::unit(1.0, -3, dim(3, 0, 0, 0, 0, 0, 0))),
    ("l", Scaled::unit(1.0, -3, dim(3, 0, 0, 0, 0, 0, 0))),
];

/// Units that take no prefix; `h` here is the hour, never hecto.
const UNPREFIXABLE: &[(&str, Scaled)] = &[
    ("min", Scaled::unit(60.0, 0, dim(0, 0, 1, 0, 0, 0, 0))),
    ("h", Scaled::unit(3600.0, 0, dim(0, 0, 1, 0, 0, 0, 0))),
    ("rpm", Scaled::unit(PI / 30.0, 0, dim(0, 0, -1, 0, 0, 0, 0))),
    ("deg", Scaled::unit(PI / 180.0, 0, Dim::NONE)),
    ("percent", Scaled::unit(1.0, -2, Dim::NONE)),
];

/// The help text for an unknown unit: what a unit atom may be.
pub const UNIT_ATOM_HELP: &str = "a unit atom is an optional SI prefix (Y Z E P T G M k h da d c m u µ n p f a) \
     followed by one of m g s A K mol cd N Pa bar J W V Ohm Ω S F H Wb T Hz rad sr C L l, \
     or one of min h rpm deg percent, e.g. `kOhm`, `mm`, `kg*m^2`, `N/mm`, `1/s`";

fn lookup(table: &[(&str, Scaled)], name: &str) -> Option<Scaled> {
    table.iter().find(|(n, _)| *n == name).map(|(_, u)| *u)
}

/// One atom (`kOhm`, `min`, `mm`): exact match first, then prefix + prefixable unit.
fn atom(name: &str) -> Option<Scaled> {
    lookup(PREFIXABLE, name)
        .or_else(|| lookup(UNPREFIXABLE, name))
        .or_else(|| {
            PREFIXES.iter().find_map(|(prefix, exp)| {
                let rest = name.strip_prefix(prefix)?;
                let base = lookup(PREFIXABLE, rest)?;
                Some(base.mul(Scaled::unit(1.0, *exp, Dim::NONE)))
            })
        })
}

fn is_unit_letter(c: char) -> bool {
    c.is_ascii_alphabetic() || matches!(c, 'µ' | 'μ' | 'Ω' | '\u{2126}')
}

/// The largest exponent accepted after `^`; more is surely a typo.
const MAX_EXPONENT: i32 = 99;

/// Reads unit text left to right; positions are byte offsets into `text`.
struct UnitReader<'a> {
    text: &'a str,
    pos: usize,
}

impl UnitReader<'_> {
    fn rest(&self) -> &str {
        &self.text[self.pos..]
    }

    fn error(&self, message: impl Into<String>, len: usize) -> UnitError {
        UnitError {
            message: message.into(),
            offset: self.pos,
            len,
        }
    }

    /// The length of the next character, for an error span at it (0 at the end).
    fn next_len(&self) -> usize {
        self.rest().chars().next().map_or(0, char::len_utf8)
    }

    fn eat(&mut self, s: &str) -> bool {
        let found = self.rest().starts_with(s);
        if found {
            self.pos += s.len();
        }
        found
    }

    /// An atom with its optional exponent: `mm^2`, `s^-1`.
    fn factor(&mut self) -> Result<Scaled, UnitError> {
        let len: usize = self
            .rest()
            .chars()
            .take_while(|c| is_unit_letter(*c))
            .map(char::len_utf8)
            .sum();
        if len == 0 {
            return Err(self.found_error("expected a unit name"));
        }
        let name = &self.text[self.pos..self.pos + len];
        let unit = atom(name).ok_or_else(|| self.error(format!("unknown unit `{name}`"), len))?;
        self.pos += len;
        if !self.eat("^") {
            return Ok(unit);
        }
        Ok(unit.powi(self.exponent()?))
    }

    fn exponent(&mut self) -> Result<i32, UnitError> {
        let start = self.pos;
        self.eat("-");
        let digits = self.rest().chars().take_while(char::is_ascii_digit).count();
        if digits == 0 {
            return Err(self.found_error("expected an integer exponent after `^`"));
        }
        self.pos += digits;
        let value = self.text[start..self.pos].parse::<i32>().ok();
        value.filter(|n| n.abs() <= MAX_EXPONENT).ok_or_else(|| UnitError {
            message: format!("exponent too large (at most {MAX_EXPONENT})"),
            offset: start,
            len: self.pos - start,
        })
    }

    /// "expected ..., found `x`" at the current position.
    fn found_error(&self, expected: &str) -> UnitError {
        match self.rest().chars().next() {
            Some(c) => self.error(format!("{expected}, found `{c}`"), self.next_len()),
            None => self.error(format!("{expected}, found the end of the unit"), 0),
        }
    }
}

/// Parses unit text such as `kg*mm^2`, `N/mm`, `1/s^2` or `1` (dimensionless).
pub fn parse_unit(text: &str) -> Result<Unit, UnitError> {
    if text == "1" {
        return Ok(Scaled::ONE.to_unit());
    }
    let mut r = UnitReader { text, pos: 0 };
    let mut acc = Scaled::ONE;
    let mut divide = r.eat("1/");
    loop {
        let f = r.factor()?;
        acc = if divide { acc.div(f) } else { acc.mul(f) };
        if r.pos == text.len() {
            return Ok(acc.to_unit());
        }
        divide = match r.rest().chars().next() {
            Some('*') => false,
            Some('/') => true,
            _ => return Err(r.found_error("expected `*`, `/` or the end of the unit")),
        };
        r.pos += 1;
    }
}

/// Named quantity types: declarations use them as types (`v: Voltage`).
const QUANTITIES: &[(&str, Dim)] = &[
    ("Real", Dim::NONE),
    ("Integer", Dim::NONE),
    ("Boolean", Dim::NONE),
    ("Length", dim(1, 0, 0, 0, 0, 0, 0)),
    ("Position", dim(1, 0, 0, 0, 0, 0, 0)),
    ("Distance", dim(1, 0, 0, 0, 0, 0, 0)),
    ("Velocity", dim(1, 0, -1, 0, 0, 0, 0)),
    ("Acceleration", dim(1, 0, -2, 0, 0, 0, 0)),
    ("Jerk", dim(1, 0, -3, 0, 0, 0, 0)),
    ("Mass", dim(0, 1, 0, 0, 0, 0, 0)),
    ("Force", dim(1, 1, -2, 0, 0, 0, 0)),
    ("Momentum", dim(1, 1, -1, 0, 0, 0, 0)),
    ("Time", dim(0, 0, 1, 0, 0, 0, 0)),
    ("Frequency", dim(0, 0, -1, 0, 0, 0, 0)),
    ("Angle", Dim::NONE),
    ("AngularVelocity", dim(0, 0, -1, 0, 0, 0, 0)),
    ("AngularAcceleration", dim(0, 0, -2, 0, 0, 0, 0)),
    ("AngularMomentum", dim(2, 1, -1, 0, 0, 0, 0)),
    ("Torque", dim(2, 1, -2, 0, 0, 0, 0)),
    ("Inertia", dim(2, 1, 0, 0, 0, 0, 0)),
    ("Energy", dim(2, 1, -2, 0, 0, 0, 0)),
    ("Power", dim(2, 1, -3, 0, 0, 0, 0)),
    ("Voltage", VOLT),
    ("Current", dim(0, 0, 0, 1, 0, 0, 0)),
    ("Resistance", OHM),
    ("Conductance", dim(-2, -1, 3, 2, 0, 0, 0)),
    ("Capacitance", dim(-2, -1, 4, 2, 0, 0, 0)),
    ("Inductance", dim(2, 1, -2, -2, 0, 0, 0)),
    ("MagneticFlux", dim(2, 1, -2, -1, 0, 0, 0)),
    ("MagneticFluxDensity", dim(0, 1, -2, -1, 0, 0, 0)),
    ("Charge", dim(0, 0, 1, 1, 0, 0, 0)),
    ("ElectricalTorqueConstant", dim(2, 1, -2, -1, 0, 0, 0)),
    ("Pressure", dim(-1, 1, -2, 0, 0, 0, 0)),
    ("PressureDifference", dim(-1, 1, -2, 0, 0, 0, 0)),
    ("BulkModulus", dim(-1, 1, -2, 0, 0, 0, 0)),
    ("Compressibility", dim(1, -1, 2, 0, 0, 0, 0)),
    ("VolumeFlowRate", dim(3, 0, -1, 0, 0, 0, 0)),
    ("MassFlowRate", dim(0, 1, -1, 0, 0, 0, 0)),
    ("Volume", dim(3, 0, 0, 0, 0, 0, 0)),
    ("Area", dim(2, 0, 0, 0, 0, 0, 0)),
    ("Density", dim(-3, 1, 0, 0, 0, 0, 0)),
    ("DynamicViscosity", dim(-1, 1, -1, 0, 0, 0, 0)),
    ("KinematicViscosity", dim(2, 0, -1, 0, 0, 0, 0)),
    ("TranslationalSpringConstant", dim(0, 1, -2, 0, 0, 0, 0)),
    ("TranslationalDampingConstant", dim(0, 1, -1, 0, 0, 0, 0)),
    ("RotationalSpringConstant", dim(2, 1, -2, 0, 0, 0, 0)),
    ("RotationalDampingConstant", dim(2, 1, -1, 0, 0, 0, 0)),
    ("Displacement", dim(3, 0, 0, 0, 0, 0, 0)),
    ("Inertance", dim(-4, 1, 0, 0, 0, 0, 0)),
    ("HydraulicConductance", dim(4, -1, 1, 0, 0, 0, 0)),
    ("HydraulicResistance", dim(-4, 1, -1, 0, 0, 0, 0)),
    ("HydraulicCapacitance", dim(4, -1, 2, 0, 0, 0, 0)),
    ("Temperature", dim(0, 0, 0, 0, 1, 0, 0)),
    ("TemperatureDifference", dim(0, 0, 0, 0, 1, 0, 0)),
    ("HeatFlowRate", dim(2, 1, -3, 0, 0, 0, 0)),
    ("HeatCapacity", dim(2, 1, -2, 0, -1, 0, 0)),
    ("SpecificHeatCapacity", dim(2, 0, -2, 0, -1, 0, 0)),
    ("ThermalConductance", dim(2, 1, -3, 0, -1, 0, 0)),
    ("ThermalResistance", dim(-2, -1, 3, 0, 1, 0, 0)),
    ("ThermalConductivity", dim(1, 1, -3, 0, -1, 0, 0)),
    ("AmountOfSubstance", dim(0, 0, 0, 0, 0, 1, 0)),
    ("LuminousIntensity", dim(0, 0, 0, 0, 0, 0, 1)),
];

/// The dimension of a named quantity type, `None` if there is no such quantity.
pub fn quantity(name: &str) -> Option<Dim> {
    QUANTITIES.iter().find(|(n, _)| *n == name).map(|(_, d)| *d)
}

/// Every quantity name, for "did you mean" help.
pub fn quantity_names() -> impl Iterator<Item = &'static str> {
    QUANTITIES.iter().map(|(n, _)| *n)
}
