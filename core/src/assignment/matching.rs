//! An exact min-cost matching on a sparse bipartite graph of robots (rows)
//! and targets (columns), by successive shortest augmenting paths with
//! Johnson potentials (the sparse form of the Hungarian method).
//!
//! Each row also has a private "park" column, so every row ends matched,
//! to a target or to its own park: the min-cost *perfect* matching of rows
//! is then the min-cost matching of robots to targets with unassigned
//! robots paying their parking cost.
//!
//! Costs are lexicographic triples ([`Cost`]), so one run maximises the count
//! of assigned targets, then their total priority, then minimises the total
//! effort, with integer arithmetic and no big-M constant to overflow.
//!
//! Why it is fast on focal planes: row `r` starts a Dijkstra search over
//! alternating paths that stops at the first free column whose reduced
//! distance is minimal. Free columns keep a zero potential (they are never
//! scanned before they are matched), so reduced distances to free columns
//! compare as true path costs; and the search stays in the neighbourhood of
//! `r` because edges join only nearby robots and targets. Components of the
//! graph are solved one after the other, so the search never leaves one.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::ops::{Add, Neg, Sub};

use serde::{Deserialize, Serialize};

/// A lexicographic cost: fewer is better, compared field by field.
///
/// An assignment edge costs `(-1, -priority, effort)`: each assigned target
/// takes one off the count term, so any matching with more targets is
/// cheaper whatever its other terms.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub struct Cost {
    /// Minus the number of assigned targets.
    pub count: i64,
    /// Minus the total priority, in thousandths.
    pub priority: i64,
    /// Total effort, in microseconds.
    pub effort: i64,
}

impl Cost {
    /// The cost of assigning a target of this priority with this effort (s).
    pub fn assign(priority: f64, effort_s: f64) -> Self {
        Self {
            count: -1,
            priority: -(priority * 1000.0).round() as i64,
            effort: (effort_s * 1e6).round() as i64,
        }
    }

    /// The cost of parking a robot with this effort (s).
    pub fn park(effort_s: f64) -> Self {
        Self {
            count: 0,
            priority: 0,
            effort: (effort_s * 1e6).round() as i64,
        }
    }

    const INFINITE: Self = Self {
        count: i64::MAX,
        priority: i64::MAX,
        effort: i64::MAX,
    };
}

impl Add for Cost {
    type Output = Cost;
    fn add(self, o: Cost) -> Cost {
        Cost {
            count: self.count + o.count,
            priority: self.priority + o.priority,
            effort: self.effort + o.effort,
        }
    }
}

impl Sub for Cost {
    type Output = Cost;
    fn sub(self, o: Cost) -> Cost {
        self + -o
    }
}

impl Neg for Cost {
    type Output = Cost;
    fn neg(self) -> Cost {
        Cost {
            count: -self.count,
            priority: -self.priority,
            effort: -self.effort,
        }
    }
}

/// A sparse bipartite graph in compressed rows.
#[derive(Clone, Debug, Default)]
pub struct Graph {
    /// Number of target columns.
    pub cols: usize,
    /// `row_start[r]..row_start[r + 1]` indexes row `r`'s edges.
    pub row_start: Vec<usize>,
    /// Edge columns.
    pub edge_col: Vec<u32>,
    /// Edge costs.
    pub edge_cost: Vec<Cost>,
    /// Each row's parking cost.
    pub park: Vec<Cost>,
}

impl Graph {
    /// A graph with `cols` target columns and no rows yet.
    pub fn new(cols: usize) -> Self {
        Self {
            cols,
            row_start: vec![0],
            ..Self::default()
        }
    }

    /// Appends a row with its parking cost and edges `(column, cost)`.
    pub fn push_row(&mut self, park: Cost, edges: impl IntoIterator<Item = (usize, Cost)>) {
        for (c, cost) in edges {
            debug_assert!(c < self.cols);
            self.edge_col.push(c as u32);
            self.edge_cost.push(cost);
        }
        self.row_start.push(self.edge_col.len());
        self.park.push(park);
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.park.len()
    }

