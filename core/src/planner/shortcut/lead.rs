//! Beyond the paper: **the latest robot leads**. A detour is a best
//! response: the robot's fastest path with every other robot on its path.
//! Where the latest robot's neighbours' paths leave it no sooner way (on
//! `hex:1000` seed 14 a neighbour turning 332 degrees of first arm held the
//! last robot 34 s), it may still come sooner if they make room: its detour
//! is searched as if its movable neighbours were not there, and then each
//! neighbour that path would come too close to searches its own around it
//! (and around the ones replanned before it), leaving its path before they
//! would meet; one that finds no such path may lead in turn, and one
//! making room for that one may too ([`FOLLOWS`]). Taken only when every
//! one of them is found, all arrive before the latest robot did, and each
//! changed path keeps the margin from everything over the whole plan;
//! otherwise nothing changes.
//!
//! Where no lead blind to its neighbours is found, the latest robot's
//! path sees them for its first seconds ([`GHOSTS_SEEN_S`]): it then asks
//! for room only once they can still make it. A robot making room that
//! leads in turn does the same.
//!
//! Where no such lead is found either, the latest robot may **stop
//! short**: to a pose just before its target (on its path in the plan,
//! then on its fastest path blind to the robots in its way), standing
//! there while they make room, and so come in first, and only then on to
//! its target. Where two targets interlock, whichever robot goes straight
//! in shuts the other out (`hex:500` seed 21: 52.5 s leading straight,
//! 37.75 s stopping short).
//!
//! Where the latest robot cannot lead, the robots in the way of its
//! fastest path (the soonest met first) may lead instead, each by the
//! same rules against its own arrival: the first that does is taken,
//! the passes run again over what it changed, and the latest robot may
//! find its way then (bench seed 46: 36.75 s without, 23.35 s with).
//!
//! Where none of them leads either, on a large plane, the latest robot
//! and a neighbour in its way (the late ones first) may **pass each
//! other**: both robots' moves searched at once
//! ([`detour::pair_detour`]), for the pairs in which either one's fastest
//! path shuts the other out. Where no pair is
//! found, a pair may search blind to the rest of the robots in the
//! latest robot's way (all of them, then each alone), and each of those
//! it comes too close to makes room, as for a lead: on `hex:3000` seed 22
//! robots 1719 and 1718 came in blind to robot 1579 (47.0 s -> 42.0 s).

use std::cell::{Cell, RefCell};

use crate::robot::JointAngles;
use crate::trajectory::RobotTrajectory;

use super::super::RobotOutcome;
use super::super::sampling::Mover;
use super::{DETOUR_FROM, MIN_GAIN_S, Shortener, detour, speed_of};

/// How many times over a robot making room may lead in turn
/// ([`Replan::make_room`]). Twice over rather than once (measured with
/// the failing tries cut, `docs/algorithm.md`): the mean ratio to the
/// lower bound on `hex:1000` seeds 0 to 23 1.2658 -> 1.2330, on `hex:500`
/// seeds 0 to 23 1.2860 -> 1.2789, on 200 bench scenarios 1.1222 ->
/// 1.1156 (10 sooner, 2 later), for 6, 29 and 46 per cent more planning.
const FOLLOWS: usize = 2;

/// Where no lead blind to the robots in the way is found, the leader's
/// path is searched seeing them, as they move on their paths, for the
/// first of these times (s), then blind; the first time that gives a lead
/// is taken. Blind from the start, the leader's fastest path can meet a
/// neighbour within a second or two, before that one can get out of the
/// way (`hex:500` seed 16: the latest robot met the next latest 1.28 s
/// in); seen for a while, the leader asks for room only later. Measured
/// (`docs/algorithm.md`): with 3, 6 and 12 s, then with these, then with
/// ten times from 1 to 24 s, the mean ratio to the lower bound on
/// `hex:500` seeds 0 to 23 went 1.4232 -> 1.3967 -> 1.3734 -> 1.3646, for
/// 13.37e9 -> 15.08e9 (these) and 16.57e9 (the ten) instructions on seed
/// 0, whose plan did not change.
const GHOSTS_SEEN_S: [f64; 5] = [1.5, 3.0, 6.0, 12.0, 24.0];

