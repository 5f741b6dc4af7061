//! The path search of one robot through its own joint space, every other
//! robot standing still.
//!
//! Written here rather than taken from a crate: it is a 2-D A* over at most
//! 361 x 361 cells with a lazily evaluated collision test; a pathfinding
//! crate would add a dependency for a dozen lines and still need the same
//! callback.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use std::cell::Cell;

use crate::collision::{Capsule, greatest, least};
use crate::focal_plane::FocalPlane;
use crate::kinematics::unit;
use crate::planner::sampling::HAIR_MM;
use crate::robot::{JointAngles, RobotGeometry};

use super::memo;

mod coarse;

use coarse::{COARSE_BLOCKS, Marks, coarse_reachable, coarse_slack_mm};

/// The joint-space grid step (degrees): an arm point moves at most 0.39 mm
/// (22.4 mm from the alpha axis) per step, 0.65 mm on a diagonal.
pub(super) const GRID_DEG: f64 = 1.0;

/// The eight steps from a cell to its neighbours (alpha, beta).
pub(super) const STEPS: [(i64, i64); 8] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
];

/// Grid steps with an end closer than this (mm) are checked in between.
const EDGE_CHECK_MM: f64 = 0.7;

/// A path's cost is its time at full speed plus this (s) per degree of
/// joint travel: where one joint sets the pace, the other's moves cost no
/// time, and without it a fold ended with the first arm anywhere (mean
/// first-arm travel 217 degrees per robot on bench seed 1, 116 with it),
/// to be turned back folded. A thousandth of the 1/12 s a degree takes.
const TRAVEL_S_PER_DEG: f64 = 0.001;

/// What a [`Goal::FoldTowards`] search charges (s) per degree of the
/// first arm's turn left after its fold: twice the travel cost, so the
/// first arm turns on the way wherever that costs no time (the second
/// arm setting the pace) and no detour, and the search stays about as
/// small as a plain retraction's. Charging the turn's real time instead
/// found folds that also turn round obstacles, for about the same
/// coordination, but each search filled the wide plateaus of equal cost
/// that time on a grid has (`docs/algorithm.md`).
const TURN_S_PER_DEG: f64 = 2.0 * TRAVEL_S_PER_DEG;

/// Where a searched path must end.
#[derive(Clone, Copy)]
pub(super) enum Goal {
    /// These angles.
    Exact(JointAngles),
    /// Any angles with beta 180 degrees.
    Retracted,
    /// Beta 180 degrees, the cost counting the turn of the first arm to
    /// this alpha (degrees) that follows, folded: a fold that can turn on
    /// its way does.
    FoldTowards(f64),
    /// Retracted if it can be, otherwise as far towards it as the robot
    /// can go: the reachable cell with beta nearest 180 degrees, a grid
    /// step or more nearer than the start's (`None` if there is none).
    Partly,
}

/// Robot `i`'s path to `goal`, every other robot standing at `angles`
/// (see [`search_from`]).
///
/// A memo keyed on the angles of the robot and all its neighbours
/// answered none of 25,000 searches on 30 bench scenarios and `hex:500`
/// and `hex:2000` plans (the waves of the fallback always move something
/// first); [`memo`] asks only that the neighbours the search read stand
/// still.
pub(super) fn search(
    plane: &FocalPlane,
    i: usize,
    angles: &[JointAngles],
    goal: Goal,
    margin_mm: f64,
) -> Option<Vec<JointAngles>> {
    search_from(plane, i, angles, goal, margin_mm, &[])
}

/// Whether robot `i` could reach `goal` if its neighbours `absent` were
/// not there at all. Taking an arm away only frees space, so `false` means
/// no poses of `absent` let `i` through: one search instead of one per
/// pose.
pub(super) fn reachable_without(
    plane: &FocalPlane,
    i: usize,
    angles: &[JointAngles],
    goal: Goal,
    margin_mm: f64,
    absent: &[usize],
) -> bool {
    search_from(plane, i, angles, goal, margin_mm, absent).is_some()
}

