//! Name resolution: the members of an instance by name, and dotted paths in
//! expressions (`motor.r.R`, `p.v`, `time`) looked up through the instance tree to
//! the parameter, variable or node they name, with the elements in scope offered
//! when a name is not found.

use rustc_hash::FxHashMap as HashMap;

use ehac_dsl::ast::Path;
use ehac_dsl::units::{self, Dim};
use ehac_dsl::{Diagnostic, Span};

use super::{Ctx, Flattener, InstId, Member, Ty};
use crate::expr::ExprId;

/// An instance's members in declaration order, names borrowed from the
/// declarations. Found by a scan while there are few, as in most components, and
/// through a map beyond that (a model of 200 000 parts): a map per instance was a
/// tenth of the memory of flattening a large model.
#[derive(Default)]
pub(super) struct Members<'a> {
    list: Vec<(&'a str, Member)>,
    /// Positions in `list`, built once it outgrows [`Members::FEW`].
    index: HashMap<&'a str, usize>,
}

impl<'a> Members<'a> {
    const FEW: usize = 16;

    fn position(&self, name: &str) -> Option<usize> {
        if self.list.len() <= Self::FEW {
            self.list.iter().position(|(n, _)| *n == name)
        } else {
            self.index.get(name).copied()
        }
    }

    pub(super) fn get(&self, name: &str) -> Option<Member> {
        self.position(name).map(|i| self.list[i].1)
    }

    /// Adds `name`, or gives it the new member and returns `false` if it is taken.
    pub(super) fn insert(&mut self, name: &'a str, member: Member) -> bool {
        if let Some(i) = self.position(name) {
            self.list[i].1 = member;
            return false;
        }
        self.list.push((name, member));
        if self.list.len() > Self::FEW {
            if self.index.is_empty() {
                self.index = self.list.iter().enumerate().map(|(i, (n, _))| (*n, i)).collect();
            } else {
                self.index.insert(name, self.list.len() - 1);
            }
        }
        true
    }

    pub(super) fn iter(&self) -> impl Iterator<Item = (&'a str, Member)> + '_ {
        self.list.iter().copied()
    }
}

impl<'a> Flattener<'a> {
    pub(super) fn unknown_component(&self, name: &str, span: Span) -> Diagnostic {
        let mut d =
            Diagnostic::error("E0202", format!("unknown component `{name}`")).at(span, "not found in any library");
        if self.reported.contains(&(d.code, Some(span), d.message.clone())) {
            return d;
        }
        let similar = self.library.similar_components(name);
        if !similar.is_empty() {
            d = d.with_help(format!("did you mean {}?", similar.join(", ")));
        } else {
            d = d.with_help("add the file that declares it with `--lib DIR` or EHAC_LIBRARY_PATH");
        }
        d
    }

    pub(super) fn member_help(&self, id: InstId) -> String {
        let names: Vec<&str> = self.inst(id).members.iter().map(|(name, _)| name).collect();
        if names.is_empty() {
            "it has no elements".to_string()
        } else {
            format!("its elements are: {}", names.join(", "))
        }
    }

