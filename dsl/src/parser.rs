//! The `.eham` parser: the pest grammar (`eham.pest`) lowered at once to the typed
//! AST of [`crate::ast`] with byte spans, and pest errors turned into diagnostics.
//!
//! Codes: `E0101` syntax errors (also the few structural checks done while lowering),
//! `E0102` unknown units in literals and bracketed types.

use pest::error::{Error as PestError, ErrorVariant, InputLocation};
use pest::iterators::Pair;
use pest::Parser as _;

use crate::ast::*;
use crate::diagnostic::{Diagnostic, Diagnostics};
use crate::source::{FileId, Span};
use crate::units;

/// Private so that the generated `Rule` enum stays inside this crate.
mod grammar {
    #[derive(pest_derive::Parser)]
    #[grammar = "eham.pest"]
    pub(super) struct EhamParser;
}

use grammar::{EhamParser, Rule};

const SYNTAX: &str = "E0101";
const UNKNOWN_UNIT: &str = "E0102";

/// The deepest expression tree accepted; deeper input is surely generated garbage,
/// and capping it keeps every later recursive pass (and `Drop`) off the stack limit.
const MAX_DEPTH: usize = 256;

/// Runs of lines longer than this are read by two threads (see [`Lower::run`]):
/// below it a thread costs more than it saves.
const SPLIT_BYTES: usize = 1 << 18;

/// Parses one file. Syntax errors stop at the first; errors found while lowering
/// (unknown units, misplaced `reinit`, ...) are all reported.
pub fn parse_file(file: FileId, text: &str) -> Result<File, Diagnostics> {
    let mut lower = Lower::new(file, text);
    match lower.items() {
        Some(items) => {
            let imports = std::mem::take(&mut lower.imports);
            lower.diags.into_result(File { items, imports })
        }
        None => Err(Diagnostics::from(file_syntax_error(file, text, lower.pos))),
    }
}

/// The syntax error of a file the statement-by-statement parse stopped in, as the
/// `file` rule reports it. Should that rule accept the file (the pieces and the rule
/// disagree, a bug), the error is the line where the pieces stopped.
fn file_syntax_error(file: FileId, text: &str, stopped_at: usize) -> Diagnostic {
    match EhamParser::parse(Rule::file, text) {
        Err(e) => syntax_error(file, text, &e),
        Ok(_) => {
            let found = found_at(text, stopped_at);
            Diagnostic::error(SYNTAX, format!("unexpected {}", found.describe)).at(
                Span::new(file, stopped_at, stopped_at + found.len),
                "the parser stopped here although the grammar accepts the file (a bug in ehac)",
            )
        }
    }
}

// ------------------------------------------------------------------ pair helpers

type P<'i> = Pair<'i, Rule>;

/// Said by `expect` where the grammar guarantees a child; never reached on any input.
const GRAMMAR: &str = "the grammar guarantees this child";

/// Tokens that only delimit; lowering never looks at them.
fn is_delimiter(rule: Rule) -> bool {
    matches!(
        rule,
        Rule::eol
            | Rule::lparen
            | Rule::rparen
            | Rule::lbracket
            | Rule::rbracket
            | Rule::comma
            | Rule::colon
            | Rule::assign
    )
}

/// The children of a pair that carry meaning.
fn kids(pair: P<'_>) -> impl Iterator<Item = P<'_>> {
    pair.into_inner().filter(|p| !is_delimiter(p.as_rule()))
}

fn has_kid(pair: &P<'_>, rule: Rule) -> bool {
    pair.clone().into_inner().any(|p| p.as_rule() == rule)
}

/// The text of a doc string without quotes, escapes resolved.
fn doc_text(pair: &P<'_>) -> String {
    let raw = pair.as_str();
    let inner = raw.strip_prefix('"').and_then(|s| s.strip_suffix('"')).unwrap_or(raw);
    let mut out = String::with_capacity(inner.len());
    let mut chars = inner.chars();
    while let Some(c) = chars.next() {
        if c != '\\' {
            out.push(c);
            continue;
        }
        match chars.next() {
            Some('n') => out.push('\n'),
            Some('t') => out.push('\t'),
            Some(other) => out.push(other),
            None => out.push('\\'),
        }
    }
    out
}

// ------------------------------------------------------------------ lowering

/// Parses one file piece by piece (the `SOI` rules of the grammar) and lowers each
/// piece's pairs, collecting the diagnostics that the grammar cannot give.
struct Lower<'t> {
    file: FileId,
    text: &'t str,
    /// Where the next piece starts.
    pos: usize,
    /// Where the piece being lowered starts: its pairs' positions are relative to it.
    offset: usize,
    diags: Diagnostics,
    /// Current expression nesting, see [`MAX_DEPTH`].
    depth: usize,
    /// Where among `diags` "nested too deeply" was said (once per file is enough).
    too_deep: Option<usize>,
    /// Runs of lines longer than this are read by two threads.
    split_bytes: usize,
    /// Whether pest stopped a piece at its stack or call limit rather than at
    /// the text: how far it gets then depends on the thread.
    hit_limit: bool,
    /// The file's `import` lines so far.
    imports: Vec<Import>,
}

/// What the declaration rules have in common, gathered in one pass over the children.
#[derive(Default)]
struct Parts {
    keywords: Vec<Rule>,
    names: Vec<Ident>,
    /// Identifiers outside the name list: extends base, node domain, instance name
    /// and component, in order.
    idents: Vec<Ident>,
    ty: Option<TypeRef>,
    default: Option<Expr>,
    modifiers: Vec<Modifier>,
    /// The condition of a conditional instance.
    condition: Option<Expr>,
    redeclares: Vec<Redeclare>,
    doc: Option<String>,
    /// Array sizes: one per name of the name list, or the instance's.
    sizes: Vec<Option<Expr>>,
}

/// Which sections a component has seen so far, by their head's span.
#[derive(Default)]
struct Seen {
    equations: Option<Span>,
    initial: Option<Span>,
    connections: Option<Span>,
    experiment: Option<Span>,
}

impl<'t> Lower<'t> {
    fn new(file: FileId, text: &'t str) -> Self {
        Lower {
            file,
            text,
            pos: 0,
            offset: 0,
            diags: Diagnostics::new(),
            depth: 0,
            too_deep: None,
            split_bytes: SPLIT_BYTES,
            hit_limit: false,
            imports: Vec::new(),
        }
    }

