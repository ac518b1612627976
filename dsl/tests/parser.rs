//! The parser against docs/language.md: structure and spans of every construct,
//! expression precedence, unit literals, line handling, comments and syntax errors.

use ehac_dsl::ast::*;
use ehac_dsl::{parse_file, Diagnostic, FileId, Span};

const FILE: FileId = FileId(7);

fn parse(src: &str) -> File {
    match parse_file(FILE, src) {
        Ok(f) => f,
        Err(d) => panic!("should parse:\n{src}\n{:#?}", d.0),
    }
}

/// The diagnostics of a file that must not parse.
fn errors(src: &str) -> Vec<Diagnostic> {
    match parse_file(FILE, src) {
        Ok(f) => panic!("should not parse:\n{src}\n{f:#?}"),
        Err(d) => d.0,
    }
}

fn error(src: &str) -> Diagnostic {
    let mut all = errors(src);
    assert_eq!(all.len(), 1, "{all:#?}");
    all.remove(0)
}

/// The (start, end) of the primary span, checked to be in [`FILE`].
fn at(d: &Diagnostic) -> (u32, u32) {
    let span = d.primary.as_ref().expect("a primary label").span;
    assert_eq!(span.file, FILE);
    (span.start, span.end)
}

fn text(src: &str, span: Span) -> &str {
    assert_eq!(span.file, FILE);
    &src[span.start as usize..span.end as usize]
}

fn component(file: &File, i: usize) -> &ComponentDecl {
    match &file.items[i] {
        Item::Component(c) => c,
        other => panic!("item {i} is not a component: {other:?}"),
    }
}

fn domain(file: &File, i: usize) -> &DomainDecl {
    match &file.items[i] {
        Item::Domain(d) => d,
        other => panic!("item {i} is not a domain: {other:?}"),
    }
}

/// A component wrapping `body` (declarations and sections).
fn wrap(body: &str) -> String {
    format!("component C\n{body}\nend\n")
}

/// The equations of a component wrapping `equations`.
fn equations(eqs: &str) -> Vec<Equation> {
    let file = parse(&wrap(&format!("equations\n{eqs}")));
    component(&file, 0).equations.clone()
}

/// The right-hand side of `x = EXPR`.
fn rhs(expr: &str) -> Expr {
    match equations(&format!("x = {expr}")).remove(0).kind {
        EquationKind::Simple { rhs, .. } => rhs,
        other => panic!("{other:?}"),
    }
}

/// Prefix notation for expressions: `(+ a (* b c))`.
fn sexpr(e: &Expr) -> String {
    match &e.kind {
        ExprKind::Number { value, unit: None } => format!("{value}"),
        ExprKind::Number { value, unit: Some(u) } => format!("{value}[{}]", u.text),
        ExprKind::Bool(b) => b.to_string(),
        ExprKind::Path(p) => path_sexpr(p),
        ExprKind::Array(items) => {
            let items: Vec<String> = items.iter().map(sexpr).collect();
            format!("{{{}}}", items.join(", "))
        }
        ExprKind::Generator { body, head } => format!("({} {})", sexpr(body), for_sexpr(head)),
        ExprKind::Unary { op, operand } => {
            let op = match op {
                UnaryOp::Neg => "neg",
                UnaryOp::Not => "not",
            };
            format!("({op} {})", sexpr(operand))
        }
        ExprKind::Binary { op, lhs, rhs } => {
            let op = match op {
                BinaryOp::Add => "+",
                BinaryOp::Sub => "-",
                BinaryOp::Mul => "*",
                BinaryOp::Div => "/",
                BinaryOp::Pow => "^",
                BinaryOp::Lt => "<",
                BinaryOp::Le => "<=",
                BinaryOp::Gt => ">",
                BinaryOp::Ge => ">=",
                BinaryOp::Eq => "==",
                BinaryOp::Ne => "<>",
                BinaryOp::And => "and",
                BinaryOp::Or => "or",
            };
            format!("({op} {} {})", sexpr(lhs), sexpr(rhs))
        }
        ExprKind::Call { function, args } => {
            let args: Vec<String> = args.iter().map(sexpr).collect();
            format!("{}({})", function.name, args.join(", "))
        }
        ExprKind::If { branches, otherwise } => {
            let mut s = String::from("(if");
            for (c, v) in branches {
                s += &format!(" {} {}", sexpr(c), sexpr(v));
            }
            s + &format!(" else {})", sexpr(otherwise))
        }
    }
}

/// `x[(+ i 1)].v`, `x[1:N]`, `x[:]`.
fn path_sexpr(p: &Path) -> String {
    let mut parts = Vec::new();
    for (i, part) in p.parts.iter().enumerate() {
        let sub = match p.subscript(i).map(|s| &s.kind) {
            None => String::new(),
            Some(SubscriptKind::Index(e)) => format!("[{}]", sexpr(e)),
            Some(SubscriptKind::Range(a, b)) => format!("[{}:{}]", sexpr(a), sexpr(b)),
            Some(SubscriptKind::All) => "[:]".to_string(),
        };
        parts.push(format!("{}{sub}", part.name));
    }
    parts.join(".")
}

fn for_sexpr(head: &ForHead) -> String {
    format!("for {} in {}:{}", head.var.name, sexpr(&head.from), sexpr(&head.to))
}

fn eq_sexpr(eq: &Equation) -> String {
    match &eq.kind {
        EquationKind::For { head, equations } => {
            let eqs: Vec<String> = equations.iter().map(eq_sexpr).collect();
            format!("{} [{}]", for_sexpr(head), eqs.join("; "))
        }
        EquationKind::Simple { lhs, rhs } => format!("{} = {}", sexpr(lhs), sexpr(rhs)),
        EquationKind::Reinit { target, value } => {
            format!("reinit {} {}", target.dotted(), sexpr(value))
        }
        EquationKind::When { branches } => {
            let parts: Vec<String> = branches
                .iter()
                .map(|b| {
                    let eqs: Vec<String> = b.equations.iter().map(eq_sexpr).collect();
                    format!("{} => [{}]", sexpr(&b.condition), eqs.join("; "))
                })
                .collect();
            format!("when {}", parts.join(" | "))
        }
        EquationKind::Assert { condition, message } => format!("assert {} {message:?}", sexpr(condition)),
        EquationKind::Terminate { message } => format!("terminate {message:?}"),
        EquationKind::Tuple { targets, call } => {
            let targets: Vec<String> = targets.iter().map(|t| t.dotted()).collect();
            format!("({}) = {}", targets.join(", "), sexpr(call))
        }
    }
}

