//! Beyond the paper: **two robots passing each other**. On large planes
//! the latest arrivals come in pairs of neighbours of which either one's
//! fastest path, blind to the other, shuts the other out
//! (`docs/algorithm.md`, "What holds the latest robots"): no order of
//! best responses lets both in soon. This searches both robots' moves at
//! once, every other robot on its path: the lattice and the safe
//! intervals of [`super::detour`], a state being a cell of each robot and
//! one of the runs of steps in which both may stand there (the runs of
//! each, where the two standing capsules keep the margin from each
//! other), so that waiting stays implicit as in the single search. A move
//! takes each robot to one of the eight cells around or keeps it where
//! it is (80 joint moves).

use std::rc::Rc;

use rustc_hash::FxHashMap;

use crate::planner::sampling::proven_clear;
use crate::robot::JointAngles;
use crate::trajectory::RobotTrajectory;

use super::around::{Around, Standing};
use super::no_pair::PairRead;
use super::{Entry, Frontier, NoDetour, Others, Parent, corners, detour, joined, time_to_go};

/// The most states a pair search expands before it gives up: a pair's
/// states are cells of both robots, and where the two cannot pass the
/// search fills every pair of poses they can reach in time. The pairs
/// taken on `hex:5000` seed 0 took 13,592 and 27,343; with 10,000 none
/// was found there. With 60,000 the pairs of `hex:3000` seeds 1 and 19
/// ran out; allowed a million (a build tracing them), they were found
/// after 128,723 and 99,668 expansions, and others of seed 19 after
/// 160,769 and 179,075, while the searches that found none ran on to
/// 480,676 and more (`docs/algorithm.md`).
const MAX_PAIR_EXPANSIONS: usize = 200_000;

/// How many times a move's check between the two robots halves the step
/// to prove it clear; a move it does not prove is not taken.
const PAIR_PROOF_DEPTH: u32 = 6;

/// States are expanded in the order of the time spent plus this many
/// times the sum of both robots' times to go ([`ToGo`]), not by the
/// estimate (which prunes at the due time): any pair of paths in by the
/// due time will do. On `hex:5000` seed 0 (`docs/algorithm.md`) the
/// search ordered this way by the time to go at full speed instead ran
/// out of expansions; with [`ToGo`] it found the pair in 13,592
/// expansions, and in 14,075 with a weight of 4 (whose plan ended a
/// quarter second later).
const GREED: f64 = 2.0;

/// A robot's cell (steps from its target in alpha and beta).
type Cell = (i32, i32);

/// Runs of steps (first and last step of each) a robot, or both, may
/// stand in a cell, shared as [`super::Cell`]'s are.
type Runs = Rc<[(u32, u32)]>;

/// A state: both robots' cells, one of the pair's safe intervals there,
/// the earliest step both are there in it, where it came from (for a
/// first state, the step both robots left their own paths at), and (for
/// a state entered unchecked) the last step its move may be taken at.
///
/// Packed into 16 bytes (40 as plain fields, 24 as packed before): most
/// of a pair search's memory is its open entries, 1,019,888 of them at
/// the cap of a search on the 1000-robot bench plan (seed 1). The packing
/// holds because a search's steps stay under [`MAX_STEPS`] (so do its
/// intervals, each at least a step long) and it expands at most
/// [`MAX_PAIR_EXPANSIONS`] states.
#[derive(Clone, Copy)]
struct State {
    /// Both robots' cells, each within [`CELL_REACH`] of its target.
    cells: [i16; 4],
    k: u16,
    /// The last step the move may be taken at, or [`CHECKED`].
    checked_to: u16,
    /// The interval (the top [`INTERVAL_BITS`] bits), then the index of
    /// the parent state or [`OWN`] and the step left at.
    link: u32,
}

/// The bits of [`State::link`] that hold the interval.
const INTERVAL_BITS: u32 = 12;

/// The flag of a first state's parent in [`State::link`].
const OWN: u32 = 1 << (31 - INTERVAL_BITS);