    /// Parses `rule` (one of the `SOI` pieces) where the previous piece ended and
    /// moves past it; `None` where it does not match, leaving the position. A
    /// piece's pairs are lowered before the next piece is parsed: spans are taken
    /// relative to the latest piece.
    fn next(&mut self, rule: Rule) -> Option<P<'t>> {
        self.next_before(rule, self.text.len())
    }

    /// As [`Lower::next`], reading the text only up to `limit`.
    fn next_before(&mut self, rule: Rule, limit: usize) -> Option<P<'t>> {
        let rest = &self.text[self.pos..limit];
        let piece = match EhamParser::parse(rule, rest) {
            Ok(mut pairs) => pairs.next().expect(GRAMMAR),
            Err(e) => {
                // pest reports its stack and call limits as custom errors.
                self.hit_limit |= matches!(e.variant, ErrorVariant::CustomError { .. });
                return None;
            }
        };
        self.offset = self.pos;
        self.pos += piece.as_span().end();
        Some(piece)
    }

    /// Reads pieces of `rule` until one does not match, lowering the statements of
    /// each into `out`.
    ///
    /// A long run is read by two threads: one reads the text only up to a line in
    /// its middle, the other reads on from that line. A piece depends only on where
    /// it starts, so if the first thread's last statement ends exactly at the line
    /// and the second thread read a piece from it, the two found what one thread
    /// would have found, and their statements are taken in order. Nothing a
    /// statement ends with can be continued on a later line (a line breaks only
    /// after an operator, `(` or `,`, or inside an unfinished `if` or `when`), so
    /// reading only up to the line changes no statement before it. Otherwise (the
    /// line was inside a statement or a block comment, one the grammar skips
    /// between statements, or the run ended before it; or pest stopped at its
    /// stack limit, which depends on the thread) both are dropped and the run is
    /// read by this thread alone.
    fn run<T: Default + Send>(
        &mut self,
        rule: Rule,
        out: &mut T,
        lower: &(impl Fn(&mut Self, P<'t>, &mut T) + Sync),
        append: impl Fn(&mut T, T),
    ) {
        if let Some(middle) = self.split_point() {
            let (file, text, start) = (self.file, self.text, self.pos);
            let read = |from: usize, limit: usize| {
                let mut half = Lower::new(file, text);
                half.pos = from;
                let mut got = T::default();
                half.pieces(rule, &mut got, lower, limit);
                (half, got)
            };
            // Where no thread can be started, the run is read alone.
            let halves = std::thread::scope(|scope| {
                let second = std::thread::Builder::new()
                    .spawn_scoped(scope, || read(middle, text.len()))
                    .ok()?;
                let first = read(start, middle);
                Some((
                    first,
                    second.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)),
                ))
            });
            let joined = halves.filter(|((first, _), (second, _))| {
                first.pos == middle && second.pos > middle && !first.hit_limit && !second.hit_limit
            });
            if let Some((first, second)) = joined {
                for (half, got) in [first, second] {
                    self.take_over(half);
                    append(out, got);
                }
                return;
            }
        }
        self.pieces(rule, out, lower, self.text.len());
    }

    fn pieces<T>(&mut self, rule: Rule, out: &mut T, lower: &impl Fn(&mut Self, P<'t>, &mut T), limit: usize) {
        while let Some(piece) = self.next_before(rule, limit) {
            for statement in kids(piece) {
                lower(self, statement, out);
            }
        }
    }

    /// A line in the middle of the run of statements starting here, where a helper
    /// may start reading: one that begins with a token, not blank and not a
    /// comment (a piece never starts on those). `None` for a short run. The run's
    /// end is guessed from the next line that starts with a section word or `end`;
    /// a wrong guess only moves the middle.
    fn split_point(&self) -> Option<usize> {
        const ENDS_RUN: [&str; 5] = ["end", "equations", "initial", "connections", "experiment"];
        // The grammar's `WHITESPACE`.
        const BLANKS: [char; 3] = [' ', '\t', '\u{feff}'];
        let text = self.text;
        if text.len() - self.pos <= self.split_bytes {
            return None; // the run is no longer than the rest of the file
        }
        let mut starts = text[self.pos..]
            .match_indices('\n')
            .map(|(i, _)| self.pos + i + 1)
            .filter(|&start| start < text.len());
        let first_word = |start: usize| {
            let line = text[start..].trim_start_matches(BLANKS);
            line.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .next()
                .unwrap_or("")
        };
        let end = starts
            .clone()
            .find(|&start| ENDS_RUN.contains(&first_word(start)))
            .unwrap_or(text.len());
        if end - self.pos <= self.split_bytes {
            return None;
        }
        let middle = self.pos + (end - self.pos) / 2;
        starts
            .find(|&start| {
                let line = text[start..].trim_start_matches(BLANKS);
                start >= middle && !line.starts_with(['\n', '\r']) && !line.starts_with("//") && !line.starts_with("/*")
            })
            .filter(|&start| start < end)
    }

    /// Goes on where `half` stopped, its diagnostics after these ("nested too
    /// deeply" still said once).
    fn take_over(&mut self, mut half: Lower<'t>) {
        self.pos = half.pos;
        if let Some(i) = half.too_deep {
            if self.too_deep.is_some() {
                half.diags.0.remove(i);
            } else {
                self.too_deep = Some(self.diags.0.len() + i);
            }
        }
        self.diags.extend(half.diags);
    }

    /// The span of a pair without the blanks, comments and line ends that pest's
    /// implicit whitespace leaves at its end: it ends where its last token ends.
    fn span(&self, pair: &P<'_>) -> Span {
        let start = pair.as_span().start();
        let mut end = pair.as_span().end();
        let mut last = pair.clone();
        while let Some(child) = last.into_inner().rev().find(|c| c.as_rule() != Rule::eol) {
            end = child.as_span().end();
            last = child;
        }
        Span::new(self.file, self.offset + start, self.offset + end)
    }

    fn error(&mut self, message: impl Into<String>, span: Span, label: impl Into<String>) {
        self.diags.push(Diagnostic::error(SYNTAX, message).at(span, label));
    }

    fn ident(&self, pair: P<'_>) -> Ident {
        Ident {
            name: pair.as_str().to_string(),
            span: self.span(&pair),
        }
    }

    fn path(&mut self, pair: P<'_>) -> Path {
        let span = self.span(&pair);
        let mut parts = Vec::new();
        let mut subscripts = Vec::new();
        for kid in pair.into_inner() {
            if kid.as_rule() == Rule::ident {
                parts.push(self.ident(kid));
                continue;
            }
            let span = self.span(&kid);
            let mut exprs = kids(kid).filter(|k| k.as_rule() == Rule::expr);
            let kind = match (exprs.next(), exprs.next()) {
                (Some(from), Some(to)) => SubscriptKind::Range(self.expr(from), self.expr(to)),
                (Some(index), None) => SubscriptKind::Index(self.expr(index)),
                _ => SubscriptKind::All,
            };
            subscripts.push(Subscript {
                part: parts.len() - 1,
                kind,
                span,
            });
        }
        Path {
            parts,
            subscripts,
            span,
        }
    }

    /// `for i in 1:N`.
    fn for_head(&mut self, pair: P<'_>) -> ForHead {
        let span = self.span(&pair);
        let mut kids = kids(pair).filter(|k| matches!(k.as_rule(), Rule::ident | Rule::expr));
        let var = self.ident(kids.next().expect(GRAMMAR));
        let from = self.expr(kids.next().expect(GRAMMAR));
        let to = self.expr(kids.next().expect(GRAMMAR));
        ForHead { var, from, to, span }
    }

    /// A `for` block of a connections section.
    fn connect_for(&mut self, pair: P<'_>) -> ConnectFor {
        let span = self.span(&pair);
        let mut kids = kids(pair);
        let head = self.for_head(kids.next().expect(GRAMMAR));
        let mut out = ConnectFor {
            head,
            connects: Vec::new(),
            loops: Vec::new(),
            span,
        };
        for kid in kids {
            match kid.as_rule() {
                Rule::connect_stmt => out.connects.push(self.connect(kid)),
                Rule::connect_for => out.loops.push(self.connect_for(kid)),
                _ => {}
            }
        }
        out
    }

    /// `file`: items separated by line ends, blank lines around them; `import`
    /// lines go to [`Lower::imports`].
    fn items(&mut self) -> Option<Vec<Item>> {
        let mut items = Vec::new();
        let mut first = true;
        self.next(Rule::file_start)?;
        while self.next(Rule::file_end).is_none() {
            if !std::mem::take(&mut first) {
                self.next(Rule::item_gap)?;
            }
            if let Some(import) = self.next(Rule::import_item) {
                let import = self.import(kids(import).next().expect(GRAMMAR));
                self.imports.push(import);
                continue;
            }
            if let Some(domain) = self.next(Rule::domain_item) {
                items.push(Item::Domain(self.domain(kids(domain).next().expect(GRAMMAR))));
            } else if let Some(function) = self.next(Rule::function_item) {
                items.push(Item::Function(self.function(kids(function).next().expect(GRAMMAR))));
            } else {
                items.push(Item::Component(self.component()?));
            }
        }
        Some(items)
    }

    /// `import [alias =] A.B.C [.*]`.
    fn import(&mut self, pair: P<'_>) -> Import {
        let span = self.span(&pair);
        let mut import = Import {
            alias: None,
            path: Path {
                parts: Vec::new(),
                subscripts: Vec::new(),
                span,
            },
            wildcard: false,
            span,
        };
        for kid in kids(pair) {
            match kid.as_rule() {
                Rule::ident => import.alias = Some(self.ident(kid)),
                Rule::path => import.path = self.path(kid),
                Rule::import_all => import.wildcard = true,
                _ => {}
            }
        }
        if !import.path.subscripts.is_empty() {
            self.error(
                "an import names a package or a declaration, not an element of an array",
                import.path.span,
                "a subscript here",
            );
        }
        import
    }

    // -------------------------------------------------------------- domains

    fn domain(&mut self, pair: P<'_>) -> DomainDecl {
        let span = self.span(&pair);
        let mut kids = kids(pair);
        kids.next(); // `domain`
        let name = self.ident(kids.next().expect(GRAMMAR));
        let mut d = DomainDecl {
            name,
            doc: None,
            across: Vec::new(),
            through: Vec::new(),
            span,
        };
        for kid in kids {
            match kid.as_rule() {
                Rule::doc => d.doc = Some(doc_text(&kid)),
                Rule::domain_var => {
                    let across = has_kid(&kid, Rule::kw_across);
                    let var = self.domain_var(kid);
                    if across {
                        d.across.push(var)
                    } else {
                        d.through.push(var)
                    }
                }
                Rule::end_clause => self.check_end(kid, &d.name, "domain"),
                _ => {}
            }
        }
        d
    }

    /// `across v: Voltage "doc"`; the doc string is accepted but [`DomainVar`] has no
    /// place for it.
    fn domain_var(&mut self, pair: P<'_>) -> DomainVar {
        let span = self.span(&pair);
        let mut kids = kids(pair).skip(1);
        let name = self.ident(kids.next().expect(GRAMMAR));
        let ty = self.type_ref(kids.next().expect(GRAMMAR));
        DomainVar { name, ty, span }
    }

    /// `end` or `end Name`: the name must be the declaration's own.
    fn check_end(&mut self, end_clause: P<'_>, name: &Ident, head: &str) {
        let Some(end_name) = end_clause.into_inner().find(|p| p.as_rule() == Rule::ident) else {
            return;
        };
        let end_name = self.ident(end_name);
        if end_name.name != name.name {
            let d = Diagnostic::error(
                SYNTAX,
                format!("`end {}` does not match `{head} {}`", end_name.name, name.name),
            )
            .at(end_name.span, format!("expected `end {}`", name.name))
            .with_label(name.span, format!("`{head}` declared here"));
            self.diags.push(d);
        }
    }

    // -------------------------------------------------------------- functions

    fn function(&mut self, pair: P<'_>) -> FunctionDecl {
        let span = self.span(&pair);
        let mut kids = kids(pair);
        kids.next(); // `function`
        let name = self.ident(kids.next().expect(GRAMMAR));
        let mut f = FunctionDecl {
            name,
            doc: None,
            inputs: Vec::new(),
            outputs: Vec::new(),
            locals: Vec::new(),
            body: Vec::new(),
            span,
        };
        for kid in kids {
            match kid.as_rule() {
                Rule::doc => f.doc = Some(doc_text(&kid)),
                Rule::function_var => self.function_var(kid, &mut f),
                Rule::algorithm_section => {
                    let statements = kid.into_inner().find(|p| p.as_rule() == Rule::statements);
                    f.body = self.statements(statements.expect(GRAMMAR));
                }
                Rule::end_clause => self.check_end(kid, &f.name, "function"),
                _ => {}
            }
        }
        f
    }

    /// `input a, b: Voltage "doc"`: one [`FunctionVar`] per name.
    fn function_var(&mut self, pair: P<'_>, f: &mut FunctionDecl) {
        let span = self.span(&pair);
        let mut kids = kids(pair);
        let list = match kids.next().expect(GRAMMAR).as_rule() {
            Rule::kw_input => &mut f.inputs,
            Rule::kw_output => &mut f.outputs,
            _ => &mut f.locals,
        };
        let names = kids.next().expect(GRAMMAR);
        let (mut ty, mut doc) = (None, None);
        for kid in kids {
            match kid.as_rule() {
                Rule::type_ref => ty = Some(self.type_ref(kid)),
                Rule::doc => doc = Some(doc_text(&kid)),
                _ => {}
            }
        }
        for name in names.into_inner().filter(|p| p.as_rule() == Rule::ident) {
            list.push(FunctionVar {
                name: self.ident(name),
                ty: ty.clone(),
                doc: doc.clone(),
                span,
            });
        }
    }

    fn statements(&mut self, pair: P<'_>) -> Vec<Statement> {
        pair.into_inner()
            .filter(|p| p.as_rule() == Rule::statement)
            .map(|s| self.statement(s))
            .collect()
    }

    fn statement(&mut self, pair: P<'_>) -> Statement {
        let stmt = pair.into_inner().next().expect(GRAMMAR);
        let span = self.span(&stmt);
        let rule = stmt.as_rule();
        let mut kids = kids(stmt);
        let kind = match rule {
            Rule::assign_stmt => {
                let target = self.ident(kids.next().expect(GRAMMAR));
                kids.next(); // `:=`
                let value = self.expr(kids.next().expect(GRAMMAR));
                StatementKind::Assign { target, value }
            }
            Rule::if_stmt => {
                let (mut branches, mut otherwise) = (Vec::new(), Vec::new());
                let mut condition = None;
                let mut after_else = false;
                for kid in kids {
                    match kid.as_rule() {
                        Rule::kw_else => after_else = true,
                        Rule::statements if after_else => otherwise = self.statements(kid),
                        Rule::statements => {
                            let c = condition.take().expect(GRAMMAR);
                            branches.push((c, self.statements(kid)));
                        }
                        Rule::expr => condition = Some(self.expr(kid)),
                        _ => {}
                    }
                }
                StatementKind::If { branches, otherwise }
            }
            Rule::for_stmt => {
                kids.next(); // `for`
                let index = self.ident(kids.next().expect(GRAMMAR));
                let mut rest = kids.filter(|k| matches!(k.as_rule(), Rule::expr | Rule::statements));
                let first = self.expr(rest.next().expect(GRAMMAR));
                let last = self.expr(rest.next().expect(GRAMMAR));
                let body = self.statements(rest.next().expect(GRAMMAR));
                StatementKind::For {
                    index,
                    first,
                    last,
                    body,
                }
            }
            Rule::while_stmt => {
                let mut rest = kids.filter(|k| matches!(k.as_rule(), Rule::expr | Rule::statements));
                let condition = self.expr(rest.next().expect(GRAMMAR));
                let body = self.statements(rest.next().expect(GRAMMAR));
                StatementKind::While { condition, body }
            }
            _ => StatementKind::Return,
        };
        Statement { kind, span }
    }

    // -------------------------------------------------------------- components

    /// `component_decl`: the head line, declarations, sections, `end`.
    fn component(&mut self) -> Option<ComponentDecl> {
        let mut head = kids(self.next(Rule::component_head)?);
        let keyword = head.next().expect(GRAMMAR);
        let (kind, word) = match keyword.as_rule() {
            Rule::kw_model => (ComponentKind::Model, "model"),
            _ => (ComponentKind::Component, "component"),
        };
        let start = self.span(&keyword);
        let name = self.ident(head.next().expect(GRAMMAR));
        let mut c = ComponentDecl {
            kind,
            name,
            doc: head.next().map(|doc| doc_text(&doc)),
            extends: Vec::new(),
            elements: Vec::new(),
            equations: Vec::new(),
            initial_equations: Vec::new(),
            connections: Vec::new(),
            connect_loops: Vec::new(),
            experiment: None,
            span: start,
        };
        let mut declared = (Vec::new(), Vec::new());
        self.run(
            Rule::declaration_lines,
            &mut declared,
            &|l: &mut Self, d, out| l.declaration(d, out),
            |all, more| {
                all.0.extend(more.0);
                all.1.extend(more.1);
            },
        );
        (c.extends, c.elements) = declared;
        self.sections(&mut c);
        let end = kids(self.next(Rule::component_end)?).next().expect(GRAMMAR);
        c.span = start.to(self.span(&end));
        self.check_end(end, &c.name, word);
        Some(c)
    }

    /// One declaration onto a component's `extends` clauses and elements.
    fn declaration(&mut self, pair: P<'_>, (extended, elements): &mut (Vec<Extends>, Vec<Element>)) {
        let decl = pair.into_inner().next().expect(GRAMMAR);
        let rule = decl.as_rule();
        let span = self.span(&decl);
        if rule == Rule::table_decl {
            elements.push(Element::Table(self.table(decl, span)));
            return;
        }
        let mut parts = self.parts(decl);
        if rule != Rule::instance_decl && !parts.redeclares.is_empty() {
            let at = parts.redeclares[0].span;
            self.error(
                "`redeclare` belongs in the modifiers of a part",
                at,
                "not a part's modifier",
            );
        }
        let sizes = std::mem::take(&mut parts.sizes);
        let made = match rule {
            Rule::extends_decl => {
                extended.push(extends(parts, span));
                return;
            }
            Rule::param_decl => self.params(parts, span),
            Rule::var_decl => variables(parts, span),
            Rule::node_decl => nodes(parts, span),
            Rule::port_decl => ports(parts, span),
            _ => vec![instance(parts, span)],
        };
        let sizes = sizes.into_iter().chain(std::iter::repeat_with(|| None));
        elements.extend(made.into_iter().zip(sizes).map(|(element, size)| match size {
            Some(size) => Element::Array(ArrayDecl {
                size,
                element: Box::new(element),
                span,
            }),
            None => element,
        }));
    }

    fn parts(&mut self, decl: P<'_>) -> Parts {
        let mut parts = Parts::default();
        for kid in kids(decl) {
            match kid.as_rule() {
                Rule::name_list => {
                    for name in kids(kid) {
                        if name.as_rule() == Rule::ident {
                            parts.names.push(self.ident(name));
                            parts.sizes.push(None);
                        } else if let Some(last) = parts.sizes.last_mut() {
                            *last = Some(self.array_size(name));
                        }
                    }
                }
                Rule::array_size => parts.sizes = vec![Some(self.array_size(kid))],
                Rule::ident => parts.idents.push(self.ident(kid)),
                // A qualified name stays one identifier of dotted text, so
                // later stages see where the name was written as one span.
                Rule::type_name => parts.idents.push(Ident {
                    name: kid.as_str().to_string(),
                    span: self.span(&kid),
                }),
                Rule::instance_if => {
                    let cond = kids(kid).nth(1).expect(GRAMMAR);
                    parts.condition = Some(self.expr(cond));
                }
                Rule::type_ref => parts.ty = Some(self.type_ref(kid)),
                Rule::expr => parts.default = Some(self.expr(kid)),
                Rule::modifiers => {
                    parts.redeclares = self.redeclares(kid.clone());
                    parts.modifiers = self.modifiers(kid);
                }
                Rule::doc => parts.doc = Some(doc_text(&kid)),
                kw => parts.keywords.push(kw),
            }
        }
        parts
    }

    fn array_size(&mut self, pair: P<'_>) -> Expr {
        let size = kids(pair).find(|k| k.as_rule() == Rule::expr).expect(GRAMMAR);
        self.expr(size)
    }

    /// One [`ParamDecl`] per name; a default value needs a single name, since
    /// `parameter a, b: Real = 1` reads as if only `b` got it.
    fn params(&mut self, parts: Parts, span: Span) -> Vec<Element> {
        if let (true, Some(default)) = (parts.names.len() > 1, &parts.default) {
            let d = Diagnostic::error(SYNTAX, "a parameter list cannot have a default value")
                .at(default.span, "default for several names")
                .with_help("declare each parameter with a default on its own line");
            self.diags.push(d);
        }
        let structural = parts.keywords.contains(&Rule::kw_structural);
        parts
            .names
            .into_iter()
            .map(|name| {
                Element::Parameter(ParamDecl {
                    name,
                    ty: parts.ty.clone(),
                    default: parts.default.clone(),
                    structural,
                    doc: parts.doc.clone(),
                    span,
                })
            })
            .collect()
    }

    fn table(&mut self, decl: P<'_>, span: Span) -> TableDecl {
        let mut idents = Vec::new();
        let mut types = Vec::new();
        let mut data = None;
        let mut doc = None;
        for kid in kids(decl) {
            match kid.as_rule() {
                Rule::ident => idents.push(self.ident(kid)),
                Rule::type_ref => types.push(self.type_ref(kid)),
                Rule::table_rows => {
                    let rows_span = self.span(&kid);
                    let rows = kids(kid)
                        .filter(|row| row.as_rule() == Rule::table_row)
                        .map(|row| {
                            kids(row)
                                .filter(|n| n.as_rule() == Rule::table_num)
                                .map(|n| n.as_str().parse::<f64>().unwrap_or(f64::NAN))
                                .collect()
                        })
                        .collect();
                    data = Some(TableData::Rows { rows, span: rows_span });
                }
                Rule::table_file => {
                    let file_span = self.span(&kid);
                    let mut inner = kids(kid).filter(|p| matches!(p.as_rule(), Rule::ident | Rule::doc));
                    let function = inner.next().map(|f| self.ident(f));
                    let path = inner.next().map(|p| doc_text(&p)).unwrap_or_default();
                    if let Some(f) = function.filter(|f| f.name != "file") {
                        let d = Diagnostic::error(
                            SYNTAX,
                            format!("expected `file(\"...\")` or `[...]`, found `{}`", f.name),
                        )
                        .at(f.span, "table data come from `file(\"name.csv\")` or inline rows");
                        self.diags.push(d);
                    }
                    data = Some(TableData::File { path, span: file_span });
                }
                Rule::doc => doc = Some(doc_text(&kid)),
                _ => {}
            }
        }
        let mut idents = idents.into_iter();
        let name = idents.next().expect(GRAMMAR);
        let method = idents.next().expect(GRAMMAR);
        let output = types.pop().expect(GRAMMAR);
        TableDecl {
            name,
            inputs: types,
            output,
            method,
            data: data.expect(GRAMMAR),
            doc,
            span,
        }
    }

    fn type_ref(&mut self, pair: P<'_>) -> TypeRef {
        let inner = pair.into_inner().next().expect(GRAMMAR);
        match inner.as_rule() {
            Rule::unit_type => {
                let unit = kids(inner).next().expect(GRAMMAR);
                TypeRef::Unit(self.unit(unit))
            }
            _ => TypeRef::Quantity(self.ident(inner)),
        }
    }

    /// A unit as written, checked against [`units::parse_unit`] (`E0102`).
    fn unit(&mut self, pair: P<'_>) -> UnitExpr {
        let unit = UnitExpr {
            text: pair.as_str().to_string(),
            span: self.span(&pair),
        };
        if let Err(e) = units::parse_unit(&unit.text) {
            let start = unit.span.start as usize + e.offset;
            let at = Span::new(self.file, start, start + e.len);
            let mut d = Diagnostic::error(UNKNOWN_UNIT, e.message).at(at, "not a unit");
            if (at.start, at.end) != (unit.span.start, unit.span.end) {
                d = d.with_label(unit.span, "in this unit");
            }
            self.diags.push(d.with_help(units::UNIT_ATOM_HELP));
        }
        unit
    }

    /// `redeclare` modifiers, which only a part's own modifiers may hold.
    fn redeclares(&mut self, pair: P<'_>) -> Vec<Redeclare> {
        self.each(pair, Rule::redeclare_mod, |s, r| {
            let span = s.span(&r);
            let mut kids = kids(r).skip(1);
            let target = s.ident(kids.next().expect(GRAMMAR));
            let name = kids.next().expect(GRAMMAR);
            let component = Ident {
                name: name.as_str().to_string(),
                span: s.span(&name),
            };
            let modifiers = match kids.next() {
                Some(m) => {
                    if !s.redeclares(m.clone()).is_empty() {
                        s.error(
                            "a `redeclare` cannot hold another `redeclare`",
                            span,
                            "give the inner one in the replacement's own declaration",
                        );
                    }
                    s.modifiers(m)
                }
                None => Vec::new(),
            };
            Redeclare {
                target,
                component,
                modifiers,
                span,
            }
        })
    }

    fn modifiers(&mut self, pair: P<'_>) -> Vec<Modifier> {
        self.each(pair, Rule::modifier, |s, m| {
            let span = s.span(&m);
            let mut kids = kids(m);
            let target = s.path(kids.next().expect(GRAMMAR));
            let value = s.expr(kids.next().expect(GRAMMAR));
            Modifier { target, value, span }
        })
    }

    /// The children of `pair` that are `rule`, lowered by `lower`, in a vector of
    /// exactly their number: a large model has hundreds of thousands of these short
    /// lists, and pushing leaves most of each one's capacity unused.
    fn each<T>(&mut self, pair: P<'_>, rule: Rule, mut lower: impl FnMut(&mut Self, P<'_>) -> T) -> Vec<T> {
        let children = pair.into_inner().filter(|p| p.as_rule() == rule);
        let mut out = Vec::with_capacity(children.clone().count());
        for child in children {
            out.push(lower(self, child));
        }
        out
    }

    // -------------------------------------------------------------- sections

    /// `section*`, each kind at most once.
    fn sections(&mut self, c: &mut ComponentDecl) {
        let mut seen = Seen::default();
        loop {
            if let Some(head) = self.next(Rule::section_head) {
                let span = self.section_head(&head);
                match kids(head).next().map(|k| k.as_rule()) {
                    Some(Rule::kw_equations) => {
                        self.note_section(&mut seen.equations, "equations", span);
                        self.equation_lines(&mut c.equations);
                    }
                    Some(Rule::kw_initial) => {
                        self.note_section(&mut seen.initial, "initial equations", span);
                        self.equation_lines(&mut c.initial_equations);
                    }
                    _ => {
                        self.note_section(&mut seen.connections, "connections", span);
                        let mut connections = (std::mem::take(&mut c.connections), Vec::new());
                        self.run(
                            Rule::connect_lines,
                            &mut connections,
                            &|l: &mut Self, p, out: &mut (Vec<Connect>, Vec<ConnectFor>)| {
                                if p.as_rule() == Rule::connect_for {
                                    out.1.push(l.connect_for(p));
                                } else {
                                    out.0.push(l.connect(p));
                                }
                            },
                            |all, more| {
                                all.0.extend(more.0);
                                all.1.extend(more.1);
                            },
                        );
                        (c.connections, c.connect_loops) = connections;
                    }
                }
            } else if let Some(item) = self.next(Rule::experiment_item) {
                let section = kids(item).next().expect(GRAMMAR);
                let span = self.section_head(&section);
                self.note_section(&mut seen.experiment, "experiment", span);
                c.experiment = Some(self.experiment(section));
            } else {
                return;
            }
        }
    }

    /// The equations of a section, piece by piece, onto `out`.
    fn equation_lines(&mut self, out: &mut Vec<Equation>) {
        self.run(
            Rule::equation_lines,
            out,
            &|l: &mut Self, p, out: &mut Vec<Equation>| out.push(l.equation(p, false)),
            |all, more| all.extend(more),
        );
    }

    /// Records a section's head, reporting a second section of the same kind.
    fn note_section(&mut self, slot: &mut Option<Span>, name: &str, head: Span) {
        if let Some(first) = *slot {
            let d = Diagnostic::error(SYNTAX, format!("duplicate `{name}` section"))
                .at(head, "second section")
                .with_label(first, "first one here")
                .with_help("put all of a component's items of one kind in one section");
            self.diags.push(d);
        }
        *slot = Some(head);
    }

    /// The keywords that open a section: `initial equations`, `connections`, ...
    fn section_head(&self, section: &P<'_>) -> Span {
        let mut keywords = section.clone().into_inner().take_while(|p| {
            matches!(
                p.as_rule(),
                Rule::kw_equations | Rule::kw_initial | Rule::kw_connections | Rule::kw_experiment
            )
        });
        let first = keywords.next().map(|k| self.span(&k));
        let last = keywords.last().map(|k| self.span(&k));
        match (first, last) {
            (Some(f), Some(l)) => f.to(l),
            (Some(f), None) => f,
            _ => self.span(section),
        }
    }

    fn connect(&mut self, pair: P<'_>) -> Connect {
        let span = self.span(&pair);
        let ends = self.each(pair, Rule::path, |s, p| s.path(p));
        if ends.len() < 2 {
            self.error("a connection needs at least two ends", span, "only one end");
        }
        Connect { ends, span }
    }

    fn experiment(&mut self, pair: P<'_>) -> Experiment {
        let span = self.span(&pair);
        let mut settings = Vec::new();
        for setting in kids(pair).filter(|p| p.as_rule() == Rule::setting) {
            let span = self.span(&setting);
            let mut kids = kids(setting);
            let name = self.ident(kids.next().expect(GRAMMAR));
            let value = self.expr(kids.next().expect(GRAMMAR));
            settings.push(Setting { name, value, span });
        }
        Experiment { settings, span }
    }

    // -------------------------------------------------------------- equations

    fn equations(&mut self, block: P<'_>, in_when: bool) -> Vec<Equation> {
        let mut out = Vec::new();
        for eq in block.into_inner().filter(|p| p.as_rule() == Rule::equation) {
            out.push(self.equation(eq, in_when));
        }
        out
    }

    fn equation(&mut self, pair: P<'_>, in_when: bool) -> Equation {
        let eq = pair.into_inner().next().expect(GRAMMAR);
        let span = self.span(&eq);
        let mut doc = None;
        let kind = match eq.as_rule() {
            Rule::simple_eq => {
                let mut kids = kids(eq);
                let lhs = self.expr(kids.next().expect(GRAMMAR));
                let rhs = self.expr(kids.next().expect(GRAMMAR));
                doc = kids.next().map(|d| doc_text(&d));
                EquationKind::Simple { lhs, rhs }
            }
            Rule::reinit_eq => self.reinit(eq, span, in_when),
            Rule::for_eq => {
                let head = self.for_head(kids(eq.clone()).next().expect(GRAMMAR));
                let equations = self.equations(eq, in_when);
                EquationKind::For { head, equations }
            }
            Rule::tuple_eq => {
                let (mut targets, mut call, mut d) = (Vec::new(), None, None);
                for kid in kids(eq) {
                    match kid.as_rule() {
                        Rule::path => targets.push(self.path(kid)),
                        Rule::call => call = Some(self.expr(kid)),
                        Rule::doc => d = Some(doc_text(&kid)),
                        _ => {}
                    }
                }
                doc = d;
                EquationKind::Tuple {
                    targets,
                    call: call.expect(GRAMMAR),
                }
            }
            Rule::assert_eq => {
                if in_when {
                    self.error(
                        "`assert` is not allowed inside `when`",
                        span,
                        "inside a `when` equation",
                    );
                }
                let mut kids = kids(eq).skip(1);
                let condition = self.expr(kids.next().expect(GRAMMAR));
                let message = doc_text(&kids.next().expect(GRAMMAR));
                EquationKind::Assert { condition, message }
            }
            Rule::terminate_eq => {
                if !in_when {
                    let d = Diagnostic::error(SYNTAX, "`terminate` is only allowed inside `when`")
                        .at(span, "not inside a `when` equation")
                        .with_help("write it as `when CONDITION then terminate(\"why\") end`");
                    self.diags.push(d);
                }
                let message = doc_text(&kids(eq).nth(1).expect(GRAMMAR));
                EquationKind::Terminate { message }
            }
            _ => self.when(eq, span, in_when),
        };
        Equation { kind, doc, span }
    }

    fn reinit(&mut self, eq: P<'_>, span: Span, in_when: bool) -> EquationKind {
        if !in_when {
            let d = Diagnostic::error(SYNTAX, "`reinit` is only allowed inside `when`")
                .at(span, "not inside a `when` equation")
                .with_help("write it as `when CONDITION then reinit(x, value) end`");
            self.diags.push(d);
        }
        let mut kids = kids(eq).skip(1);
        let target = self.path(kids.next().expect(GRAMMAR));
        let value = self.expr(kids.next().expect(GRAMMAR));
        EquationKind::Reinit { target, value }
    }

    /// A nested `when` is reported and its body skipped, so nesting depth in the
    /// input never becomes recursion depth here.
    fn when(&mut self, eq: P<'_>, span: Span, in_when: bool) -> EquationKind {
        if in_when {
            self.error("`when` equations cannot be nested", span, "inside another `when`");
            return EquationKind::When { branches: Vec::new() };
        }
        let mut branches = Vec::new();
        for branch in eq.into_inner() {
            if !matches!(branch.as_rule(), Rule::when_branch | Rule::elsewhen_branch) {
                continue;
            }
            let span = self.span(&branch);
            let condition = self.expr(kids(branch.clone()).nth(1).expect(GRAMMAR));
            let equations = self.equations(branch, true);
            branches.push(WhenBranch {
                condition,
                equations,
                span,
            });
        }
        EquationKind::When { branches }
    }

    // -------------------------------------------------------------- expressions

    fn expr(&mut self, pair: P<'_>) -> Expr {
        let pair = skip_wrappers(pair);
        let span = self.span(&pair);
        let kind = self.nested(1, span, |s| s.expr_kind(pair));
        Expr { kind, span }
    }

    /// Runs `f` `levels` deeper in the expression tree, or reports the input as
    /// nested too deeply and gives a placeholder (the result is an error anyway).
    fn nested(&mut self, levels: usize, span: Span, f: impl FnOnce(&mut Self) -> ExprKind) -> ExprKind {
        if self.depth + levels > MAX_DEPTH {
            if self.too_deep.is_none() {
                self.too_deep = Some(self.diags.0.len());
                let message = format!("expression nested too deeply (more than {MAX_DEPTH} levels)");
                self.error(message, span, "too deep");
            }
            return ExprKind::Bool(false);
        }
        self.depth += levels;
        let kind = f(self);
        self.depth -= levels;
        kind
    }

    fn expr_kind(&mut self, pair: P<'_>) -> ExprKind {
        match pair.as_rule() {
            Rule::if_expr => self.if_expr(pair),
            Rule::not_expr => {
                let operand = self.expr(kids(pair).nth(1).expect(GRAMMAR));
                ExprKind::Unary {
                    op: UnaryOp::Not,
                    operand: Box::new(operand),
                }
            }
            Rule::unary => {
                let operand = self.expr(kids(pair).nth(1).expect(GRAMMAR));
                ExprKind::Unary {
                    op: UnaryOp::Neg,
                    operand: Box::new(operand),
                }
            }
            Rule::power => {
                let mut kids = kids(pair);
                let base = self.expr(kids.next().expect(GRAMMAR));
                let exponent = self.expr(kids.nth(1).expect(GRAMMAR));
                ExprKind::Binary {
                    op: BinaryOp::Pow,
                    lhs: Box::new(base),
                    rhs: Box::new(exponent),
                }
            }
            Rule::or_expr | Rule::and_expr | Rule::cmp_expr | Rule::sum | Rule::product => self.chain(pair),
            Rule::number => self.number(pair),
            Rule::kw_true => ExprKind::Bool(true),
            Rule::kw_false => ExprKind::Bool(false),
            Rule::initial_call => {
                let keyword = kids(pair).next().expect(GRAMMAR);
                let function = Ident {
                    name: "initial".to_string(),
                    span: self.span(&keyword),
                };
                ExprKind::Call {
                    function,
                    args: Vec::new(),
                }
            }
            Rule::call => {
                let mut kids = kids(pair);
                let function = self.ident(kids.next().expect(GRAMMAR));
                let mut args: Vec<Expr> = Vec::new();
                for kid in kids {
                    if kid.as_rule() != Rule::for_head {
                        args.push(self.expr(kid));
                        continue;
                    }
                    let head = Box::new(self.for_head(kid));
                    let body = Box::new(args.pop().expect(GRAMMAR));
                    let span = body.span.to(head.span);
                    args.push(Expr {
                        kind: ExprKind::Generator { body, head },
                        span,
                    });
                }
                ExprKind::Call { function, args }
            }
            Rule::array_lit => ExprKind::Array(
                kids(pair)
                    .filter(|k| k.as_rule() == Rule::expr)
                    .map(|e| self.expr(e))
                    .collect(),
            ),
            Rule::paren => {
                // The parenthesised expression keeps the span with its parentheses.
                let inner = kids(pair).next().expect(GRAMMAR);
                self.expr(inner).kind
            }
            _ => ExprKind::Path(self.path(pair)),
        }
    }

    /// `a op b op c`, folded to the left; the fold makes the tree one level deeper per
    /// operator.
    fn chain(&mut self, pair: P<'_>) -> ExprKind {
        let span = self.span(&pair);
        let mut kids = kids(pair);
        let first = kids.next().expect(GRAMMAR);
        let rest: Vec<(P<'_>, P<'_>)> = std::iter::from_fn(|| Some((kids.next()?, kids.next()?))).collect();
        self.nested(rest.len().saturating_sub(1), span, |s| {
            let mut acc = s.expr(first);
            for (op, operand) in rest {
                let rhs = s.expr(operand);
                let span = acc.span.to(rhs.span);
                let kind = ExprKind::Binary {
                    op: binary_op(&op),
                    lhs: Box::new(acc),
                    rhs: Box::new(rhs),
                };
                acc = Expr { kind, span };
            }
            acc.kind
        })
    }

    fn if_expr(&mut self, pair: P<'_>) -> ExprKind {
        let mut exprs: Vec<Expr> = Vec::new();
        for kid in pair.into_inner().filter(|p| p.as_rule() == Rule::expr) {
            exprs.push(self.expr(kid));
        }
        let otherwise = exprs.pop().expect(GRAMMAR);
        let mut parts = exprs.into_iter();
        let branches = std::iter::from_fn(|| Some((parts.next()?, parts.next()?))).collect();
        ExprKind::If {
            branches,
            otherwise: Box::new(otherwise),
        }
    }

    fn number(&mut self, pair: P<'_>) -> ExprKind {
        let mut value = 0.0;
        let mut unit = None;
        for kid in pair.into_inner() {
            match kid.as_rule() {
                Rule::num_lit => value = self.number_value(&kid),
                _ => unit = Some(self.unit(kid)),
            }
        }
        ExprKind::Number { value, unit }
    }

    fn number_value(&mut self, lit: &P<'_>) -> f64 {
        match lit.as_str().parse::<f64>() {
            Ok(v) if v.is_finite() => v,
            _ => {
                let span = self.span(lit);
                self.error("number too large", span, "beyond the range of a 64-bit float");
                0.0
            }
        }
    }
}