/// A* on robot `i`'s joint grid (anchored at its current angles) to `goal`,
/// every other robot (but `absent`) standing at `angles`. Cells must keep
/// `margin_mm` from every neighbour and fiducial (the start cell is exempt:
/// it may already be closer, and the search then only leaves it). Cost:
/// time at full speed. Within a `resolve`, the answer of an earlier search
/// that this one would repeat is taken instead ([`memo`]).
fn search_from(
    plane: &FocalPlane,
    i: usize,
    angles: &[JointAngles],
    goal: Goal,
    margin_mm: f64,
    absent: &[usize],
) -> Option<Vec<JointAngles>> {
    if !memo::installed() {
        return searched(plane, i, angles, goal, margin_mm, absent).0;
    }
    let question = memo::Question::of(i, angles[i], goal, margin_mm, absent, COARSE.get());
    let disc_of = |k: usize, a: JointAngles| memo::disc(&plane.capsule(k, a));
    if let Some(answer) = memo::recall(&question, |k| angles[k], disc_of) {
        // The argument checked where it is cheap to (tests).
        debug_assert!(
            answer == searched(plane, i, angles, goal, margin_mm, absent).0,
            "robot {i}: a remembered answer that the search does not give"
        );
        return answer;
    }
    let (answer, seen) = searched(plane, i, angles, goal, margin_mm, absent);
    memo::remember(question, seen, &answer);
    answer
}

/// [`search_from`]'s search, and how it saw each neighbour
/// ([`memo::Seen`]).
fn searched(
    plane: &FocalPlane,
    i: usize,
    angles: &[JointAngles],
    goal: Goal,
    margin_mm: f64,
    absent: &[usize],
) -> (Option<Vec<JointAngles>>, Vec<memo::Seen>) {
    let nbrs: Vec<usize> = plane
        .neighbours(i)
        .iter()
        .copied()
        .filter(|k| !absent.contains(k))
        .collect();
    let slack = vec![Cell::new(f64::INFINITY); nbrs.len()];
    let answer = search_grid(plane, i, angles, goal, margin_mm, &nbrs, &slack);
    let seen = nbrs
        .iter()
        .zip(&slack)
        .map(|(&k, slack)| memo::Seen {
            robot: k,
            angles: angles[k],
            slack_mm: slack.get(),
        })
        .collect();
    (answer, seen)
}