/// Where no lead is found, the leader may stop short ([`Replan::staged`]):
/// at the pose its path (in the plan, then its fastest path blind to the
/// robots in its way) passes this long (s) before it arrives, the first
/// that gives a lead.
const STAGED_S: [f64; 4] = [1.0, 2.0, 3.0, 4.0];

/// A stopping-short leader's path sees the robots in its way for the
/// first of these times (s), as [`GHOSTS_SEEN_S`] does for a lead (0 for
/// blind), the first that gives a lead. With 0 and all of
/// [`GHOSTS_SEEN_S`] instead: the same mean ratio to the lower bound on
/// `hex:500` seeds 0 to 23 (1.2860), 1.1206 against 1.1222 on 200 bench
/// scenarios, for 181.6 s of planning on those against 109.9 s; with 0
/// alone 1.3007 and 1.1247 (`docs/algorithm.md`).
const STAGED_SEEN_S: [f64; 3] = [0.0, 12.0, 24.0];

/// Where no lead is found, by the latest robot or by any robot in its
/// way, the latest robot and a neighbour in its way (first those arriving
/// after [`DETOUR_FROM`] of its time, then the others) may **pass each
/// other** ([`detour::pair_detour`]), on planes of this many working
/// robots or more. On large planes the latest arrivals come in such
/// pairs, each one's fastest path blind to the other shutting the other
/// out: `hex:5000` seed 0 took 47.5 s without and 43.25 s with it
/// (`docs/algorithm.md`). On the bench it brought 4 of the first 40
/// scenarios in sooner, none later, but its searches that fail doubled
/// their planning (9.9 s -> 21.0 s); smaller planes keep their plans.
const PAIRS_FROM: usize = 900;

/// A lead's changes: each robot's new path and arrival (s).
type Changes = Vec<(usize, RobotTrajectory, f64)>;

