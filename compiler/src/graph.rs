//! Bipartite matching (iterative augmenting paths, so 100 000-long chains do not
//! overflow the stack) and Tarjan's strongly connected components, both linear in
//! the size of the incidence structure for the chain-like graphs models produce.

/// A matching between equations (rows) and unknowns (columns).
#[derive(Clone, Debug)]
pub struct Matching {
    pub col_of_row: Vec<Option<usize>>,
    pub row_of_col: Vec<Option<usize>>,
}

impl Matching {
    pub fn new(rows: usize, cols: usize) -> Self {
        Matching {
            col_of_row: vec![None; rows],
            row_of_col: vec![None; cols],
        }
    }

    pub fn grow(&mut self, rows: usize, cols: usize) {
        self.col_of_row.resize(rows, None);
        self.row_of_col.resize(cols, None);
    }
}

/// Rows and columns visited by a failed augmenting search: the "colored" sets of
/// Pantelides' algorithm, and the core of a structural-singularity report.
#[derive(Default, Debug)]
pub struct Visited {
    pub rows: Vec<usize>,
    pub cols: Vec<usize>,
}

/// Scratch for repeated searches: a stamp per column avoids clearing per search.
pub struct Augmenter {
    stamp: Vec<u32>,
    current: u32,
}

impl Augmenter {
    pub fn new(cols: usize) -> Self {
        Augmenter {
            stamp: vec![0; cols],
            current: 0,
        }
    }

    /// Tries to match `root` by an augmenting path over columns for which `allowed`
    /// holds. On failure, `visited` holds the rows and columns the search reached.
    pub fn augment(
        &mut self,
        root: usize,
        adj: &[Vec<usize>],
        allowed: &dyn Fn(usize) -> bool,
        m: &mut Matching,
        visited: &mut Visited,
    ) -> bool {
        self.stamp.resize(m.row_of_col.len(), 0);
        self.current += 1;
        let stamp = self.current;
        visited.rows.clear();
        visited.cols.clear();
        // Each frame: (row, next edge, column through which the row was entered).
        let mut stack: Vec<(usize, usize, Option<usize>)> = vec![(root, 0, None)];
        visited.rows.push(root);
        while let Some(top) = stack.last_mut() {
            let row = top.0;
            // Look ahead for a free column first: short paths are the common case.
            let free = adj[row]
                .iter()
                .copied()
                .find(|&c| allowed(c) && self.stamp[c] != stamp && m.row_of_col[c].is_none());
            if let Some(col) = free {
                let mut col = col;
                for &(r, _, via) in stack.iter().rev() {
                    m.row_of_col[col] = Some(r);
                    m.col_of_row[r] = Some(col);
                    match via {
                        Some(v) => col = v,
                        None => break,
                    }
                }
                return true;
            }
            let top = stack.last_mut().expect("stack is not empty here");
            if top.1 >= adj[row].len() {
                stack.pop();
                continue;
            }
            let col = adj[row][top.1];
            top.1 += 1;
            if !allowed(col) || self.stamp[col] == stamp {
                continue;
            }
            self.stamp[col] = stamp;
            visited.cols.push(col);
            if let Some(next) = m.row_of_col[col] {
                visited.rows.push(next);
                stack.push((next, 0, Some(col)));
            }
        }
        false
    }
}

/// Maximum matching of all rows; returns the rows left unmatched.
pub fn match_all(adj: &[Vec<usize>], cols: usize, allowed: &dyn Fn(usize) -> bool) -> (Matching, Vec<usize>) {
    let mut m = Matching::new(adj.len(), cols);
    match_forced(adj, allowed, &mut m);
    let mut aug = Augmenter::new(cols);
    let mut visited = Visited::default();
    let mut unmatched = Vec::new();
    for row in 0..adj.len() {
        if m.col_of_row[row].is_none() && !aug.augment(row, adj, allowed, &mut m, &mut visited) {
            unmatched.push(row);
        }
    }
    (m, unmatched)
}