    fn edges(&self, r: usize) -> impl Iterator<Item = (usize, Cost)> + '_ {
        let span = self.row_start[r]..self.row_start[r + 1];
        self.edge_col[span.clone()]
            .iter()
            .zip(&self.edge_cost[span])
            .map(|(&c, &cost)| (c as usize, cost))
    }
}

/// The matching found, and how the graph split.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Matching {
    /// Each row's target column, `None` when it parks.
    pub row_col: Vec<Option<usize>>,
    /// Connected components of the graph (rows with no edge count as their own).
    pub components: usize,
    /// Rows in the largest component.
    pub largest_component: usize,
}

/// The state of the successive-shortest-path solver.
struct Solver<'g> {
    graph: &'g Graph,
    /// Row potentials.
    u: Vec<Cost>,
    /// Column potentials (targets, then parks).
    v: Vec<Cost>,
    col_row: Vec<Option<u32>>,
    row_col: Vec<usize>,
    // Dijkstra scratch, reset lazily by comparing stamps with the epoch.
    dist: Vec<Cost>,
    pred: Vec<u32>,
    reached: Vec<u32>,
    done: Vec<u32>,
    epoch: u32,
    heap: BinaryHeap<Reverse<(Cost, u32)>>,
    scanned: Vec<usize>,
    rows_seen: Vec<(usize, Cost)>,
}

impl<'g> Solver<'g> {
    fn new(graph: &'g Graph) -> Self {
        let n = graph.rows();
        let total = graph.cols + n;
        // Initial potentials: v = 0 on every column, u_r = the row's cheapest
        // edge, so every reduced cost c - u - v starts at zero or more.
        let u = (0..n)
            .map(|r| {
                graph
                    .edges(r)
                    .map(|(_, c)| c)
                    .fold(graph.park[r], Cost::min)
            })
            .collect();
        Self {
            graph,
            u,
            v: vec![Cost::default(); total],
            col_row: vec![None; total],
            row_col: vec![usize::MAX; n],
            dist: vec![Cost::INFINITE; total],
            pred: vec![0; total],
            reached: vec![0; total],
            done: vec![0; total],
            epoch: 0,
            heap: BinaryHeap::new(),
            scanned: Vec::new(),
            rows_seen: Vec::new(),
        }
    }

    /// Relaxes every edge of `row`, reached at reduced distance `d_row`.
    fn relax(&mut self, row: usize, d_row: Cost) {
        self.rows_seen.push((row, d_row));
        let park = std::iter::once((self.graph.cols + row, self.graph.park[row]));
        for (c, cost) in self.graph.edges(row).chain(park) {
            if self.done[c] == self.epoch {
                continue;
            }
            let reduced = cost - self.u[row] - self.v[c];
            debug_assert!(reduced >= Cost::default(), "negative reduced cost");
            let nd = d_row + reduced;
            if self.reached[c] != self.epoch || nd < self.dist[c] {
                self.reached[c] = self.epoch;
                self.dist[c] = nd;
                self.pred[c] = row as u32;
                self.heap.push(Reverse((nd, c as u32)));
            }
        }
    }

    /// Matches the free row `r` along a shortest augmenting path.
    fn augment_from(&mut self, r: usize) {
        self.epoch += 1;
        self.heap.clear();
        self.scanned.clear();
        self.rows_seen.clear();
        self.relax(r, Cost::default());
        let (sink, length) = loop {
            let Reverse((d, c)) = self.heap.pop().expect("a row always reaches its own park");
            let c = c as usize;
            if self.done[c] == self.epoch || d > self.dist[c] {
                continue;
            }
            match self.col_row[c] {
                None => break (c, d),
                Some(next) => {
                    self.done[c] = self.epoch;
                    self.scanned.push(c);
                    // The matched edge is tight: its row sits at the column's distance.
                    self.relax(next as usize, d);
                }
            }
        };

        // pi(x) += min(d(x), L) - L keeps every reduced cost non-negative and
        // makes the path tight; only scanned nodes change, and free columns
        // keep v = 0.
        for &c in &self.scanned {
            self.v[c] = self.v[c] + (self.dist[c] - length);
        }
        for &(row, d) in &self.rows_seen {
            self.u[row] = self.u[row] + (length - d);
        }

        let mut c = sink;
        loop {
            let row = self.pred[c] as usize;
            let previous = self.row_col[row];
            self.col_row[c] = Some(row as u32);
            self.row_col[row] = c;
            if row == r {
                break;
            }
            c = previous;
        }
    }
}