/// The search itself, among the neighbours `nbrs` (the others absent);
/// `slack` (mm, one per neighbour, lowered here): how far each one's
/// bounding disc stayed outside the bound that lets it into a clearance.
fn search_grid(
    plane: &FocalPlane,
    i: usize,
    angles: &[JointAngles],
    goal: Goal,
    margin_mm: f64,
    nbrs: &[usize],
    slack: &[Cell<f64>],
) -> Option<Vec<JointAngles>> {
    let g = &plane.geometry;
    let from = angles[i];
    let (a_lo, a_hi) = steps(from.alpha, g.alpha_range.min_deg, g.alpha_range.max_deg);
    let (b_lo, b_hi) = steps(from.beta, g.beta_range.min_deg, g.beta_range.max_deg);
    let (wa, wb) = ((a_hi - a_lo + 1) as usize, (b_hi - b_lo + 1) as usize);
    // The angles `ka`, `kb` grid steps (whole or not) from the start.
    let angles_at =
        |ka: f64, kb: f64| JointAngles::new(from.alpha + ka * GRID_DEG, from.beta + kb * GRID_DEG);
    // A cell's column and row in the grid, from its index (two integer
    // divisions), and its angles from those: the search has the columns
    // and rows of the cells around the one it expands at hand.
    let column_row = |c: usize| ((c % wa) as i64, (c / wa) as i64);
    let offset_angles = |ca: i64, cb: i64| angles_at((ca + a_lo) as f64, (cb + b_lo) as f64);
    let cell_angles = |c: usize| {
        let (ca, cb) = column_row(c);
        offset_angles(ca, cb)
    };
    // Every decision below compares a clearance with the margin or with
    // EDGE_CHECK_MM, or with a smaller clearance: a clearance of CAP or more
    // can be reported as CAP without changing any path. That lets a cheap
    // bound (centre distance less half lengths) skip the exact distance for
    // everything not near; most cells are far from most neighbours.
    let cap = EDGE_CHECK_MM.max(margin_mm) + 0.5;
    let others: Vec<_> = nbrs
        .iter()
        .map(|&k| {
            let c = plane.capsule(k, angles[k]);
            let (mid, reach) = memo::disc(&c);
            (c, mid, reach)
        })
        .collect();
    let fiducials: Vec<_> = plane
        .fiducials_near(i)
        .iter()
        .map(|&f| plane.fiducials[f].circle)
        .collect();
    let base = plane.robots[i].base;
    // The capsule at offsets (ka, kb) from the start, whole or half cells.
    let capsule_at = |ka: f64, kb: f64| Capsule {
        segment: g.segment_of(
            base,
            unit(from.alpha + ka * GRID_DEG),
            unit(from.alpha + from.beta + (ka + kb) * GRID_DEG),
        ),
        radius_mm: g.collision_buffer_mm,
    };
    let clearance_of = |c: Capsule| {
        let (mid, reach) = memo::disc(&c);
        let reach = reach + cap;
        let robots = others
            .iter()
            .zip(slack)
            .filter(|((_, m, r), slack)| {
                let d = mid.distance(*m);
                slack.set(least(slack.get(), d - (reach + r)));
                d < reach + r
            })
            .map(|((o, _, _), _)| c.clearance(o));
        let posts = fiducials
            .iter()
            .filter(|f| mid.distance(f.centre) < reach + f.radius_mm)
            .map(|f| c.clearance_to_circle(f));
        robots.chain(posts).fold(cap, least)
    };
    let clearance = |a: JointAngles| clearance_of(plane.capsule(i, a));
    let cell_clearance = |ka: i64, kb: i64| clearance_of(capsule_at(ka as f64, kb as f64));
    let edge_free = |a: JointAngles, b: JointAngles, ca: f64, cb: f64| {
        step_clear(g, a, b, (ca, cb), margin_mm, clearance)
    };
    // The cost of going straight from `a` to `b` (s): the slower joint
    // at full speed, plus the travel.
    let (va, vb) = (g.alpha_speed_dps, g.beta_speed_dps);
    let cost_between = |(da, db): (f64, f64)| {
        let (da, db) = (da.abs(), db.abs());
        (da / va).max(db / vb) + TRAVEL_S_PER_DEG * (da + db)
    };
    // Each of the eight steps' cost, worked out once.
    let step_cost =
        STEPS.map(|(da, db)| cost_between((da as f64 * GRID_DEG, db as f64 * GRID_DEG)));
    // Cost to go (s), the straight line's: admissible, and consistent.
    let heuristic = |a: JointAngles| match goal {
        Goal::Exact(t) => cost_between((t.alpha - a.alpha, t.beta - a.beta)),
        Goal::Retracted | Goal::Partly => cost_between((0.0, 180.0 - a.beta)),
        // Exact without obstacles: the first arm turns for free in time
        // while the second retracts, and what it cannot turn then is
        // charged after. A looser estimate (travel cost on all of the
        // turn) made each search fill the cells a plain retraction ties
        // between, ten times the cells.
        Goal::FoldTowards(alpha) => {
            let (turn, fold) = ((alpha - a.alpha).abs(), (180.0 - a.beta).abs());
            let on_the_way = turn.min(fold * va / vb);
            cost_between((0.0, fold))
                + TRAVEL_S_PER_DEG * on_the_way
                + TURN_S_PER_DEG * (turn - on_the_way)
        }
    };
    // What a path ending at `end` leaves to do: the folded turn of
    // `Goal::FoldTowards`.
    let after = |end: JointAngles| match goal {
        Goal::FoldTowards(alpha) => TURN_S_PER_DEG * (alpha - end.alpha).abs(),
        _ => 0.0,
    };
    // The goal is reached from a cell within a grid step of it.
    // The goal pose a path from `a` would end on, if `a` is near enough.
    let goal_from = |a: JointAngles| {
        let end = match goal {
            Goal::Exact(t) => t,
            Goal::Retracted | Goal::Partly | Goal::FoldTowards(_) => {
                JointAngles::new(a.alpha, 180.0)
            }
        };
        let near = (end.alpha - a.alpha).abs() <= GRID_DEG + 1e-9
            && (end.beta - a.beta).abs() <= GRID_DEG + 1e-9;
        near.then_some(end)
    };
    let finish = |a: JointAngles, ca: f64| -> Option<JointAngles> {
        let end = goal_from(a)?;
        let ce = clearance(end);
        (ce >= margin_mm && edge_free(a, end, ca, ce)).then_some(end)
    };
    // A goal that collides with a robot standing still cannot be reached:
    // one clearance says so, where the search would fill the whole free
    // space to find out.
    if let Goal::Exact(t) = goal
        && clearance(t) < margin_mm
    {
        return None;
    }
    let start = ((-a_lo) + (-b_lo) * wa as i64) as usize;
    SCRATCH.with_borrow_mut(|scratch| {
        scratch.reset(wa * wb);
        let Scratch {
            state,
            cost,
            parent,
            closed,
            open,
            touched,
            seen,
        } = scratch;
        if COARSE.get() && !matches!(goal, Goal::Partly) {
            for block in COARSE_BLOCKS {
                // The finest blocks are the search's own cells, their centres
                // the cells' angles: their clearances are kept for it.
                let mut clearance_at = |ka: f64, kb: f64| {
                    if block > 1 {
                        return clearance_of(capsule_at(ka, kb));
                    }
                    let c = (ka as i64 - a_lo) as usize + (kb as i64 - b_lo) as usize * wa;
                    if state[c].is_nan() {
                        state[c] = clearance_of(capsule_at(ka, kb));
                        touched.push(c);
                    }
                    state[c]
                };
                let reachable = coarse_reachable(
                    block,
                    ((a_lo, a_hi), (b_lo, b_hi)),
                    &mut clearance_at,
                    |ka, kb| goal_from(angles_at(ka as f64, kb as f64)).is_some(),
                    |ka, kb| heuristic(angles_at(ka, kb)),
                    margin_mm - coarse_slack_mm(plane, block),
                    seen,
                );
                if !reachable {
                    return None;
                }
            }
        }
        cost[start] = 0.0;
        state[start] = clearance(from);
        touched.push(start);
        open.push((Reverse(Key::new(heuristic(from), 0.0)), start));
        // The path to cell `c`, then `end` if given.
        let path_to = |parent: &[usize], c: usize, end: Option<JointAngles>| {
            let mut path: Vec<JointAngles> = end.into_iter().collect();
            let mut k = c;
            while k != usize::MAX {
                path.push(cell_angles(k));
                k = parent[k];
            }
            path.reverse();
            path.dedup();
            path
        };
        // For `Goal::Partly`: the expanded cell with beta nearest 180 (its
        // distance from 180 in degrees).
        let mut nearest = ((from.beta - 180.0).abs(), start);
        // For `Goal::FoldTowards`, whose ends differ in what is left after
        // them: the best end found so far (its total cost, last cell and
        // end), which enters the open list as `END`; the search is over
        // when it comes first.
        const END: usize = usize::MAX;
        let mut best_end: Option<(f64, usize, JointAngles)> = None;
        while let Some((Reverse(key), c)) = open.pop() {
            if c == END {
                let (_, last, end) = best_end.expect("the end entered has its end");
                return Some(path_to(parent, last, Some(end)));
            }
            let f = key.f;
            let (ca, cb) = column_row(c);
            let here = offset_angles(ca, cb);
            if closed[c] || f > cost[c] + heuristic(here) + 1e-12 {
                continue;
            }
            closed[c] = true;
            if let Some(end) = finish(here, state[c]) {
                let left = after(end);
                if left == 0.0 {
                    return Some(path_to(parent, c, Some(end)));
                }
                let total =
                    cost[c] + cost_between((end.alpha - here.alpha, end.beta - here.beta)) + left;
                if best_end.is_none_or(|(best, _, _)| total < best) {
                    best_end = Some((total, c, end));
                    open.push((Reverse(Key::new(total, total)), END));
                }
            }
            if (here.beta - 180.0).abs() < nearest.0 {
                nearest = ((here.beta - 180.0).abs(), c);
            }
            for (&(da, db), &step) in STEPS.iter().zip(&step_cost) {
                let (na, nb) = (ca + da, cb + db);
                if na < 0 || nb < 0 || na >= wa as i64 || nb >= wb as i64 {
                    continue;
                }
                let nc = (na + nb * wa as i64) as usize;
                if closed[nc] {
                    continue;
                }
                let there = offset_angles(na, nb);
                if state[nc].is_nan() {
                    state[nc] = cell_clearance(na + a_lo, nb + b_lo);
                    touched.push(nc);
                }
                if state[nc] < margin_mm || !edge_free(here, there, state[c], state[nc]) {
                    continue;
                }
                let nk = cost[c] + step;
                if nk < cost[nc] {
                    cost[nc] = nk;
                    parent[nc] = c;
                    open.push((Reverse(Key::new(nk + heuristic(there), nk)), nc));
                }
            }
        }
        let closer = (from.beta - 180.0).abs() - nearest.0 >= GRID_DEG - 1e-9;
        (matches!(goal, Goal::Partly) && closer).then(|| path_to(parent, nearest.1, None))
    })
}