/// The most steps a pair search looks ahead: a due time past this many
/// lattice steps (over a quarter of an hour on the fine lattice) is searched
/// by no pair.
const MAX_STEPS: u32 = (1 << INTERVAL_BITS) - 2;

const _: () = assert!(MAX_PAIR_EXPANSIONS < OWN as usize && MAX_STEPS < OWN);

/// [`State::checked_to`] of a state whose move is checked (no step is
/// this late: [`MAX_STEPS`] is far below).
const CHECKED: u16 = u16::MAX;

/// How far from its target (lattice steps of either joint) a robot's cell
/// in a [`State`] may be: joint ranges over this many steps are searched
/// by no pair (a joint under 0.05 deg/s over 360 degrees).
const CELL_REACH: f64 = i16::MAX as f64 - 2.0;

impl State {
    fn new(cells: (Cell, Cell), interval: usize, k: u32, parent: Parent) -> Self {
        let parent = match parent {
            Parent::State(p) => p,
            Parent::Own(k) => OWN | k,
        };
        debug_assert!(interval < 1 << INTERVAL_BITS && k <= MAX_STEPS && parent < 2 * OWN);
        Self {
            cells: packed(cells),
            k: k as u16,
            checked_to: CHECKED,
            link: (interval as u32) << (32 - INTERVAL_BITS) | parent,
        }
    }

    /// The state entered unchecked, its move taken by step `last` at the
    /// latest.
    fn unchecked(self, last: u32) -> Self {
        Self {
            checked_to: last as u16,
            ..self
        }
    }

    /// The state with its move checked, taken at step `k`.
    fn checked_at(self, k: u32) -> Self {
        Self {
            k: k as u16,
            checked_to: CHECKED,
            ..self
        }
    }

    fn cells(&self) -> (Cell, Cell) {
        let [a, b, c, e] = self.cells.map(i32::from);
        ((a, b), (c, e))
    }

    fn interval(&self) -> usize {
        (self.link >> (32 - INTERVAL_BITS)) as usize
    }

    fn checked_to(&self) -> Option<u32> {
        (self.checked_to != CHECKED).then_some(u32::from(self.checked_to))
    }
}

/// One of the two robots: its surroundings (the other not seen), target,
/// own path and the lattice's cells worked out so far.
struct One<'a> {
    around: Around<'a>,
    target: JointAngles,
    own: &'a RobotTrajectory,
    cells: FxHashMap<Cell, (Standing, Runs)>,
}

impl<'a> One<'a> {
    fn angles(&self, c: Cell, (da, db): (f64, f64)) -> JointAngles {
        JointAngles::new(
            self.target.alpha + f64::from(c.0) * da,
            self.target.beta + f64::from(c.1) * db,
        )
    }
}

