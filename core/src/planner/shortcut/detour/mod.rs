//! Beyond the paper: **detours in space and time**. A straight finish
//! leaves a robot's path for a straight line to its target; where no such
//! line keeps clear, the robot may still get there sooner on a path that
//! waits, turns aside or follows a neighbour out of the way. This is a
//! best response: every other robot keeps its path, and robot i's fastest
//! path among them is searched for over (alpha, beta, time).
//!
//! The lattice: cells a full-speed step of [`Others::lattice_s`] apart in each joint,
//! anchored at the target; a move goes to one of the eight cells around in
//! one step, and the robot may leave its own path at any step into the
//! cell nearest it. The search is by safe intervals (SIPP, Phillips and
//! Likhachev 2011): a state is a cell and one of the runs of steps in
//! which the robot may stand there, reached as early as possible, so
//! waiting is implicit and the time axis does not multiply the states; A*
//! on the arrival, estimated by the time to the target at full speed and
//! no earlier than the target is free for good.
//!
//! Safety: a step keeps the margin from a neighbour where the clearances
//! at its two ends sum to at least twice the margin plus how far the two
//! capsules can move within it (the clearance stays at least half that
//! excess above the margin in between), and otherwise where conservative
//! advancement over the step says so. The caller checks the
//! path found again over the whole plan before taking it, and the plan is
//! verified anyway.
//!
//! Hand-written rather than a crate's search: the states and their safe
//! intervals are made lazily, and the core stays free of dependencies for
//! its Wasm build.

mod around;
mod no_pair;
mod pair;
mod queue;
mod waits;

use std::collections::BTreeMap;
use std::collections::btree_map::Entry as Slot;
use std::rc::Rc;

use rustc_hash::FxHashMap;

use crate::focal_plane::FocalPlane;
use crate::robot::JointAngles;
use crate::trajectory::{JointPath, RobotTrajectory};

use super::up_to;
use around::{Around, Standing};
pub(super) use pair::pair_detour;
use queue::{Pool, Queue};
pub(super) use waits::Waits;

/// The coarse lattice's time step (s): 6 degrees a step at 12 deg/s.
/// Measured on 100 bench scenarios against 0.25 s (`docs/algorithm.md`):
/// nearly the same coordination for less than half the planning time.
pub(in crate::planner::shortcut) const STEP_S: f64 = 0.5;

/// The fine lattice's time step (s), 3 degrees a step: a second
/// shortening's ([`super::shorten`]).
pub(in crate::planner::shortcut) const FINE_STEP_S: f64 = 0.25;

/// Time at full speed from a lattice cell (steps from the target in
/// alpha and beta) to the target (s), on a lattice of `step` (s): a
/// lattice step of either joint takes a step's time at full speed.
fn time_to_go(c: (i32, i32), step: f64) -> f64 {
    f64::from(c.0.abs().max(c.1.abs())) * step
}

/// The most states a search expands before it gives up: a guard (on 100
/// bench scenarios no search reached it: the plans are the same with a
/// limit of three million).
const MAX_EXPANSIONS: usize = 50_000;

/// What a search is run against: every other robot on its path.
pub(super) struct Others<'a> {
    pub plane: &'a FocalPlane,
    pub paths: &'a [RobotTrajectory],
    /// Each robot's top capsule-point speed on its path (mm/s).
    pub speed: &'a [f64],
    /// Clearance to keep (mm).
    pub margin_mm: f64,
    /// Robots the search does not see: neighbours that will be replanned
    /// around the path found ([`super::lead`]).
    pub ghosts: &'a [usize],
    /// Until when the ghosts are seen all the same, on their paths (s):
    /// 0 for not at all.
    pub ghosts_seen_s: f64,
    /// What the shortening's searches share ([`Waits`]); `None` for a
    /// search that works everything out itself.
    pub waits: Option<&'a Waits>,
    /// The lattice's time step (s): [`STEP_S`] or [`FINE_STEP_S`].
    pub lattice_s: f64,
}

impl Others<'_> {
    /// The lattice's joint steps (degrees, alpha and beta): how far each
    /// joint turns over one of its time steps at full speed.
    fn joint_steps(&self) -> (f64, f64) {
        let g = &self.plane.geometry;
        (
            g.alpha_speed_dps * self.lattice_s,
            g.beta_speed_dps * self.lattice_s,
        )
    }
}

