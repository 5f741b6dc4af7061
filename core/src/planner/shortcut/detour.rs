//! Beyond the paper: **detours in space and time**. A straight finish
//! leaves a robot's path for a straight line to its target; where no such
//! line keeps clear, the robot may still get there sooner on a path that
//! waits, turns aside or follows a neighbour out of the way. This is a
//! best response: every other robot keeps its path, and robot i's fastest
//! path among them is searched for over (alpha, beta, time).
//!
//! The lattice: cells a full-speed step of [`STEP_S`] apart in each joint,
//! anchored at the target; a move goes to one of the eight cells around in
//! one step, and the robot may leave its own path at any step into the
//! cell nearest it. The search is by safe intervals (SIPP, Phillips and
//! Likhachev 2011): a state is a cell and one of the runs of steps in
//! which the robot may stand there, reached as early as possible, so
//! waiting is implicit and the time axis does not multiply the states; A*
//! on the arrival, estimated by the time to the target at full speed and
//! no earlier than the target is free for good.
//!
//! Safety: a step keeps the margin from a neighbour where both ends keep
//! it plus half a step of both robots' top capsule-point speeds (the
//! clearance can lose no more in between), and otherwise where
//! conservative advancement over the step says so. The caller checks the
//! path found again over the whole plan before taking it, and the plan is
//! verified anyway.
//!
//! Hand-written rather than a crate's search: the states and their safe
//! intervals are made lazily, and the core stays free of dependencies for
//! its Wasm build.

use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap, HashSet};

use glam::DVec2;

use crate::collision::{Capsule, Circle};
use crate::focal_plane::FocalPlane;
use crate::planner::sampling::{Mover, keeps_margin};
use crate::robot::JointAngles;
use crate::trajectory::{JointPath, RobotTrajectory};

use super::{MIN_STEP_MM, up_to};

/// The lattice's time step (s): 6 degrees a step at 12 deg/s. Measured on
/// 100 bench scenarios against 0.25 s (`docs/algorithm.md`): nearly the
/// same coordination for less than half the planning time.
const STEP_S: f64 = 0.5;

/// The most states a search expands before it gives up (a guard: the
/// bench's searches expand a few thousand).
const MAX_EXPANSIONS: usize = 50_000;

/// What a search is run against: every other robot on its path.
pub(super) struct Others<'a> {
    pub plane: &'a FocalPlane,
    pub paths: &'a [RobotTrajectory],
    /// Each robot's top capsule-point speed on its path (mm/s).
    pub speed: &'a [f64],
    /// Clearance to keep (mm).
    pub margin_mm: f64,
}

/// A search state: a lattice cell (steps from the target in alpha and
/// beta), one of its safe intervals, and the earliest step the robot is
/// there in that interval.
#[derive(Clone, Copy)]
struct State {
    cell: (i32, i32),
    interval: usize,
    k: u32,
    parent: Parent,
}

/// Where a state came from: another state, or the robot's own path, left
/// at a step.
#[derive(Clone, Copy)]
enum Parent {
    State(u32),
    Own(u32),
}

/// An open entry: its estimated arrival (s), then the later step first
/// (nearer the goal among equals).
#[derive(PartialEq)]
struct Open {
    f: f64,
    /// The estimate before it is raised to when the target is free (s).
    raw: f64,
    k: u32,
    state: u32,
}

impl Eq for Open {}

impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .f
            .total_cmp(&self.f)
            .then(other.raw.total_cmp(&self.raw))
            .then(self.k.cmp(&other.k))
            .then(other.state.cmp(&self.state))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// A neighbour's capsule at a step, with its axis' midpoint and half
/// length for a quick bound: two capsules whose midpoints are farther
/// apart than the half lengths and radii keep at least the difference.
#[derive(Clone, Copy)]
struct Standing {
    capsule: Capsule,
    mid: DVec2,
    reach: f64,
}

impl Standing {
    fn of(capsule: Capsule) -> Self {
        let s = capsule.segment;
        Self {
            capsule,
            mid: (s.a + s.b) / 2.0,
            reach: s.a.distance(s.b) / 2.0 + capsule.radius_mm,
        }
    }

    /// A lower bound of the clearance to `other` (mm), from the midpoints.
    fn bound(&self, other: &Standing) -> f64 {
        self.mid.distance(other.mid) - self.reach - other.reach
    }

    /// Whether the clearance to `other` is at least `keep` (mm).
    fn keeps(&self, other: &Standing, keep: f64) -> bool {
        self.bound(other) >= keep || self.capsule.clearance(&other.capsule) >= keep
    }
}

