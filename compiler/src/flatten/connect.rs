//! Connections: the ends of `connect` statements resolved to nodes or signal ports,
//! checked for domain and unit, gathered into sets and turned into equations.

use rustc_hash::FxHashMap as HashMap;

use ehac_dsl::ast::Path;
use ehac_dsl::{Diagnostic, Span};

use super::{Flattener, InstId, Member, NodeId, Role};
use crate::expr::VarId;
use crate::flat::FlatEquation;

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Side {
    Inside,
    Outside,
}

enum End {
    Node(NodeId, Side),
    Signal(VarId, Side, Role),
}

/// Where each signal end (two per variable: seen from outside, from inside) was
/// connected, by which instance, and its role there.
type SignalSpans = Vec<Option<(Span, InstId, Role)>>;

/// Disjoint sets over `0..n`, for connection sets.
pub(crate) struct UnionFind {
    parent: Vec<usize>,
}

impl UnionFind {
    pub(crate) fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n).collect(),
        }
    }

    pub(crate) fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] != x {
            self.parent[x] = self.parent[self.parent[x]];
            x = self.parent[x];
        }
        x
    }

    /// The sets of the elements `used` marks, each in first-seen order, the sets in
    /// the order of their first element: deterministic, whatever the hashing.
    pub(crate) fn groups(&mut self, used: impl Iterator<Item = bool>) -> Vec<Vec<usize>> {
        let mut index: HashMap<usize, usize> = HashMap::default();
        let mut out: Vec<Vec<usize>> = Vec::new();
        for (k, used) in used.enumerate() {
            if used {
                let root = self.find(k);
                let slot = *index.entry(root).or_insert_with(|| {
                    out.push(Vec::new());
                    out.len() - 1
                });
                out[slot].push(k);
            }
        }
        out
    }

    pub(crate) fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            self.parent[rb.max(ra)] = rb.min(ra);
        }
    }
}

impl<'a> Flattener<'a> {
    fn resolve_end(&mut self, scope: InstId, path: &Path) -> Option<End> {
        let parts = &path.parts;
        // A part's member, its subscript applied (`seg[i].p`).
        let lookup = |this: &mut Self, inst: InstId, part: usize| match this.inst(inst).members.get(&parts[part].name) {
            Some(m) => this.pick(scope, m, path, part).map(Some),
            None => Some(None),
        };
        let first = lookup(self, scope, 0)?;
        if parts.len() <= 2 && matches!(first, Some(Member::Broken)) {
            return None;
        }
        let (member, side) = match (parts.len(), first) {
            (1, m) => (m, Side::Inside),
            (2, Some(Member::Instance(child))) => (lookup(self, child, 1)?, Side::Outside),
            _ => (None, Side::Outside),
        };
        match member {
            Some(Member::Node(n)) => Some(End::Node(n, side)),
            Some(Member::Var(v, role)) if role != Role::Local => Some(End::Signal(v, side, role)),
            _ => self.fail(
                path.span,
                "E0209",
                &format!("`{}` is not a node or signal port", path.dotted()),
                "connect takes nodes (`r.p`) or inputs and outputs (`pid.y`) of this component or its parts",
            ),
        }
    }

    /// Turns the collected `connect` statements into equations: across variables equal,
    /// through variables summing to zero (outside ends count positive, inside ends
    /// negative), signals equal to their one driver. Unconnected node ends get zero flow.
    pub(super) fn connect_all(&mut self) {
        let n_nodes = self.nodes.len();
        let mut node_sets = UnionFind::new(2 * n_nodes);
        let mut node_span: Vec<Option<(Span, InstId)>> = vec![None; 2 * n_nodes];
        // Two ends per variable, made at the first signal connection: a model of
        // physical nodes only has none, and a million variables.
        let n_vars = self.vars.len();
        let mut signals: Option<(UnionFind, SignalSpans)> = None;
        let connects = std::mem::take(&mut self.connects);
        for &(c, scope, set) in &connects {
            // The loop variables' values this `connect` was written with.
            self.bindings.clone_from(&self.binding_sets[set as usize]);
            // The ends at absent conditional parts are dropped, and with them a
            // connection left with one end.
            let absent = |p: &&Path| matches!(self.inst(scope).members.get(&p.parts[0].name), Some(Member::Absent(_)));
            let present: Vec<&Path> = c.ends.iter().filter(|p| !absent(p)).collect();
            if present.len() < c.ends.len() && present.len() < 2 {
                continue;
            }
            let ends: Vec<End> = present.iter().filter_map(|p| self.resolve_end(scope, p)).collect();
            if ends.len() != present.len() {
                continue;
            }
            if ends.len() < 2 {
                self.report(Diagnostic::error("E0209", "`connect` needs at least two ends").at(c.span, "only one end"));
                continue;
            }
            let key = |e: &End| match *e {
                End::Node(n, s) => (true, 2 * n.0 as usize + usize::from(s == Side::Inside)),
                End::Signal(v, s, _) => (false, 2 * v.0 as usize + usize::from(s == Side::Inside)),
            };
            let first = key(&ends[0]);
            for (end, path) in ends.iter().zip(present.iter().copied()) {
                let k = key(end);
                if k.0 != first.0 {
                    self.report(
                        Diagnostic::error("E0209", "cannot connect a node with a signal port")
                            .at(path.span, "this end")
                            .with_label(present[0].span, "is not the same kind as this one"),
                    );
                    break;
                }
                match end {
                    End::Node(n, _) => {
                        let (a, b) = (self.nodes[n.0 as usize].domain, self.nodes[first.1 / 2].domain);
                        if !std::ptr::eq(a, b) {
                            let (a, b) = (&a.name.name, &b.name.name);
                            self.report(
                                Diagnostic::error("E0209", format!("cannot connect a {a} node with a {b} node"))
                                    .at(path.span, format!("{a}"))
                                    .with_label(present[0].span, format!("{b}")),
                            );
                            break;
                        }
                        node_sets.union(first.1, k.1);
                        node_span[k.1] = Some((c.span, scope));
                    }
                    End::Signal(v, _, role) => {
                        let (a, b) = (self.vars[v.0 as usize].dim, self.vars[first.1 / 2].dim);
                        // Plain `Real` signals carry SI values of any quantity.
                        if a != b && !a.is_none() && !b.is_none() {
                            self.report(
                                Diagnostic::error(
                                    "E0231",
                                    format!("unit mismatch: cannot connect a signal in {a} with a signal in {b}"),
                                )
                                .at(path.span, format!("in {a}"))
                                .with_label(present[0].span, format!("in {b}")),
                            );
                            break;
                        }
                        let (sets, spans) =
                            signals.get_or_insert_with(|| (UnionFind::new(2 * n_vars), vec![None; 2 * n_vars]));
                        sets.union(first.1, k.1);
                        spans[k.1] = Some((c.span, scope, *role));
                    }
                }
            }
        }
        self.bindings.clear();
        self.node_equations(&mut node_sets, &node_span);
        if let Some((sets, spans)) = &mut signals {
            self.signal_equations(sets, spans);
        }
        // Inputs of parts left unconnected must be set by an equation of the parent;
        // if none does, the balance check names them.
        let connected = |v: VarId| {
            signals
                .as_ref()
                .is_some_and(|(_, spans)| spans[2 * v.0 as usize].is_some())
        };
        self.unconnected_inputs = self.instances[1..]
            .iter()
            .flat_map(|inst| {
                inst.members.iter().filter_map(|(_, member)| match member {
                    Member::Var(v, Role::Input) if !connected(v) => Some(v),
                    _ => None,
                })
            })
            .collect();
    }