impl Shortener<'_> {
    /// Once every working robot has arrived, the latest one leads, or
    /// else one of the robots in its way does: the robots whose paths and
    /// outcomes changed, if one did.
    pub(super) fn take_lead(
        &mut self,
        paths: &mut [RobotTrajectory],
        outcomes: &mut [RobotOutcome],
        targets: &[JointAngles],
    ) -> Option<Vec<usize>> {
        let plane = self.plane;
        let working = || (0..plane.len()).filter(|&i| plane.robots[i].enabled);
        if working().any(|i| !outcomes[i].arrived) {
            return None;
        }
        let l =
            working().max_by(|&a, &b| outcomes[a].arrival_s.total_cmp(&outcomes[b].arrival_s))?;
        let changes = match self.lead(paths, outcomes, targets, l) {
            Ok(changes) => changes,
            Err(in_the_way) => in_the_way
                .iter()
                .find_map(|&j| self.lead(paths, outcomes, targets, j).ok())
                .or_else(|| self.pass(paths, outcomes, targets, l, &in_the_way))?,
        };
        Some(
            changes
                .into_iter()
                .map(|(c, path, arrival)| {
                    self.speed[c] = speed_of(plane, &path);
                    paths[c] = path;
                    let o = &mut outcomes[c];
                    o.arrived = true;
                    o.arrival_s = arrival;
                    o.reason = None;
                    c
                })
                .collect(),
        )
    }

    /// Where no lead is found: robot `l` and one of `in_the_way` pass
    /// each other ([`PAIRS_FROM`]), the first pair found, if all their
    /// changes arrive before `l` does now; failing that, a pair blind to
    /// the rest of `in_the_way` (all of them, then each alone), which then
    /// make room ([`Replan::pair`]). The late robots of `in_the_way` are
    /// tried first, then the others (on `hex:5000` seed 49 the latest
    /// robot's fastest path met only a robot arriving at 32 s of 46 s, so
    /// no pair was tried): with the others tried too, 20 of the 50 plans
    /// of the 5000-robot suite ended sooner and one later, seed 44 41.25 s
    /// -> 37.0 s (`docs/algorithm.md`).
    fn pass(
        &self,
        paths: &[RobotTrajectory],
        outcomes: &[RobotOutcome],
        targets: &[JointAngles],
        l: usize,
        in_the_way: &[usize],
    ) -> Option<Changes> {
        let working = self.plane.robots.iter().filter(|r| r.enabled).count();
        if working < PAIRS_FROM {
            return None;
        }
        let due = outcomes[l].arrival_s - MIN_GAIN_S;
        let (mut partners, others): (Vec<usize>, Vec<usize>) = in_the_way
            .iter()
            .partition(|&&m| outcomes[m].arrival_s >= DETOUR_FROM * outcomes[l].arrival_s);
        partners.extend(others);
        let pair =
            |m: usize, ghosts: &[usize]| Replan::new(self, paths, targets, due).pair(l, m, ghosts);
        partners.iter().find_map(|&m| pair(m, &[])).or_else(|| {
            partners.iter().find_map(|&m| {
                let rest: Vec<usize> = in_the_way.iter().copied().filter(|&k| k != m).collect();
                let each = rest.iter().map(|&k| vec![k]).filter(|_| rest.len() > 1);
                std::iter::once(rest.clone())
                    .chain(each)
                    .filter(|ghosts| !ghosts.is_empty())
                    .find_map(|ghosts| pair(m, &ghosts))
            })
        })
    }

    /// Robot `l` leads (module docs): the changes, if every robot they
    /// touch arrives at least [`MIN_GAIN_S`] before `l` does now; else
    /// the neighbours in the way of its fastest path.
    fn lead(
        &self,
        paths: &[RobotTrajectory],
        outcomes: &[RobotOutcome],
        targets: &[JointAngles],
        l: usize,
    ) -> Result<Changes, Vec<usize>> {
        if !outcomes[l].arrived || !outcomes[l].arrival_s.is_finite() {
            return Err(Vec::new());
        }
        let due = outcomes[l].arrival_s - MIN_GAIN_S;
        // The neighbours in the way of its fastest path among the rest:
        // all of them make room, or else each one alone.
        let start = Replan::new(self, paths, targets, due);
        let touched = start
            .in_the_way(l, &start.movable(l), f64::INFINITY)
            .ok_or_else(Vec::new)?;
        let (tried, stops) = (Tried::default(), Tried::default());
        std::iter::once(touched.clone())
            .chain(
                (touched.len() > 1)
                    .then(|| touched.iter().map(|&j| vec![j]))
                    .into_iter()
                    .flatten(),
            )
            .find_map(|ghosts| start.fork().lead(l, &ghosts, 0.0, &tried))
            .or_else(|| {
                GHOSTS_SEEN_S
                    .iter()
                    .find_map(|&seen_s| start.fork().lead(l, &touched, seen_s, &tried))
            })
            .or_else(|| start.staged_leads(l, &touched, &paths[l], &stops))
            .or_else(|| {
                let (blind, _) = start.blind(l, &touched, f64::INFINITY)?;
                start.staged_leads(l, &touched, &blind, &stops)
            })
            .ok_or(touched)
    }
}

/// The paths a robot was tried on from one trial, with the robots it was
/// blind to: the searches of a ladder (seeing the robots in the way for
/// longer, stopping elsewhere) often find a path tried already, and from
/// the same trial the same path fails the same way.
#[derive(Default)]
struct Tried(RefCell<Vec<(Vec<usize>, RobotTrajectory)>>);

impl Tried {
    /// Whether `path` blind to `ghosts` is new, now counted as tried.
    fn first(&self, ghosts: &[usize], path: &RobotTrajectory) -> bool {
        let mut tried = self.0.borrow_mut();
        let new = !tried.iter().any(|(g, p)| g == ghosts && p == path);
        if new {
            tried.push((ghosts.to_vec(), path.clone()));
        }
        new
    }
}

