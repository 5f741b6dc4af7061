//! The exact matching against brute force on many small random instances:
//! count first, then priority, then effort.

#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test as test;

use csa_core::assignment::matching::{Cost, Graph, solve};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

struct Instance {
    graph: Graph,
    edges: Vec<Vec<(usize, Cost)>>,
    park: Vec<Cost>,
}

fn random_instance(rng: &mut ChaCha8Rng) -> Instance {
    let rows = rng.random_range(1..=10usize);
    let cols = rng.random_range(1..=10usize);
    let density = rng.random_range(0.15..0.5);
    let mut graph = Graph::new(cols);
    let mut edges = Vec::new();
    let mut park = Vec::new();
    for _ in 0..rows {
        // Priorities from a small set so that ties happen; efforts too.
        let mut row: Vec<(usize, Cost)> = Vec::new();
        for c in 0..cols {
            if rng.random_bool(density) {
                let priority = [0.0, 1.0, 1.0, 2.5][rng.random_range(0..4)];
                let effort = rng.random_range(0..6) as f64 * 0.5;
                row.push((c, Cost::assign(priority, effort)));
            }
        }
        let p = Cost::park(rng.random_range(0..3) as f64);
        graph.push_row(p, row.iter().copied());
        edges.push(row);
        park.push(p);
    }
    Instance { graph, edges, park }
}

/// The least total cost over every matching, by exhaustive search.
fn brute_force(inst: &Instance) -> Cost {
    fn go(inst: &Instance, r: usize, used: &mut Vec<bool>, acc: Cost, best: &mut Cost) {
        if r == inst.edges.len() {
            *best = (*best).min(acc);
            return;
        }
        go(inst, r + 1, used, acc + inst.park[r], best);
        for &(c, cost) in &inst.edges[r] {
            if !used[c] {
                used[c] = true;
                go(inst, r + 1, used, acc + cost, best);
                used[c] = false;
            }
        }
    }
    let mut best = Cost {
        count: i64::MAX / 4,
        priority: 0,
        effort: 0,
    };
    go(
        inst,
        0,
        &mut vec![false; inst.graph.cols],
        Cost::default(),
        &mut best,
    );
    best
}

fn total(inst: &Instance, row_col: &[Option<usize>]) -> Cost {
    row_col
        .iter()
        .enumerate()
        .map(|(r, col)| match col {
            None => inst.park[r],
            Some(c) => {
                inst.edges[r]
                    .iter()
                    .find(|(k, _)| k == c)
                    .expect("matched along an edge")
                    .1
            }
        })
        .fold(Cost::default(), |a, b| a + b)
}

#[test]
fn matches_brute_force_on_random_small_instances() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for trial in 0..400 {
        let inst = random_instance(&mut rng);
        let m = solve(&inst.graph);
        let mut seen = vec![false; inst.graph.cols];
        for c in m.row_col.iter().flatten() {
            assert!(!seen[*c], "trial {trial}: column {c} matched twice");
            seen[*c] = true;
        }
        let got = total(&inst, &m.row_col);
        let best = brute_force(&inst);
        assert_eq!(got, best, "trial {trial}: count, priority, effort");
    }
}