/// Robots `l` and `m` to their targets at once, every other robot on its
/// path (`w`, whose ghosts must include the two), both arriving before `due`
/// (s): their new paths, each its old one up to a step both leave theirs
/// at. `None` where the search finds none or gives up.
pub(in crate::planner::shortcut) fn pair_detour(
    w: &Others,
    (l, m): (usize, usize),
    (target_l, target_m): (JointAngles, JointAngles),
    due: f64,
) -> Option<(RobotTrajectory, RobotTrajectory)> {
    let plane = w.plane;
    let g = &plane.geometry;
    let step = w.lattice_s;
    let d = w.joint_steps();
    // What a packed [`State`] holds.
    if g.alpha_range.max_deg - g.alpha_range.min_deg > CELL_REACH * d.0
        || g.beta_range.max_deg - g.beta_range.min_deg > CELL_REACH * d.1
        || due / step >= f64::from(MAX_STEPS - 1)
    {
        return None;
    }
    // Each robot's moves in a pair are moves its own search takes with the
    // other not there (the same lattice, safe intervals and checks, and
    // the pair's bound prunes no less): where that search proves there is
    // no way in by the due time, there is no pair. On the 1000-robot bench
    // plan (seed 0) robot 612's own search proved so in under 10 ms, twice,
    // where the pair search with robot 611 ran to its cap (1.3 s each).
    // First, before the pair's own surroundings and times to go are
    // worked out: each robot's search also proves there is none where its
    // target is not free for good in time.
    for (i, target) in [(l, target_l), (m, target_m)] {
        if let Err(NoDetour::Barred { .. }) = detour(w, i, target, due, f64::INFINITY) {
            return None;
        }
    }
    let horizon = (due / step).ceil() as u32 + 1;
    let mut robots = [(l, target_l), (m, target_m)].map(|(i, target)| One {
        around: Around::new(w, i, horizon),
        target,
        own: &w.paths[i],
        cells: FxHashMap::default(),
    });
    // A pair that found none before, reading the same but for neighbours
    // then seen that barred nothing, finds none again
    // ([`super::no_pair`]).
    let Some(waits) = w.waits else {
        return search(w, (l, m), &mut robots, due, horizon);
    };
    let around = robots.each_ref().map(|r| &r.around);
    let read = PairRead::new(waits, w, (l, m), around, [target_l, target_m], due);
    let known = waits.found_no_pair(&read);
    // A debug build searches all the same, to check the argument.
    if known && !cfg!(debug_assertions) {
        return None;
    }
    let found = search(w, (l, m), &mut robots, due, horizon);
    debug_assert!(
        !known || found.is_none(),
        "robots {l} and {m}: a pair known to be none"
    );
    if found.is_none() && !known {
        waits.no_pair(read, robots.each_ref().map(|r| r.around.barring()));
    }
    found
}