/// A search state: a lattice cell (steps from the target in alpha and
/// beta), one of its safe intervals, and the earliest step the robot is
/// there in that interval.
///
/// A state is entered unchecked (`checked_to` is `Some(last)`): `k` is
/// then the first step the intervals allow, and the move from its parent
/// is checked only when it comes first in the open list, at `k` and on
/// to `last` until a step keeps clear (lazy edge evaluation). Most
/// states entered are never expanded, and checking each move on entry
/// was most of a search's time.
#[derive(Clone, Copy)]
struct State {
    cell: (i32, i32),
    interval: u32,
    k: u32,
    parent: Parent,
    checked_to: Option<u32>,
}

/// Robot i's capsule at a lattice cell, and the cell's safe intervals
/// (first and last step of each), shared: a cell is looked up for every
/// move into and out of it, and a shared slice is not copied each time
/// (no measurable change in time on 30 bench scenarios, same plans).
type Cell = (Standing, Rc<[(u32, u32)]>);

/// Where a state came from: another state, or the robot's own path, left
/// at a step.
#[derive(Clone, Copy)]
enum Parent {
    State(u32),
    Own(u32),
}

/// Where an open entry stands, least first: its estimated arrival (s);
/// among equals, the estimate before it was raised to when the target
/// is free (on that plateau the later steps first expanded intervals over
/// and over), then the later step (nearer the goal). Kept as integers
/// ordered as those are. Among the entries of one place the one entered
/// first comes first.
type Place = (u64, u64, u32);

/// The place of an entry at step `k`, estimated to arrive at `f` (s),
/// `raw` (s) before the estimate was raised.
fn place(f: f64, raw: f64, k: u32) -> Place {
    (total_order(f), total_order(raw), u32::MAX - k)
}

/// `x`'s bits as an integer ordered as [`f64::total_cmp`] orders them.
fn total_order(x: f64) -> u64 {
    let bits = x.to_bits();
    if bits >> 63 == 1 {
        !bits
    } else {
        bits | (1 << 63)
    }
}

/// Why a search found no detour.
#[derive(Debug, PartialEq)]
pub(super) enum NoDetour {
    /// There is none, and there will be none while robot i's path, its
    /// due time and the paths of the neighbours `by` stay as they are:
    /// every check against its other neighbours passed, so other paths of
    /// theirs could only take room away. The argument: each step or wait
    /// a search on their new paths takes, the search that failed checked
    /// and passed too (it expanded every state it reached, and checked the
    /// moves out of each from the earliest step on), so it reached
    /// everything the new one would.
    Barred { by: Vec<usize> },
    /// None found, and nothing proven: the search gave up
    /// ([`MAX_EXPANSIONS`]), or (in the shortener) what it found was not
    /// taken.
    Unproven,
}

