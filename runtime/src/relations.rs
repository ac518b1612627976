//! Which value each relation takes: its sign at a point, the side a relation at
//! its zero moves into after initialization or an event, and the relations that
//! disagree with their function after a step.

use ehac_compiler::expr::CmpOp;

use crate::params;
use crate::sim::System;

impl System<'_> {
    /// The value each relation has at this point, from its zero-crossing function
    /// (state events) or the clock (time events).
    pub(crate) fn evaluate_relations(&mut self, t: f64, y: &[f64], yp: &[f64]) -> Vec<bool> {
        let g = self.roots.eval(&self.state.inputs(t, y, yp)).to_vec();
        (0..self.model.relations.len())
            .map(|r| self.relation_at(r, t, &g))
            .collect()
    }

    fn relation_at(&self, r: usize, t: f64, g: &[f64]) -> bool {
        let rel = &self.model.relations[r];
        let g = match (rel.root, rel.time_event) {
            (Some(k), _) => g[k],
            (None, Some((at, rising))) => {
                let t_event = params::eval(self.model, at, &self.state.p);
                if rising {
                    t - t_event
                } else {
                    t_event - t
                }
            }
            (None, None) => 0.0,
        };
        compare(rel.op, g)
    }

    /// Relations between `time` and parameters, with the value each takes just
    /// after `t`: one whose event is at `t` is on its far side.
    pub(crate) fn time_relations(&self, t: f64) -> Vec<(usize, bool)> {
        let model = self.model;
        model
            .relations
            .iter()
            .enumerate()
            .filter_map(|(r, rel)| {
                let (at, rising) = rel.time_event?;
                let te = params::eval(model, at, &self.state.p);
                let g = match (t == te, rising) {
                    (true, true) => 1.0,
                    (true, false) => -1.0,
                    (false, true) => t - te,
                    (false, false) => te - t,
                };
                Some((r, compare(rel.op, g)))
            })
            .collect()
    }

    /// The value each relation takes just after `(t, y, y')`, the start of a run or
    /// the end of an event; `scale` is the time scale the solution is resolved on
    /// there (the solver's last step, or the run's [`resolution`](crate::sim::resolution) at its start):
    /// - a relation that `crossed` a zero at this event (a located root) keeps its
    ///   value while its function agrees with it or is about zero (the crossing's
    ///   side, to begin with); it changes only when its function is on the other
    ///   side and heads further into it (the event made it jump). A look along
    ///   the tangent cannot overrule a value its function agrees with: a diode
    ///   switched on at zero current grows its current only in the second
    ///   derivative. Should the solution leave that side, the run sees the
    ///   relation disagree with its function after the next step
    ///   ([`System::disagreeing`]) and handles that as an event here;
    /// - a relation whose function is exactly zero takes the side it moves into,
    ///   followed along the tangent `y + dt y'` for a step `dt` far below `scale`
    ///   but far above the time error of a located root (`1e-12 |t|`); not moving
    ///   (a speed held at zero, a clutch breaking loose at zero acceleration), it
    ///   keeps its value, which the event iteration changes only where the other
    ///   value moves it away, and the step that follows corrects where the
    ///   solution leaves it by a higher derivative;
    /// - any other relation has the sign of its function.
    pub(crate) fn relations_after(&mut self, t: f64, y: &[f64], yp: &[f64], crossed: &[bool], scale: f64) -> Vec<bool> {
        let g0 = self.roots.eval(&self.state.inputs(t, y, yp)).to_vec();
        let dt = (STEP_OFF * scale).max(1e-12 * t.abs());
        let ahead: Vec<f64> = y.iter().zip(yp).map(|(a, b)| a + dt * b).collect();
        let g1 = self.roots.eval(&self.state.inputs(t + dt, &ahead, yp)).to_vec();
        let mut values: Vec<bool> = (0..self.model.relations.len())
            .map(|r| {
                let rel = &self.model.relations[r];
                let Some(k) = rel.root else {
                    return self.relation_at(r, t, &g0);
                };
                let (now, ahead) = (g0[k], g1[k]);
                match crossed[r] {
                    true => {
                        let current = self.state.relations[r];
                        let (side, heading) = (compare(rel.op, now), compare(rel.op, ahead));
                        if now != 0.0 && side != current && heading == side {
                            side
                        } else {
                            current
                        }
                    }
                    false if now == 0.0 && ahead != 0.0 => compare(rel.op, ahead),
                    false if now == 0.0 => self.state.relations[r],
                    false => compare(rel.op, now),
                }
            })
            .collect();
        for (r, value) in self.time_relations(t) {
            values[r] = value;
        }
        values
    }

    /// The value of each state relation's zero-crossing function at `(t, y, y')`,
    /// by relation (`NaN` for the others).
    pub(crate) fn relation_functions(&mut self, t: f64, y: &[f64], yp: &[f64]) -> Vec<f64> {
        let g = self.roots.eval(&self.state.inputs(t, y, yp));
        self.model
            .relations
            .iter()
            .map(|rel| rel.root.map_or(f64::NAN, |k| g[k]))
            .collect()
    }

    /// The state relations whose function at `(t, y, y')` is off zero on the side
    /// opposite their value, by more than the solver's tolerance `tol` on `y`
    /// makes it uncertain, and heads further into it along the tangent over `dt`
    /// (the last step), with the value it stands for: the solution left a zero
    /// without a sign change IDA could see (it restarted exactly on it, or left
    /// it by a higher derivative). A function on the wrong side within its
    /// uncertainty, or heading back, is the integration error of a relation
    /// switched at its zero (a diode whose current grows in its second
    /// derivative), not a crossing. `skip` marks relations whose roots the step
    /// located.
    pub(crate) fn disagreeing(
        &mut self,
        t: f64,
        (y, yp): (&[f64], &[f64]),
        skip: &[bool],
        dt: f64,
        tol: &[f64],
    ) -> Vec<(usize, bool)> {
        let g = self.relation_functions(t, y, yp);
        let mut candidates: Vec<usize> = self
            .root_relations
            .iter()
            .copied()
            .filter(|&r| {
                !skip[r] && g[r] != 0.0 && compare(self.model.relations[r].op, g[r]) != self.state.relations[r]
            })
            .collect();
        if candidates.is_empty() {
            return Vec::new();
        }
        let ahead: Vec<f64> = y.iter().zip(yp).map(|(a, b)| a + dt * b).collect();
        let g1 = self.relation_functions(t + dt, &ahead, yp);
        candidates.retain(|&r| (g1[r] - g[r]) * g[r] > 0.0);
        // The uncertainty of each function: how far moving each unknown by its
        // tolerance moves it.
        let mut uncertainty = vec![0.0; g.len()];
        let mut moved = y.to_vec();
        for (i, &w) in tol.iter().enumerate().filter(|_| !candidates.is_empty()) {
            moved[i] = y[i] + w;
            let gi = self.relation_functions(t, &moved, yp);
            for &r in &candidates {
                uncertainty[r] += (gi[r] - g[r]).abs();
            }
            moved[i] = y[i];
        }
        candidates
            .into_iter()
            .filter(|&r| g[r].abs() > uncertainty[r])
            .map(|r| (r, compare(self.model.relations[r].op, g[r])))
            .collect()
    }
}

/// How far past a zero, relative to the local time scale, a relation is judged.
const STEP_OFF: f64 = 1e-6;

pub(crate) fn compare(op: CmpOp, g: f64) -> bool {
    op.apply(g, 0.0)
}