/// Robot i's surroundings over time: its neighbours as they stand at each
/// step, and what a step of robot i must keep from them.
struct Around<'a> {
    w: &'a Others<'a>,
    i: usize,
    nbrs: &'a [usize],
    /// Neighbour j at step k: `stand[k * nbrs.len() + j]`.
    stand: Vec<Standing>,
    /// The last step: every neighbour stands for good from there on.
    steps: u32,
    moving_until: Vec<f64>,
    fiducials: Vec<Circle>,
    /// Robot i's top capsule-point speed (mm/s).
    v_i: f64,
    /// Neighbour j's capsule-point travel over step k (mm):
    /// `travel[k * nbrs.len() + j]`.
    travel: Vec<f64>,
    /// Per neighbour, per block of [`BLOCK`] steps (the steps of the
    /// block and the next one): a disc holding its capsule throughout,
    /// as centre and radius (mm).
    blocks: Vec<Vec<(DVec2, f64)>>,
}

/// Steps per block of [`Around::blocks`].
const BLOCK: u32 = 4;

impl<'a> Around<'a> {
    fn new(w: &'a Others<'a>, i: usize, horizon: u32) -> Self {
        let plane = w.plane;
        let g = &plane.geometry;
        let nbrs = plane.neighbours(i);
        let moving_until: Vec<f64> = nbrs.iter().map(|&n| w.paths[n].end_s()).collect();
        let last_end = moving_until.iter().copied().fold(0.0, f64::max);
        let steps = ((last_end / STEP_S).ceil() as u32).max(horizon) + 1;
        let stand: Vec<Standing> = (0..=steps)
            .flat_map(|k| {
                let t = f64::from(k) * STEP_S;
                nbrs.iter()
                    .map(move |&n| Standing::of(plane.capsule(n, w.paths[n].at(t))))
            })
            .collect();
        let blocks = (0..nbrs.len())
            .map(|j| {
                (0..steps.div_ceil(BLOCK))
                    .map(|b| {
                        let ks = (b * BLOCK)..=((b + 1) * BLOCK).min(steps);
                        let of = |k: u32| &stand[k as usize * nbrs.len() + j];
                        let (lo, hi) = ks.clone().fold(
                            (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
                            |(lo, hi), k| (lo.min(of(k).mid), hi.max(of(k).mid)),
                        );
                        let centre = (lo + hi) / 2.0;
                        let radius = ks
                            .map(|k| of(k).mid.distance(centre) + of(k).reach)
                            .fold(0.0, f64::max);
                        (centre, radius)
                    })
                    .collect()
            })
            .collect();
        let turned: Vec<[Vec<f64>; 2]> = nbrs
            .iter()
            .map(|&n| {
                let p = &w.paths[n];
                [
                    turned_per_step(&p.alpha, steps),
                    turned_per_step(&p.beta, steps),
                ]
            })
            .collect();
        let travel = (0..steps as usize)
            .flat_map(|k| turned.iter().map(move |[a, b]| g.arm_travel_mm(a[k], b[k])))
            .collect();
        Self {
            travel,
            blocks,
            w,
            i,
            nbrs,
            stand,
            steps,
            moving_until,
            fiducials: plane
                .fiducials_near(i)
                .iter()
                .map(|&f| plane.fiducials[f].circle)
                .collect(),
            v_i: g.arm_travel_mm(g.alpha_speed_dps, g.beta_speed_dps),
        }
    }

    fn at(&self, k: u32) -> &[Standing] {
        let k = k.min(self.steps) as usize;
        &self.stand[k * self.nbrs.len()..(k + 1) * self.nbrs.len()]
    }

    /// Robot i's capsule at `a`.
    fn capsule(&self, a: JointAngles) -> Standing {
        Standing::of(self.w.plane.capsule(self.i, a))
    }

    /// Whether the step from `from` at step k to `to` at step k + 1 keeps
    /// the margin (see [`Around::pair_clear`]).
    fn step_clear(&self, from: JointAngles, to: JointAngles, k: u32) -> bool {
        self.step_clear_with((from, &self.capsule(from)), (to, &self.capsule(to)), k)
    }

    /// [`Around::step_clear`] with robot i's capsules at both ends.
    fn step_clear_with(
        &self,
        from: (JointAngles, &Standing),
        to: (JointAngles, &Standing),
        k: u32,
    ) -> bool {
        let v_me = if from.0 != to.0 { self.v_i } else { 0.0 };
        let keep = self.w.margin_mm + v_me * STEP_S / 2.0;
        self.fiducials.iter().all(|f| {
            from.1.capsule.clearance_to_circle(f) >= keep
                && to.1.capsule.clearance_to_circle(f) >= keep
        }) && (0..self.nbrs.len()).all(|j| self.pair_clear(from, to, k, j))
    }

    /// Whether the step keeps the margin from neighbour j: where both ends
    /// keep it plus the half-step of motion (the clearance can lose no more
    /// in between), from the ends alone, else by conservative advancement
    /// over the step.
    fn pair_clear(
        &self,
        (from, c0): (JointAngles, &Standing),
        (to, c1): (JointAngles, &Standing),
        k: u32,
        j: usize,
    ) -> bool {
        let (w, plane, i) = (self.w, self.w.plane, self.i);
        let n = self.nbrs[j];
        let moving = from != to;
        let v_me = if moving { self.v_i } else { 0.0 };
        let t0 = f64::from(k) * STEP_S;
        let t1 = t0 + STEP_S;
        // Over the step each capsule point moves at most `moved` (mm) in
        // all, so the clearance stays at least (c0 + c1 - moved) / 2.
        let g = &plane.geometry;
        let mine = g.arm_travel_mm((to.alpha - from.alpha).abs(), (to.beta - from.beta).abs());
        let need = 2.0 * w.margin_mm + mine + self.travel[k as usize * self.nbrs.len() + j];
        let (n0, n1) = (&self.at(k)[j], &self.at(k + 1)[j]);
        if c0.bound(n0) + c1.bound(n1) >= need {
            return true;
        }
        let (e0, e1) = (
            c0.capsule.clearance(&n0.capsule),
            c1.capsule.clearance(&n1.capsule),
        );
        if e0.min(e1) < w.margin_mm {
            return false;
        }
        if e0 + e1 >= need {
            return true;
        }
        let me = Mover {
            end_s: if moving { t1 } else { t0 },
            speed_mm_s: v_me,
        };
        let them = Mover {
            end_s: self.moving_until[j].min(t1),
            speed_mm_s: w.speed[n],
        };
        keeps_margin(t0, me, them, w.margin_mm, MIN_STEP_MM, |t| {
            let s = ((t - t0) / STEP_S).clamp(0.0, 1.0);
            let a = JointAngles::new(
                from.alpha + (to.alpha - from.alpha) * s,
                from.beta + (to.beta - from.beta) * s,
            );
            plane
                .capsule(i, a)
                .clearance(&plane.capsule(n, w.paths[n].at(t.min(t1))))
        })
    }

    /// The safe intervals [first, last] (steps) of standing at `a` from
    /// step `from` to step `last`: the runs of steps it may be waited in. A
    /// neighbour is checked step by step only in the blocks of steps where
    /// its bounding disc comes near enough.
    fn intervals(&self, a: JointAngles, c: &Standing, from: u32, last: u32) -> Vec<(u32, u32)> {
        let mut ok: Vec<bool> = (0..last).map(|k| k >= from).collect();
        for j in 0..self.nbrs.len() {
            let v_n = self.w.speed[self.nbrs[j]];
            let keep = self.w.margin_mm + v_n * STEP_S / 2.0;
            for (b, &(centre, radius)) in self.blocks[j].iter().enumerate() {
                let first = b as u32 * BLOCK;
                if first >= last {
                    break;
                }
                if first + BLOCK <= from {
                    continue;
                }
                if c.mid.distance(centre) - c.reach - radius >= keep {
                    continue;
                }
                // A wait over step k keeps the margin where the capsule
                // keeps `keep` at both ends (each end checked once).
                let mut end_ok = c.keeps(&self.at(first)[j], keep);
                for k in first..(first + BLOCK).min(last) {
                    let next_ok = c.keeps(&self.at(k + 1)[j], keep);
                    if ok[k as usize]
                        && !(end_ok && next_ok)
                        && !self.pair_clear((a, c), (a, c), k, j)
                    {
                        ok[k as usize] = false;
                    }
                    end_ok = next_ok;
                }
            }
        }
        let fiducials_ok = self
            .fiducials
            .iter()
            .all(|f| c.capsule.clearance_to_circle(f) >= self.w.margin_mm);
        let mut out = Vec::new();
        let mut from = None;
        for k in 0..last {
            match (from, fiducials_ok && ok[k as usize]) {
                (None, true) => from = Some(k),
                (Some(f), false) => {
                    out.push((f, k));
                    from = None;
                }
                _ => {}
            }
        }
        if let Some(f) = from {
            out.push((f, last));
        }
        out
    }
}

/// Robot `i`'s fastest path to `target` through joint space and time,
/// everyone else on their paths, if it arrives before `due` (s): the path
/// and when it leaves the old one (s). A lattice of full-speed steps of
/// each joint (eight moves), searched by safe intervals; the robot may
/// leave its own path at any step.
pub(super) fn detour(
    w: &Others,
    i: usize,
    target: JointAngles,
    due: f64,
) -> Option<(RobotTrajectory, f64)> {
    let g = &w.plane.geometry;
    let own = &w.paths[i];
    let (va, vb) = (g.alpha_speed_dps, g.beta_speed_dps);
    let (da, db) = (va * STEP_S, vb * STEP_S);
    let horizon = (due / STEP_S).ceil() as u32 + 1;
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
    // Time at full speed between two poses (s); from a cell to the target.
    let go_between = |a: JointAngles, b: JointAngles| {
        ((a.alpha - b.alpha).abs() / va).max((a.beta - b.beta).abs() / vb)
    };
    let go = |c: (i32, i32)| (f64::from(c.0.abs()) * da / va).max(f64::from(c.1.abs()) * db / vb);
    let start = own.at(0.0);
    let mut intervals: HashMap<(i32, i32), Vec<(u32, u32)>> = HashMap::new();
    let mut intervals_of = |c: (i32, i32)| -> Vec<(u32, u32)> {
        intervals
            .entry(c)
            .or_insert_with(|| {
                // Only the steps it could be reached in from the start at
                // full speed, and could still arrive from before `due`.
                let a = angles_of(c);
                let from = (go_between(start, a) / STEP_S - 1e-9).floor().max(0.0) as u32;
                let last = if c == (0, 0) {
                    steps
                } else {
                    horizon.min(((due - go(c)) / STEP_S).ceil().max(0.0) as u32 + 1)
                };
                around.intervals(a, &around.capsule(a), from, last)
            })
            .clone()
    };
    let free_from = match intervals_of((0, 0)).last() {
        Some(&(f, l)) if l == steps => f,
        _ => return None,
    };
    if f64::from(free_from) * STEP_S >= due {
        return None;
    }
    let mut frontier = Frontier::default();
    let estimate = |s: &State| {
        let raw = f64::from(s.k) * STEP_S + go(s.cell);
        (raw.max(f64::from(free_from) * STEP_S), raw)
    };
    let push = |frontier: &mut Frontier, cell, interval, k, parent| {
        let s = State {
            cell,
            interval,
            k,
            parent,
        };
        let (f, raw) = estimate(&s);
        if f < due {
            frontier.push(s, f, raw);
        }
    };
    let own_end = own.end_s().min(due);
    for k in 0..((own_end / STEP_S) as u32) {
        let from = own.at(f64::from(k) * STEP_S);
        let cell = (
            ((from.alpha - target.alpha) / da).round() as i32,
            ((from.beta - target.beta) / db).round() as i32,
        );
        let to = angles_of(cell);
        if !in_range(to) {
            continue;
        }
        let Some(interval) = intervals_of(cell)
            .iter()
            .position(|&(f, l)| f <= k + 1 && k < l)
        else {
            continue;
        };
        if around.step_clear(from, to, k) {
            push(&mut frontier, cell, interval, k + 1, Parent::Own(k));
        }
    }
    let mut expanded = 0;
    while let Some((state, s)) = frontier.pop() {
        if s.cell == (0, 0) && intervals_of(s.cell)[s.interval].1 == steps {
            return Some(path_to(own, &frontier.states, state, &angles_of));
        }
        expanded += 1;
        if expanded > MAX_EXPANSIONS {
            return None;
        }
        let here = angles_of(s.cell);
        let here_c = around.capsule(here);
        let until = intervals_of(s.cell)[s.interval].1;
        for sa in -1..=1 {
            for sb in -1..=1 {
                if sa == 0 && sb == 0 {
                    continue;
                }
                let cell = (s.cell.0 + sa, s.cell.1 + sb);
                let there = angles_of(cell);
                if !in_range(there) {
                    continue;
                }
                let there_c = around.capsule(there);
                for (interval, &(first, last)) in intervals_of(cell).iter().enumerate() {
                    let k0 = (s.k + 1).max(first);
                    let k1 = last.min(until + 1);
                    if let Some(k) = (k0..=k1).find(|&k| {
                        around.step_clear_with((here, &here_c), (there, &there_c), k - 1)
                    }) {
                        push(&mut frontier, cell, interval, k, Parent::State(state));
                    }
                }
            }
        }
    }
    None
}

/// The search's states and its open list: each cell and interval kept
/// with its earliest step, and expanded once.
#[derive(Default)]
struct Frontier {
    states: Vec<State>,
    open: BinaryHeap<Open>,
    best: HashMap<((i32, i32), usize), u32>,
    closed: HashSet<((i32, i32), usize)>,
}

impl Frontier {
    /// Adds `s` with its estimate `f` and the estimate before it was
    /// raised to when the target is free (s), unless its cell and interval
    /// are already reached as early.
    fn push(&mut self, s: State, f: f64, raw: f64) {
        let seen = self.best.entry((s.cell, s.interval)).or_insert(u32::MAX);
        if s.k < *seen {
            *seen = s.k;
            self.open.push(Open {
                f,
                raw,
                k: s.k,
                state: self.states.len() as u32,
            });
            self.states.push(s);
        }
    }