/// A search's working arrays, kept between searches: a fresh 1-degree
/// grid is 1.5 MB, and allocating (and faulting in) that for every one of
/// thousands of searches took a sixth of the planning time.
#[derive(Default)]
struct Scratch {
    /// Per cell: its clearance (mm), NaN until computed.
    state: Vec<f64>,
    /// Per cell: the best cost found (s).
    cost: Vec<f64>,
    /// Per cell: where the best path came from.
    parent: Vec<usize>,
    /// Per cell: expanded already, and never again. With consistent
    /// estimates a closed cell's cost is the best; reopening one for a
    /// cost better by a rounding error (or by an inflated estimate, tried
    /// for [`Goal::FoldTowards`]) expanded cells over and over.
    closed: Vec<bool>,
    open: BinaryHeap<(Reverse<Key>, usize)>,
    /// The cells evaluated (the only ones whose entries are set).
    touched: Vec<usize>,
    /// The blocks the coarse pre-check has seen.
    seen: Marks,
}

impl Scratch {
    /// Ready for a grid of `n` cells: every cell unevaluated. Only the
    /// cells the last search evaluated are cleared (a search mostly
    /// touches a small part of the grid, and clearing all of it was a
    /// twentieth of the planning time).
    fn reset(&mut self, n: usize) {
        for c in self.touched.drain(..) {
            self.state[c] = f64::NAN;
            self.cost[c] = f64::INFINITY;
            self.parent[c] = usize::MAX;
            self.closed[c] = false;
        }
        if self.state.len() < n {
            self.state.resize(n, f64::NAN);
            self.cost.resize(n, f64::INFINITY);
            self.parent.resize(n, usize::MAX);
            self.closed.resize(n, false);
        }
        self.open.clear();
    }
}