/// Robot `i`'s fastest path to `target` through joint space and time,
/// everyone else on their paths, if it arrives before `due` (s): the path
/// and when it leaves the old one (s). A lattice of full-speed steps of
/// each joint (eight moves), searched by safe intervals; the robot may
/// leave its own path at any step before `leave_by` (s): its own path is
/// taken to keep clear until then.
pub(super) fn detour(
    w: &Others,
    i: usize,
    target: JointAngles,
    due: f64,
    leave_by: f64,
) -> Result<(RobotTrajectory, f64), NoDetour> {
    let g = &w.plane.geometry;
    let own = &w.paths[i];
    let step = w.lattice_s;
    let (da, db) = w.joint_steps();
    let horizon = (due / step).ceil() as u32 + 1;
    let around = Around::new(w, i, horizon);
    let steps = around.steps;
    let angles_of = |c: (i32, i32)| {
        JointAngles::new(
            target.alpha + f64::from(c.0) * da,
            target.beta + f64::from(c.1) * db,
        )
    };
    let in_range =
        |a: JointAngles| g.alpha_range.contains(a.alpha) && g.beta_range.contains(a.beta);
    let go = |c: (i32, i32)| time_to_go(c, step);
    let start = own.at(0.0);
    let mut cells: FxHashMap<(i32, i32), Cell> = FxHashMap::default();
    let mut cell_of = |c: (i32, i32)| -> Cell {
        cells
            .entry(c)
            .or_insert_with(|| around.cell(start, angles_of(c), (c == (0, 0), go(c)), due, horizon))
            .clone()
    };
    let barred = || NoDetour::Barred {
        by: around.barring(),
    };
    let free_from = match cell_of((0, 0)).1.last() {
        Some(&(f, l)) if l == steps => f,
        _ => return Err(barred()),
    };
    if f64::from(free_from) * step >= due {
        return Err(barred());
    }
    let mut frontier: Frontier<State> = Frontier::default();
    // The estimated arrival of being at `cell` at step `k` (s), and the
    // same before it is raised to when the target is free.
    let estimate = |k: u32, cell: (i32, i32)| {
        let raw = f64::from(k) * step + go(cell);
        (raw.max(f64::from(free_from) * step), raw)
    };
    // Whether `cell` reached at step `k` or later could still arrive in
    // time: the estimate grows with the step, so where it does not, no
    // state of the cell is pushed, and its safe intervals (most of a
    // search's time) are not worked out.
    let in_time = |k: u32, cell: (i32, i32)| estimate(k, cell).0 < due;
    let push = |frontier: &mut Frontier<State>, s: State| {
        let (f, raw) = estimate(s.k, s.cell);
        if f < due {
            frontier.push(s, f, raw);
        }
    };
    let own_end = own.end_s().min(due).min(leave_by);
    for k in 0..((own_end / step) as u32) {
        let from = own.at(f64::from(k) * step);
        let cell = (
            ((from.alpha - target.alpha) / da).round() as i32,
            ((from.beta - target.beta) / db).round() as i32,
        );
        let to = angles_of(cell);
        if !in_range(to) || !in_time(k + 1, cell) {
            continue;
        }
        let Some(interval) = cell_of(cell)
            .1
            .iter()
            .position(|&(f, l)| f <= k + 1 && k < l)
        else {
            continue;
        };
        if around.step_clear(from, to, k) {
            let s = State {
                cell,
                interval: interval as u32,
                k: k + 1,
                parent: Parent::Own(k),
                checked_to: None,
            };
            push(&mut frontier, s);
        }
    }
    let mut expanded = 0;
    while let Some(s) = frontier.pop() {
        if let (Some(last), Parent::State(p)) = (s.checked_to, s.parent) {
            let from = frontier.states[p as usize].cell;
            let (here, there) = (angles_of(from), angles_of(s.cell));
            let (here_c, there_c) = (cell_of(from).0, cell_of(s.cell).0);
            if let Some(k) = (s.k..=last)
                .find(|&k| around.step_clear_with((here, &here_c), (there, &there_c), k - 1))
            {
                let checked = State {
                    k,
                    checked_to: None,
                    ..s
                };
                push(&mut frontier, checked);
            }
            continue;
        }
        let state = frontier.expand(s);
        if s.cell == (0, 0) && cell_of(s.cell).1[s.interval as usize].1 == steps {
            return Ok(path_to(own, frontier.chain(state), &angles_of, step));
        }
        expanded += 1;
        if expanded > MAX_EXPANSIONS {
            return Err(NoDetour::Unproven);
        }
        let until = cell_of(s.cell).1[s.interval as usize].1;
        for sa in -1..=1 {
            for sb in -1..=1 {
                if sa == 0 && sb == 0 {
                    continue;
                }
                let cell = (s.cell.0 + sa, s.cell.1 + sb);
                if !in_range(angles_of(cell)) || !in_time(s.k + 1, cell) {
                    continue;
                }
                for (interval, &(first, last)) in cell_of(cell).1.iter().enumerate() {
                    let k0 = (s.k + 1).max(first);
                    let k1 = last.min(until + 1);
                    if k0 <= k1 {
                        let unchecked = State {
                            cell,
                            interval: interval as u32,
                            k: k0,
                            parent: Parent::State(state),
                            checked_to: Some(k1),
                        };
                        push(&mut frontier, unchecked);
                    }
                }
            }
        }
    }
    Err(barred())
}

/// A search state as its open list sees it: what it is kept by (a cell,
/// or a pair of cells, and an interval), its earliest step, whether the
/// move into it is checked yet, and where it came from.
trait Entry: Copy {
    type Key: Copy + Eq + std::hash::Hash;
    fn key(&self) -> Self::Key;
    fn k(&self) -> u32;
    fn checked(&self) -> bool;
    fn parent(&self) -> Parent;
}

impl Entry for State {
    type Key = ((i32, i32), u32);
    fn key(&self) -> Self::Key {
        (self.cell, self.interval)
    }
    fn k(&self) -> u32 {
        self.k
    }
    fn checked(&self) -> bool {
        self.checked_to.is_none()
    }
    fn parent(&self) -> Parent {
        self.parent
    }
}