// ------------------------------------------------------------------ whole files

#[test]
fn every_example_in_the_language_reference_parses() {
    let doc = include_str!("../../docs/language.md");
    let mut blocks = 0;
    for block in doc.split("```").skip(1).step_by(2) {
        let code = block.strip_prefix('\n').unwrap_or(block);
        if code.contains("end") {
            parse(code);
            blocks += 1;
        }
    }
    assert!(blocks >= 2);
}

#[test]
fn reference_example_has_the_expected_structure() {
    let src = include_str!("data/reference.eham");
    let file = parse(src);
    assert_eq!(file.items.len(), 2);

    let d = domain(&file, 0);
    assert_eq!(text(src, d.name.span), "Electrical");
    assert!(d.doc.as_deref().is_some_and(|s| s.starts_with("electrical pins")));
    assert_eq!(d.across.len(), 1);
    assert_eq!(text(src, d.across[0].span), "across v: Voltage");
    assert_eq!(text(src, d.through[0].name.span), "i");
    assert!(matches!(&d.through[0].ty, TypeRef::Quantity(q) if q.name == "Current"));
    assert!(text(src, d.span).starts_with("domain Electrical"));
    assert!(text(src, d.span).ends_with("Current\nend"));

    let c = component(&file, 1);
    assert_eq!(c.kind, ComponentKind::Component);
    assert_eq!(c.name.name, "Resistor");
    assert_eq!(
        c.doc.as_deref(),
        Some("ideal linear resistor; i flows from p to n through the resistor")
    );
    assert_eq!(c.extends.len(), 1);
    assert_eq!(text(src, c.extends[0].span), "extends TwoPin");
    assert!(text(src, c.span).starts_with("component Resistor"));
    assert!(text(src, c.span).ends_with("interval = 10 us\nend"));

    let names: Vec<&str> = c
        .elements
        .iter()
        .map(|e| match e {
            Element::Parameter(p) => p.name.name.as_str(),
            Element::Variable(v) => v.name.name.as_str(),
            Element::Node(n) => n.name.name.as_str(),
            Element::Port(p) => p.name.name.as_str(),
            Element::Instance(i) => i.name.name.as_str(),
            Element::Table(t) => t.name.name.as_str(),
            Element::Array(_) => "array",
        })
        .collect();
    assert_eq!(names, ["R", "G", "n", "v", "u", "p", "n", "u_in", "y", "sub"]);

    let Element::Parameter(r) = &c.elements[0] else {
        panic!()
    };
    assert_eq!(
        text(src, r.span),
        "parameter R: Resistance = 1 Ohm \"resistance at reference temperature\""
    );
    assert_eq!(r.doc.as_deref(), Some("resistance at reference temperature"));
    assert!(!r.structural);
    let default = r.default.as_ref().expect("a default");
    assert_eq!(text(src, default.span), "1 Ohm");
    assert_eq!(sexpr(default), "1[Ohm]");

    let Element::Parameter(g) = &c.elements[1] else {
        panic!()
    };
    assert_eq!(
        text(src, g.span),
        "parameter G: Conductance = 1 / R",
        "no trailing comment"
    );
    assert_eq!(sexpr(g.default.as_ref().expect("a default")), "(/ 1 R)");

    let Element::Parameter(n) = &c.elements[2] else {
        panic!()
    };
    assert!(n.structural);
    assert_eq!(text(src, n.span), "structural parameter n: Integer = 3");

    let Element::Variable(v) = &c.elements[3] else { panic!() };
    assert!(!v.discrete);
    assert_eq!(v.attributes.len(), 1);
    assert_eq!(v.attributes[0].target.dotted(), "start");
    assert_eq!(text(src, v.attributes[0].span), "start = 0 V");
    let Element::Variable(u) = &c.elements[4] else { panic!() };
    assert!(u.discrete);

    let (Element::Node(p), Element::Node(n)) = (&c.elements[5], &c.elements[6]) else {
        panic!()
    };
    assert_eq!(p.domain.name, "Electrical");
    assert_eq!(text(src, p.span), "node p, n: Electrical");
    assert_eq!(p.span, n.span, "a list lowers to decls sharing the line's span");
    assert_eq!(text(src, n.name.span), "n");

    let Element::Port(u_in) = &c.elements[7] else { panic!() };
    assert_eq!(u_in.direction, Direction::Input);
    let Element::Port(y) = &c.elements[8] else { panic!() };
    assert_eq!(y.direction, Direction::Output);

    let Element::Instance(sub) = &c.elements[9] else {
        panic!()
    };
    assert_eq!(sub.component.name, "Capacitor");
    assert_eq!(sub.doc.as_deref(), Some("an instance with modifiers"));
    let mods: Vec<String> = sub
        .modifiers
        .iter()
        .map(|m| format!("{}={}", m.target.dotted(), sexpr(&m.value)))
        .collect();
    assert_eq!(mods, ["C=1[uF]", "v.start=0[V]"]);
    assert_eq!(text(src, sub.modifiers[1].target.span), "v.start");

    let eqs: Vec<String> = c.equations.iter().map(eq_sexpr).collect();
    assert_eq!(eqs, ["v = (- p.v n.v)", "der(x) = (/ (neg x) tau)"]);
    assert_eq!(text(src, c.equations[1].span), "der(x) = -x / tau");
    let inits: Vec<String> = c.initial_equations.iter().map(eq_sexpr).collect();
    assert_eq!(inits, ["der(x) = 0"]);

    assert_eq!(c.connections.len(), 2);
    assert_eq!(text(src, c.connections[0].span), "connect(sub.p, p)");
    let ends: Vec<String> = c.connections[1].ends.iter().map(Path::dotted).collect();
    assert_eq!(ends, ["a.n", "b.n", "c.p"]);

    let exp = c.experiment.as_ref().expect("an experiment");
    let settings: Vec<String> = exp
        .settings
        .iter()
        .map(|s| format!("{}={}", s.name.name, sexpr(&s.value)))
        .collect();
    assert_eq!(
        settings,
        ["start=0[s]", "stop=20[ms]", "tolerance=0.00000001", "interval=10[us]"]
    );
    assert_eq!(
        text(src, exp.span),
        "experiment\n  start = 0 s, stop = 20 ms, tolerance = 1e-8, interval = 10 us"
    );
    assert_eq!(text(src, exp.settings[1].span), "stop = 20 ms");
}