/// [`pair_detour`]'s search, past the checks before it: `robots` the two
/// (their surroundings, targets and own paths), `horizon` the last
/// lattice step it looks at.
fn search(
    w: &Others,
    (l, m): (usize, usize),
    robots: &mut [One; 2],
    due: f64,
    horizon: u32,
) -> Option<(RobotTrajectory, RobotTrajectory)> {
    let plane = w.plane;
    let g = &plane.geometry;
    let step = w.lattice_s;
    let d = w.joint_steps();
    let (target_l, target_m) = (robots[0].target, robots[1].target);
    let go = |c: Cell| time_to_go(c, step);
    let in_range =
        |a: JointAngles| g.alpha_range.contains(a.alpha) && g.beta_range.contains(a.beta);
    let to_go = [
        ToGo::new(w, l, target_l, (m, target_m), step),
        ToGo::new(w, m, target_m, (l, target_l), step),
    ];
    // A robot's capsule at a cell and the runs of steps it may stand there
    // (the last step of a run that lasts for good as `u32::MAX`).
    let cell_of = |one: &mut One, c: Cell| -> (Standing, Runs) {
        let a = one.angles(c, d);
        let start = one.own.at(0.0);
        let steps = one.around.steps;
        let around = &one.around;
        one.cells
            .entry(c)
            .or_insert_with(|| {
                let (standing, runs) = around.cell(start, a, (c == (0, 0), go(c)), due, horizon);
                let runs: Runs = runs
                    .iter()
                    .map(|&(f, e)| (f, if e == steps { u32::MAX } else { e }))
                    .collect();
                (standing, runs)
            })
            .clone()
    };
    // The first step from which both targets are free for good.
    let mut free_from = 0;
    for one in robots.iter_mut() {
        match cell_of(one, (0, 0)).1.last() {
            Some(&(f, u32::MAX)) => free_from = free_from.max(f),
            _ => return None,
        }
    }
    if f64::from(free_from) * step >= due {
        return None;
    }
    let margin = w.margin_mm;
    let mut pairs = PairRuns::default();
    // Where in `pairs.runs` the runs of a pair of cells are.
    let pair_of = |pairs: &mut PairRuns, robots: &mut [One; 2], cells: (Cell, Cell)| {
        let of_l = pairs.at.entry(cells.0).or_default();
        if let Some(&(first, len)) = of_l.get(&cells.1) {
            return first as usize..(first + len) as usize;
        }
        let (cl, rl) = cell_of(&mut robots[0], cells.0);
        let (cm, rm) = cell_of(&mut robots[1], cells.1);
        let first = pairs.runs.len();
        if cl.clearance(&cm) >= margin {
            intersect(&rl, &rm, &mut pairs.runs);
        }
        let len = pairs.runs.len() - first;
        of_l.insert(cells.1, (first as u32, len as u32));
        first..first + len
    };
    let estimate = |k: u32, cells: (Cell, Cell)| {
        let t = f64::from(k) * step;
        let (go_l, go_m) = (go(cells.0), go(cells.1));
        let f = (t + go_l.max(go_m)).max(f64::from(free_from) * step);
        (f, t + go_l + go_m)
    };
    let mut frontier: Frontier<State> = Frontier::default();
    let push = |frontier: &mut Frontier<State>, s: State| {
        let cells = s.cells();
        let (f, _) = estimate(s.k(), cells);
        if f < due {
            let t = f64::from(s.k()) * step;
            let greedy = t + GREED * (to_go[0].at(cells.0) + to_go[1].at(cells.1));
            frontier.push(s, greedy, f);
        }
    };
    // Whether both robots' moves over step k, from `from` to `to`, keep
    // the margin from everyone else and from each other.
    let move_clear = |robots: &mut [One; 2], from: (Cell, Cell), to: (Cell, Cell), k: u32| {
        // Robot r's move from cell a to cell b, if it keeps the margin
        // from everyone else: its poses and capsules at the two ends.
        let mut one = |r: usize, (a, b): (Cell, Cell)| {
            let (ca, _) = cell_of(&mut robots[r], a);
            let (cb, _) = cell_of(&mut robots[r], b);
            let (pa, pb) = (robots[r].angles(a, d), robots[r].angles(b, d));
            let clear = robots[r].around.step_clear_with((pa, &ca), (pb, &cb), k);
            clear.then_some(((pa, pb), (ca, cb)))
        };
        let Some((poses_l, caps_l)) = one(0, (from.0, to.0)) else {
            return false;
        };
        let Some((poses_m, caps_m)) = one(1, (from.1, to.1)) else {
            return false;
        };
        between_clear(
            plane,
            (l, m),
            [poses_l, poses_m],
            (caps_l, caps_m),
            (k, step),
            margin,
        )
    };
    // Both on their own paths up to step k, then each into the cell
    // nearest it.
    let own_end = robots[0].own.end_s().min(robots[1].own.end_s()).min(due);
    for k in 0..((own_end / step) as u32) {
        let t = f64::from(k) * step;
        let mut cells = [(0, 0); 2];
        let mut ok = true;
        for (r, one) in robots.iter().enumerate() {
            let from = one.own.at(t);
            cells[r] = (
                ((from.alpha - one.target.alpha) / d.0).round() as i32,
                ((from.beta - one.target.beta) / d.1).round() as i32,
            );
            ok &= in_range(one.angles(cells[r], d));
        }
        let cells = (cells[0], cells[1]);
        if !ok || estimate(k + 1, cells).0 >= due {
            continue;
        }
        let runs = pair_of(&mut pairs, robots, cells);
        let Some(interval) = pairs.runs[runs]
            .iter()
            .position(|&(f, e)| f <= k + 1 && k < e)
        else {
            continue;
        };
        let froms = [robots[0].own.at(t), robots[1].own.at(t)];
        let mut caps = Vec::with_capacity(2);
        let mut poses = Vec::with_capacity(2);
        for (r, c) in [cells.0, cells.1].into_iter().enumerate() {
            let (to_c, _) = cell_of(&mut robots[r], c);
            let to = robots[r].angles(c, d);
            let from_c = robots[r].around.capsule(froms[r]);
            if !robots[r]
                .around
                .step_clear_with((froms[r], &from_c), (to, &to_c), k)
            {
                break;
            }
            caps.push((from_c, to_c));
            poses.push((froms[r], to));
        }
        let entered = caps.len() == 2
            && between_clear(
                plane,
                (l, m),
                [poses[0], poses[1]],
                (caps[0], caps[1]),
                (k, step),
                margin,
            );
        if entered {
            push(
                &mut frontier,
                State::new(cells, interval, k + 1, Parent::Own(k)),
            );
        }
    }
    let mut expanded = 0;
    while let Some(s) = frontier.pop() {
        let here = s.cells();
        if let (Some(last), Parent::State(p)) = (s.checked_to(), s.parent()) {
            let from = frontier.states[p as usize].cells();
            if let Some(k) = (s.k()..=last).find(|&k| move_clear(robots, from, here, k - 1)) {
                push(&mut frontier, s.checked_at(k));
            }
            continue;
        }
        let index = frontier.expand(s);
        let runs = pair_of(&mut pairs, robots, here);
        let until = pairs.runs[runs.start + s.interval()].1;
        if here == ((0, 0), (0, 0)) && until == u32::MAX {
            return Some(paths_to(robots, frontier.chain(index), d, step));
        }
        expanded += 1;
        if expanded > MAX_PAIR_EXPANSIONS {
            return None;
        }
        // Each robot's moves from here, to the cells within its joint
        // ranges.
        let moves = |r: usize, from: Cell| {
            MOVES.map(|(sa, sb)| {
                let c = (from.0 + sa, from.1 + sb);
                in_range(robots[r].angles(c, d)).then_some(c)
            })
        };
        let (moves_l, moves_m) = (moves(0, here.0), moves(1, here.1));
        for (a, cl) in moves_l.into_iter().enumerate() {
            for (b, cm) in moves_m.into_iter().enumerate() {
                // The first move of each is to stay.
                if a == 0 && b == 0 {
                    continue;
                }
                let (Some(cl), Some(cm)) = (cl, cm) else {
                    continue;
                };
                let cells = (cl, cm);
                if estimate(s.k() + 1, cells).0 >= due {
                    continue;
                }
                let runs = pair_of(&mut pairs, robots, cells);
                for (interval, &(first, last)) in pairs.runs[runs].iter().enumerate() {
                    let k0 = (s.k() + 1).max(first);
                    let k1 = last.min(until.saturating_add(1)).min(horizon);
                    if k0 <= k1 {
                        let unchecked = State::new(cells, interval, k0, Parent::State(index));
                        push(&mut frontier, unchecked.unchecked(k1));
                    }
                }
            }
        }
    }
    None
}