/// Descends through precedence levels that hold a single operand (`expr` → `or_expr`
/// → ... → `power` for a plain `x`), to the rule that builds a node.
fn skip_wrappers(mut pair: P<'_>) -> P<'_> {
    loop {
        let passes_through = matches!(
            pair.as_rule(),
            Rule::expr
                | Rule::or_expr
                | Rule::and_expr
                | Rule::not_expr
                | Rule::cmp_expr
                | Rule::sum
                | Rule::product
                | Rule::unary
                | Rule::power
        );
        let mut inner = kids(pair.clone());
        match (passes_through, inner.next(), inner.next()) {
            (true, Some(only), None) => pair = only,
            _ => return pair,
        }
    }
}

fn binary_op(op: &P<'_>) -> BinaryOp {
    match op.as_str() {
        "+" => BinaryOp::Add,
        "-" => BinaryOp::Sub,
        "*" => BinaryOp::Mul,
        "/" => BinaryOp::Div,
        "^" => BinaryOp::Pow,
        "<" => BinaryOp::Lt,
        "<=" => BinaryOp::Le,
        ">" => BinaryOp::Gt,
        ">=" => BinaryOp::Ge,
        "==" => BinaryOp::Eq,
        "<>" => BinaryOp::Ne,
        "and" => BinaryOp::And,
        _ => BinaryOp::Or,
    }
}

// ------------------------------------------------------------------ declarations

fn extends(parts: Parts, span: Span) -> Extends {
    let base = parts.idents.into_iter().next().expect(GRAMMAR);
    Extends {
        base,
        modifiers: parts.modifiers,
        span,
    }
}

fn variables(parts: Parts, span: Span) -> Vec<Element> {
    let discrete = parts.keywords.contains(&Rule::kw_discrete);
    let Parts {
        names,
        ty,
        modifiers,
        doc,
        ..
    } = parts;
    names
        .into_iter()
        .map(|name| {
            Element::Variable(VarDecl {
                name,
                ty: ty.clone(),
                attributes: modifiers.clone(),
                discrete,
                doc: doc.clone(),
                span,
            })
        })
        .collect()
}

fn nodes(parts: Parts, span: Span) -> Vec<Element> {
    let domain = parts.idents.into_iter().next().expect(GRAMMAR);
    let doc = parts.doc;
    parts
        .names
        .into_iter()
        .map(|name| {
            Element::Node(NodeDecl {
                name,
                domain: domain.clone(),
                doc: doc.clone(),
                span,
            })
        })
        .collect()
}

fn ports(parts: Parts, span: Span) -> Vec<Element> {
    let direction = if parts.keywords.contains(&Rule::kw_input) {
        Direction::Input
    } else {
        Direction::Output
    };
    let Parts {
        names,
        ty,
        modifiers,
        doc,
        ..
    } = parts;
    names
        .into_iter()
        .map(|name| {
            Element::Port(PortDecl {
                direction,
                name,
                ty: ty.clone(),
                attributes: modifiers.clone(),
                doc: doc.clone(),
                span,
            })
        })
        .collect()
}

fn instance(parts: Parts, span: Span) -> Element {
    let mut idents = parts.idents.into_iter();
    let name = idents.next().expect(GRAMMAR);
    let component = idents.next().expect(GRAMMAR);
    Element::Instance(InstanceDecl {
        name,
        component,
        modifiers: parts.modifiers,
        condition: parts.condition,
        replaceable: parts.keywords.contains(&Rule::kw_replaceable),
        redeclares: parts.redeclares,
        doc: parts.doc,
        span,
    })
}

// ------------------------------------------------------------------ syntax errors

/// Keywords, for "`end` is a keyword" help.
const KEYWORDS: &[&str] = &[
    "domain",
    "component",
    "model",
    "end",
    "extends",
    "parameter",
    "structural",
    "variable",
    "discrete",
    "node",
    "input",
    "import",
    "output",
    "replaceable",
    "redeclare",
    "equations",
    "initial",
    "connections",
    "experiment",
    "connect",
    "when",
    "elsewhen",
    "then",
    "if",
    "elseif",
    "else",
    "and",
    "or",
    "not",
    "true",
    "false",
    "across",
    "through",
    "for",
];

/// What a rule is called in "expected ..." messages; empty for rules never worth
/// naming.
fn expected_names(rule: Rule) -> &'static [&'static str] {
    use Rule::*;
    match rule {
        EOI => &["end of file"],
        eol => &["end of line"],
        item => &["`import`", "`domain`", "`component`", "`model`"],
        kw_import => &["`import`"],
        redeclare_mod | kw_redeclare => &["`redeclare`"],
        kw_replaceable => &["`replaceable`"],
        import_decl | type_name => &["a name"],
        ident | path | name_list => &["a name"],
        doc => &["a doc string"],
        declaration => &["a declaration"],
        section => &["a section"],
        equation | simple_eq => &["an equation"],
        domain_var => &["`across`", "`through`"],
        end_clause | kw_end => &["`end`"],
        type_ref | unit_type => &["a type"],
        modifiers | lparen => &["`(`"],
        modifier => &["a modifier"],
        setting => &["a setting"],
        connect_stmt | kw_connect => &["`connect`"],
        when_eq | when_branch | kw_when => &["`when`"],
        elsewhen_branch | kw_elsewhen => &["`elsewhen`"],
        reinit_eq | kw_reinit => &["`reinit`"],
        for_eq | connect_for | for_head | kw_for => &["`for`"],
        kw_in => &["`in`"],
        array_size | subscript => &["`[`"],
        array_lit | lbrace => &["`{`"],
        rbrace => &["`}`"],
        expr | if_expr | or_expr | and_expr | not_expr | cmp_expr | sum | product | unary | power | paren | call
        | neg_op => &["an expression"],
        number | num_lit => &["a number"],
        unit | unit_one => &["a unit"],
        cmp_op | add_op | mul_op | pow_op | kw_and | kw_or => &["an operator"],
        rparen => &["`)`"],
        lbracket => &["`[`"],
        rbracket => &["`]`"],
        comma => &["`,`"],
        colon => &["`:`"],
        assign => &["`=`"],
        equations_section | kw_equations => &["`equations`"],
        initial_section | kw_initial => &["`initial equations`"],
        connections_section | kw_connections => &["`connections`"],
        experiment_section | kw_experiment => &["`experiment`"],
        kw_domain => &["`domain`"],
        kw_component => &["`component`"],
        kw_model => &["`model`"],
        kw_extends => &["`extends`"],
        kw_parameter => &["`parameter`"],
        kw_structural => &["`structural`"],
        kw_variable => &["`variable`"],
        kw_discrete => &["`discrete`"],
        kw_node => &["`node`"],
        kw_input => &["`input`"],
        kw_output => &["`output`"],
        kw_then => &["`then`"],
        kw_if => &["`if`"],
        kw_elseif => &["`elseif`"],
        kw_else => &["`else`"],
        kw_not => &["`not`"],
        kw_true => &["`true`"],
        kw_false => &["`false`"],
        kw_across => &["`across`"],
        kw_through => &["`through`"],
        _ => &[],
    }
}