/// The search's open list and its expanded states: each cell and
/// interval kept with its earliest step, and expanded once.
///
/// The open list is a queue per [`Place`], in the order of the places: a
/// search's estimates are whole steps, so a few places hold every entry
/// (at the cap of a pair search of the 1000-robot bench plan, seed 0,
/// 760,348 entries in 2,131 places), and an entry is taken or put in its
/// place at once, where a binary heap over them all sifted through its
/// depth at each pop (39 % of that plan's time, by `perf`). The queues
/// take their entries in blocks from one pool ([`queue`]). The entry
/// holds its state, so a state is kept only while it is open, or once it
/// is expanded ([`Frontier::expand`]): nearly every state entered is
/// unchecked and never expanded, and keeping them all was most of a pair
/// search's memory (6.1 million states kept for 200,000 expanded by that
/// search).
struct Frontier<S: Entry> {
    /// The states expanded, in order: what a state's parent points to.
    states: Vec<S>,
    /// The open entries by place, none empty.
    open: BTreeMap<Place, Queue<S>>,
    /// The blocks of entries the queues have given back ([`queue`]).
    pool: Pool<S>,
    /// By cell and interval: the earliest step a checked state reaches
    /// it, with [`CLOSED`] set once one is expanded. One map rather than
    /// a second set of the expanded: the peak heap of planning `hex:1000`
    /// seeds 0 to 2 went from 59.49 to 56.24 MiB, the plans the same
    /// (`csa bench --sizes 1000`).
    best: FxHashMap<S::Key, u32>,
}

/// The flag of [`Frontier::best`] for a cell and interval expanded.
const CLOSED: u32 = 1 << 31;

impl<S: Entry> Default for Frontier<S> {
    fn default() -> Self {
        Self {
            states: Vec::new(),
            open: BTreeMap::new(),
            pool: Pool::default(),
            best: FxHashMap::default(),
        }
    }
}

impl<S: Entry> Frontier<S> {
    /// Adds `s` with its estimate `f` and the estimate before it was
    /// raised to when the target is free (s), unless its cell and interval
    /// are already reached as early by a checked state, or expanded.
    fn push(&mut self, s: S, f: f64, raw: f64) {
        let key = s.key();
        let seen = self.best.get(&key).copied();
        // An entry of a cell and interval already expanded would only be
        // dropped when it comes first ([`Frontier::pop`]).
        if seen.is_none_or(|seen| seen & CLOSED == 0 && s.k() < seen) {
            if s.checked() {
                self.best.insert(key, s.k());
            }
            match self.open.entry(place(f, raw, s.k())) {
                Slot::Vacant(slot) => {
                    slot.insert(Queue::new(s, &mut self.pool));
                }
                Slot::Occupied(mut slot) => slot.get_mut().push(s, &mut self.pool),
            }
        }
    }

    /// The next state to check or expand: a checked state is expanded
    /// once per cell and interval, an unchecked one only while no checked
    /// state reaches them as early.
    fn pop(&mut self) -> Option<S> {
        while let Some(mut first) = self.open.first_entry() {
            let (s, empty) = first.get_mut().pop(&mut self.pool);
            if empty {
                first.remove();
            }
            let key = s.key();
            let seen = self.best.get(&key).copied().unwrap_or(!CLOSED);
            let (best, closed) = (seen & !CLOSED, seen & CLOSED != 0);
            let live = if s.checked() {
                let live = best >= s.k() && !closed;
                if live {
                    self.best.insert(key, seen | CLOSED);
                }
                live
            } else {
                best > s.k() && !closed
            };
            if live {
                return Some(s);
            }
        }
        None
    }

    /// Keeps checked state `s`, popped, as expanded: its index, for the
    /// states it leads to.
    fn expand(&mut self, s: S) -> u32 {
        self.states.push(s);
        (self.states.len() - 1) as u32
    }

    /// The expanded states from the first to the one at index `last`,
    /// and the step the first left the own path at.
    fn chain(&self, last: u32) -> (Vec<S>, u32) {
        let mut chain = vec![self.states[last as usize]];
        let left = loop {
            match chain[chain.len() - 1].parent() {
                Parent::State(p) => chain.push(self.states[p as usize]),
                Parent::Own(k) => break k,
            }
        };
        chain.reverse();
        (chain, left)
    }
}