/// A robot's time to its target (s) from each lattice cell with every
/// neighbour standing for good where its path ends (the partner at its
/// target): steps of the lattice through the cells that keep the margin
/// then, counted back from the target. Not a bound (a cell barred at the
/// end may be open before), but it sees the way round that the time at
/// full speed does not: it orders the search, and the bound prunes it.
struct ToGo {
    lo: Cell,
    width: i32,
    height: i32,
    steps: Vec<u32>,
    /// The lattice's time step (s).
    step: f64,
}

/// What a cell not reached from the target by [`ToGo`] costs beyond its
/// time at full speed (s).
const UNREACHED_S: f64 = 10.0;

impl ToGo {
    fn new(
        w: &Others,
        i: usize,
        target: JointAngles,
        (partner, partner_end): (usize, JointAngles),
        step: f64,
    ) -> Self {
        let plane = w.plane;
        let g = &plane.geometry;
        let d = w.joint_steps();
        let lo = (
            ((g.alpha_range.min_deg - target.alpha) / d.0).ceil() as i32,
            ((g.beta_range.min_deg - target.beta) / d.1).ceil() as i32,
        );
        let hi = (
            ((g.alpha_range.max_deg - target.alpha) / d.0).floor() as i32,
            ((g.beta_range.max_deg - target.beta) / d.1).floor() as i32,
        );
        let (width, height) = (hi.0 - lo.0 + 1, hi.1 - lo.1 + 1);
        let standing: Vec<_> = plane
            .neighbours(i)
            .iter()
            .map(|&n| {
                let end = if n == partner {
                    partner_end
                } else {
                    w.paths[n].at(f64::INFINITY)
                };
                plane.capsule(n, end)
            })
            .collect();
        let fiducials: Vec<_> = plane
            .fiducials_near(i)
            .iter()
            .map(|&f| plane.fiducials[f].circle)
            .collect();
        let free = |c: Cell| {
            let a = JointAngles::new(
                target.alpha + f64::from(c.0) * d.0,
                target.beta + f64::from(c.1) * d.1,
            );
            let me = plane.capsule(i, a);
            standing.iter().all(|o| me.clearance(o) >= w.margin_mm)
                && fiducials
                    .iter()
                    .all(|f| me.clearance_to_circle(f) >= w.margin_mm)
        };
        let index = |c: Cell| ((c.1 - lo.1) * width + (c.0 - lo.0)) as usize;
        let mut steps = vec![u32::MAX; (width * height).max(0) as usize];
        let mut queue = std::collections::VecDeque::new();
        if lo.0 <= 0 && 0 <= hi.0 && lo.1 <= 0 && 0 <= hi.1 {
            steps[index((0, 0))] = 0;
            queue.push_back((0, 0));
        }
        while let Some(c) = queue.pop_front() {
            let n = steps[index(c)] + 1;
            for (sa, sb) in MOVES.into_iter().skip(1) {
                let next = (c.0 + sa, c.1 + sb);
                if next.0 < lo.0 || next.0 > hi.0 || next.1 < lo.1 || next.1 > hi.1 {
                    continue;
                }
                let k = index(next);
                if steps[k] == u32::MAX && free(next) {
                    steps[k] = n;
                    queue.push_back(next);
                }
            }
        }
        Self {
            lo,
            width,
            height,
            steps,
            step,
        }
    }

