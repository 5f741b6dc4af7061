//! The three strategies' first step: a choice of candidate per robot
//! (an index into `Problem::candidates[robot]`), before repair.

use super::Problem;
use super::matching::{Cost, Graph, solve};

/// Each robot's chosen candidate, `None` to park.
pub(crate) type Choice = Vec<Option<usize>>;

/// The exact lexicographic optimum, with the graph's component count and the
/// size of its largest component.
pub(crate) fn optimal(p: &Problem) -> (Choice, usize, usize) {
    let mut graph = Graph::new(p.targets.len());
    for (i, candidates) in p.candidates.iter().enumerate() {
        let edges = candidates.iter().map(|c| {
            (
                c.target,
                Cost::assign(p.targets[c.target].priority, c.effort_s + c.penalty_s),
            )
        });
        graph.push_row(Cost::park(p.park_effort(i)), edges);
    }
    let matching = solve(&graph);
    let choice = matching
        .row_col
        .iter()
        .enumerate()
        .map(|(i, col)| col.map(|t| index_of_target(p, i, t)))
        .collect();
    (choice, matching.components, matching.largest_component)
}

fn index_of_target(p: &Problem, robot: usize, target: usize) -> usize {
    p.candidates[robot]
        .iter()
        .position(|c| c.target == target)
        .expect("matched along an edge")
}

/// Greedy: all robot-target pairs by increasing effort, each taken when both
/// are still free (the paper's minimum coordination).
pub(crate) fn nearest(p: &Problem) -> Choice {
    let mut pairs: Vec<(f64, usize, usize)> = p
        .candidates
        .iter()
        .enumerate()
        .flat_map(|(i, cs)| {
            cs.iter()
                .enumerate()
                .map(move |(k, c)| (c.effort_s + c.penalty_s, i, k))
        })
        .collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    let mut taken = vec![false; p.targets.len()];
    let mut choice = vec![None; p.candidates.len()];
    for (_, i, k) in pairs {
        let t = p.candidates[i][k].target;
        if choice[i].is_none() && !taken[t] {
            choice[i] = Some(k);
            taken[t] = true;
        }
    }
    choice
}

/// Greedy spreading: robots in plane order each take the free target whose
/// distance to the fibres already placed by the robots it can touch is
/// largest (ties to the lower effort).
pub(crate) fn max_distribution(p: &Problem) -> Choice {
    let mut taken = vec![false; p.targets.len()];
    let mut choice: Choice = vec![None; p.candidates.len()];
    for i in 0..p.candidates.len() {
        let spread = |t: usize| {
            p.plane
                .neighbours(i)
                .iter()
                .filter_map(|&k| choice[k].map(|c: usize| p.candidates[k][c].target))
                .map(|other| p.targets[other].pos.distance(p.targets[t].pos))
                .fold(f64::INFINITY, f64::min)
        };
        let best = p.candidates[i]
            .iter()
            .enumerate()
            .filter(|(_, c)| !taken[c.target])
            .max_by(|(_, a), (_, b)| {
                spread(a.target)
                    .total_cmp(&spread(b.target))
                    .then((b.effort_s + b.penalty_s).total_cmp(&(a.effort_s + a.penalty_s)))
            })
            .map(|(k, _)| k);
        if let Some(k) = best {
            taken[p.candidates[i][k].target] = true;
        }
        choice[i] = best;
    }
    choice
}