/// A trial of changes: the plan's paths with some replaced, and their
/// speeds, checked as the shortener checks.
struct Replan<'s, 'p> {
    s: Shortener<'p>,
    paths: Vec<RobotTrajectory>,
    targets: &'s [JointAngles],
    due: f64,
    changed: Vec<usize>,
}

impl<'s, 'p> Replan<'s, 'p> {
    fn new(
        s: &Shortener<'p>,
        paths: &[RobotTrajectory],
        targets: &'s [JointAngles],
        due: f64,
    ) -> Self {
        Self {
            s: Shortener {
                speed: s.speed.clone(),
                blocker: Cell::new(None),
                barring: RefCell::default(),
                ..*s
            },
            paths: paths.to_vec(),
            targets,
            due,
            changed: Vec::new(),
        }
    }

    /// Robot `i`'s detour arriving before the due time, not seeing
    /// `ghosts`, leaving its path before `leave_by` (s).
    fn search(&self, i: usize, ghosts: &[usize], leave_by: f64) -> Option<RobotTrajectory> {
        self.search_seeing(i, ghosts, 0.0, leave_by)
    }

    /// [`Self::search`], seeing the ghosts until `seen_s` (s).
    fn search_seeing(
        &self,
        i: usize,
        ghosts: &[usize],
        seen_s: f64,
        leave_by: f64,
    ) -> Option<RobotTrajectory> {
        self.search_to(i, self.targets[i], ghosts, seen_s, leave_by)
    }

    /// [`Self::search_seeing`], to `goal` instead of the robot's target.
    fn search_to(
        &self,
        i: usize,
        goal: JointAngles,
        ghosts: &[usize],
        seen_s: f64,
        leave_by: f64,
    ) -> Option<RobotTrajectory> {
        let others = detour::Others {
            plane: self.s.plane,
            paths: &self.paths,
            speed: &self.s.speed,
            margin_mm: self.s.margin_mm,
            ghosts,
            ghosts_seen_s: seen_s,
            waits: Some(self.s.waits),
            lattice_s: self.s.lattice_s,
        };
        detour::detour(&others, i, goal, self.due, leave_by)
            .ok()
            .map(|(path, _)| path)
    }

    fn set(&mut self, i: usize, path: RobotTrajectory) {
        self.s.speed[i] = speed_of(self.s.plane, &path);
        self.paths[i] = path;
        if !self.changed.contains(&i) {
            self.changed.push(i);
        }
    }

    /// This trial as it stands, to try more changes on.
    fn fork(&self) -> Self {
        Self {
            changed: self.changed.clone(),
            ..Self::new(&self.s, &self.paths, self.targets, self.due)
        }
    }

    /// Robot `j` makes room for the robots changed before it: a detour
    /// around everyone as they now are, leaving its path before it first
    /// comes too close to one of them; failing that, `depth` more times,
    /// it leads in turn among the robots not yet changed (blind to the
    /// ones its fastest such path touches, which then make room for it;
    /// failing that, seeing them for its first seconds as the leader
    /// does, [`GHOSTS_SEEN_S`]: bench seed 194 48.75 s -> 34.25 s).
    fn make_room(&mut self, j: usize, depth: usize) -> Option<()> {
        let plane = self.s.plane;
        let leave_by = plane
            .neighbours(j)
            .iter()
            .filter_map(|&k| self.loss(j, k))
            .fold(f64::INFINITY, f64::min);
        if leave_by.is_infinite() {
            return Some(());
        }
        if let Some(path) = self.search(j, &[], leave_by) {
            self.set(j, path);
            return Some(());
        }
        if depth == 0 {
            return None;
        }
        let touched = self.in_the_way(j, &self.movable(j), leave_by)?;
        let tried = Tried::default();
        let next = std::iter::once(0.0)
            .chain(GHOSTS_SEEN_S)
            .find_map(|seen_s| {
                self.fork()
                    .go_first(j, &touched, seen_s, leave_by, depth, &tried)
            })?;
        *self = next;
        Some(())
    }