/// Tokens that could only continue a complete line; at the end of the file the
/// missing `end` is what matters, so they are not offered there.
const CONTINUATIONS: &[&str] = &[
    "an operator",
    "a unit",
    "`(`",
    "a doc string",
    "end of line",
    "end of file",
];

/// Names in a readable order: what may start here first, then doc strings, `end`
/// and line ends. "end of file" is only offered where no line end could come.
fn expected_list(positives: &[Rule], at_eof: bool) -> Vec<&'static str> {
    let mut names: Vec<&'static str> = Vec::new();
    for name in positives.iter().flat_map(|r| expected_names(*r)) {
        if !names.contains(name) && !(at_eof && CONTINUATIONS.contains(name)) {
            names.push(name);
        }
    }
    if names.contains(&"end of line") {
        names.retain(|n| *n != "end of file");
    }
    let rank = |n: &&str| match *n {
        "a section" => 1,
        "a doc string" => 2,
        "`end`" => 3,
        "end of line" => 4,
        "end of file" => 5,
        _ => 0,
    };
    names.sort_by_key(rank);
    names
}

/// `a`, `a or b`, `a, b or c`.
fn join_or(names: &[&str]) -> String {
    match names {
        [] => String::new(),
        [one] => one.to_string(),
        [init @ .., last] => format!("{} or {last}", init.join(", ")),
    }
}