/// Matches every row left with one free column to it, as long as there are such
/// rows (the degree-one rule of Karp and Sipser): a maximum matching can always
/// make that choice. On a chain `x_i = x_(i-1) + s_i` this matches the whole chain
/// from its end in linear time, where rows taken in declaration order could each
/// need an augmenting path along the chain.
fn match_forced(adj: &[Vec<usize>], allowed: &dyn Fn(usize) -> bool, m: &mut Matching) {
    let mut rows_of_col: Vec<Vec<u32>> = vec![Vec::new(); m.row_of_col.len()];
    let mut free: Vec<u32> = vec![0; adj.len()];
    for (r, cols) in adj.iter().enumerate() {
        for &c in cols.iter().filter(|&&c| allowed(c)) {
            rows_of_col[c].push(r as u32);
            free[r] += 1;
        }
    }
    let mut ready: Vec<usize> = (0..adj.len()).filter(|&r| free[r] == 1).collect();
    ready.reverse();
    while let Some(r) = ready.pop() {
        if m.col_of_row[r].is_some() {
            continue;
        }
        let Some(c) = adj[r]
            .iter()
            .copied()
            .find(|&c| allowed(c) && m.row_of_col[c].is_none())
        else {
            continue;
        };
        m.col_of_row[r] = Some(c);
        m.row_of_col[c] = Some(r);
        for &r2 in &rows_of_col[c] {
            let r2 = r2 as usize;
            if m.col_of_row[r2].is_none() {
                free[r2] -= 1;
                if free[r2] == 1 {
                    ready.push(r2);
                }
            }
        }
    }
}

/// Strongly connected components of the graph `succ`, in reverse topological order
/// of the condensation: a component comes after every component it points to.
pub fn tarjan(succ: &[Vec<usize>]) -> Vec<Vec<usize>> {
    let n = succ.len();
    const NONE: usize = usize::MAX;
    let mut index = vec![NONE; n];
    let mut low = vec![0; n];
    let mut on_stack = vec![false; n];
    let mut stack = Vec::new();
    let mut out = Vec::new();
    let mut next = 0;
    for start in 0..n {
        if index[start] != NONE {
            continue;
        }
        let mut call: Vec<(usize, usize)> = vec![(start, 0)];
        index[start] = next;
        low[start] = next;
        next += 1;
        stack.push(start);
        on_stack[start] = true;
        while let Some(&mut (v, ref mut edge)) = call.last_mut() {
            if *edge < succ[v].len() {
                let w = succ[v][*edge];
                *edge += 1;
                if index[w] == NONE {
                    index[w] = next;
                    low[w] = next;
                    next += 1;
                    stack.push(w);
                    on_stack[w] = true;
                    call.push((w, 0));
                } else if on_stack[w] {
                    low[v] = low[v].min(index[w]);
                }
                continue;
            }
            call.pop();
            if let Some(&(parent, _)) = call.last() {
                low[parent] = low[parent].min(low[v]);
            }
            if low[v] == index[v] {
                let mut comp = Vec::new();
                while let Some(w) = stack.pop() {
                    on_stack[w] = false;
                    comp.push(w);
                    if w == v {
                        break;
                    }
                }
                out.push(comp);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matching_finds_augmenting_paths() {
        // r0: {c0, c1}, r1: {c0}: r0 must move to c1.
        let adj = vec![vec![0, 1], vec![0]];
        let (m, unmatched) = match_all(&adj, 2, &|_| true);
        assert!(unmatched.is_empty());
        assert_eq!(m.col_of_row, vec![Some(1), Some(0)]);
    }

    #[test]
    fn matching_reports_overdetermined_rows() {
        let adj = vec![vec![0], vec![0], vec![1]];
        let (_, unmatched) = match_all(&adj, 2, &|_| true);
        assert_eq!(unmatched, vec![1]);
    }

    #[test]
    fn tarjan_orders_dependencies_first() {
        // 0 -> 1 -> 2 -> 1 (cycle {1,2}), 3 -> 0
        let succ = vec![vec![1], vec![2], vec![1], vec![0]];
        let comps = tarjan(&succ);
        let pos = |v: usize| comps.iter().position(|c| c.contains(&v)).unwrap_or(usize::MAX);
        assert_eq!(comps.len(), 3);
        assert!(pos(1) < pos(0) && pos(0) < pos(3));
        assert_eq!(pos(1), pos(2));
    }

    #[test]
    fn long_chains_do_not_overflow() {
        let n = 200_000;
        let adj: Vec<Vec<usize>> = (0..n)
            .map(|i| if i + 1 < n { vec![i, i + 1] } else { vec![i] })
            .collect();
        // Force long augmenting paths: the greedy look-ahead takes column i for row i.
        let (_, unmatched) = match_all(&adj, n, &|_| true);
        assert!(unmatched.is_empty());
        let succ: Vec<Vec<usize>> = (0..n).map(|i| if i + 1 < n { vec![i + 1] } else { vec![] }).collect();
        assert_eq!(tarjan(&succ).len(), n);
    }
}