/// The path through the states of `chain` ([`Frontier::chain`]), waits
/// included, after the old path up to where it was left (step `left`);
/// and when it was left (s).
fn path_to(
    own: &RobotTrajectory,
    (chain, left): (Vec<State>, u32),
    angles_of: &dyn Fn((i32, i32)) -> JointAngles,
    step: f64,
) -> (RobotTrajectory, f64) {
    let leave = f64::from(left) * step;
    let corners = corners(chain.iter().map(|s| (s.k, angles_of(s.cell))), step);
    (joined(own, leave, &corners), leave)
}

/// The corners of a path through states reached at steps `k` (of `step`,
/// s) with the robot at `angles` (s, angles): each state's arrival, and
/// the step before it where the robot waited in the cell before.
fn corners(states: impl Iterator<Item = (u32, JointAngles)>, step: f64) -> Vec<(f64, JointAngles)> {
    let mut corners = Vec::new();
    let mut prev: Option<(u32, JointAngles)> = None;
    for (k, angles) in states {
        if let Some((k0, at)) = prev
            && k > k0 + 1
        {
            corners.push((f64::from(k - 1) * step, at));
        }
        corners.push((f64::from(k) * step, angles));
        prev = Some((k, angles));
    }
    corners
}

/// Robot `own`'s path up to `leave` (s), then through `corners`.
fn joined(own: &RobotTrajectory, leave: f64, corners: &[(f64, JointAngles)]) -> RobotTrajectory {
    let joint = |old: &JointPath, of: fn(JointAngles) -> f64| {
        let mut points = up_to(old, leave);
        points.extend(corners.iter().map(|&(t, a)| (t, of(a))));
        JointPath {
            points: simplified(points),
        }
    };
    RobotTrajectory {
        robot: own.robot,
        alpha: joint(&own.alpha, |a| a.alpha),
        beta: joint(&own.beta, |a| a.beta),
    }
}