#[test]
fn multi_line_model_parses() {
    let src = include_str!("data/bouncing.eham");
    let file = parse(src);
    assert_eq!(file.items.len(), 3);
    let ball = component(&file, 2);
    assert_eq!(ball.kind, ComponentKind::Model);
    assert_eq!(ball.doc.as_deref(), Some("a bouncing ball"));

    let Element::Variable(v) = &ball.elements[9] else {
        panic!("{:?}", ball.elements[9])
    };
    assert_eq!(v.name.name, "v");
    let attrs: Vec<String> = v
        .attributes
        .iter()
        .map(|m| format!("{}={}", m.target.dotted(), sexpr(&m.value)))
        .collect();
    assert_eq!(attrs, ["start=0[m/s]", "nominal=1[m/s]"]);
    assert!(text(src, v.span).starts_with("variable v: Velocity(\n"));
    assert!(text(src, v.span).ends_with("nominal = 1 m/s\n  )"));

    let Element::Instance(pump) = &ball.elements[12] else {
        panic!()
    };
    assert_eq!(pump.modifiers.len(), 2);

    let eqs: Vec<String> = ball.equations.iter().map(eq_sexpr).collect();
    assert_eq!(
        eqs,
        [
            "der(h) = v",
            "der(v) = (if (> h 0[m]) (neg g) (< v 0) 0 else (neg g))",
            "a = der(v)",
            "when (and (< h 0) (< v 0)) => [reinit v (* (neg e) pre(v)); bounces = (+ pre(bounces) 1)] \
             | (> h 10[m]) => [reinit h 10[m]]",
            "k = (+ d (* 2 k))",
        ]
    );
    let EquationKind::When { branches } = &ball.equations[3].kind else {
        panic!()
    };
    assert!(text(src, ball.equations[3].span).starts_with("when h < 0"));
    assert!(text(src, ball.equations[3].span).ends_with("reinit(h, 10 m)\n  end when"));
    assert!(text(src, branches[1].span).starts_with("elsewhen h > 10 m then"));
    assert!(text(src, branches[1].span).ends_with("reinit(h, 10 m)"));

    let exp = ball.experiment.as_ref().expect("an experiment");
    let names: Vec<&str> = exp.settings.iter().map(|s| s.name.name.as_str()).collect();
    assert_eq!(names, ["stop", "tolerance", "interval"]);
}

#[test]
fn empty_and_comment_only_files_parse() {
    assert!(parse("").items.is_empty());
    assert!(parse("\n\n  // nothing\n/* at\n all */\n").items.is_empty());
}

// ------------------------------------------------------------------ declarations

#[test]
fn each_declaration_kind() {
    let src = wrap(concat!(
        "  extends Base(v.start = 1 V, R = 2 Ohm) \"base doc\"\n",
        "  extends Plain\n",
        "  parameter a\n",
        "  parameter b: [N*s/m]\n",
        "  parameter c = 2\n",
        "  parameter d, e: Real\n",
        "  variable f\n",
        "  variable g(start = 1)\n",
        "  variable h, i: Current(start = 0 A) \"two\"\n",
        "  discrete variable j: Integer\n",
        "  node k: Electrical \"pin\"\n",
        "  input l\n",
        "  output m: Real(start = 0)\n",
        "  n = Part\n",
        "  o = Part()\n",
        "  q = Part(r1.R = 3 Ohm)",
    ));
    let file = parse(&src);
    let c = component(&file, 0);
    assert_eq!(c.extends.len(), 2);
    assert_eq!(c.extends[0].base.name, "Base");
    assert_eq!(c.extends[0].modifiers.len(), 2);
    assert!(c.extends[1].modifiers.is_empty());
    assert_eq!(c.elements.len(), 16);

    let Element::Parameter(a) = &c.elements[0] else {
        panic!()
    };
    assert!(a.ty.is_none() && a.default.is_none() && a.doc.is_none());
    let Element::Parameter(b) = &c.elements[1] else {
        panic!()
    };
    let Some(TypeRef::Unit(u)) = &b.ty else { panic!("{b:?}") };
    assert_eq!(u.text, "N*s/m");
    assert_eq!(text(&src, u.span), "N*s/m");
    let Element::Parameter(c_) = &c.elements[2] else {
        panic!()
    };
    assert!(c_.ty.is_none() && c_.default.is_some());
    let (Element::Parameter(d), Element::Parameter(e)) = (&c.elements[3], &c.elements[4]) else {
        panic!()
    };
    assert_eq!((d.name.name.as_str(), e.name.name.as_str()), ("d", "e"));
    assert_eq!(d.ty, e.ty);

    let Element::Variable(g) = &c.elements[6] else { panic!() };
    assert!(g.ty.is_none());
    assert_eq!(g.attributes.len(), 1);
    let (Element::Variable(h), Element::Variable(i)) = (&c.elements[7], &c.elements[8]) else {
        panic!()
    };
    assert_eq!(h.attributes, i.attributes);
    assert_eq!(i.doc.as_deref(), Some("two"));
    let Element::Variable(j) = &c.elements[9] else { panic!() };
    assert!(j.discrete);
    let Element::Node(k) = &c.elements[10] else { panic!() };
    assert_eq!((k.domain.name.as_str(), k.doc.as_deref()), ("Electrical", Some("pin")));
    let Element::Port(l) = &c.elements[11] else { panic!() };
    assert!(l.ty.is_none() && l.direction == Direction::Input);
    let Element::Port(m) = &c.elements[12] else { panic!() };
    assert_eq!(m.attributes.len(), 1);
    let Element::Instance(n) = &c.elements[13] else {
        panic!()
    };
    assert!(n.modifiers.is_empty());
    let Element::Instance(q) = &c.elements[15] else {
        panic!()
    };
    assert_eq!(q.modifiers[0].target.dotted(), "r1.R");
    assert_eq!(q.modifiers[0].target.parts.len(), 2);
}