    /// The time to go from cell `c` (s).
    fn at(&self, c: Cell) -> f64 {
        let (x, y) = (c.0 - self.lo.0, c.1 - self.lo.1);
        // The time at full speed, for the cells the count does not reach.
        let full = time_to_go(c, self.step);
        if x < 0 || y < 0 || x >= self.width || y >= self.height {
            return full + UNREACHED_S;
        }
        match self.steps[(y * self.width + x) as usize] {
            u32::MAX => full + UNREACHED_S,
            n => f64::from(n) * self.step,
        }
    }
}

impl Entry for State {
    type Key = ([i16; 4], u32);
    fn key(&self) -> Self::Key {
        (self.cells, self.interval() as u32)
    }
    fn k(&self) -> u32 {
        u32::from(self.k)
    }
    fn checked(&self) -> bool {
        self.checked_to == CHECKED
    }
    fn parent(&self) -> Parent {
        let parent = self.link & (2 * OWN - 1);
        if parent & OWN == 0 {
            Parent::State(parent)
        } else {
            Parent::Own(parent & !OWN)
        }
    }
}

/// A robot's moves: to one of the eight cells around, or staying.
const MOVES: [(i32, i32); 9] = [
    (0, 0),
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
];

// The expansion takes the first move of each robot as staying.
const _: () = assert!(MOVES[0].0 == 0 && MOVES[0].1 == 0);

/// The steps in both lists of runs (each run first to last step),
/// appended to `out` in order.
fn intersect(a: &[(u32, u32)], b: &[(u32, u32)], out: &mut Vec<(u32, u32)>) {
    let first = out.len();
    for &(fa, la) in a {
        for &(fb, lb) in b {
            let (f, e) = (fa.max(fb), la.min(lb));
            if f <= e {
                out.push((f, e));
            }
        }
    }
    out[first..].sort_unstable();
}

/// Both robots' cells as a [`State`] holds them.
fn packed(((a, b), (c, e)): (Cell, Cell)) -> [i16; 4] {
    [a, b, c, e].map(|x| x as i16)
}

