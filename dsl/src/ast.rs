//! The typed syntax tree of one `.eham` file. Every node carries the [`Span`] of the
//! text it came from, so later stages can point at the user's source.
//!
//! The tree is plain data; names are not resolved here.

use crate::source::Span;

#[derive(Clone, Debug, PartialEq)]
pub struct Ident {
    pub name: String,
    pub span: Span,
}

/// A dotted reference such as `r.p.v` or `c.v.start`, its parts optionally
/// subscripted: `x[i + 1]`, `seg[2].p.v`, `x[2:N]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Path {
    pub parts: Vec<Ident>,
    /// The subscripts, in part order; empty for a plain path.
    pub subscripts: Vec<Subscript>,
    pub span: Span,
}

/// `[i]`, `[2:N]` or `[:]` after part `part` of a path.
#[derive(Clone, Debug, PartialEq)]
pub struct Subscript {
    pub part: usize,
    pub kind: SubscriptKind,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum SubscriptKind {
    /// One element, counted from 1.
    Index(Expr),
    /// The elements `from` to `to`, both included.
    Range(Expr, Expr),
    /// Every element.
    All,
}

/// `for i in 1:N`: the head of a for-equation, a for-connection or a generator.
#[derive(Clone, Debug, PartialEq)]
pub struct ForHead {
    pub var: Ident,
    pub from: Expr,
    pub to: Expr,
    pub span: Span,
}

impl Path {
    /// The dotted text, `a.b.c` (without subscripts).
    pub fn dotted(&self) -> String {
        self.parts.iter().map(|p| p.name.as_str()).collect::<Vec<_>>().join(".")
    }