#[test]
fn bracketed_dimensionless_type() {
    let file = parse(&wrap("  parameter k: [1] = 1"));
    let Element::Parameter(k) = &component(&file, 0).elements[0] else {
        panic!()
    };
    assert!(matches!(&k.ty, Some(TypeRef::Unit(u)) if u.text == "1"));
}

#[test]
fn doc_strings_unescape() {
    let file = parse(&wrap(r#"  parameter a = 1 "say \"hi\" \\ back\tslash""#));
    let Element::Parameter(a) = &component(&file, 0).elements[0] else {
        panic!()
    };
    assert_eq!(a.doc.as_deref(), Some("say \"hi\" \\ back\tslash"));
}

#[test]
fn end_may_repeat_the_name() {
    parse("component A\nend A\n");
    parse("model M\nend M");
    parse("domain D\nend D\n");
    let d = error("component A\nend B\n");
    assert_eq!(d.code, "E0101");
    assert_eq!(d.message, "`end B` does not match `component A`");
    assert_eq!(at(&d), (16, 17));
    assert_eq!(d.secondary[0].span.start, 10);
}

#[test]
fn sections_in_any_order_each_once() {
    let file = parse(&wrap(
        "connections\n  connect(a, b)\nexperiment\n  stop = 1\nequations\n  x = 1\ninitial equations\n  x = 0",
    ));
    let c = component(&file, 0);
    assert_eq!(
        (c.connections.len(), c.equations.len(), c.initial_equations.len()),
        (1, 1, 1)
    );
    assert!(c.experiment.is_some());
    parse(&wrap("equations\nconnections\nexperiment"));

    let src = wrap("equations\n  x = 1\nequations\n  y = 2");
    let d = error(&src);
    assert_eq!(d.message, "duplicate `equations` section");
    assert_eq!(text(&src, d.primary.as_ref().expect("primary").span), "equations");
    assert_eq!(d.primary.as_ref().expect("primary").span.start, 30);
}

#[test]
fn experiment_settings_on_one_or_several_lines() {
    for body in [
        "experiment\n  start = 0 s, stop = 1 s",
        "experiment\n  start = 0 s\n  stop = 1 s",
        "experiment\n  start = 0 s,\n  stop = 1 s,",
        "experiment start = 0 s, stop = 1 s",
    ] {
        let file = parse(&wrap(body));
        let exp = component(&file, 0).experiment.clone().expect("an experiment");
        assert_eq!(exp.settings.len(), 2, "{body}");
    }
}

#[test]
fn parameter_list_with_default_is_an_error() {
    let src = wrap("  parameter a, b: Real = 1");
    let d = error(&src);
    assert_eq!(d.code, "E0101");
    assert_eq!(text(&src, d.primary.as_ref().expect("primary").span), "1");
}

// ------------------------------------------------------------------ expressions

#[test]
fn words_that_start_with_a_keyword_are_identifiers() {
    // Every reserved word as the prefix of a name, including the pairs where one
    // keyword is a prefix of another (`else`/`elseif`/`elsewhen`, `connect`/`connections`).
    let cases = [
        ("elsewhere + iffy", "(+ elsewhere iffy)"),
        ("connector * endpoint", "(* connector endpoint)"),
        ("tables - notes", "(- tables notes)"),
        ("orbit / android", "(/ orbit android)"),
        (
            "modelled + nodes + inputs + truer + falsehood",
            "(+ (+ (+ (+ modelled nodes) inputs) truer) falsehood)",
        ),
        (
            "if elseiffy then thenceforth else elsewhen2",
            "(if elseiffy thenceforth else elsewhen2)",
        ),
    ];
    for (src, expected) in cases {
        assert_eq!(sexpr(&rhs(src)), expected, "{src}");
    }
    for kw in [
        "else",
        "elseif",
        "elsewhen",
        "connect",
        "connections",
        "end",
        "table",
        "or",
    ] {
        errors(&wrap(&format!("equations\nx = {kw}")));
    }
}

#[test]
fn precedence() {
    let cases = [
        ("a + b * c ^ 2", "(+ a (* b (^ c 2)))"),
        ("a - b - c", "(- (- a b) c)"),
        ("a / b * c", "(* (/ a b) c)"),
        ("a ^ b ^ c", "(^ a (^ b c))"),
        ("-x^2", "(neg (^ x 2))"),
        ("-a * b", "(* (neg a) b)"),
        ("a * -b", "(* a (neg b))"),
        ("x^-1", "(^ x (neg 1))"),
        ("- -x", "(neg (neg x))"),
        ("not a and b", "(and (not a) b)"),
        ("not a < b", "(not (< a b))"),
        ("a or b and c", "(or a (and b c))"),
        ("a < b + 1", "(< a (+ b 1))"),
        ("a <= b", "(<= a b)"),
        ("a >= b", "(>= a b)"),
        ("a == b", "(== a b)"),
        ("a <> b", "(<> a b)"),
        ("a > b", "(> a b)"),
        ("(a + b) * c", "(* (+ a b) c)"),
        ("if c then a else b", "(if c a else b)"),
        ("if c then a elseif d then b else e", "(if c a d b else e)"),
        ("if a > b or c then 1 else 2 + 3", "(if (or (> a b) c) 1 else (+ 2 3))"),
        ("f(if c then 1 else 2, g())", "f((if c 1 else 2), g())"),
        ("true and false", "(and true false)"),
        ("r.p.v + time", "(+ r.p.v time)"),
        ("sample(0, 1 ms)", "sample(0, 1[ms])"),
        (".5 + 1. + 2.5E+3 + 1e-8", "(+ (+ (+ 0.5 1) 2500) 0.00000001)"),
    ];
    for (src, expected) in cases {
        assert_eq!(sexpr(&rhs(src)), expected, "{src}");
    }
}

#[test]
fn expression_spans_cover_their_text() {
    let src = wrap("equations\n  y = -(a + b) * f(c, 2 V) // trailing");
    let file = parse(&src);
    let EquationKind::Simple { lhs, rhs } = &component(&file, 0).equations[0].kind else {
        panic!()
    };
    assert_eq!(text(&src, lhs.span), "y");
    assert_eq!(text(&src, rhs.span), "-(a + b) * f(c, 2 V)");
    let ExprKind::Binary {
        lhs: neg, rhs: call, ..
    } = &rhs.kind
    else {
        panic!()
    };
    assert_eq!(text(&src, neg.span), "-(a + b)");
    let ExprKind::Unary { operand, .. } = &neg.kind else {
        panic!()
    };
    assert_eq!(text(&src, operand.span), "(a + b)");
    let ExprKind::Call { function, args } = &call.kind else {
        panic!()
    };
    assert_eq!(text(&src, function.span), "f");
    assert_eq!(text(&src, args[1].span), "2 V");
    let ExprKind::Number { unit: Some(u), .. } = &args[1].kind else {
        panic!()
    };
    assert_eq!(text(&src, u.span), "V");
}

#[test]
fn unit_literals() {
    let cases = [
        ("1566 kg*mm^2", "1566[kg*mm^2]"),
        ("241.381 N/mm", "241.381[N/mm]"),
        ("1000 1/s", "1000[1/s]"),
        ("100 1/s^2", "100[1/s^2]"),
        ("0.137 V/rpm", "0.137[V/rpm]"),
        ("2 bar", "2[bar]"),
        ("10mH", "10[mH]"),
        ("1 kΩ", "1[kΩ]"),
        ("2 m * x", "(* 2[m] x)"),
        ("2 * m", "(* 2 m)"),
        ("1/s", "(/ 1 s)"),
        ("1 / s", "(/ 1 s)"),
        ("2 m ^ 2", "(^ 2[m] 2)"),
        ("if x > 0 then 1 else 2", "(if (> x 0) 1 else 2)"),
        ("if x > 0 V then 1 V else 2 V", "(if (> x 0[V]) 1[V] else 2[V])"),
        ("1 and b", "(and 1 b)"),
        ("1e3 m", "1000[m]"),
    ];
    for (src, expected) in cases {
        assert_eq!(sexpr(&rhs(src)), expected, "{src}");
    }
}

#[test]
fn unknown_units_are_e0102_on_the_unit() {
    let src = wrap("  parameter m = 2 kgg\n  parameter c = 1 N/kgg\n  parameter t: [kgg]");
    let all = errors(&src);
    assert_eq!(all.len(), 3, "all unit errors are reported: {all:#?}");
    for d in &all {
        assert_eq!(d.code, "E0102");
        assert_eq!(d.message, "unknown unit `kgg`");
        assert_eq!(text(&src, d.primary.as_ref().expect("primary").span), "kgg");
        assert!(d.help.as_deref().is_some_and(|h| h.contains("SI prefix")));
    }
    let d = error(&wrap("  parameter x = 2 y"));
    assert_eq!(
        d.message, "unknown unit `y`",
        "a name right after a number reads as a unit"
    );
}

// ------------------------------------------------------------------ equations and lines

#[test]
fn one_equation_per_line() {
    let eqs: Vec<String> = equations("  x = y\n  -z = w\n\n  a = b\n  c = d")
        .iter()
        .map(eq_sexpr)
        .collect();
    assert_eq!(eqs, ["x = y", "(neg z) = w", "a = b", "c = d"]);
}

#[test]
fn lines_continue_after_operators_and_inside_parentheses() {
    let eqs: Vec<String> = equations(concat!(
        "  x = a +\n      b\n",
        "  y = f(\n    a,\n    b\n  )\n",
        "  z = (a\n  )\n",
        "  w = if c\n  then 1\n  elseif d then\n 2\n  else 3\n",
        "  v = a and\n  not\n b",
    ))
    .iter()
    .map(eq_sexpr)
    .collect();
    assert_eq!(
        eqs,
        [
            "x = (+ a b)",
            "y = f(a, b)",
            "z = a",
            "w = (if c 1 d 2 else 3)",
            "v = (and a (not b))"
        ]
    );
}

#[test]
fn when_equations() {
    let eqs = equations("  when x > 1 then\n    reinit(v, 0)\n    y = 1\n  elsewhen x < 0 then\n    y = 2\n  end\n  when c then\n  end when");
    let shown: Vec<String> = eqs.iter().map(eq_sexpr).collect();
    assert_eq!(
        shown,
        [
            "when (> x 1) => [reinit v 0; y = 1] | (< x 0) => [y = 2]",
            "when c => []"
        ]
    );
}

#[test]
fn reinit_outside_when_is_an_error() {
    let src = wrap("equations\n  reinit(x, 1)");
    let d = error(&src);
    assert_eq!(d.code, "E0101");
    assert_eq!(d.message, "`reinit` is only allowed inside `when`");
    assert_eq!(text(&src, d.primary.as_ref().expect("primary").span), "reinit(x, 1)");
    // `reinit` is no keyword: as a plain name it is fine.
    assert_eq!(eq_sexpr(&equations("  reinit = 1")[0]), "reinit = 1");
}

#[test]
fn assert_terminate_initial_and_equation_doc_strings() {
    let eqs = equations(
        "  assert(x > 0,\n    \"x must stay positive\")\n  v = R * i \"Ohm's law\"\n  y = if initial() then 1 else 2\n  when initial() then\n    terminate(\"at once\")\n  end",
    );
    let shown: Vec<String> = eqs.iter().map(eq_sexpr).collect();
    assert_eq!(
        shown,
        [
            "assert (> x 0) \"x must stay positive\"",
            "v = (* R i)",
            "y = (if initial() 1 else 2)",
            "when initial() => [terminate \"at once\"]",
        ]
    );
    assert_eq!(eqs[1].doc.as_deref(), Some("Ohm's law"));
    assert_eq!(eqs[0].doc, None);
    // Neither word is reserved: as plain names they are fine.
    assert_eq!(eq_sexpr(&equations("  assert = terminate")[0]), "assert = terminate");
}

#[test]
fn functions_declare_inputs_outputs_locals_and_statements() {
    let file = parse(include_str!("data/functions.eham"));
    let Item::Function(f) = &file.items[0] else {
        panic!("{:?}", file.items[0])
    };
    let names = |list: &[FunctionVar]| list.iter().map(|v| v.name.name.clone()).collect::<Vec<_>>();
    assert_eq!(f.name.name, "clip");
    assert_eq!(f.doc.as_deref(), Some("u within [lo, hi]"));
    assert_eq!(names(&f.inputs), ["u", "lo", "hi"]);
    assert_eq!(names(&f.outputs), ["y", "clipped"]);
    assert_eq!(names(&f.locals), ["k"]);
    let kinds: Vec<&str> = f
        .body
        .iter()
        .map(|s| match &s.kind {
            StatementKind::Assign { .. } => "assign",
            StatementKind::If { .. } => "if",
            StatementKind::For { .. } => "for",
            StatementKind::While { .. } => "while",
            StatementKind::Return => "return",
        })
        .collect();
    assert_eq!(kinds, ["assign", "assign", "if", "for", "while", "return"]);
    let StatementKind::If { branches, otherwise } = &f.body[2].kind else {
        unreachable!()
    };
    assert_eq!((branches.len(), branches[0].1.len(), otherwise.len()), (2, 2, 1));
    let StatementKind::For {
        index,
        first,
        last,
        body,
    } = &f.body[3].kind
    else {
        unreachable!()
    };
    assert_eq!(
        (index.name.as_str(), sexpr(first), sexpr(last), body.len()),
        ("i", "1".into(), "3".into(), 1)
    );
    let Item::Component(model) = &file.items[1] else {
        panic!("{:?}", file.items[1])
    };
    assert_eq!(eq_sexpr(&model.equations[1]), "(a, b) = clip(x, 0, 1)");
}

#[test]
fn terminate_outside_when_and_assert_inside_are_errors() {
    let src = wrap("equations\n  terminate(\"now\")");
    let d = error(&src);
    assert_eq!(d.message, "`terminate` is only allowed inside `when`");
    assert_eq!(
        text(&src, d.primary.as_ref().expect("primary").span),
        "terminate(\"now\")"
    );
    let d = error(&wrap("equations\n  when c then\n    assert(x > 0, \"m\")\n  end"));
    assert_eq!(d.message, "`assert` is not allowed inside `when`");
    // The message is a string literal.
    let d = error(&wrap("equations\n  assert(x > 0, 3)"));
    assert_eq!(d.code, "E0101");
}

#[test]
fn nested_when_is_an_error() {
    let d = error(&wrap("equations\n  when a then\n    when b then\n    end\n  end"));
    assert_eq!(d.message, "`when` equations cannot be nested");
}

#[test]
fn connect_needs_two_ends() {
    let src = wrap("connections\n  connect(a.p)");
    let d = error(&src);
    assert_eq!(d.message, "a connection needs at least two ends");
    assert_eq!(text(&src, d.primary.as_ref().expect("primary").span), "connect(a.p)");
}

#[test]
fn comments_are_whitespace() {
    let src = "// head\ncomponent /* inline */ C // after\n  /* block\n comment */ parameter a = 1 /* x */ + 2 // t\nequations // e\n  x = y /* multi\n line */ + z\nend // done";
    let file = parse(src);
    let c = component(&file, 0);
    let Element::Parameter(a) = &c.elements[0] else {
        panic!()
    };
    assert_eq!(sexpr(a.default.as_ref().expect("default")), "(+ 1 2)");
    assert_eq!(text(src, a.span), "parameter a = 1 /* x */ + 2");
    assert_eq!(eq_sexpr(&c.equations[0]), "x = (+ y z)");
}

#[test]
fn crlf_line_ends() {
    let file = parse("component C\r\n  parameter a = 1\r\nequations\r\n  x = a\r\n  y = 2\r\nend\r\n");
    assert_eq!(component(&file, 0).equations.len(), 2);
}

#[test]
fn keywords_are_not_names() {
    for kw in [
        "end",
        "when",
        "then",
        "connect",
        "true",
        "across",
        "if",
        "not",
        "equations",
    ] {
        let d = error(&wrap(&format!("  parameter {kw} = 1")));
        assert_eq!(d.message, format!("expected a name, found `{kw}`"), "{kw}");
        assert_eq!(at(&d), (24, 24 + kw.len() as u32));
        assert_eq!(
            d.help.as_deref(),
            Some(format!("`{kw}` is a keyword and cannot be used as a name").as_str())
        );
    }
    // Names that merely start with a keyword are fine.
    parse(&wrap(
        "  parameter endx = 1\n  parameter iff = 2\n  parameter notes = 3",
    ));
}

// ------------------------------------------------------------------ syntax errors

#[test]
fn missing_end() {
    let src = "component A\nequations\n  x = 1\n";
    let d = error(src);
    assert_eq!(d.code, "E0101");
    assert_eq!(d.message, "expected an equation, a section or `end`, found end of file");
    assert_eq!(at(&d), (src.len() as u32, src.len() as u32));
    assert_eq!(d.help.as_deref(), Some("a closing `end` is missing"));
}

#[test]
fn missing_expression() {
    let src = "component A\nequations\n  x = \nend\n";
    let d = error(src);
    assert_eq!(d.message, "expected an expression, found end of line");
    assert_eq!(at(&d), (28, 29));
}

#[test]
fn junk_after_an_expression() {
    let d = error("component A\nequations\n  x = y z\nend\n");
    // An equation may end with its doc string.
    assert_eq!(
        d.message,
        "expected an operator, `(`, a doc string or end of line, found `z`"
    );
    assert_eq!(at(&d), (30, 31));
}

#[test]
fn line_starting_with_an_operator() {
    let src = "component A\nequations\n  x = a\n    + b\nend\n";
    let d = error(src);
    assert_eq!(d.message, "expected an equation, a section or `end`, found `+`");
    assert_eq!(at(&d), (34, 35));
    assert!(d
        .help
        .as_deref()
        .is_some_and(|h| h.contains("cannot start with a binary operator")));
}

#[test]
fn declaration_errors() {
    let d = error("component A\n  parameter R Resistance\nend\n");
    assert_eq!(
        d.message,
        "expected `[`, `,`, `:`, `=`, a doc string or end of line, found `Resistance`"
    );
    assert_eq!(at(&d), (26, 36));
    let d = error("component A\n  node p\nend\n");
    assert_eq!(d.message, "expected `[`, `,` or `:`, found end of line");
    let d = error("component A\n  r = \nend\n");
    assert_eq!(d.message, "expected a name, found end of line");
    let d = error("component A\n  foo bar\nend\n");
    assert_eq!(d.message, "expected `[` or `=`, found `bar`");
    let d = error("domain D\n  across v\nend\n");
    assert_eq!(d.message, "expected `:`, found end of line");
    let d = error("domain D\n  foo\nend\n");
    assert_eq!(d.message, "expected `across`, `through` or `end`, found `foo`");
}

#[test]
fn top_level_errors() {
    let d = error("component A\nend\ngarbage\n");
    assert_eq!(
        d.message,
        "expected `import`, `domain`, `component`, `model` or end of file, found `garbage`"
    );
    assert_eq!(at(&d), (16, 23));
    let d = error("  x = 1");
    assert_eq!(
        d.message,
        "expected `import`, `domain`, `component`, `model` or end of file, found `x`"
    );
    let d = error("component\n");
    assert_eq!(d.message, "expected a name, found end of line");
}

#[test]
fn unterminated_tokens() {
    let d = error("component A \"no end\nend\n");
    assert_eq!(
        d.message,
        "expected a doc string or end of line, found an unterminated string"
    );
    assert_eq!(at(&d), (12, 19));
    let d = error("component A\n/* never closed\nend\n");
    assert!(d.message.ends_with("found an unterminated comment"), "{}", d.message);
    assert_eq!(at(&d), (12, 14));
}

#[test]
fn connect_in_equations_gets_a_hint() {
    let d = error("component A\nequations\n  connect(a, b)\nend\n");
    assert_eq!(d.message, "expected an equation, a section or `end`, found `connect`");
    assert_eq!(d.help.as_deref(), Some("connections go in the `connections` section"));
}

#[test]
fn misspelled_section_gets_a_hint() {
    let d = error("component A\nequation\n  x = 1\nend\n");
    assert!(
        d.help
            .as_deref()
            .is_some_and(|h| h.contains("did you mean `equations`")),
        "{d:?}"
    );
}

#[test]
fn comparisons_do_not_chain() {
    let d = error("component A\nequations\n  x = a < b < c\nend\n");
    assert!(d.message.ends_with("found `<`"), "{}", d.message);
}

#[test]
fn messages_are_lowercase_without_final_punctuation() {
    let bad = [
        "component",
        "component A\n  x",
        "model M\nequations\n  x = (1",
        "domain D\n across v: [m/] \nend",
    ];
    for src in bad {
        for d in errors(src) {
            let first = d.message.chars().next().expect("a message");
            assert!(!first.is_uppercase(), "{}", d.message);
            assert!(!d.message.ends_with('.'), "{}", d.message);
            assert!(d.primary.is_some());
        }
    }
}

#[test]
fn table_declarations() {
    let src = "component T\n  table cd([1]) -> [1] = akima [0, 0.5;\n    1, -2e-1; 2, 3]\n  table map([rpm], [bar]) -> [N*m] = linear file(\"map.csv\") \"torque map\"\nend\n";
    let file = ehac_dsl::parse_file(ehac_dsl::FileId(0), src).unwrap_or_else(|d| panic!("{d:?}"));
    let ehac_dsl::ast::Item::Component(c) = &file.items[0] else {
        panic!("a component")
    };
    let Element::Table(cd) = &c.elements[0] else {
        panic!("a table")
    };
    assert_eq!(cd.name.name, "cd");
    assert_eq!(cd.method.name, "akima");
    assert_eq!(cd.inputs.len(), 1);
    let ehac_dsl::ast::TableData::Rows { rows, .. } = &cd.data else {
        panic!("inline rows")
    };
    assert_eq!(rows, &vec![vec![0.0, 0.5], vec![1.0, -0.2], vec![2.0, 3.0]]);
    let Element::Table(map) = &c.elements[1] else {
        panic!("a table")
    };
    assert_eq!(map.inputs.len(), 2);
    assert_eq!(map.doc.as_deref(), Some("torque map"));
    assert!(matches!(&map.data, ehac_dsl::ast::TableData::File { path, .. } if path == "map.csv"));
}

/// Array declarations wrap the element they repeat, with their size.
#[test]
fn arrays_declare_their_size_on_the_name() {
    let f = parse(include_str!("data/arrays.eham"));
    let c = component(&f, 0);
    let arrays: Vec<(String, String)> = c
        .elements
        .iter()
        .filter_map(|e| match e {
            Element::Array(a) => Some((format!("{:?}", std::mem::discriminant(&*a.element)), sexpr(&a.size))),
            _ => None,
        })
        .collect();
    let sizes: Vec<&str> = arrays.iter().map(|(_, s)| s.as_str()).collect();
    assert_eq!(sizes, ["N", "N", "N", "(+ N 1)", "N"], "R, x, y, p, seg");
    let Element::Parameter(n) = &c.elements[0] else {
        panic!("N is a scalar")
    };
    assert!(n.structural);
    let Element::Array(r) = &c.elements[1] else {
        panic!("R is an array")
    };
    let Element::Parameter(r) = &*r.element else {
        panic!("of parameters")
    };
    assert_eq!(sexpr(r.default.as_ref().unwrap()), "{1[Ohm], 2[Ohm], 3[Ohm], 4[Ohm]}");
}

/// Subscripts, slices, generators and nested `for` loops, in equations and connections.
#[test]
fn for_loops_nest_and_subscripts_take_expressions() {
    let f = parse(include_str!("data/arrays.eham"));
    let c = component(&f, 0);
    let eqs: Vec<String> = c.equations.iter().map(eq_sexpr).collect();
    assert_eq!(
        eqs,
        [
            "der(x) = y",
            "for i in 1:N [y[i] = (+ (/ (* x[i] 2) 1[s]) (/ sum((x[j] for j in 1:i)) 1[s])); \
             for j in 1:2 [seg[i].v[j] = 0[V]]]",
            "x[(- N 1)] = (+ max(x[1:(- N 1)]) sum(x[:]))",
        ]
    );
    assert_eq!(c.connections.len(), 1, "connect(p[1], ground.p)");
    assert_eq!(c.connect_loops.len(), 1);
    let lp = &c.connect_loops[0];
    assert_eq!(for_sexpr(&lp.head), "for i in 1:N");
    let ends: Vec<String> = lp.connects[0].ends.iter().map(path_sexpr).collect();
    assert_eq!(ends, ["seg[i].p", "p[i]"]);
    assert_eq!(lp.loops.len(), 1);
    let inner: Vec<String> = lp.loops[0].connects[0].ends.iter().map(path_sexpr).collect();
    assert_eq!(inner, ["seg[i].n", "p[(+ i j)]"]);
}

/// `for` is reserved (never a name or a unit); `in` is not.
#[test]
fn for_is_a_keyword_and_in_is_a_name() {
    errors("model M\n  parameter for = 1\nend\n");
    parse("model M\n  parameter in = 1\n  variable x\nequations\n  x = in\nend\n");
}

// ------------------------------------------------------------------ packages

#[test]
fn imports_qualified_names_and_conditions_are_read() {
    let src = include_str!("data/packages.eham");
    let file = parse(src);
    assert_eq!(file.items.len(), 1);
    let imports: Vec<(Option<&str>, String, bool)> = file
        .imports
        .iter()
        .map(|i| (i.alias.as_ref().map(|a| a.name.as_str()), i.path.dotted(), i.wildcard))
        .collect();
    assert_eq!(
        imports,
        [
            (None, "Electrical".to_string(), true),
            (None, "Rotational.Inertia".to_string(), false),
            (Some("Damp"), "Translational.TranslationalDamper".to_string(), false),
            (None, "Signals.Constant".to_string(), false),
        ]
    );
    assert_eq!(text(src, file.imports[0].span), "import Electrical.*");
    assert_eq!(file.imports[0].name(), None);
    assert_eq!(file.imports[1].name().map(|n| n.name.as_str()), Some("Inertia"));
    assert_eq!(file.imports[2].name().map(|n| n.name.as_str()), Some("Damp"));

    let c = component(&file, 0);
    assert_eq!(c.extends[0].base.name, "Electrical.OnePort");
    assert_eq!(text(src, c.extends[0].base.span), "Electrical.OnePort");
    let Element::Node(n) = &c.elements[1] else { panic!() };
    assert_eq!(n.domain.name, "Rotational.Rotational");
    let Element::Instance(motor) = &c.elements[2] else {
        panic!()
    };
    assert_eq!(motor.component.name, "Electrical.DCMotor");
    assert!(motor.condition.is_none());
    let Element::Instance(d) = &c.elements[3] else { panic!() };
    assert_eq!(d.component.name, "Damp");
    assert_eq!(text(src, d.condition.as_ref().unwrap().span), "useDamper");
    assert_eq!(d.doc.as_deref(), Some("only with a damper"));
    let Element::Instance(j) = &c.elements[4] else { panic!() };
    assert_eq!(text(src, j.condition.as_ref().unwrap().span), "not useDamper and true");
    assert!(!j.replaceable && !d.replaceable);
    let Element::Instance(friction) = &c.elements[5] else {
        panic!()
    };
    assert!(friction.replaceable);
    assert_eq!(friction.component.name, "Rotational.RotationalDamper");
    let Element::Instance(axis) = &c.elements[6] else {
        panic!()
    };
    assert_eq!(axis.modifiers.len(), 1);
    assert_eq!(axis.modifiers[0].target.dotted(), "J");
    let swaps: Vec<(&str, &str, usize)> = axis
        .redeclares
        .iter()
        .map(|r| (r.target.name.as_str(), r.component.name.as_str(), r.modifiers.len()))
        .collect();
    assert_eq!(
        swaps,
        [("friction", "Rotational.RotationalFriction", 1), ("load", "Mass", 0)]
    );
    assert_eq!(
        text(src, axis.redeclares[0].span),
        "redeclare friction = Rotational.RotationalFriction(tau = 1 N*m)"
    );
}

#[test]
fn redeclare_belongs_in_a_parts_modifiers() {
    let d = error(
        "component A
  extends B(redeclare r = C)
end
",
    );
    assert!(d.message.contains("redeclare"), "{}", d.message);
    let d = error(
        "component A
  a = B(redeclare r = C(redeclare s = D))
end
",
    );
    assert!(d.message.contains("another `redeclare`"), "{}", d.message);
}

#[test]
fn a_bad_import_is_a_syntax_error() {
    for src in [
        "import\n",
        "import Electrical.\n",
        "import A = \n",
        "import A.*.B\n",
        "import 3\n",
    ] {
        let d = error(src);
        assert_eq!(d.code, "E0101", "{src:?}");
    }
    // `import` is reserved.
    assert_eq!(error("component import\nend\n").code, "E0101");
}