    /// Robot `j` detours blind to `ghosts` from `seen_s` (s) on, leaving
    /// its path before `leave_by` (s), and each of them it comes too
    /// close to makes room ([`Self::make_room`], `depth - 1` more times
    /// leading in turn): the leader's move and a lead in turn alike.
    fn go_first(
        self,
        j: usize,
        ghosts: &[usize],
        seen_s: f64,
        leave_by: f64,
        depth: usize,
        tried: &Tried,
    ) -> Option<Self> {
        let path = self.search_seeing(j, ghosts, seen_s, leave_by)?;
        self.goes_first(j, path, ghosts, depth, tried)
    }

    /// Robot `j` takes `path`, and each of `ghosts` it comes too close to
    /// makes room ([`Self::make_room`], `depth - 1` more times leading in
    /// turn); not where the path is one `tried` already.
    fn goes_first(
        mut self,
        j: usize,
        path: RobotTrajectory,
        ghosts: &[usize],
        depth: usize,
        tried: &Tried,
    ) -> Option<Self> {
        tried.first(ghosts, &path).then_some(())?;
        self.set(j, path);
        for k in self.touched_by(j, ghosts) {
            self.make_room(k, depth - 1)?;
        }
        Some(self)
    }

    /// Robot `i`'s working neighbours not changed yet: disabled robots
    /// stand for good, so they stay in view.
    fn movable(&self, i: usize) -> Vec<usize> {
        let plane = self.s.plane;
        plane
            .neighbours(i)
            .iter()
            .copied()
            .filter(|&k| plane.robots[k].enabled && !self.changed.contains(&k))
            .collect()
    }

    /// Of `among`, the robots in the way of robot `i`'s fastest detour
    /// blind to them (leaving its path before `leave_by`, s), the soonest
    /// met first; `None` if there is no such detour.
    fn in_the_way(&self, i: usize, among: &[usize], leave_by: f64) -> Option<Vec<usize>> {
        self.blind(i, among, leave_by).map(|(_, touched)| touched)
    }

    /// Robot `i`'s fastest detour blind to `among` (leaving its path
    /// before `leave_by`, s), and the robots of `among` in its way
    /// ([`Self::in_the_way`]).
    fn blind(
        &self,
        i: usize,
        among: &[usize],
        leave_by: f64,
    ) -> Option<(RobotTrajectory, Vec<usize>)> {
        let mut blind = self.fork();
        let path = blind.search(i, among, leave_by)?;
        blind.set(i, path.clone());
        Some((path, blind.touched_by(i, among)))
    }

    /// The first time (s) robot `j` on its path comes closer than the
    /// margin to robot `k` on its own ([`Shortener::loss_with`]).
    fn loss(&self, j: usize, k: usize) -> Option<f64> {
        let path = &self.paths[j];
        let me = Mover {
            end_s: path.end_s(),
            speed_mm_s: self.s.speed[j],
        };
        self.s.loss_with(&self.paths, j, path, me, 0.0, k)
    }

    /// Of `among`, the robots that robot `l` on its path comes too close
    /// to, the soonest met first.
    fn touched_by(&self, l: usize, among: &[usize]) -> Vec<usize> {
        let mut touched: Vec<(f64, usize)> = among
            .iter()
            .filter_map(|&j| self.loss(j, l).map(|t| (t, j)))
            .collect();
        touched.sort_by(|a, b| a.0.total_cmp(&b.0));
        touched.into_iter().map(|(_, j)| j).collect()
    }

    /// Robot `l` detours as if `ghosts` were not there from `seen_s` (s)
    /// on, and each of them it comes too close to makes room
    /// ([`Self::make_room`]): each keeps clear of the ones before it and
    /// of those still on their paths, so one pass leaves no conflict.
    fn lead(self, l: usize, ghosts: &[usize], seen_s: f64, tried: &Tried) -> Option<Changes> {
        self.go_first(l, ghosts, seen_s, f64::INFINITY, FOLLOWS + 1, tried)?
            .changes()
    }