/// The token at a syntax error: how to name it and how many bytes it covers.
struct Found {
    describe: String,
    len: usize,
    text: String,
}

fn found_at(text: &str, pos: usize) -> Found {
    let rest = text.get(pos..).unwrap_or("");
    let found = |describe: &str, len: usize| Found {
        describe: describe.to_string(),
        len,
        text: rest.get(..len).unwrap_or("").to_string(),
    };
    let Some(c) = rest.chars().next() else {
        return found("end of file", 0);
    };
    if rest.starts_with("\r\n") {
        return found("end of line", 2);
    }
    if c == '\n' || c == '\r' {
        return found("end of line", 1);
    }
    if rest.starts_with("/*") {
        return found("an unterminated comment", 2);
    }
    if c == '"' {
        let line = rest.lines().next().unwrap_or(rest);
        return match line[1..].find('"') {
            Some(close) => found("a string", close + 2),
            None => found("an unterminated string", line.len()),
        };
    }
    if c.is_whitespace() {
        return found("whitespace", c.len_utf8());
    }
    let len = if c.is_ascii_alphanumeric() || c == '_' {
        let numeric = c.is_ascii_digit() || c == '.';
        rest.find(|ch: char| !(ch.is_ascii_alphanumeric() || ch == '_' || (numeric && ch == '.')))
            .unwrap_or(rest.len())
    } else if ["<=", ">=", "<>", "=="].iter().any(|op| rest.starts_with(op)) {
        2
    } else {
        c.len_utf8()
    };
    let token = &rest[..len];
    Found {
        describe: format!("`{token}`"),
        len,
        text: token.to_string(),
    }
}