    fn node_equations(&mut self, sets: &mut UnionFind, spans: &[Option<(Span, InstId)>]) {
        for members in &sets.groups(spans.iter().map(Option::is_some)) {
            let Some((span, scope)) = spans[members[0]] else {
                continue;
            };
            let origin = self.inst(scope).origin.clone();
            let first = &self.nodes[members[0] / 2];
            let first_across = first.across.clone();
            let n_through = first.through.len();
            let mut eqs = Vec::new();
            for &m in &members[1..] {
                for (a, &b) in first_across.iter().zip(&self.nodes[m / 2].across) {
                    let (ea, eb) = (self.pool.var(*a), self.pool.var(b));
                    eqs.push(self.pool.sub(ea, eb));
                }
            }
            for t in 0..n_through {
                let mut sum = self.pool.constant(0.0);
                for &m in members {
                    let v = self.pool.var(self.nodes[m / 2].through[t]);
                    sum = if m % 2 == 1 {
                        self.pool.sub(sum, v)
                    } else {
                        self.pool.add(sum, v)
                    };
                }
                eqs.push(sum);
            }
            self.inst_mut(scope).equations += eqs.len();
            for residual in eqs {
                self.equations.push(FlatEquation {
                    residual,
                    span,
                    origin: origin.clone(),
                });
            }
        }
        // Ends seen from outside that no `connect` names carry no flow.
        for (n, node) in self.nodes.iter().enumerate() {
            if spans[2 * n].is_some() {
                continue;
            }
            let scope = self.instances[node.owner.0 as usize].parent.unwrap_or(node.owner);
            let origin = self.instances[node.owner.0 as usize].origin.clone();
            for &t in &node.through {
                let residual = self.pool.var(t);
                self.equations.push(FlatEquation {
                    residual,
                    span: node.span,
                    origin: origin.clone(),
                });
                self.instances[scope.0 as usize].equations += 1;
            }
        }
    }

    fn signal_equations(&mut self, sets: &mut UnionFind, spans: &SignalSpans) {
        for members in &sets.groups(spans.iter().map(Option::is_some)) {
            let Some((span, scope, _)) = spans[members[0]] else {
                continue;
            };
            // A driver is an output seen from outside or an input seen from inside.
            let drivers: Vec<usize> = members
                .iter()
                .copied()
                .filter(|&k| {
                    let role = spans[k].map(|s| s.2);
                    (k % 2 == 0 && role == Some(Role::Output)) || (k % 2 == 1 && role == Some(Role::Input))
                })
                .collect();
            if drivers.len() != 1 {
                let names: Vec<String> = members.iter().map(|&k| self.vars[k / 2].name.clone()).collect();
                let message = if drivers.is_empty() {
                    format!("these signals have no source: {}", names.join(", "))
                } else {
                    format!("these signals have {} sources: {}", drivers.len(), names.join(", "))
                };
                self.report(
                    Diagnostic::error("E0210", message)
                        .at(span, "connected here")
                        .with_help("connect exactly one output (or the enclosing component's input) to inputs"),
                );
                continue;
            }
            let driver = self.pool.var(VarId((drivers[0] / 2) as u32));
            let origin = self.inst(scope).origin.clone();
            for &k in members.iter().filter(|&&k| k != drivers[0]) {
                let sink = self.pool.var(VarId((k / 2) as u32));
                let residual = self.pool.sub(sink, driver);
                self.equations.push(FlatEquation {
                    residual,
                    span,
                    origin: origin.clone(),
                });
                self.inst_mut(scope).equations += 1;
            }
        }
    }
}