    /// Robot `l` leads stopping short ([`Self::staged`]) at the poses
    /// `way` passes [`STAGED_S`] before its end, seeing `ghosts` for each
    /// of [`STAGED_SEEN_S`]: the first lead found. `tried`: the paths to a
    /// stop tried from this trial so far.
    fn staged_leads(
        &self,
        l: usize,
        ghosts: &[usize],
        way: &RobotTrajectory,
        tried: &Tried,
    ) -> Option<Changes> {
        STAGED_SEEN_S.iter().find_map(|&seen_s| {
            STAGED_S
                .iter()
                .find_map(|&before_s| self.fork().staged(l, ghosts, way, before_s, seen_s, tried))
        })
    }

    /// Robot `l` leads in two moves, for targets that interlock: first,
    /// blind to `ghosts` from `seen_s` (s) on, to the pose `way` passes
    /// `before_s` (s) before its end, standing there while each of them
    /// it comes too close to makes room (and so may come in); then on to
    /// its target around them all. On `hex:500` seed 21 robots 284 and 345
    /// arrived last, within a second of each other (52.5 s, each alone in
    /// by 23.5 s): once 284 stands at its target 345 has no path to its
    /// own, and with 345 in first 284 has none from where it would have
    /// to leave its path; stopping short where its fastest path blind to
    /// 345 is 4 s before its target (at 19.5 s), 284 lets 345 in, and the
    /// plan takes 37.75 s.
    fn staged(
        mut self,
        l: usize,
        ghosts: &[usize],
        way: &RobotTrajectory,
        before_s: f64,
        seen_s: f64,
        tried: &Tried,
    ) -> Option<Changes> {
        let at_s = way.end_s() - before_s;
        if at_s <= 0.0 {
            return None;
        }
        let stop = way.at(at_s);
        if self.shuts_out(l, stop) {
            return None;
        }
        let path = self.search_to(l, stop, ghosts, seen_s, f64::INFINITY)?;
        self = self.goes_first(l, path, ghosts, FOLLOWS + 1, tried)?;
        // With no robot making room, the final move is a detour of `l`
        // alone around paths the shortener's passes have already searched
        // its detours around: on 40 bench and 12 `hex:500` scenarios none
        // of 403 such tries gave a lead.
        if self.changed == [l] {
            return None;
        }
        let path = self.search(l, &[], f64::INFINITY)?;
        self.set(l, path);
        self.changes()
    }

    /// Whether robot `l` standing at `stop` comes closer than the margin
    /// to a neighbour standing where its path ends (its target): that
    /// neighbour could never come in while `l` stands there, so a stop
    /// short there fails, however long its searches (on 40 bench
    /// scenarios 291 of 1051 tries).
    fn shuts_out(&self, l: usize, stop: JointAngles) -> bool {
        let plane = self.s.plane;
        let mine = plane.capsule(l, stop);
        plane.neighbours(l).iter().any(|&k| {
            let path = &self.paths[k];
            mine.clearance(&plane.capsule(k, path.at(path.end_s()))) < self.s.margin_mm
        })
    }

    /// Robots `l` and `m` pass each other ([`detour::pair_detour`]),
    /// every other robot on its path but `ghosts`, each of which they
    /// come too close to then makes room ([`Self::make_room`], leading
    /// in turn as a robot making room for a leader may).
    fn pair(mut self, l: usize, m: usize, ghosts: &[usize]) -> Option<Changes> {
        let unseen: Vec<usize> = [l, m].into_iter().chain(ghosts.iter().copied()).collect();
        let others = detour::Others {
            plane: self.s.plane,
            paths: &self.paths,
            speed: &self.s.speed,
            margin_mm: self.s.margin_mm,
            ghosts: &unseen,
            ghosts_seen_s: 0.0,
            waits: Some(self.s.waits),
            lattice_s: self.s.lattice_s,
        };
        let (path_l, path_m) = detour::pair_detour(
            &others,
            (l, m),
            (self.targets[l], self.targets[m]),
            self.due,
        )?;
        self.set(l, path_l);
        self.set(m, path_m);
        let mut touched = self.touched_by(l, ghosts);
        for k in self.touched_by(m, ghosts) {
            if !touched.contains(&k) {
                touched.push(k);
            }
        }
        for k in touched {
            self.make_room(k, FOLLOWS)?;
        }
        self.changes()
    }