/// The word a line starts with, for hints about misspelled section keywords.
fn first_word_of_line(text: &str, pos: usize) -> &str {
    let before = text.get(..pos).unwrap_or("");
    let line = text
        .get(before.rfind('\n').map_or(0, |nl| nl + 1)..)
        .unwrap_or("")
        .trim_start();
    let end = line
        .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .unwrap_or(line.len());
    &line[..end]
}

/// Whether the token at `pos` is the first thing on its line.
fn starts_line(text: &str, pos: usize) -> bool {
    let before = text.get(..pos).unwrap_or("");
    let line_start = before.rfind('\n').map_or(0, |nl| nl + 1);
    before[line_start..].trim().is_empty()
}

/// A hint for the common mistakes behind a syntax error.
fn syntax_help(text: &str, pos: usize, found: &Found, expected: &[&str]) -> Option<String> {
    let token = found.text.as_str();
    if KEYWORDS.contains(&token) && expected.contains(&"a name") {
        return Some(format!("`{token}` is a keyword and cannot be used as a name"));
    }
    if token == "connect" && expected.contains(&"an equation") {
        return Some("connections go in the `connections` section".to_string());
    }
    let binary = ["+", "*", "/", "^", "<", ">", "<=", ">=", "==", "<>", "and", "or"];
    if binary.contains(&token) && starts_line(text, pos) {
        return Some(
            "a line cannot start with a binary operator; to continue an expression on \
             the next line, end this line with the operator"
                .to_string(),
        );
    }
    let section = match first_word_of_line(text, pos) {
        "equation" => Some("equations"),
        "connection" => Some("connections"),
        _ => None,
    };
    if let Some(section) = section {
        return Some(format!(
            "did you mean `{section}`? sections are `equations`, `initial equations`, \
             `connections` and `experiment`"
        ));
    }
    if pos == text.len() && expected.contains(&"`end`") {
        return Some("a closing `end` is missing".to_string());
    }
    None
}