std::thread_local! {
    /// Whether the coarse pre-check runs (off only in a test comparing
    /// the searches with and without it).
    static COARSE: std::cell::Cell<bool> = const { std::cell::Cell::new(true) };
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::default();
}

/// The grid steps from `from` to the joint's limits: (lowest, highest).
pub(super) fn steps(from: f64, min: f64, max: f64) -> (i64, i64) {
    (
        -((from - min) / GRID_DEG + 1e-9).floor() as i64,
        ((max - from) / GRID_DEG + 1e-9).floor() as i64,
    )
}

/// Whether a grid step from `a` to `b` (their clearances `ca`, `cb`, mm)
/// keeps clear: between two cells an arm point moves up to 0.65 mm, so
/// near contact (an end closer than [`EDGE_CHECK_MM`]) the step's quarter
/// points must keep `margin_mm`, or the smaller end clearance if less (a
/// start inside the margin may only be left).
///
/// A quarter point is worked out only where the ends do not already
/// prove it: the clearance at a fraction of the step is at least each
/// end's less how far an arm point can move from that end
/// ([`RobotGeometry::arm_travel_mm`] of the joints' turns), and a bound a
/// rounding hair over what the point must keep gives the answer its
/// clearance would (the same plans; `csa plan --layout hex:500 --seed 0`
/// took 16.5e9 instructions before, 15.3e9 after).
pub(super) fn step_clear(
    g: &RobotGeometry,
    a: JointAngles,
    b: JointAngles,
    (ca, cb): (f64, f64),
    margin_mm: f64,
    clearance: impl Fn(JointAngles) -> f64,
) -> bool {
    if least(ca, cb) >= EDGE_CHECK_MM {
        return true;
    }
    let keep = least(least(margin_mm, ca), cb);
    let moved = g.arm_travel_mm((b.alpha - a.alpha).abs(), (b.beta - a.beta).abs());
    (1..4).all(|k| {
        let s = f64::from(k) / 4.0;
        if greatest(ca - s * moved, cb - (1.0 - s) * moved) >= keep + HAIR_MM {
            return true;
        }
        let p = JointAngles::new(
            a.alpha + s * (b.alpha - a.alpha),
            a.beta + s * (b.beta - a.beta),
        );
        clearance(p) >= keep
    })
}