    /// This trial's changes, if each changed robot arrives before the due
    /// time and keeps the margin over the whole plan.
    fn changes(self) -> Option<Changes> {
        let keeps = self.changed.iter().all(|&c| {
            self.paths[c].end_s() < self.due && self.s.clear(&self.paths, c, &self.paths[c], 0.0)
        });
        keeps.then(|| {
            self.changed
                .iter()
                .map(|&c| (c, self.paths[c].clone(), self.paths[c].end_s()))
                .collect()
        })
    }
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::super::tests::{MARGIN_MM, arrived, held, shortener, through, verified};
    use super::*;
    use crate::focal_plane::FocalPlane;
    use crate::layout::Layout;
    use crate::robot::RobotGeometry;

    /// With robot 1 on its path (`held`) robot 0 can come no sooner; when
    /// robot 0 leads, robot 1 folds out of its way at once.
    #[test]
    fn the_latest_robot_leads_and_its_neighbour_makes_room() {
        let (plane, paths, targets) = held();
        let outcomes: Vec<RobotOutcome> = paths.iter().map(arrived).collect();
        let due = outcomes[0].arrival_s;
        let s = shortener(&plane, &paths);
        // Its best response alone is no sooner than robot 1 leaves.
        assert!(
            s.detour(&paths, 0, targets[0], due)
                .ok()
                .is_none_or(|(_, t)| t > 20.0)
        );
        let changes = s.lead(&paths, &outcomes, &targets, 0).expect("a lead");
        let mut led = paths.clone();
        for (c, path, arrival) in &changes {
            assert!(
                *arrival < due - MIN_GAIN_S,
                "robot {c}: {arrival} s of {due} s"
            );
            assert_eq!(path.at(f64::INFINITY), targets[*c]);
            assert_eq!(path.at(0.0), paths[*c].at(0.0));
            led[*c] = path.clone();
        }
        let robots: Vec<usize> = changes.iter().map(|c| c.0).collect();
        assert_eq!(robots, [0, 1]);
        assert!(changes[0].2 < 20.0, "robot 0 arrives at {} s", changes[0].2);
        assert!(verified(&plane, &led) >= MARGIN_MM - super::super::MIN_STEP_MM);
    }

    /// Robot 1 reaching out (alpha 120, beta 0) puts its fibre where
    /// robot 0's target puts robot 0's; folded, it keeps clear.
    #[test]
    fn a_stop_over_a_neighbours_target_shuts_it_out() {
        let (plane, paths, targets) = held();
        let s = shortener(&plane, &paths);
        let trial = Replan::new(&s, &paths, &targets, f64::INFINITY);
        assert!(trial.shuts_out(1, JointAngles::new(120.0, 0.0)));
        assert!(!trial.shuts_out(1, JointAngles::FOLDED));
    }

    #[test]
    fn a_path_tried_again_with_the_same_ghosts_is_not_new() {
        let (_, paths, _) = held();
        let tried = Tried::default();
        assert!(tried.first(&[1], &paths[0]));
        assert!(!tried.first(&[1], &paths[0]));
        assert!(tried.first(&[], &paths[0]));
        assert!(tried.first(&[1], &paths[1]));
    }