    pub(super) fn lower_path(&mut self, scope: InstId, path: &Path, ctx: Ctx) -> Option<(ExprId, Ty)> {
        if !self.frames.is_empty() {
            return self.function_path(path);
        }
        if let Some(v) = self.loop_value(path) {
            return Some((self.pool.constant(v as f64), Ty::Num(None)));
        }
        let mut cur = scope;
        let parts = &path.parts;
        for (i, part) in parts.iter().enumerate() {
            let last = i + 1 == parts.len();
            let member = match self.inst(cur).members.get(part.name.as_str()) {
                Some(m) => Some(self.pick(scope, m, path, i)?),
                None => None,
            };
            match member {
                None if i == 0 && last && part.name == "time" => {
                    if ctx.params_only {
                        return self.fail(path.span, "E0207", "a parameter cannot depend on `time`", "here");
                    }
                    let s = units::parse_unit("s").map(|u| u.dim).unwrap_or(Dim::NONE);
                    return Some((self.pool.time(), Ty::Num(Some(s))));
                }
                None if i == 0 && last && part.name == "pi" => {
                    return Some((self.pool.constant(std::f64::consts::PI), Ty::Num(Some(Dim::NONE))));
                }
                None => {
                    let owner = if i == 0 {
                        format!("in `{}`", self.inst(cur).decl.name.name)
                    } else {
                        format!("in `{}` ({})", self.inst_name(cur), self.inst(cur).decl.name.name)
                    };
                    let help = self.member_help(cur);
                    self.report(
                        Diagnostic::error("E0201", format!("unknown name `{}` {owner}", part.name))
                            .at(part.span, "not declared")
                            .with_help(help),
                    );
                    return None;
                }
                Some(Member::Param(p)) if last => {
                    let info = &self.params[p.0 as usize];
                    let ty = if info.boolean {
                        Ty::Bool
                    } else {
                        Ty::Num(Some(info.dim))
                    };
                    return Some((self.pool.param(p), ty));
                }
                Some(Member::Var(v, _)) if last => {
                    if ctx.params_only {
                        return self.fail(
                            path.span,
                            "E0207",
                            &format!(
                                "a parameter or start value cannot depend on the variable `{}`",
                                path.dotted()
                            ),
                            "a variable",
                        );
                    }
                    let dim = self.vars[v.0 as usize].dim;
                    return Some((self.pool.var(v), Ty::Num(Some(dim))));
                }
                Some(Member::Node(n)) if i + 2 == parts.len() => {
                    let field = &parts[i + 1];
                    let node = &self.nodes[n.0 as usize];
                    let d = node.domain;
                    let names = d.across.iter().chain(&d.through).map(|v| v.name.name.as_str());
                    let vars = node.across.iter().chain(&node.through);
                    let found = names.zip(vars).find(|(nm, _)| *nm == field.name).map(|(_, &v)| v);
                    let Some(v) = found else {
                        return self.fail(
                            field.span,
                            "E0201",
                            &format!("a {} node has no variable `{}`", d.name.name, field.name),
                            "unknown",
                        );
                    };
                    if ctx.params_only {
                        return self.fail(
                            path.span,
                            "E0207",
                            "a parameter cannot depend on a node variable",
                            "a variable",
                        );
                    }
                    let dim = self.vars[v.0 as usize].dim;
                    return Some((self.pool.var(v), Ty::Num(Some(dim))));
                }
                Some(Member::Instance(child)) if !last => cur = child,
                Some(Member::Broken) => return None,
                Some(Member::Absent(cond)) => {
                    self.report(
                        Diagnostic::error("E0262", format!("`{}` is a conditional part that is absent", part.name))
                            .at(part.span, "read here")
                            .with_label(cond, "its condition is false")
                            .with_help("only `connect` may name an absent part; its connections are dropped"),
                    );
                    return None;
                }
                Some(_) => {
                    let what = match member {
                        Some(Member::Node(_)) => "a node; name one of its variables, like `p.v`",
                        Some(Member::Instance(_)) => "a component, not a value",
                        _ => "a value and has no members",
                    };
                    return self.fail(path.span, "E0201", &format!("`{}` is {what}", path.dotted()), "here");
                }
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::ParamId;

    /// Lookups, duplicates and order, below and above the size where the map starts.
    #[test]
    fn members_are_found_and_kept_in_order_at_any_size() {
        let names: Vec<String> = (0..3 * Members::FEW).map(|i| format!("m{i}")).collect();
        let mut members = Members::default();
        for (i, name) in names.iter().enumerate() {
            assert!(members.insert(name, Member::Param(ParamId(i as u32))));
            assert!(
                !members.insert(&names[i / 2], Member::Broken),
                "{} is taken",
                names[i / 2]
            );
            members.insert(&names[i / 2], Member::Param(ParamId((i / 2) as u32)));
            for (j, known) in names.iter().enumerate().take(i + 1) {
                assert!(matches!(members.get(known), Some(Member::Param(p)) if p.0 == j as u32));
            }
            assert!(members.get("absent").is_none());
        }
        let order: Vec<&str> = members.iter().map(|(name, _)| name).collect();
        assert_eq!(order, names.iter().map(String::as_str).collect::<Vec<_>>());
    }
}