/// A cell's priority for the heap: its estimated total cost `f` (s), ties
/// broken towards the larger cost so far `g` (s), the cell nearer the goal.
/// With equal joint speeds the costs are Chebyshev distances and most open
/// cells tie (up to rounding: `f` is compared in nanoseconds); expanding the
/// deepest first goes straight for the goal instead of widening a front of
/// equal cells. Costs are finite, never NaN.
#[derive(Clone, Copy, PartialEq)]
struct Key {
    f: f64,
    rank: (i64, i64),
}

impl Key {
    fn new(f: f64, g: f64) -> Self {
        Self {
            f,
            rank: (nearest_integer(f * 1e9), -nearest_integer(g * 1e9)),
        }
    }
}

/// `x.round() as i64`, halves away from zero, for `x` within 2^62:
/// without SSE4.1 `f64::round` is a call into libm, and the rank of every
/// cell entered took two (a truncation to an integer is one instruction,
/// and what it leaves, `x` less an integer within one of it, is exact).
fn nearest_integer(x: f64) -> i64 {
    let whole = x as i64;
    let left = x - whole as f64;
    if left >= 0.5 {
        whole + 1
    } else if left <= -0.5 {
        whole - 1
    } else {
        whole
    }
}

impl Eq for Key {}

impl PartialOrd for Key {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Key {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.rank.cmp(&other.rank)
    }
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::assignment::{AssignmentOptions, assign};
    use crate::layout::Layout;
    use crate::robot::RobotGeometry;
    use crate::{Scenario, ScenarioSpec};