/// The pair's safe intervals by pair of cells, each worked out once: all
/// in one list, a pair of cells keeping where its own are (first and
/// how many). A search at its cap works out some 330,000 pairs of cells
/// (`hex:1000` seed 1, counted in a build that printed it), and a shared
/// slice for each held an allocation of its own besides its entry. With
/// the 16-byte [`State`] (24 bytes before), the peak heap of planning
/// `hex:1000` seeds 0 to 2 went from 90.15 to 59.49 MiB, the plans the
/// same (`csa bench --sizes 1000`). Keyed first by `l`'s cell, then by
/// `m`'s: many small maps grow one at a time where one map of some
/// 330,000 entries held its old and its doubled table at once while it
/// grew; the peak heap went from 108.52 to 97.38 MiB (`csa bench --sizes
/// 1000`), the plans of `hex:1000` seeds 0 to 2 byte for byte the same,
/// for 0.8 % more instructions (`hex:1000` seed 2, cachegrind).
#[derive(Default)]
struct PairRuns {
    at: FxHashMap<Cell, FxHashMap<Cell, (u32, u32)>>,
    runs: Vec<(u32, u32)>,
}

/// Whether robots `l` and `m`, each turning at a steady rate from the
/// first to the second of its `poses` over step k (of `step`, s), keep
/// `margin` (mm) from each other; `caps`: their capsules at the two ends.
fn between_clear(
    plane: &crate::focal_plane::FocalPlane,
    (l, m): (usize, usize),
    poses: [(JointAngles, JointAngles); 2],
    caps: ((Standing, Standing), (Standing, Standing)),
    (k, step): (u32, f64),
    margin: f64,
) -> bool {
    let g = &plane.geometry;
    let travel = |(a, b): (JointAngles, JointAngles)| {
        g.arm_travel_mm((b.alpha - a.alpha).abs(), (b.beta - a.beta).abs())
    };
    let moved_all = travel(poses[0]) + travel(poses[1]);
    let e0 = caps.0.0.clearance(&caps.1.0);
    let e1 = caps.0.1.clearance(&caps.1.1);
    let t0 = f64::from(k) * step;
    let at = |(a, b): (JointAngles, JointAngles), t: f64| {
        let s = ((t - t0) / step).clamp(0.0, 1.0);
        JointAngles::new(
            a.alpha + (b.alpha - a.alpha) * s,
            a.beta + (b.beta - a.beta) * s,
        )
    };
    let clearance = |t: f64| {
        plane
            .capsule(l, at(poses[0], t))
            .clearance(&plane.capsule(m, at(poses[1], t)))
    };
    let moved = |a: f64, b: f64| moved_all * (b - a) / step;
    proven_clear(
        (t0, e0),
        (t0 + step, e1),
        PAIR_PROOF_DEPTH,
        margin,
        &moved,
        &clearance,
    )
}

