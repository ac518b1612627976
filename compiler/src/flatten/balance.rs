//! The balance check, the last step of flattening: a model needs one equation per
//! unknown, and a message that says which part lacks or repeats one.

use ehac_dsl::Diagnostic;

use super::{Flattener, InstId, Member, Role};

impl<'a> Flattener<'a> {
    /// Compares equations with unknowns for the whole model and, when they differ,
    /// per component instance, so the message points at the part that is off.
    pub(super) fn check_balance(&mut self, top: InstId) {
        if !self.diags.is_empty() {
            return;
        }
        let unknowns = self.vars.len();
        let equations = self.equations.len() + self.when_assigned.iter().filter(|&&a| a).count();
        if unknowns == equations {
            return;
        }
        let mut local_unknowns = vec![0usize; self.instances.len()];
        for (i, inst) in self.instances.iter().enumerate() {
            for (_, member) in inst.members.iter() {
                match member {
                    Member::Var(_, Role::Local | Role::Output) => local_unknowns[i] += 1,
                    Member::Var(_, Role::Input) => local_unknowns[inst.parent.map_or(i, |p| p.0 as usize)] += 1,
                    Member::Node(n) => {
                        let node = &self.nodes[n.0 as usize];
                        local_unknowns[i] += node.across.len();
                        local_unknowns[inst.parent.map_or(i, |p| p.0 as usize)] += node.through.len();
                    }
                    _ => {}
                }
            }
        }
        let kind = if equations > unknowns {
            "over-determined"
        } else {
            "under-determined"
        };
        let model = self.inst(top).decl.name.name.clone();
        let mut d = Diagnostic::error(
            "E0401",
            format!("model `{model}` is {kind}: {equations} equations for {unknowns} unknowns"),
        );
        let mut first = true;
        for (i, inst) in self.instances.iter().enumerate() {
            let (e, u) = (inst.equations, local_unknowns[i]);
            if e == u {
                continue;
            }
            let name = if inst.prefix.is_empty() {
                model.clone()
            } else {
                inst.prefix.trim_end_matches('.').to_string()
            };
            let label = format!("`{name}` ({}) has {e} equations for {u} unknowns", inst.decl.name.name);
            d = if first {
                d.at(inst.span, label)
            } else {
                d.with_label(inst.span, label)
            };
            first = false;
            if inst.decl.name.span != inst.span {
                d = d.with_label(inst.decl.name.span, format!("`{}` declared here", inst.decl.name.name));
            }
        }
        if first {
            d = d.at(self.inst(top).span, "in this model");
        }
        if !self.unconnected_inputs.is_empty() {
            let names: Vec<&str> = self
                .unconnected_inputs
                .iter()
                .take(8)
                .map(|v| self.vars[v.0 as usize].name.as_str())
                .collect();
            d = d.with_note(format!("inputs not connected to any output: {}", names.join(", ")));
        }
        d = d.with_note("each component needs one equation per variable it declares, counting node across variables but not node through variables (those are set by connections)");
        self.report(d);
    }
}