    #[test]
    fn nearest_integer_is_round() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let halves = [
            0.5,
            1.5,
            2.5,
            -0.5,
            -1.5,
            0.49999999999999994,
            -0.49999999999999994,
        ];
        let drawn =
            (0..10_000).map(|_| rng.random_range(-1e15..1e15) * rng.random::<f64>().powi(8));
        for x in halves
            .into_iter()
            .chain([0.0, -0.0, 1e15, -1e15, 4503599627370497.0])
            .chain(drawn)
        {
            assert_eq!(nearest_integer(x), x.round() as i64, "{x}");
        }
    }

    /// Bench scenario `seed` and its assigned targets' angles.
    fn assigned(plane: &FocalPlane, seed: u64) -> (Scenario, Vec<JointAngles>) {
        let s = Scenario::generate(plane, &ScenarioSpec::uniform(plane, seed)).unwrap();
        let a = assign(plane, &s.start, &s.targets, &AssignmentOptions::default()).unwrap();
        let targets = a.final_configuration().angles;
        (s, targets)
    }

    /// The coarse pre-check only skips searches that fail: with and
    /// without it every search gives the same answer, on crowded
    /// configurations (every robot at its target but one, going there or
    /// retracting) where many fail.
    #[test]
    fn the_coarse_check_never_loses_a_path() {
        let plane = FocalPlane::bench19();
        let margin = 0.1;
        let (mut searches, mut failed) = (0, 0);
        for seed in 0..6 {
            let (s, targets) = assigned(&plane, seed);
            for i in 0..plane.len() {
                let mut world = targets.clone();
                world[i] = s.start.angles[i];
                for (angles, goal) in [
                    (&world, Goal::Exact(targets[i])),
                    (&targets, Goal::Retracted),
                ] {
                    let with = search_from(&plane, i, angles, goal, margin, &[]);
                    COARSE.set(false);
                    let without = search_from(&plane, i, angles, goal, margin, &[]);
                    COARSE.set(true);
                    assert_eq!(with, without, "seed {seed} robot {i}");
                    searches += 1;
                    failed += usize::from(with.is_none());
                }
            }
        }
        assert!(
            failed > 5 && failed < searches,
            "{failed} of {searches} failed"
        );
    }

    /// A remembered answer is taken only where the search would give it:
    /// a neighbour that stayed well clear of every clearance the search
    /// worked out may move a little (the answer stands, and is the
    /// search's own); one that was let into a clearance may not move at
    /// all. Retractions from crowded configurations (every robot at its
    /// target).
    #[test]
    fn a_remembered_answer_is_the_searchs_own() {
        let plane = FocalPlane::bench19();
        let margin: f64 = 0.1;
        let _memo = memo::install(plane.len());
        let (mut far, mut near) = (0, 0);
        for seed in 0..4 {
            let (_, targets) = assigned(&plane, seed);
            for i in 0..plane.len() {
                let question =
                    memo::Question::of(i, targets[i], Goal::Retracted, margin, &[], true);
                let (answer, seen) = searched(&plane, i, &targets, Goal::Retracted, margin, &[]);
                memo::remember(question.clone(), seen.clone(), &answer);
                let recall = |angles: &[JointAngles]| {
                    memo::recall(
                        &question,
                        |k| angles[k],
                        |k, a| memo::disc(&plane.capsule(k, a)),
                    )
                };
                assert_eq!(
                    recall(&targets),
                    Some(answer.clone()),
                    "seed {seed} robot {i}"
                );
                for n in &seen {
                    // A turn of 0.05 degrees moves an arm point 0.02 mm at most.
                    let mut moved = targets.clone();
                    let alpha = moved[n.robot].alpha;
                    moved[n.robot].alpha = if alpha < 359.0 {
                        alpha + 0.05
                    } else {
                        alpha - 0.05
                    };
                    let recalled = recall(&moved);
                    let fresh = searched(&plane, i, &moved, Goal::Retracted, margin, &[]).0;
                    if let Some(r) = &recalled {
                        assert_eq!(*r, fresh, "seed {seed} robot {i} neighbour {}", n.robot);
                    }
                    if n.slack_mm > 0.1 {
                        assert!(recalled.is_some(), "seed {seed} robot {i}: {}", n.slack_mm);
                        far += 1;
                    } else if n.slack_mm < 0.0 {
                        assert!(recalled.is_none(), "seed {seed} robot {i}: {}", n.slack_mm);
                        near += 1;
                    }
                }
            }
        }
        assert!(far > 20 && near > 20, "{far} far, {near} near");
    }

    /// The step check works out only the quarter points its ends do not
    /// prove, and answers as checking every one does: near contact, on
    /// crowded configurations (every other robot at its target), steps
    /// that keep clear and steps that do not (with a margin near the
    /// clearances, or an end inside it).
    #[test]
    fn the_step_check_agrees_with_every_quarter_point() {
        let plane = FocalPlane::bench19();
        let g = &plane.geometry;
        let (mut near, mut barred) = (0, 0);
        for (seed, margin) in [(0, 0.1_f64), (1, 0.1), (2, 0.6)] {
            let (_, targets) = assigned(&plane, seed);
            for i in 0..plane.len() {
                let clearance = |a: JointAngles| {
                    let c = plane.capsule(i, a);
                    let robots = plane
                        .neighbours(i)
                        .iter()
                        .map(|&k| c.clearance(&plane.capsule(k, targets[k])));
                    let posts = plane
                        .fiducials_near(i)
                        .iter()
                        .map(|&f| c.clearance_to_circle(&plane.fiducials[f].circle));
                    robots.chain(posts).fold(f64::INFINITY, f64::min)
                };
                for (da, db) in (-10..=10).flat_map(|x| (-10..=10).map(move |y| (x, y))) {
                    let from = JointAngles::new(
                        targets[i].alpha + f64::from(da) * 3.0,
                        targets[i].beta + f64::from(db) * 3.0,
                    );
                    for (sa, sb) in STEPS {
                        let to = JointAngles::new(
                            from.alpha + sa as f64 * GRID_DEG,
                            from.beta + sb as f64 * GRID_DEG,
                        );
                        let (ca, cb) = (clearance(from), clearance(to));
                        if ca.min(cb) >= EDGE_CHECK_MM {
                            continue;
                        }
                        let every = (1..4).all(|k| {
                            let s = f64::from(k) / 4.0;
                            let p = JointAngles::new(
                                from.alpha + s * (to.alpha - from.alpha),
                                from.beta + s * (to.beta - from.beta),
                            );
                            clearance(p) >= margin.min(ca).min(cb)
                        });
                        let checked = step_clear(g, from, to, (ca, cb), margin, clearance);
                        assert_eq!(checked, every, "seed {seed} robot {i}: {from:?} to {to:?}");
                        near += 1;
                        barred += usize::from(!every);
                    }
                }
            }
        }
        assert!(
            near > 100 && barred > 0,
            "{near} steps near contact, {barred} barred"
        );
    }

    /// A lone robot's fold towards an alpha turns its first arm on the way
    /// as far as the second arm's retraction takes in time, and no
    /// further; a plain retraction leaves the first arm where it was.
    #[test]
    fn a_fold_towards_an_alpha_turns_on_its_way() {
        let plane = FocalPlane::new(&Layout::hex(1, 22.4), RobotGeometry::paper_bench());
        let g = &plane.geometry;
        let angles = [JointAngles::new(100.0, 90.0)];
        let time = |cells: &[JointAngles]| -> f64 {
            cells.windows(2).map(|w| g.move_time_s(w[0], w[1])).sum()
        };
        let fold_s = 90.0 / g.beta_speed_dps;
        let turned = 90.0 * g.alpha_speed_dps / g.beta_speed_dps;
        for (goal, alpha) in [
            (Goal::Retracted, 100.0),
            (Goal::FoldTowards(150.0), 150.0),
            (Goal::FoldTowards(60.0), 60.0),
            (Goal::FoldTowards(300.0), 100.0 + turned),
        ] {
            let cells = search_from(&plane, 0, &angles, goal, 0.1, &[]).unwrap();
            let end = cells.last().unwrap();
            assert_eq!(end.beta, 180.0);
            assert!(
                (end.alpha - alpha).abs() < 1e-9,
                "{alpha}: ended at {end:?}"
            );
            assert!(
                (time(&cells) - fold_s).abs() < 1e-9,
                "{alpha}: {} s",
                time(&cells)
            );
        }
    }

    /// A partial retraction is the retraction where there is one, and
    /// otherwise ends with beta a grid step or more nearer 180 degrees
    /// than it started, every cell keeping the margin.
    #[test]
    fn a_partial_retraction_goes_as_far_as_it_can() {
        let plane = FocalPlane::bench19();
        let margin = 0.1;
        let (mut partial, mut stuck) = (0, 0);
        for seed in 0..6 {
            let (_, targets) = assigned(&plane, seed);
            for i in 0..plane.len() {
                let full = search_from(&plane, i, &targets, Goal::Retracted, margin, &[]);
                let part = search_from(&plane, i, &targets, Goal::Partly, margin, &[]);
                match (full, part) {
                    (Some(full), part) => assert_eq!(Some(full), part, "seed {seed} robot {i}"),
                    (None, Some(cells)) => {
                        partial += 1;
                        let end = cells.last().unwrap();
                        let (was, now) =
                            ((targets[i].beta - 180.0).abs(), (end.beta - 180.0).abs());
                        assert!(now <= was - GRID_DEG + 1e-9, "seed {seed} robot {i}");
                        assert!(now > 0.0, "seed {seed} robot {i}: it could retract");
                        for c in &cells[1..] {
                            let capsule = plane.capsule(i, *c);
                            for &k in plane.neighbours(i) {
                                let other = plane.capsule(k, targets[k]);
                                assert!(capsule.clearance(&other) >= margin);
                            }
                        }
                    }
                    (None, None) => stuck += 1,
                }
            }
        }
        assert!(partial > 0, "{partial} partial, {stuck} stuck");
    }

    /// Leaving a neighbour out only frees space: whenever a robot can
    /// retract with the neighbour standing somewhere, it can without it.
    /// And a retraction that is found keeps the margin and ends folded.
    #[test]
    fn leaving_a_neighbour_out_never_loses_a_path() {
        let plane = FocalPlane::bench19();
        let margin = 0.1;
        let (mut found, mut barred) = (0, 0);
        for seed in 0..4 {
            let s = Scenario::generate(&plane, &ScenarioSpec::uniform(&plane, seed)).unwrap();
            let angles = s.start.angles;
            for i in 0..plane.len() {
                let path = search(&plane, i, &angles, Goal::Retracted, margin);
                for &j in plane.neighbours(i) {
                    let without =
                        reachable_without(&plane, i, &angles, Goal::Retracted, margin, &[j]);
                    assert!(
                        path.is_none() || without,
                        "seed {seed} robot {i} without {j}"
                    );
                }
                match path {
                    Some(cells) => {
                        found += 1;
                        let end = cells.last().unwrap();
                        assert_eq!(end.beta, 180.0);
                        for c in &cells[1..] {
                            let capsule = plane.capsule(i, *c);
                            for &k in plane.neighbours(i) {
                                let other = plane.capsule(k, angles[k]);
                                assert!(capsule.clearance(&other) >= margin);
                            }
                        }
                    }
                    None => barred += 1,
                }
            }
        }
        assert!(found > 50, "{found} retractions found, {barred} barred");
    }
}