    /// The subscript on part `part`, if any.
    pub fn subscript(&self, part: usize) -> Option<&Subscript> {
        self.subscripts.iter().find(|s| s.part == part)
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct File {
    pub items: Vec<Item>,
    /// The file's `import` lines, wherever they stand: they apply to all its declarations.
    pub imports: Vec<Import>,
}

/// `import Electrical.Resistor`, `import Electrical.*` or `import R = Electrical.Resistor`.
/// The path is absolute: it starts at a top-level package.
#[derive(Clone, Debug, PartialEq)]
pub struct Import {
    /// `R` of `import R = ...`.
    pub alias: Option<Ident>,
    pub path: Path,
    /// `.*`: every declaration of the package `path`.
    pub wildcard: bool,
    pub span: Span,
}

impl Import {
    /// The name the import brings in; `None` for a wildcard.
    pub fn name(&self) -> Option<&Ident> {
        if self.wildcard {
            return None;
        }
        self.alias.as_ref().or(self.path.parts.last())
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    Domain(DomainDecl),
    Component(ComponentDecl),
    Function(FunctionDecl),
}

/// `function f "doc"`: a pure function of its inputs, computed by an algorithm.
#[derive(Clone, Debug, PartialEq)]
pub struct FunctionDecl {
    pub name: Ident,
    pub doc: Option<String>,
    pub inputs: Vec<FunctionVar>,
    pub outputs: Vec<FunctionVar>,
    /// Local variables of the algorithm.
    pub locals: Vec<FunctionVar>,
    pub body: Vec<Statement>,
    pub span: Span,
}

/// `input v: Voltage "doc"`, `output i: Current`, `variable x: Real`.
#[derive(Clone, Debug, PartialEq)]
pub struct FunctionVar {
    pub name: Ident,
    pub ty: Option<TypeRef>,
    pub doc: Option<String>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Statement {
    pub kind: StatementKind,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum StatementKind {
    /// `x := expr`
    Assign { target: Ident, value: Expr },
    /// `if c then ... elseif c then ... else ... end`
    If {
        branches: Vec<(Expr, Vec<Statement>)>,
        otherwise: Vec<Statement>,
    },
    /// `for i in first:last loop ... end`
    For {
        index: Ident,
        first: Expr,
        last: Expr,
        body: Vec<Statement>,
    },
    /// `while c loop ... end`
    While { condition: Expr, body: Vec<Statement> },
    /// `return`: the outputs keep the values they have.
    Return,
}

/// `domain Electrical  across v: Voltage  through i: Current  end`
#[derive(Clone, Debug, PartialEq)]
pub struct DomainDecl {
    pub name: Ident,
    pub doc: Option<String>,
    pub across: Vec<DomainVar>,
    pub through: Vec<DomainVar>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct DomainVar {
    pub name: Ident,
    pub ty: TypeRef,
    pub span: Span,
}

/// The quantity of a declaration: a named quantity (`Voltage`, `Real`) or a unit in
/// brackets (`[N*s/m]`) whose dimension is used.
#[derive(Clone, Debug, PartialEq)]
pub enum TypeRef {
    Quantity(Ident),
    Unit(UnitExpr),
}

/// The text of a unit (`kg*mm^2`, `N/mm`, `1/s`) as written; resolved by [`crate::units`].
#[derive(Clone, Debug, PartialEq)]
pub struct UnitExpr {
    pub text: String,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ComponentKind {
    /// A reusable part, instantiated in other components and models.
    Component,
    /// A runnable system; may carry an `experiment` section. Also instantiable.
    Model,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ComponentDecl {
    pub kind: ComponentKind,
    pub name: Ident,
    pub doc: Option<String>,
    pub extends: Vec<Extends>,
    pub elements: Vec<Element>,
    pub equations: Vec<Equation>,
    pub initial_equations: Vec<Equation>,
    pub connections: Vec<Connect>,
    /// `for` blocks of the connections section.
    pub connect_loops: Vec<ConnectFor>,
    pub experiment: Option<Experiment>,
    pub span: Span,
}

/// `extends TwoPin(v.start = 0 V)`; the base's name may be qualified
/// (`Electrical.OnePort`), its text then kept whole in `base`.
#[derive(Clone, Debug, PartialEq)]
pub struct Extends {
    pub base: Ident,
    pub modifiers: Vec<Modifier>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Element {
    Parameter(ParamDecl),
    Variable(VarDecl),
    Node(NodeDecl),
    Port(PortDecl),
    Instance(InstanceDecl),
    Table(TableDecl),
    /// `variable x[N]: Length`, `seg[N] = Segment()`: an array of the element inside.
    Array(ArrayDecl),
}

/// An array declaration: `size` elements named `name[1]` .. `name[size]`, each
/// declared as `element` is. The size must be a structural integer.
#[derive(Clone, Debug, PartialEq)]
pub struct ArrayDecl {
    pub size: Expr,
    pub element: Box<Element>,
    pub span: Span,
}

/// `table torque([rpm], [bar]) -> [N*m] = akima file("pump.csv")`: a lookup table
/// used like a function, `torque(n, dp)`. Data are in the declared units.
#[derive(Clone, Debug, PartialEq)]
pub struct TableDecl {
    pub name: Ident,
    pub inputs: Vec<TypeRef>,
    pub output: TypeRef,
    /// `linear` or `akima`.
    pub method: Ident,
    pub data: TableData,
    pub doc: Option<String>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum TableData {
    /// Rows of numbers: for 1-D `x, y`; for 2-D a first row `_, u2...` then `u1, values...`.
    Rows { rows: Vec<Vec<f64>>, span: Span },
    /// A CSV file of the same layout, relative to the file that declares the table.
    File { path: String, span: Span },
}

/// `parameter R: Resistance = 1 Ohm "resistance"`; `structural parameter n: Integer = 3`.
/// A parameter whose default refers to other parameters is a derived parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamDecl {
    pub name: Ident,
    pub ty: Option<TypeRef>,
    pub default: Option<Expr>,
    pub structural: bool,
    pub doc: Option<String>,
    pub span: Span,
}

/// `variable v: Voltage(start = 0 V) "voltage drop"`; `discrete variable u: Real`.
#[derive(Clone, Debug, PartialEq)]
pub struct VarDecl {
    pub name: Ident,
    pub ty: Option<TypeRef>,
    /// Attribute modifiers in parentheses after the type: `start`, `fixed`, `nominal`.
    pub attributes: Vec<Modifier>,
    pub discrete: bool,
    pub doc: Option<String>,
    pub span: Span,
}

/// `node p, n: Electrical` is lowered to one `NodeDecl` per name; the domain's
/// name may be qualified (`Electrical.Electrical`).
#[derive(Clone, Debug, PartialEq)]
pub struct NodeDecl {
    pub name: Ident,
    pub domain: Ident,
    pub doc: Option<String>,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    Input,
    Output,
}

/// `input u: Voltage`, `output y: Real(start = 0)`.
#[derive(Clone, Debug, PartialEq)]
pub struct PortDecl {
    pub direction: Direction,
    pub name: Ident,
    pub ty: Option<TypeRef>,
    pub attributes: Vec<Modifier>,
    pub doc: Option<String>,
    pub span: Span,
}

/// `r = Resistor(R = 1 kOhm) "load resistor"`; `d = Damper() if useDamper`.
#[derive(Clone, Debug, PartialEq)]
pub struct InstanceDecl {
    pub name: Ident,
    /// The component's name as written, qualified or not (`Electrical.Resistor`).
    pub component: Ident,
    pub modifiers: Vec<Modifier>,
    /// The structural Boolean condition of a conditional instance.
    pub condition: Option<Expr>,
    /// `replaceable`: a `redeclare` in the containing part's modifiers may swap
    /// the component for another with the same nodes and ports.
    pub replaceable: bool,
    /// `redeclare` modifiers: other components for replaceable parts of this one.
    pub redeclares: Vec<Redeclare>,
    pub doc: Option<String>,
    pub span: Span,
}

/// `redeclare friction = Coulomb(tau = 1 N*m)`: `friction`, a replaceable part of
/// the component being instantiated, becomes a `Coulomb`.
#[derive(Clone, Debug, PartialEq)]
pub struct Redeclare {
    pub target: Ident,
    /// The new component's name, qualified or not.
    pub component: Ident,
    pub modifiers: Vec<Modifier>,
    pub span: Span,
}

/// `R = 1 kOhm`, `v.start = 0 V`, `r.R = 2 Ohm`.
#[derive(Clone, Debug, PartialEq)]
pub struct Modifier {
    pub target: Path,
    pub value: Expr,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Equation {
    pub kind: EquationKind,
    /// The doc string at the end of a plain equation: `v = R * i "Ohm's law"`.
    pub doc: Option<String>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum EquationKind {
    /// `lhs = rhs`
    Simple { lhs: Expr, rhs: Expr },
    /// `when cond then ... elsewhen cond then ... end`
    When { branches: Vec<WhenBranch> },
    /// `reinit(x, value)`, only inside `when`.
    Reinit { target: Path, value: Expr },
    /// `for i in 1:N ... end`: the equations once per value of `i`.
    For { head: ForHead, equations: Vec<Equation> },
    /// `assert(condition, "message")`: the run stops with the message where the
    /// condition is false.
    Assert { condition: Expr, message: String },
    /// `terminate("message")`, only inside `when`: the run ends there.
    Terminate { message: String },
    /// `(a, b) = f(x)`: the first outputs of a function, one equation each.
    Tuple { targets: Vec<Path>, call: Expr },
}

#[derive(Clone, Debug, PartialEq)]
pub struct WhenBranch {
    pub condition: Expr,
    pub equations: Vec<Equation>,
    pub span: Span,
}

/// `for i in 1:N ... end` in a connections section; loops nest.
#[derive(Clone, Debug, PartialEq)]
pub struct ConnectFor {
    pub head: ForHead,
    pub connects: Vec<Connect>,
    pub loops: Vec<ConnectFor>,
    pub span: Span,
}

/// `connect(a.p, b.n, c.p)`: two or more nodes or signal ports.
#[derive(Clone, Debug, PartialEq)]
pub struct Connect {
    pub ends: Vec<Path>,
    pub span: Span,
}

/// `experiment  stop = 20 ms, tolerance = 1e-8, interval = 10 us`
#[derive(Clone, Debug, PartialEq)]
pub struct Experiment {
    pub settings: Vec<Setting>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Setting {
    pub name: Ident,
    pub value: Expr,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    /// A literal, with an optional unit: `1.5`, `10 mH`, `241.381 N/mm`.
    Number {
        value: f64,
        unit: Option<UnitExpr>,
    },
    /// `true` / `false`
    Bool(bool),
    /// A name or dotted reference; `time` is a plain path resolved by the compiler.
    Path(Path),
    Unary {
        op: UnaryOp,
        operand: Box<Expr>,
    },
    Binary {
        op: BinaryOp,
        lhs: Box<Expr>,
        rhs: Box<Expr>,
    },
    /// `sin(x)`, `der(x)`, `pre(u)`, `sample(0, 1 ms)`, `noEvent(c)`.
    Call {
        function: Ident,
        args: Vec<Expr>,
    },
    /// `if c1 then a elseif c2 then b else c`
    If {
        branches: Vec<(Expr, Expr)>,
        otherwise: Box<Expr>,
    },
    /// `{1 kg, 2 kg, 3 kg}`: an array of values.
    Array(Vec<Expr>),
    /// `x[i]^2 for i in 1:N`, the argument of a reduction (`sum(...)`).
    Generator {
        body: Box<Expr>,
        head: Box<ForHead>,
    },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UnaryOp {
    Neg,
    Not,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinaryOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    And,
    Or,
}