/// Both robots' paths through the states of `chain`
/// ([`Frontier::chain`]), waits included, after their own paths up to the
/// step `left` they left them at.
fn paths_to(
    robots: &[One; 2],
    (chain, left): (Vec<State>, u32),
    d: (f64, f64),
    step: f64,
) -> (RobotTrajectory, RobotTrajectory) {
    let leave = f64::from(left) * step;
    let path = |r: usize| {
        let one = &robots[r];
        let cell = |s: &State| if r == 0 { s.cells().0 } else { s.cells().1 };
        let mut corners = corners(chain.iter().map(|s| (s.k(), one.angles(cell(s), d))), step);
        // A robot that is in by the end stands there: its path ends when
        // it last moved.
        while corners.len() >= 2 && corners[corners.len() - 2].1 == corners[corners.len() - 1].1 {
            corners.pop();
        }
        joined(one.own, leave, &corners)
    };
    (path(0), path(1))
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::super::STEP_S;
    use super::*;
    use crate::focal_plane::{Configuration, FocalPlane};
    use crate::layout::Layout;
    use crate::robot::RobotGeometry;
    use crate::trajectory::{JointPath, Trajectory};
    use crate::verify::{VerifyOptions, verify};

    /// Robot `i` waits folded until `wait_s` (s), then goes straight to
    /// `target` at full speed.
    fn waiting(plane: &FocalPlane, i: usize, target: JointAngles, wait_s: f64) -> RobotTrajectory {
        let go = plane.geometry.move_time_s(JointAngles::FOLDED, target);
        let joint = |from: f64, to: f64| JointPath {
            points: vec![(0.0, from), (wait_s, from), (wait_s + go, to)],
        };
        RobotTrajectory {
            robot: plane.robots[i].id,
            alpha: joint(JointAngles::FOLDED.alpha, target.alpha),
            beta: joint(JointAngles::FOLDED.beta, target.beta),
        }
    }

    /// Two folded robots a pitch apart that wait 30 s before deploying,
    /// one towards the other: searched together they set off at once,
    /// each in about its time alone, and the plan verifies.
    #[test]
    fn two_robots_set_off_together() {
        let plane = FocalPlane::new(&Layout::hex(2, 22.4), RobotGeometry::paper_bench());
        let g = &plane.geometry;
        let d = plane.robots[1].base - plane.robots[0].base;
        let towards = d.y.atan2(d.x).to_degrees().rem_euclid(360.0);
        let targets = [
            JointAngles::new(towards, 320.0),
            JointAngles::new(towards, 90.0),
        ];
        let paths: Vec<RobotTrajectory> = (0..2)
            .map(|i| waiting(&plane, i, targets[i], 30.0))
            .collect();
        let speed: Vec<f64> = paths
            .iter()
            .map(|p| g.arm_travel_mm(p.alpha.max_speed_dps(), p.beta.max_speed_dps()))
            .collect();
        let others = Others {
            plane: &plane,
            paths: &paths,
            speed: &speed,
            margin_mm: 0.1,
            ghosts: &[0, 1],
            ghosts_seen_s: 0.0,
            waits: None,
            lattice_s: STEP_S,
        };
        let due = paths[0].end_s().min(paths[1].end_s());
        let (p0, p1) = pair_detour(&others, (0, 1), (targets[0], targets[1]), due).expect("a pair");
        // No pair of paths is in before the slower robot could be alone.
        let alone = |i: usize| g.move_time_s(JointAngles::FOLDED, targets[i]);
        let too_soon = alone(0).max(alone(1)) - STEP_S;
        assert!(pair_detour(&others, (0, 1), (targets[0], targets[1]), too_soon).is_none());
        for (i, p) in [&p0, &p1].into_iter().enumerate() {
            let alone = g.move_time_s(JointAngles::FOLDED, targets[i]);
            assert!(
                p.end_s() < alone + 3.0,
                "robot {i}: {} s, {alone} s alone",
                p.end_s()
            );
            assert_eq!(p.at(f64::INFINITY), targets[i]);
            assert!(p.alpha.max_speed_dps() <= g.alpha_speed_dps * (1.0 + 1e-9));
            assert!(p.beta.max_speed_dps() <= g.beta_speed_dps * (1.0 + 1e-9));
        }
        let start = Configuration {
            angles: vec![JointAngles::FOLDED; 2],
        };
        let report = verify(
            &plane,
            &start,
            &Trajectory {
                robots: vec![p0, p1],
            },
            &VerifyOptions::default(),
        );
        assert!(report.ok, "{:?}", report.violations);
    }

    #[test]
    fn runs_intersect_step_by_step() {
        let both = |a: &[(u32, u32)], b: &[(u32, u32)]| {
            let mut out = vec![(0, 0)];
            intersect(a, b, &mut out);
            assert_eq!(out[0], (0, 0), "what was there before stays");
            out[1..].to_vec()
        };
        assert_eq!(
            both(&[(0, 4), (8, u32::MAX)], &[(2, 10)]),
            [(2, 4), (8, 10)]
        );
        assert!(both(&[(0, 1)], &[(2, 3)]).is_empty());
        assert_eq!(both(&[(5, u32::MAX)], &[(3, u32::MAX)]), [(5, u32::MAX)]);
        assert_eq!(both(&[(6, 9)], &[(0, 2), (5, 7), (9, 9)]), [(6, 7), (9, 9)]);
    }
}
