//! Replaceable parts: `replaceable friction = RotationalDamper(d = d)` in a
//! component, and `axis = Axis(redeclare friction = RotationalFriction(...))` where
//! it is instantiated, which builds that part from another component. The
//! replacement must have every node of the declared component, of the same domain,
//! and every signal port, in the same direction, so each `connect` of the
//! component still means what it says; it may have more. As in Modelica, the
//! declaration's modifiers belong to the declared component and are dropped with
//! it: the replacement takes the redeclare's modifiers, and those from further out
//! (`sys = System(axis.friction.tau = ...)`), which must name its parameters.
//!
//! Codes: `E0263` a redeclare of a part that does not exist or is not
//! `replaceable`, `E0264` a replacement whose nodes or ports differ.

use ehac_dsl::ast::{ComponentDecl, Direction, DomainDecl, Element, InstanceDecl, Redeclare};
use ehac_dsl::Diagnostic;

use super::modifiers::PendingMod;
use super::{Flattener, InstId};
use crate::library::Found;

/// Bases nest at most this deep when gathering an interface (a deeper chain is a
/// cycle, reported when instantiating).
const MAX_BASES: usize = 32;

/// What a connection can name in a component: a node of a domain, or a signal port.
#[derive(Clone, Copy)]
enum End<'a> {
    Node(&'a DomainDecl),
    Port(Direction),
}

impl<'a> Flattener<'a> {
    /// Notes the `redeclare`s of part declaration `inst`, written in instance
    /// `scope`, for the instance about to be made from it (the next id).
    pub(super) fn expect_redeclares(&mut self, scope: InstId, inst: &'a InstanceDecl) {
        let child = InstId(self.instances.len() as u32);
        for r in &inst.redeclares {
            if self
                .redeclares
                .insert((child, r.target.name.as_str()), (r, scope))
                .is_some()
            {
                self.report(
                    Diagnostic::error("E0263", format!("`{}` is redeclared twice", r.target.name))
                        .at(r.target.span, "redeclared again here"),
                );
            }
        }
    }

    /// Redeclares of instance `child` that named no part of it.
    pub(super) fn unused_redeclares(&mut self, child: InstId, inst: &'a InstanceDecl) {
        for r in &inst.redeclares {
            if self.redeclares.remove(&(child, r.target.name.as_str())).is_some() {
                let help = self.member_help(child);
                self.report(
                    Diagnostic::error(
                        "E0263",
                        format!("`{}` has no part `{}`", self.inst(child).decl.name.name, r.target.name),
                    )
                    .at(r.target.span, "no such part")
                    .with_help(help),
                );
            }
        }
    }

    /// The component part `inst` of instance `id` is made from: the declared
    /// `decl`, or a replacement a redeclare names, whose modifiers then follow the
    /// outer ones (the first `outer` of `mods`) instead of the declaration's.
    pub(super) fn variant(
        &mut self,
        id: InstId,
        inst: &'a InstanceDecl,
        decl: &'a ComponentDecl,
        mods: &mut Vec<PendingMod<'a>>,
        outer: usize,
    ) -> Option<&'a ComponentDecl> {
        let Some((r, scope)) = self.redeclares.remove(&(id, inst.name.name.as_str())) else {
            return Some(decl);
        };
        if !inst.replaceable {
            self.report(
                Diagnostic::error("E0263", format!("`{}` is not replaceable", inst.name.name))
                    .at(r.target.span, "redeclared here")
                    .with_label(inst.name.span, "declared without `replaceable`")
                    .with_help(format!("declare it `replaceable {} = ...`", inst.name.name)),
            );
            return None;
        }
        let new = match self.library.find_component(&r.component) {
            Found::Decl(c) => c,
            Found::Missing => {
                let d = self.unknown_component(&r.component.name, r.component.span);
                self.report(d);
                return None;
            }
            Found::Error(d) => {
                self.report(d);
                return None;
            }
        };
        if !self.same_ends(inst, decl, new, r) {
            return None;
        }
        let theirs = r.modifiers.iter().map(|m| PendingMod {
            modifier: m,
            depth: 0,
            scope,
            element: None,
        });
        mods.truncate(outer);
        mods.extend(theirs);
        Some(new)
    }

    /// Whether `new` has every node and port of `old`, alike; reports the first
    /// that differs.
    fn same_ends(
        &mut self,
        inst: &InstanceDecl,
        old: &'a ComponentDecl,
        new: &'a ComponentDecl,
        r: &Redeclare,
    ) -> bool {
        let (mut want, mut have) = (Vec::new(), Vec::new());
        self.ends(old, &mut want, 0);
        self.ends(new, &mut have, 0);
        for (name, end) in want {
            let found = have.iter().find(|(n, _)| *n == name).map(|e| e.1);
            let problem = match (end, found) {
                (_, None) => format!("it has no `{name}`"),
                (End::Node(a), Some(End::Node(b))) if std::ptr::eq(a, b) => continue,
                (End::Node(a), Some(End::Node(b))) => {
                    format!("its node `{name}` is {}, not {}", b.name.name, a.name.name)
                }
                (End::Port(a), Some(End::Port(b))) if a == b => continue,
                (End::Node(_), Some(End::Port(_))) => format!("its `{name}` is a signal port, not a node"),
                (End::Port(_), Some(End::Node(_))) => format!("its `{name}` is a node, not a signal port"),
                (End::Port(a), Some(End::Port(_))) => {
                    let (is, was) = match a {
                        Direction::Input => ("an output", "an input"),
                        Direction::Output => ("an input", "an output"),
                    };
                    format!("its `{name}` is {is}, not {was}")
                }
            };
            self.report(
                Diagnostic::error(
                    "E0264",
                    format!("`{}` cannot replace `{}`: {problem}", new.name.name, old.name.name),
                )
                .at(r.component.span, "the replacement")
                .with_label(inst.component.span, "the declared component")
                .with_note("a replacement needs every node and signal port of the declared component, alike"),
            );
            return false;
        }
        true
    }

    /// The nodes and signal ports of `decl`, its bases' included.
    fn ends(&self, decl: &'a ComponentDecl, out: &mut Vec<(&'a str, End<'a>)>, depth: usize) {
        if depth > MAX_BASES {
            return;
        }
        for ext in &decl.extends {
            if let Found::Decl(base) = self.library.find_component(&ext.base) {
                self.ends(base, out, depth + 1);
            }
        }
        for element in &decl.elements {
            match element {
                Element::Node(n) => {
                    if let Found::Decl(d) = self.library.find_domain(&n.domain) {
                        out.push((&n.name.name, End::Node(d)));
                    }
                }
                Element::Port(p) => out.push((&p.name.name, End::Port(p.direction))),
                _ => {}
            }
        }
    }
}