    /// The next state to expand, with its index.
    fn pop(&mut self) -> Option<(u32, State)> {
        while let Some(Open { state, .. }) = self.open.pop() {
            let s = self.states[state as usize];
            let key = (s.cell, s.interval);
            if self.best.get(&key).is_some_and(|&k| k < s.k) || !self.closed.insert(key) {
                continue;
            }
            return Some((state, s));
        }
        None
    }
}

/// The path through the states ending at `last`, waits included, after
/// the old path up to where it was left; and when it was left (s).
fn path_to(
    own: &RobotTrajectory,
    states: &[State],
    last: u32,
    angles_of: &dyn Fn((i32, i32)) -> JointAngles,
) -> (RobotTrajectory, f64) {
    let mut chain = vec![states[last as usize]];
    let left = loop {
        match chain[chain.len() - 1].parent {
            Parent::State(p) => chain.push(states[p as usize]),
            Parent::Own(k) => break k,
        }
    };
    chain.reverse();
    let leave = f64::from(left) * STEP_S;
    // Each state's arrival, and the step before it where the robot waited
    // in the cell before.
    let mut corners = Vec::new();
    for (m, c) in chain.iter().enumerate() {
        if let Some(prev) = m.checked_sub(1).map(|p| chain[p])
            && c.k > prev.k + 1
        {
            corners.push((f64::from(c.k - 1) * STEP_S, angles_of(prev.cell)));
        }
        corners.push((f64::from(c.k) * STEP_S, angles_of(c.cell)));
    }
    let joint = |old: &JointPath, of: fn(JointAngles) -> f64| {
        let mut points = up_to(old, leave);
        points.extend(corners.iter().map(|&(t, a)| (t, of(a))));
        JointPath {
            points: simplified(points),
        }
    };
    (
        RobotTrajectory {
            robot: own.robot,
            alpha: joint(&own.alpha, |a| a.alpha),
            beta: joint(&own.beta, |a| a.beta),
        },
        leave,
    )
}

/// How far `path` turns within each of the first `steps` steps (degrees,
/// the sum over its segments), a hair over: a bound on the motion.
fn turned_per_step(path: &JointPath, steps: u32) -> Vec<f64> {
    let mut out = vec![0.0; steps as usize];
    for w in path.points.windows(2) {
        let ((ta, a), (tb, b)) = (w[0], w[1]);
        if a == b || tb <= ta {
            continue;
        }
        let rate = (b - a).abs() / (tb - ta);
        let k0 = (ta / STEP_S).floor() as usize;
        let k1 = ((tb / STEP_S).ceil() as usize).min(out.len());
        for (k, turned) in out.iter_mut().enumerate().take(k1).skip(k0) {
            let lo = ta.max(k as f64 * STEP_S);
            let hi = tb.min((k + 1) as f64 * STEP_S);
            if hi > lo {
                *turned += rate * (hi - lo) * (1.0 + 1e-9) + 1e-12;
            }
        }
    }
    out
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
    /// finish and then deploys (56.7 s). The detour starts robot 0 on its way
    /// while robot 1 is still turning: it arrives earlier, never before its
    /// target is clear of robot 1, and the plan verifies.
    #[test]
    fn a_robot_follows_a_neighbour_out_of_the_way() {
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
        let go = ((target.alpha - start0.alpha).abs() / g.alpha_speed_dps)
            .max((target.beta - start0.beta).abs() / g.beta_speed_dps);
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
        let others = Others {
            plane: &plane,
            paths: &paths,
            speed: &speed,
            margin_mm: MARGIN_MM,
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
        let (path, leave) = detour(&others, 0, target, due).expect("a detour");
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
        let min_clearance = verified(vec![path, paths[1].clone()]);
        assert!(
            min_clearance >= MARGIN_MM - MIN_STEP_MM,
            "{min_clearance} mm"
        );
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
        };
        assert!(detour(&others, 0, target, 60.0).is_none());
    }
}