/// `points` without the ones on a straight line between their neighbours
/// (the lattice's runs of equal steps).
fn simplified(points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(points.len());
    for p in points {
        if out.len() >= 2 {
            let (t0, a0) = out[out.len() - 2];
            let (t1, a1) = out[out.len() - 1];
            let lhs = (a1 - a0) * (p.0 - t1);
            let rhs = (p.1 - a1) * (t1 - t0);
            if (lhs - rhs).abs() <= 1e-9 * (1.0 + lhs.abs().max(rhs.abs())) {
                out.pop();
            }
        }
        out.push(p);
    }
    out
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::*;
    use crate::focal_plane::Configuration;
    use crate::layout::Layout;
    use crate::planner::shortcut::MIN_STEP_MM;
    use crate::robot::RobotGeometry;
    use crate::trajectory::Trajectory;
    use crate::verify::{VerifyOptions, verify};

    const MARGIN_MM: f64 = 0.1;

    fn joint(points: &[(f64, f64)]) -> JointPath {
        JointPath {
            points: points.to_vec(),
        }
    }

    /// Two robots a pitch apart. Robot 1 reaches over robot 0's target and
    /// turns away at 2 deg/s for 45 s; robot 0, folded, waits for it to
    /// finish and then deploys (56.7 s): the plane, the paths, robot 0's
    /// target and the robots' speeds (mm/s).
    fn turning_away() -> (FocalPlane, Vec<RobotTrajectory>, JointAngles, Vec<f64>) {
        let plane = FocalPlane::new(&Layout::hex(2, 22.4), RobotGeometry::paper_bench());
        let g = &plane.geometry;
        let d = plane.robots[1].base - plane.robots[0].base;
        let towards = d.y.atan2(d.x).to_degrees().rem_euclid(360.0);
        let start0 = JointAngles::FOLDED;
        let target = JointAngles::new(towards, 320.0);
        let out1 = JointAngles::new((towards + 180.0).rem_euclid(360.0), 90.0);
        let away1 = JointAngles::new(out1.alpha + 90.0, out1.beta);
        let robot1 = RobotTrajectory {
            robot: plane.robots[1].id,
            alpha: joint(&[(0.0, out1.alpha), (45.0, away1.alpha)]),
            beta: joint(&[(0.0, out1.beta)]),
        };
        let go = g.move_time_s(start0, target);
        let robot0 = RobotTrajectory {
            robot: plane.robots[0].id,
            alpha: joint(&[
                (0.0, start0.alpha),
                (45.0, start0.alpha),
                (45.0 + go, target.alpha),
            ]),
            beta: joint(&[
                (0.0, start0.beta),
                (45.0, start0.beta),
                (45.0 + go, target.beta),
            ]),
        };
        let paths = vec![robot0, robot1];
        let speed: Vec<f64> = paths
            .iter()
            .map(|p| g.arm_travel_mm(p.alpha.max_speed_dps(), p.beta.max_speed_dps()))
            .collect();
        (plane, paths, target, speed)
    }

    /// The detour starts robot 0 of [`turning_away`] on its way while
    /// robot 1 is still turning: it arrives earlier, never before its
    /// target is clear of robot 1, and the plan verifies.
    #[test]
    fn a_robot_follows_a_neighbour_out_of_the_way() {
        let (plane, paths, target, speed) = turning_away();
        let g = &plane.geometry;
        let (start0, out1) = (paths[0].at(0.0), paths[1].at(0.0));
        let others = Others {
            plane: &plane,
            paths: &paths,
            speed: &speed,
            margin_mm: MARGIN_MM,
            ghosts: &[],
            ghosts_seen_s: 0.0,
            waits: None,
            lattice_s: STEP_S,
        };
        let due = paths[0].end_s();
        let start = Configuration {
            angles: vec![start0, out1],
        };
        let verified = |robots: Vec<RobotTrajectory>| {
            let report = verify(
                &plane,
                &start,
                &Trajectory { robots },
                &VerifyOptions::default(),
            );
            assert!(report.ok, "{:?}", report.violations);
            report.min_clearance_mm
        };
        verified(paths.clone());
        let (path, leave) = detour(&others, 0, target, due, f64::INFINITY).expect("a detour");
        let arrival = path.end_s();
        // When robot 1 has cleared robot 0's target for good.
        let on_target = plane.capsule(0, target);
        let clear_s = (0..=4500)
            .rev()
            .map(|k| f64::from(k) * 0.01)
            .find(|&t| plane.capsule(1, paths[1].at(t)).clearance(&on_target) < MARGIN_MM)
            .unwrap_or(0.0);
        println!("arrival {arrival} (was {due}), leaves at {leave}, target clear from {clear_s}");
        assert!(arrival < due - 5.0, "{arrival} s against {due} s");
        assert!(arrival >= clear_s, "{arrival} s, clear from {clear_s} s");
        assert_eq!(path.at(f64::INFINITY), target);
        assert!(path.alpha.max_speed_dps() <= g.alpha_speed_dps * (1.0 + 1e-9));
        assert!(path.beta.max_speed_dps() <= g.beta_speed_dps * (1.0 + 1e-9));
        // Told to leave its path by 1 s, it does, and still comes sooner.
        let (early, left) = detour(&others, 0, target, due, 1.0).expect("a detour leaving by 1 s");
        assert!(left < 1.0, "left at {left} s");
        assert!(early.end_s() < due - 5.0, "{} s", early.end_s());
        verified(vec![early, paths[1].clone()]);
        let min_clearance = verified(vec![path, paths[1].clone()]);
        assert!(
            min_clearance >= MARGIN_MM - MIN_STEP_MM,
            "{min_clearance} mm"
        );
    }

    /// A ghost seen for a while ([`Others::ghosts_seen_s`]) is kept clear
    /// of for that while: blind to robot 1, robot 0 of [`turning_away`]
    /// goes straight to its target under it; seeing it for its first 20 s,
    /// it keeps the margin from it until then, and arrives no sooner.
    #[test]
    fn a_ghost_is_kept_clear_of_while_it_is_seen() {
        let (plane, paths, target, speed) = turning_away();
        let due = paths[0].end_s();
        let seeing = |seen_s: f64| {
            let others = Others {
                plane: &plane,
                paths: &paths,
                speed: &speed,
                margin_mm: MARGIN_MM,
                ghosts: &[1],
                ghosts_seen_s: seen_s,
                waits: None,
                lattice_s: STEP_S,
            };
            detour(&others, 0, target, due, f64::INFINITY)
                .expect("a detour")
                .0
        };
        let closest = |path: &RobotTrajectory, until_s: f64| {
            (0..=(until_s * 100.0) as u32)
                .map(|k| {
                    let t = f64::from(k) * 0.01;
                    plane
                        .capsule(0, path.at(t))
                        .clearance(&plane.capsule(1, paths[1].at(t)))
                })
                .fold(f64::INFINITY, f64::min)
        };
        let (blind, seen) = (seeing(0.0), seeing(20.0));
        // Straight on the lattice of full-speed steps, a step or two over.
        let straight = plane.geometry.move_time_s(paths[0].at(0.0), target);
        assert!(
            blind.end_s() <= straight + 2.0 * STEP_S,
            "{} s",
            blind.end_s()
        );
        assert!(closest(&blind, 20.0) < 0.0, "{} mm", closest(&blind, 20.0));
        assert!(
            closest(&seen, 20.0) >= MARGIN_MM - MIN_STEP_MM,
            "{} mm",
            closest(&seen, 20.0)
        );
        assert!(seen.end_s() >= blind.end_s());
    }

    /// The open list's places order as [`f64::total_cmp`] and the
    /// entries' fields do.
    #[test]
    fn open_entries_order_as_their_fields() {
        let xs = [-3.5, -0.0, 0.0, 1e-300, 0.25, 12.0, 40.5, f64::INFINITY];
        for a in xs {
            for b in xs {
                assert_eq!(
                    total_order(a).cmp(&total_order(b)),
                    a.total_cmp(&b),
                    "{a} {b}"
                );
            }
        }
        // Least estimate first, then least raw estimate, later step, first entered.
        let mut frontier: Frontier<State> = Frontier::default();
        let entries = [
            (3.0, 1.0, 2),
            (2.0, 2.0, 1),
            (2.0, 1.0, 1),
            (2.0, 1.0, 4),
            (2.0, 1.0, 4),
        ];
        for (n, (f, raw, k)) in entries.into_iter().enumerate() {
            let s = State {
                cell: (n as i32, 0),
                interval: 0,
                k,
                parent: Parent::Own(0),
                checked_to: None,
            };
            frontier.push(s, f, raw);
        }
        let popped: Vec<i32> = std::iter::from_fn(|| frontier.pop().map(|s| s.cell.0)).collect();
        assert_eq!(popped, [3, 4, 2, 1, 0]);
    }

    /// Searches sharing what they worked out ([`Waits`]) find what each
    /// finds alone: robot 0 of [`turning_away`] seeing robot 1 all along,
    /// for a while, blind to it, and for a while again (a search seeing a
    /// neighbour for less must not take what one seeing it for longer
    /// kept); due when it is now, too soon to make (robot 1 bars it), and
    /// later.
    #[test]
    fn searches_sharing_waits_find_what_each_finds_alone() {
        let (plane, paths, target, speed) = turning_away();
        let waits = Waits::default();
        let search = |due: f64, seen_s: f64, waits: Option<&Waits>| {
            let others = Others {
                plane: &plane,
                paths: &paths,
                speed: &speed,
                margin_mm: MARGIN_MM,
                ghosts: if seen_s.is_finite() { &[1] } else { &[] },
                ghosts_seen_s: if seen_s.is_finite() { seen_s } else { 0.0 },
                waits,
                lattice_s: STEP_S,
            };
            detour(&others, 0, target, due, f64::INFINITY)
        };
        let (mut found, mut barred) = (0, 0);
        // The second due time looks at fewer steps than the first, the
        // third at more ([`Waits::barred`]).
        for due in [paths[0].end_s(), 20.0, paths[0].end_s() + 5.0] {
            for seen_s in [f64::INFINITY, 20.0, 10.0, 0.0, 10.0, 20.0] {
                let alone = search(due, seen_s, None);
                let shared = search(due, seen_s, Some(&waits));
                match (alone, shared) {
                    (Ok((a, la)), Ok((s, ls))) => {
                        assert!(a == s && la == ls, "due {due} s, seen {seen_s} s");
                        found += 1;
                    }
                    (Err(a), Err(s)) => {
                        assert_eq!(a, s, "due {due} s, seen {seen_s} s");
                        barred += usize::from(a == NoDetour::Barred { by: vec![1] });
                    }
                    _ => panic!("due {due} s, seen {seen_s} s: one found a detour, one not"),
                }
            }
        }
        println!("{found} found, {barred} barred by robot 1");
        assert!(found > 0 && barred > 0, "{found} found, {barred} barred");
        assert!(waits.len() > 0);
    }

    /// The same on bench plans, as a lead searches: the latest robots,
    /// each blind to one neighbour or seeing it for a while, around the
    /// plan's paths and around the same paths with that neighbour
    /// setting off a second later, all sharing one table per scenario.
    #[test]
    fn searches_sharing_waits_find_what_each_finds_alone_on_the_bench() {
        use crate::assignment::{AssignmentOptions, assign};
        use crate::planner::{CapfParams, Coordination, plan};
        use crate::{Scenario, ScenarioSpec};
        let plane = FocalPlane::bench19();
        let g = &plane.geometry;
        let (mut found, mut none) = (0, 0);
        for seed in 0..2 {
            let s = Scenario::generate(&plane, &ScenarioSpec::uniform(&plane, seed)).unwrap();
            let a = assign(&plane, &s.start, &s.targets, &AssignmentOptions::default()).unwrap();
            let targets = a.final_configuration();
            let made = plan(
                &plane,
                &s.start,
                &targets,
                Coordination::Direct,
                &CapfParams::default(),
            )
            .unwrap();
            let paths = made.trajectory.robots;
            let speed_of = |paths: &[RobotTrajectory]| -> Vec<f64> {
                paths
                    .iter()
                    .map(|p| g.arm_travel_mm(p.alpha.max_speed_dps(), p.beta.max_speed_dps()))
                    .collect()
            };
            let mut latest: Vec<usize> = (0..plane.len()).collect();
            latest.sort_by(|&x, &y| paths[y].end_s().total_cmp(&paths[x].end_s()));
            let waits = Waits::default();
            for &i in &latest[..3] {
                let due = paths[i].end_s();
                for &j in plane.neighbours(i) {
                    let mut later = paths.clone();
                    let delay = |p: &JointPath| JointPath {
                        points: std::iter::once(p.points[0])
                            .chain(p.points.iter().map(|&(t, x)| (t + 1.0, x)))
                            .collect(),
                    };
                    later[j].alpha = delay(&paths[j].alpha);
                    later[j].beta = delay(&paths[j].beta);
                    for (paths, seen_s) in [(&paths, 0.0), (&later, 3.0), (&paths, 3.0)] {
                        let speed = speed_of(paths);
                        let search = |waits: Option<&Waits>| {
                            let others = Others {
                                plane: &plane,
                                paths,
                                speed: &speed,
                                margin_mm: MARGIN_MM,
                                ghosts: &[j],
                                ghosts_seen_s: seen_s,
                                waits,
                                lattice_s: STEP_S,
                            };
                            detour(&others, i, targets.angles[i], due, f64::INFINITY)
                        };
                        match (search(None), search(Some(&waits))) {
                            (Ok(alone), Ok(shared)) => {
                                assert!(alone == shared, "seed {seed} robots {i}, {j}");
                                found += 1;
                            }
                            (Err(alone), Err(shared)) => {
                                assert_eq!(alone, shared, "seed {seed} robots {i}, {j}");
                                none += 1;
                            }
                            _ => panic!("seed {seed} robots {i}, {j}: found by one only"),
                        }
                    }
                }
            }
        }
        println!("{found} found, {none} none");
        assert!(found > 0 && none > 0, "{found} found, {none} none");
    }

    /// With a neighbour standing over its target for good, there is no
    /// detour to take.
    #[test]
    fn no_detour_onto_a_target_that_never_clears() {
        let plane = FocalPlane::new(&Layout::hex(2, 22.4), RobotGeometry::paper_bench());
        let g = &plane.geometry;
        let target = JointAngles::new(0.0, 320.0);
        let over = JointAngles::new(180.0, 90.0);
        assert!(plane.capsule(0, target).clearance(&plane.capsule(1, over)) < 0.0);
        let paths = vec![
            RobotTrajectory {
                robot: plane.robots[0].id,
                alpha: joint(&[(0.0, 0.0)]),
                beta: joint(&[(0.0, 180.0)]),
            },
            RobotTrajectory {
                robot: plane.robots[1].id,
                alpha: joint(&[(0.0, over.alpha)]),
                beta: joint(&[(0.0, over.beta)]),
            },
        ];
        let speed = vec![g.arm_travel_mm(12.0, 12.0); 2];
        let others = Others {
            plane: &plane,
            paths: &paths,
            speed: &speed,
            margin_mm: MARGIN_MM,
            ghosts: &[],
            ghosts_seen_s: 0.0,
            waits: None,
            lattice_s: STEP_S,
        };
        // Robot 1 is what bars it, and so it stays while robot 1 stays.
        match detour(&others, 0, target, 60.0, f64::INFINITY) {
            Err(no) => assert_eq!(no, NoDetour::Barred { by: vec![1] }),
            Ok((path, _)) => panic!("a detour arriving at {} s", path.end_s()),
        }
    }
}