fn syntax_error(file: FileId, text: &str, err: &PestError<Rule>) -> Diagnostic {
    let pos = match err.location {
        InputLocation::Pos(p) => p,
        InputLocation::Span((start, _)) => start,
    }
    .min(text.len());
    let found = found_at(text, pos);
    let span = Span::new(file, pos, pos + found.len);
    match &err.variant {
        ErrorVariant::ParsingError { positives, .. } => {
            let expected = expected_list(positives, pos == text.len());
            let message = if expected.is_empty() {
                format!("unexpected {}", found.describe)
            } else {
                format!("expected {}, found {}", join_or(&expected), found.describe)
            };
            let help = syntax_help(text, pos, &found, &expected);
            let d = Diagnostic::error(SYNTAX, message).at(span, format!("unexpected {}", found.describe));
            match help {
                Some(h) => d.with_help(h),
                None => d,
            }
        }
        ErrorVariant::CustomError { message } => Diagnostic::error(SYNTAX, "the input is nested too deeply to parse")
            .at(span, "while parsing this")
            .with_note(format!("the parser stopped: {message}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The statement-by-statement parse of `text` with runs split for two threads
    /// above `split_bytes`: the items and diagnostics, or `None` where it stops
    /// (where exactly depends on how the statements were grouped into pieces, and
    /// the error is then the `file` rule's).
    fn parse_split(text: &str, split_bytes: usize) -> Option<(Vec<Item>, Diagnostics)> {
        let mut lower = Lower::new(FileId(0), text);
        lower.split_bytes = split_bytes;
        lower.items().map(|items| (items, lower.diags))
    }

    /// Whether the statement-by-statement parse reads the whole of `text`; on the
    /// way, that splitting every run in two changes nothing.
    fn pieces_accept(text: &str) -> bool {
        let alone = parse_split(text, usize::MAX);
        assert_eq!(
            parse_split(text, 0),
            alone,
            "split and unsplit parses differ for {text:?}"
        );
        alone.is_some()
    }

    fn assert_agree(text: &str) {
        let whole = EhamParser::parse(Rule::file, text).is_ok();
        assert_eq!(pieces_accept(text), whole, "the `file` rule says {whole} for {text:?}");
    }

    const VALID: [&str; 5] = [
        include_str!("../tests/data/reference.eham"),
        include_str!("../tests/data/bouncing.eham"),
        include_str!("../tests/data/arrays.eham"),
        include_str!("../tests/data/functions.eham"),
        include_str!("../tests/data/packages.eham"),
    ];

    #[test]
    fn the_pieces_accept_every_prefix_the_file_rule_accepts() {
        for src in VALID {
            assert!(pieces_accept(src));
            for (i, _) in src.char_indices() {
                assert_agree(&src[..i]);
            }
        }
    }

    /// Two pieces on one line, where the grammar wants a line end between them.
    #[test]
    fn the_pieces_need_the_line_ends_the_file_rule_needs() {
        let cases = [
            "component A\nend component B\nend\n",
            "domain D\nend domain E\nend\n",
            "component A extends B\nend\n",
            "component A \"doc\" p = B()\nend\n",
            "component A\np = B() q = C()\nend\n",
            "component A\np = B() equations\nend\n",
            "component A\nequations x = 1\nend\n",
            "component A\nequations\nx = 1 y = 2\nend\n",
            "component A\nequations\nx = 1 end\n",
            "component A\ninitial\nequations\nend\n",
            "component A\nconnections connect(a, b)\nend\n",
            "component A\nconnections\nconnect(a, b) connect(c, d)\nend\n",
            "model M\nexperiment stop = 1 end\n",
            "model M\nexperiment\nstop = 1\nend",
            "component A\nend\n\n// c\n\ncomponent B\nend",
        ];
        for case in cases {
            assert_agree(case);
        }
    }

    /// Each line dropped, doubled or moved one down, and tokens put before it, after
    /// it and on a line of their own: edits around the places where one piece ends
    /// and the next begins.
    #[test]
    fn the_pieces_agree_with_the_file_rule_on_edited_files() {
        let tokens = [
            "",
            "end",
            "end X",
            "equations",
            "initial equations",
            "connections",
            "experiment",
            "x = 1",
            "connect(a.p, b.n)",
            "parameter p = 1",
            "component C",
            "model M",
            "domain D",
            "\"doc\"",
            "// c",
            "/* c */",
            "(",
            ")",
            ",",
            "+",
            "when x > 0 then",
            "stop = 1",
            "for i in 1:N",
            "end for",
            "x[i] = y[i + 1]",
        ];
        // Sections longer than one piece, so edits fall on every place in a piece.
        let long: String = std::iter::once("model Long".to_string())
            .chain((1..=20).map(|k| format!("  r{k} = R(x = {k})")))
            .chain(std::iter::once("equations".to_string()))
            .chain((1..=20).map(|k| format!("  x{k} = {k}")))
            .chain(std::iter::once("connections".to_string()))
            .chain((1..=20).map(|k| format!("  connect(a{k}.p, b{k}.n)")))
            .chain(std::iter::once("end".to_string()))
            .collect::<Vec<_>>()
            .join("\n");
        for src in VALID.into_iter().chain([long.as_str()]) {
            assert!(pieces_accept(src));
            let lines: Vec<&str> = src.lines().collect();
            let edit = |at: usize, replacement: &[&str]| {
                let mut edited = lines[..at].to_vec();
                edited.extend_from_slice(replacement);
                edited.extend_from_slice(&lines[(at + 1).min(lines.len())..]);
                assert_agree(&edited.join("\n"));
            };
            for (i, line) in lines.iter().enumerate() {
                edit(i, &[]);
                edit(i, &[line, line]);
                if i + 1 < lines.len() {
                    let mut moved = lines.clone();
                    moved.swap(i, i + 1);
                    assert_agree(&moved.join("\n"));
                }
                for token in tokens {
                    edit(i, &[&format!("{line} {token}")]);
                    edit(i, &[&format!("{token} {line}")]);
                    edit(i, &[token, line]);
                }
            }
        }
    }

    /// An expression too deep for the helper thread's stack, after the middle of a
    /// run (1 000 short lines come before it), reads as it does on one thread with
    /// a large stack.
    #[test]
    fn a_split_run_does_not_depend_on_the_helper_threads_stack() {
        let deep = format!("  y = {}1{}", "(".repeat(3000), ")".repeat(3000));
        let lines: Vec<String> = std::iter::once("model M\nequations".to_string())
            .chain((0..1000).map(|k| format!("  x{k} = {k}")))
            .chain(std::iter::once(deep))
            .chain((0..10).map(|k| format!("  z{k} = {k}")))
            .chain(std::iter::once("end".to_string()))
            .collect();
        let text = lines.join("\n");
        let agree = move || {
            let alone = parse_split(&text, usize::MAX);
            assert!(alone.is_some(), "a large stack parses it");
            assert_eq!(parse_split(&text, 0), alone);
        };
        std::thread::Builder::new()
            .stack_size(256 << 20)
            .spawn(agree)
            .expect("a thread")
            .join()
            .expect("split and unsplit parses agree");
    }

    /// Statements over several lines, comments and blank lines, slid line by line
    /// across the middle of a run, where the helper thread starts reading.
    #[test]
    fn a_run_split_anywhere_reads_as_one() {
        let tricky = [
            "  r = R(",
            "    x = 1,",
            "    y = 2",
            "  )",
            "",
            "   ",
            "  // a comment line",
            "  \u{feff}// a comment after a byte-order mark",
            "  /* a block",
            "  q = Q()",
            "  */",
            "  p = P(x = 1 +",
            "    2) // trailing",
            "  s = S(x = if a",
            "    then 1 else 2)",
        ];
        let equations = [
            "  when x > 0 then",
            "    y = 1",
            "  elsewhen x < 0 then",
            "    y = 2",
            "  end when",
            "  z = 1 +",
            "    2",
        ];
        for before in 0..24 {
            let filler = |n: usize, line: &dyn Fn(usize) -> String| (0..n).map(line).collect::<Vec<_>>();
            let mut lines = vec!["model M".to_string()];
            lines.extend(filler(before, &|k| format!("  a{k} = A(v = {k})")));
            lines.extend(tricky.iter().map(|l| l.to_string()));
            lines.extend(filler(24 - before, &|k| format!("  b{k} = B()")));
            lines.push("equations".into());
            lines.extend(filler(before, &|k| format!("  e{k} = {k}")));
            lines.extend(equations.iter().map(|l| l.to_string()));
            lines.extend(filler(24 - before, &|k| format!("  f{k} = {k}")));
            lines.push("connections".into());
            lines.extend(filler(before, &|k| format!("  connect(a{k}.p, b{k}.n)")));
            lines.extend(["  connect(a.p,".to_string(), "    b.n)".to_string()]);
            lines.extend(filler(24 - before, &|k| format!("  connect(c{k}.p, d{k}.n)")));
            lines.push("end".into());
            let text = lines.join("\n");
            assert!(pieces_accept(&text), "{text}");
            // Syntax errors around the middle stop both parses.
            for (good, bad) in [("    y = 2", "    y = = 2"), ("  connect(a.p,", "  connect(a.p")] {
                assert!(!pieces_accept(&text.replace(good, bad)));
            }
        }
    }
}