/// Solves the min-cost perfect matching of rows (each to a target column or
/// its park column).
pub fn solve(graph: &Graph) -> Matching {
    let (order, components, largest_component) = component_order(graph);
    let mut solver = Solver::new(graph);
    for &r in &order {
        solver.augment_from(r);
    }
    let m = graph.cols;
    Matching {
        row_col: solver
            .row_col
            .into_iter()
            .map(|c| (c < m).then_some(c))
            .collect(),
        components,
        largest_component,
    }
}

/// Rows grouped by connected component (rows sharing a target column are
/// connected), each component's rows in their original order; with the
/// number of components and the size of the largest.
fn component_order(graph: &Graph) -> (Vec<usize>, usize, usize) {
    let n = graph.rows();
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(parent: &mut [usize], mut x: usize) -> usize {
        while parent[x] != x {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        x
    }
    let mut first_row_of_col: Vec<usize> = vec![usize::MAX; graph.cols];
    for r in 0..n {
        for (c, _) in graph.edges(r) {
            if first_row_of_col[c] == usize::MAX {
                first_row_of_col[c] = r;
            } else {
                let (a, b) = (find(&mut parent, r), find(&mut parent, first_row_of_col[c]));
                if a != b {
                    parent[a.max(b)] = a.min(b);
                }
            }
        }
    }
    let roots: Vec<usize> = (0..n).map(|r| find(&mut parent, r)).collect();
    let mut size = vec![0usize; n];
    for &root in &roots {
        size[root] += 1;
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&r| (roots[r], r));
    let components = size.iter().filter(|&&s| s > 0).count();
    let largest = size.iter().copied().max().unwrap_or(0);
    (order, components, largest)
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::*;

    fn cost(effort: i64) -> Cost {
        Cost {
            count: -1,
            priority: -1000,
            effort,
        }
    }

    #[test]
    fn takes_the_swap_that_assigns_everyone() {
        // Row 0 prefers column 0, but only row 0 can take column 1 and only
        // row 1 column 0: the count term forces the swap.
        let mut g = Graph::new(2);
        g.push_row(Cost::default(), [(0, cost(1)), (1, cost(100))]);
        g.push_row(Cost::default(), [(0, cost(5))]);
        let m = solve(&g);
        assert_eq!(m.row_col, vec![Some(1), Some(0)]);
        assert_eq!(m.components, 1);
    }

    #[test]
    fn minimises_effort_among_full_matchings() {
        let mut g = Graph::new(2);
        g.push_row(Cost::default(), [(0, cost(10)), (1, cost(1))]);
        g.push_row(Cost::default(), [(0, cost(1)), (1, cost(10))]);
        assert_eq!(solve(&g).row_col, vec![Some(1), Some(0)]);
    }

    #[test]
    fn isolated_rows_park_and_components_are_counted() {
        let mut g = Graph::new(3);
        g.push_row(Cost::park(2.0), []);
        g.push_row(Cost::default(), [(0, cost(3))]);
        g.push_row(Cost::default(), [(0, cost(1))]);
        g.push_row(Cost::default(), [(2, cost(1))]);
        let m = solve(&g);
        assert_eq!(m.row_col, vec![None, None, Some(0), Some(2)]);
        assert_eq!(m.components, 3);
        assert_eq!(m.largest_component, 2);
    }
}