    /// Robots 0 and 1 of three (a triangle) wait 50 s folded before they
    /// deploy; robot 2 holds its second arm 30 degrees out, across robot
    /// 0's way, for 40 s before it folds. Searched together with robot 2
    /// on its path the two find no way in by 30 s; blind to it they do,
    /// and robot 2 makes room.
    #[test]
    fn a_pair_blind_to_a_robot_in_its_way_has_it_make_room() {
        let plane = FocalPlane::new(&Layout::hex(3, 22.4), RobotGeometry::paper_bench());
        assert_eq!(plane.neighbours(0), &[1, 2]);
        let targets = [
            JointAngles::new(0.0, 320.0),
            JointAngles::new(0.0, 90.0),
            JointAngles::FOLDED,
        ];
        let folded = JointAngles::FOLDED;
        let paths = vec![
            through(&plane, 0, &[folded, targets[0]], 50.0),
            through(&plane, 1, &[folded, targets[1]], 50.0),
            through(&plane, 2, &[JointAngles::new(180.0, 150.0), folded], 40.0),
        ];
        verified(&plane, &paths);
        let s = shortener(&plane, &paths);
        let due = 30.0;
        let trial = || Replan::new(&s, &paths, &targets, due);
        assert!(trial().pair(0, 1, &[]).is_none());
        let changes = trial().pair(0, 1, &[2]).expect("a pair blind to robot 2");
        let robots: Vec<usize> = changes.iter().map(|c| c.0).collect();
        assert_eq!(robots, [0, 1, 2]);
        let mut passed = paths.clone();
        for (c, path, arrival) in changes {
            assert!(arrival < due, "robot {c}: {arrival} s");
            assert_eq!(path.at(f64::INFINITY), targets[c]);
            assert_eq!(path.at(0.0), paths[c].at(0.0));
            passed[c] = path;
        }
        assert!(verified(&plane, &passed) >= MARGIN_MM - super::super::MIN_STEP_MM);
    }

    /// Robots 0 and 1 of four, folded side by side, each to turn its
    /// second arm into the gap between them: alone each is in at 7.5 s,
    /// together there is no way in by 8.1 s. Robot 2 reaches over the
    /// gap for the first second, robot 3 beside robot 0 stays folded and
    /// bars nothing. Blind to robot 3 the pair is known to be none from
    /// the search before, not searched again (a debug build searches all
    /// the same, and checks it finds none); blind to robot 2, which
    /// barred it, it is searched again.
    #[test]
    fn a_pair_found_none_is_known_none_without_a_robot_that_barred_nothing() {
        let plane = FocalPlane::new(&Layout::hex(4, 22.4), RobotGeometry::paper_bench());
        assert!(plane.neighbours(0).contains(&3));
        let folded = JointAngles::FOLDED;
        let targets = [
            JointAngles::new(90.0, 270.0),
            JointAngles::new(90.0, 90.0),
            folded,
            folded,
        ];
        let paths = vec![
            through(&plane, 0, &[folded], 50.0),
            through(&plane, 1, &[folded], 50.0),
            through(&plane, 2, &[JointAngles::new(240.0, 150.0), folded], 1.0),
            through(&plane, 3, &[folded], 0.0),
        ];
        verified(&plane, &paths);
        let s = shortener(&plane, &paths);
        let alone = |i: usize| plane.geometry.move_time_s(folded, targets[i]);
        assert_eq!((alone(0), alone(1)), (7.5, 7.5));
        let trial = || Replan::new(&s, &paths, &targets, 8.1);
        assert!(trial().pair(0, 1, &[]).is_none());
        assert_eq!(s.waits.no_pairs(), 1, "the search that found none is kept");
        assert!(trial().pair(0, 1, &[3]).is_none());
        assert_eq!(s.waits.no_pairs(), 1, "known, not searched and kept again");
        assert!(trial().pair(0, 1, &[2]).is_none());
        assert_eq!(s.waits.no_pairs(), 2, "searched again");
    }

    #[test]
    fn a_disabled_neighbour_does_not_make_room() {
        let (mut plane, paths, targets) = held();
        // Robot 1 stands reaching over robot 0's target for good.
        plane.robots[1].enabled = false;
        let paths = vec![
            paths[0].clone(),
            through(&plane, 1, &[paths[1].at(0.0)], 0.0),
        ];
        let outcomes: Vec<RobotOutcome> = paths.iter().map(arrived).collect();
        let s = shortener(&plane, &paths);
        assert!(s.lead(&paths, &outcomes, &targets, 0).is_err());
    }
}
