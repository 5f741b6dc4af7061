//! Beyond the paper: **straight finishes**. Once every robot has a path,
//! each one in turn (latest arrival first) may cut its waits short and
//! leave its path at some time to go straight to its target, each joint at
//! its full speed (or one joint after the other: a folded robot turns to
//! its target's alpha while a neighbour clears the room it deploys into),
//! if that keeps the margin to every robot and fiducial it can touch as
//! they actually move ([`finish`], each change checked by [`check`]).
//! Nothing else changes, so a change can only bring the robot in
//! earlier, and the plan stays as safe as each check; the whole plan is
//! verified independently afterwards anyway.
//!
//! Where no straight finish keeps clear, a robot among the last to arrive
//! may take a **detour in space and time** ([`detour`]): its fastest path
//! through joint space and time with everyone else on their paths. Where
//! even that finds nothing sooner, the latest robot may **lead**
//! ([`lead`]): its neighbours make room for it. On a large plane a plan
//! still late after all that is shortened a second time, from the same
//! paths, on a lattice twice as fine, and the sooner plan kept
//! ([`FINE_ABOVE`]).
//!
//! Why: the fallback's robots fold, turn and deploy in waves, and the
//! field's detours and holds add time; a robot whose way is clear by the
//! time it is held up still follows them. The gain is measured in
//! `docs/algorithm.md`.

use std::cell::{Cell, RefCell};

use crate::focal_plane::FocalPlane;
use crate::robot::JointAngles;
use crate::trajectory::{JointPath, RobotTrajectory};

mod check;
mod detour;
mod finish;
mod lead;

use detour::{FINE_STEP_S, NoDetour, STEP_S};

use super::{Progress, RobotOutcome};

/// Passes over the robots in each stage, at most: a finish can clear the
/// way for another that was checked before it. Each stage (the late
/// robots' detours, then the latest robots' neighbours' too) ends sooner,
/// at a pass that takes nothing: with 8 and 16 the first stage alone gave
/// nearly the same plans on 200 bench scenarios (`docs/algorithm.md`).
/// Each stage has its own passes: shared, a first stage that used all 16
/// would leave the second none (`hex:1000` seed 0 used 16).
const PASSES: usize = 16;

/// Detours are searched for the robots arriving after this fraction of the
/// coordination time (the latest first): the ones that set it, and the
/// ones that could set it once those are earlier. Measured on 100 bench
/// scenarios against 0.9 and 0.5 (`docs/algorithm.md`).
const DETOUR_FROM: f64 = 0.8;

/// Once the late robots' detours are done, the neighbours of the robots
/// arriving after this fraction of the coordination time may detour too:
/// on 200 bench scenarios the same coordination time in each as with the
/// neighbours of every late robot ([`DETOUR_FROM`]), for less planning
/// (`docs/algorithm.md`).
const CLEAR_FOR: f64 = 0.95;

/// Leads ([`lead`]) taken at most, each followed by passes until quiet:
/// this many, or one per [`ROBOTS_PER_LEAD`] working robots where that is
/// more.
const LEADS: usize = 8;

/// On a large plane more robots arrive last within a second of each
/// other, and a lead brings one of them in: on `hex:3000` seed 0 all 8
/// leads were taken, the plan 37.0 s -> 34.5 s half a second at a time,
/// and with 30 it took 15 and ended at 33.5 s (`docs/algorithm.md`). Up
/// to 899 robots the cap stays 8, and so do their plans.
const ROBOTS_PER_LEAD: usize = 100;

/// A finish is taken only if it saves at least this much time (s).
const MIN_GAIN_S: f64 = 0.01;

/// Path points closer than this to where a change starts or ends are
/// dropped, and no segment a change makes is shorter (s): a segment's speed
/// is its angle over its time, and over a shorter one the rounding of
/// times near a minute (1e-14 s) would show as speed beyond the joint's
/// (the verifier allows a relative 1e-9).
const TIME_EPS_S: f64 = 1e-3;

/// Between two checks the clearance may shrink by at most this (mm): the
/// verifier's own sampling step.
const MIN_STEP_MM: f64 = 0.05;

/// On a plane of enough working robots
/// (`CapfParams::fine_shortening_from`), a plan whose latest arrival is
/// later than this many times its kinematic lower bound after the
/// shortening on the coarse lattice (or that leaves a robot short) is
/// shortened a second time from the same paths on the fine lattice
/// ([`FINE_STEP_S`]), and the better of the two kept. The shortening is a
/// chain of best responses, each taken on the paths the ones before
/// left, and a different lattice takes a different chain: on the
/// 5000-robot suite the fine lattice alone ended 14 of 37 plans sooner
/// and 20 later, some by 10 s either way, while the better of the two
/// ended 19 of 50 sooner and none later (`docs/algorithm.md`).
///
/// 1.3, the planner's target on average: a plan within it gains little
/// from a second try (from 1.2: 1000-robot suite mean ratio 1.2082
/// against 1.2019, 5000 robots 1.2861 against 1.2824, the same plans
/// within 1.3), and a second try took most of a 1000-robot plan's
/// planning (`hex:1000` seeds 0 and 1, at 1.27 and 1.25: 23.8 s against
/// 6.0 s, 29.6 s against 11.9 s, the same plans) and the peak heap of
/// its pair searches. On the bench it brought 131 of 1000 plans in
/// sooner (mean ratio 1.126 -> 1.111), but each plan it ran on took five
/// to nine times the instructions, so small planes go without by
/// default: the console plans in the browser.
const FINE_ABOVE: f64 = 1.3;

/// Shortens the robots' paths in place, keeping `margin_mm` (mm) to
/// everything around them: waits pulled in and straight finishes, on a
/// grid of `step_s` (s), and detours for the last to arrive, on the
/// coarse lattice and, where that leaves the plan of a plane of
/// `fine_from` working robots or more late against its kinematic lower
/// bound `bound` (s, [`FINE_ABOVE`]), on the fine one too. Updates each
/// robot's arrival (and brings in a robot that had not arrived, if its
/// finish reaches the target). Tells `observe` where each pass starts
/// ([`Progress::Shortening`]). Returns how many changes the shortening
/// kept took.
#[allow(clippy::too_many_arguments)]
pub(super) fn shorten(
    plane: &FocalPlane,
    paths: &mut [RobotTrajectory],
    outcomes: &mut [RobotOutcome],
    targets: &[JointAngles],
    margin_mm: f64,
    step_s: f64,
    (fine_from, bound): (usize, f64),
    observe: &dyn Fn(Progress),
) -> usize {
    let working = plane.robots.iter().filter(|r| r.enabled).count();
    // What the second shortening starts from, on a plane that may have one.
    let unshortened = (working >= fine_from).then(|| (paths.to_vec(), outcomes.to_vec()));
    let on = |paths: &mut [RobotTrajectory], outcomes: &mut [RobotOutcome], lattice_s| {
        shorten_on(
            plane,
            paths,
            outcomes,
            targets,
            (margin_mm, step_s),
            (lattice_s, bound),
            observe,
        )
    };
    let taken = on(paths, outcomes, STEP_S);
    let coarse = standing(outcomes);
    let late = coarse.0 < outcomes.len() || coarse.1 > FINE_ABOVE * bound;
    let Some((mut fine_paths, mut fine_outcomes)) = unshortened.filter(|_| late) else {
        return taken;
    };
    let fine_taken = on(&mut fine_paths, &mut fine_outcomes, FINE_STEP_S);
    let fine = standing(&fine_outcomes);
    if fine.0 > coarse.0 || (fine.0 == coarse.0 && fine.1 < coarse.1) {
        paths.clone_from_slice(&fine_paths);
        outcomes.clone_from_slice(&fine_outcomes);
        return fine_taken;
    }
    taken
}

/// How many robots arrive, and the latest arrival among them (s).
fn standing(outcomes: &[RobotOutcome]) -> (usize, f64) {
    outcomes
        .iter()
        .filter(|o| o.arrived)
        .fold((0, 0.0), |(n, latest), o| (n + 1, o.arrival_s.max(latest)))
}

/// [`shorten`] on the lattice of `lattice_s` (s), keeping `margin_mm`
/// (mm), on a grid of `step_s` (s), until the plan ends at its kinematic
/// lower bound `bound` (s, [`at_bound`]), telling `observe` where each
/// pass starts.
fn shorten_on(
    plane: &FocalPlane,
    paths: &mut [RobotTrajectory],
    outcomes: &mut [RobotOutcome],
    targets: &[JointAngles],
    (margin_mm, step_s): (f64, f64),
    (lattice_s, bound): (f64, f64),
    observe: &dyn Fn(Progress),
) -> usize {
    let waits = detour::Waits::default();
    let mut s = Shortener {
        plane,
        speed: paths.iter().map(|p| speed_of(plane, p)).collect(),
        margin_mm,
        step_s,
        lattice_s,
        blocker: Cell::new(None),
        barring: RefCell::default(),
        waits: &waits,
    };
    let mut taken = 0;
    // What each robot was last tried with and nothing came of: the
    // versions of its own path and of the robots that barred a try, and
    // whether a detour was among the tries. Every try is a pure function
    // of the paths around, and the checks against the other robots
    // passed: on new paths they could bar a try, never let one through
    // that was barred (for a detour, see [`NoDetour::Barred`]). So the
    // tries are not made again until one of those paths changes (on the
    // bench, most robots of a second pass).
    let mut version = vec![0u64; paths.len()];
    let mut settled: Vec<Option<(Versions, bool)>> = vec![None; paths.len()];
    // Where a detour search proved there is none, what that holds for
    // ([`NoDetour::Barred`]): most searches find nothing, and a robot is
    // tried again whenever a neighbour's path changes, mostly one that was
    // never in its way.
    let mut no_detour: Vec<Option<NoneFound>> = vec![None; paths.len()];
    // Detours first for the late robots alone, until a pass takes
    // nothing; then also for the latest robots' neighbours. A neighbour's
    // detour can clear the way for a late robot, but it is a best response
    // for the neighbour: taken while the late robots still had better
    // paths to find, it could take the room they would have found them in
    // (bench seed 128 took 33.7 s with neighbours' detours from the first
    // pass, 23.2 s without). Taken only after, it only brings robots in
    // sooner.
    let mut widened = false;
    let mut passes = 0;
    let mut leads = 0;
    let lead_cap = most_leads(plane.robots.iter().filter(|r| r.enabled).count());
    'lead: loop {
        loop {
            if at_bound(plane, outcomes, bound) {
                break 'lead;
            }
            // The latest arrival among the robots that arrive (s).
            let (arrived, makespan) = standing(outcomes);
            observe(Progress::Shortening {
                lattice_s,
                latest_s: if arrived == outcomes.len() {
                    makespan
                } else {
                    f64::INFINITY
                },
                lower_bound_s: bound,
            });
            let mut order: Vec<usize> = (0..plane.len())
                .filter(|&i| plane.robots[i].enabled)
                .collect();
            let due = |o: &RobotOutcome| {
                if o.arrived {
                    o.arrival_s
                } else {
                    f64::INFINITY
                }
            };
            order.sort_by(|&a, &b| due(&outcomes[b]).total_cmp(&due(&outcomes[a])));
            let before = taken;
            // Read only once widened.
            let latest: Vec<bool> = if widened {
                outcomes
                    .iter()
                    .map(|o| due(o) >= CLEAR_FOR * makespan)
                    .collect()
            } else {
                Vec::new()
            };
            let may_detour = |i: usize, o: &RobotOutcome| {
                due(o) >= DETOUR_FROM * makespan
                    || (widened && plane.neighbours(i).iter().any(|&k| latest[k]))
            };
            for i in order {
                let o = &mut outcomes[i];
                let detours = may_detour(i, o);
                if settled[i].as_ref().is_some_and(|(seen, detoured)| {
                    unchanged(seen, &version) && (*detoured || !detours)
                }) {
                    continue;
                }
                let tried = version[i];
                s.barring.take();
                while let Some((path, wait_end, cut)) = s.pull_in(paths, i) {
                    s.speed[i] = speed_of(plane, &path);
                    paths[i] = path;
                    version[i] += 1;
                    if o.arrival_s >= wait_end {
                        o.arrival_s -= cut;
                    }
                    taken += 1;
                }
                // After the waits pulled in: they may bring the arrival earlier.
                let detours = may_detour(i, o);
                let changed = s.finish(paths, i, targets[i], due(o)).or_else(|| {
                    if !detours {
                        return None;
                    }
                    if let Some(b) = no_detour[i].as_ref().filter(|b| b.holds(&version, due(o))) {
                        // The argument checked where it is cheap to (tests).
                        debug_assert!(
                            matches!(
                                s.detour(paths, i, targets[i], due(o)),
                                Err(NoDetour::Barred { .. })
                            ),
                            "robot {i}: a detour where a search proved none"
                        );
                        s.barring
                            .borrow_mut()
                            .extend(b.versions.iter().map(|&(k, _)| k));
                        return None;
                    }
                    match s.detour(paths, i, targets[i], due(o)) {
                        Ok(found) => Some(found),
                        Err(NoDetour::Barred { by }) => {
                            no_detour[i] = Some(NoneFound::new(i, &by, &version, due(o)));
                            s.barring.borrow_mut().extend(by);
                            None
                        }
                        Err(NoDetour::Unproven) => {
                            s.barring.borrow_mut().extend(plane.neighbours(i));
                            None
                        }
                    }
                });
                if let Some((path, arrival)) = changed {
                    s.speed[i] = speed_of(plane, &path);
                    paths[i] = path;
                    version[i] += 1;
                    o.arrived = true;
                    o.arrival_s = arrival;
                    o.reason = None;
                    taken += 1;
                }
                settled[i] = (version[i] == tried)
                    .then(|| (versions_of(i, &s.barring.take(), &version), detours));
            }
            passes += 1;
            if taken == before || passes == PASSES {
                if widened {
                    break;
                }
                (widened, passes) = (true, 0);
            }
        }
        // Quiet: the latest robot may lead ([`lead`]), and the passes run
        // again over what it changed.
        if leads == lead_cap {
            break 'lead;
        }
        let Some(changed) = s.take_lead(paths, outcomes, targets) else {
            break 'lead;
        };
        for c in changed {
            version[c] += 1;
            taken += 1;
        }
        leads += 1;
        passes = 0;
    }
    taken
}

/// Whether every working robot arrives and the latest within
/// [`MIN_GAIN_S`] of the plan's kinematic lower bound `bound` (s): no
/// change can then bring the plan in sooner by as much as a change must
/// gain, and the shortening, whose aim is the coordination time, stops.
fn at_bound(plane: &FocalPlane, outcomes: &[RobotOutcome], bound: f64) -> bool {
    let mut working = outcomes
        .iter()
        .zip(&plane.robots)
        .filter(|(_, r)| r.enabled)
        .map(|(o, _)| o);
    working.all(|o| o.arrived && o.arrival_s <= bound + MIN_GAIN_S)
}

/// The most leads a plane of `working` robots may take ([`LEADS`],
/// [`ROBOTS_PER_LEAD`]).
fn most_leads(working: usize) -> usize {
    LEADS.max(working / ROBOTS_PER_LEAD)
}

/// Robots and the versions of their paths (each counts the changes
/// taken).
type Versions = Vec<(usize, u64)>;

/// A detour search that found none ([`NoDetour::Barred`]): the versions
/// of the robot's own path and of the neighbours in its way, and its due
/// time (s).
#[derive(Clone)]
struct NoneFound {
    versions: Versions,
    due: f64,
}

impl NoneFound {
    fn new(i: usize, by: &[usize], version: &[u64], due: f64) -> Self {
        Self {
            versions: versions_of(i, by, version),
            due,
        }
    }

    /// Whether a search now would find none too.
    fn holds(&self, version: &[u64], due: f64) -> bool {
        self.due == due && unchanged(&self.versions, version)
    }
}

/// Robot `i`'s and the robots `by`'s versions now, each once.
fn versions_of(i: usize, by: &[usize], version: &[u64]) -> Versions {
    let mut robots: Vec<usize> = std::iter::once(i).chain(by.iter().copied()).collect();
    robots.sort_unstable();
    robots.dedup();
    robots.into_iter().map(|k| (k, version[k])).collect()
}

/// Whether none of `seen`'s paths has changed since.
fn unchanged(seen: &Versions, version: &[u64]) -> bool {
    seen.iter().all(|&(k, v)| version[k] == v)
}

/// The bound on how fast any capsule point of a robot on `path` moves
/// (mm/s).
fn speed_of(plane: &FocalPlane, path: &RobotTrajectory) -> f64 {
    plane
        .geometry
        .arm_travel_mm(path.alpha.max_speed_dps(), path.beta.max_speed_dps())
}

/// What the changes are checked against.
struct Shortener<'p> {
    plane: &'p FocalPlane,
    /// Each robot's [`speed_of`] its current path (mm/s).
    speed: Vec<f64>,
    margin_mm: f64,
    step_s: f64,
    /// The detour lattice's time step (s): [`STEP_S`] or [`FINE_STEP_S`].
    lattice_s: f64,
    /// The robot that barred the last change checked, and the time (s)
    /// it was first seen too close.
    blocker: Cell<Option<(usize, f64)>>,
    /// The robots that barred a change checked since this was last
    /// taken (the fiducials stand still and are not counted).
    barring: RefCell<Vec<usize>>,
    /// What every search of the shortening shares ([`detour::Waits`]).
    waits: &'p detour::Waits,
}

impl Shortener<'_> {
    /// Robot `i`'s fastest detour in space and time ([`detour`]) that
    /// arrives at least [`MIN_GAIN_S`] before `due` (s) and keeps the
    /// margin, with its arrival (s). Only for a robot that arrives.
    fn detour(
        &self,
        paths: &[RobotTrajectory],
        i: usize,
        target: JointAngles,
        due: f64,
    ) -> Result<(RobotTrajectory, f64), NoDetour> {
        if !due.is_finite() {
            return Err(NoDetour::Unproven);
        }
        let others = detour::Others {
            plane: self.plane,
            paths,
            speed: &self.speed,
            margin_mm: self.margin_mm,
            ghosts: &[],
            ghosts_seen_s: 0.0,
            waits: Some(self.waits),
            lattice_s: self.lattice_s,
        };
        let (path, leave) = detour::detour(&others, i, target, due - MIN_GAIN_S, f64::INFINITY)?;
        let arrival = path.end_s();
        (arrival < due - MIN_GAIN_S && self.clear(paths, i, &path, leave))
            .then_some((path, arrival))
            .ok_or(NoDetour::Unproven)
    }
}

/// The joint's points up to time `t` (s), ending with one at `t`. Points
/// a hair before `t` (times summed from steps round off) would make a
/// segment too short for its angle's rounding error: they go, and the
/// chord to `t` averages the path's own speeds.
fn up_to(path: &JointPath, t: f64) -> Vec<(f64, f64)> {
    // The times increase: the points kept are a prefix. Room for the
    // point at `t` and the two a straight finish adds after it.
    let kept = path.points.partition_point(|p| p.0 < t - TIME_EPS_S);
    let mut points = Vec::with_capacity(kept + 3);
    points.extend_from_slice(&path.points[..kept]);
    points.push((t, path.at(t)));
    points
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::finish::{Finish, finished};
    use super::*;
    use crate::focal_plane::Configuration;
    use crate::layout::Layout;
    use crate::robot::RobotGeometry;
    use crate::trajectory::Trajectory;
    use crate::verify::{VerifyOptions, verify};

    pub(super) const MARGIN_MM: f64 = 0.1;

    /// A path through `stops` (angles), each joint at full speed from one
    /// to the next, both joints starting together, from `t0` (s); the
    /// first stop held from 0.
    pub(super) fn through(
        plane: &FocalPlane,
        i: usize,
        stops: &[JointAngles],
        t0: f64,
    ) -> RobotTrajectory {
        let g = &plane.geometry;
        let mut alpha = vec![(0.0, stops[0].alpha)];
        let mut beta = vec![(0.0, stops[0].beta)];
        let mut t = t0;
        if t0 > 0.0 {
            alpha.push((t0, stops[0].alpha));
            beta.push((t0, stops[0].beta));
        }
        for w in stops.windows(2) {
            let da = (w[1].alpha - w[0].alpha).abs() / g.alpha_speed_dps;
            let db = (w[1].beta - w[0].beta).abs() / g.beta_speed_dps;
            let leg = da.max(db);
            alpha.push((t + da.max(1e-3), w[1].alpha));
            beta.push((t + db.max(1e-3), w[1].beta));
            if da < leg {
                alpha.push((t + leg, w[1].alpha));
            }
            if db < leg {
                beta.push((t + leg, w[1].beta));
            }
            t += leg;
        }
        RobotTrajectory {
            robot: plane.robots[i].id,
            alpha: JointPath { points: alpha },
            beta: JointPath { points: beta },
        }
    }

    pub(super) fn arrived(path: &RobotTrajectory) -> RobotOutcome {
        RobotOutcome {
            robot: path.robot,
            arrived: true,
            arrival_s: path.end_s(),
            oscillations: 0,
            path_deg: 0.0,
            by_field: false,
            reason: None,
        }
    }

    /// Two robots a pitch apart; robot 1 folded.
    pub(super) fn two() -> (FocalPlane, JointAngles, JointAngles) {
        let plane = FocalPlane::new(&Layout::hex(2, 22.4), RobotGeometry::paper_bench());
        assert_eq!(plane.neighbours(0), &[1]);
        // Robot 0 from folded to its arm stretched out at 60 degrees, away
        // from folded robot 1.
        (plane, JointAngles::FOLDED, JointAngles::new(60.0, 0.0))
    }

    /// Robot 1 starts reaching out to where robot 0's fibre goes (alpha
    /// 120, beta 0 puts both tips at the same point) and folds after 20 s;
    /// robot 0 waits until it is folded and deploys (`two`). The paths and
    /// the targets.
    pub(super) fn held() -> (FocalPlane, Vec<RobotTrajectory>, [JointAngles; 2]) {
        let (plane, start, target) = two();
        let out = JointAngles::new(120.0, 0.0);
        let theirs = through(&plane, 1, &[out, JointAngles::FOLDED], 20.0);
        let folded_s = theirs.end_s();
        let paths = vec![through(&plane, 0, &[start, target], folded_s), theirs];
        verified(&plane, &paths);
        (plane, paths, [target, JointAngles::FOLDED])
    }

    pub(super) fn shortener<'p>(plane: &'p FocalPlane, paths: &[RobotTrajectory]) -> Shortener<'p> {
        Shortener {
            plane,
            speed: paths.iter().map(|p| speed_of(plane, p)).collect(),
            margin_mm: MARGIN_MM,
            step_s: 0.25,
            lattice_s: STEP_S,
            blocker: Cell::new(None),
            barring: RefCell::default(),
            // A test's shortener lives for the test.
            waits: Box::leak(Box::default()),
        }
    }

    pub(super) fn verified(plane: &FocalPlane, paths: &[RobotTrajectory]) -> f64 {
        let start = Configuration {
            angles: paths.iter().map(|p| p.at(0.0)).collect(),
        };
        let trajectory = Trajectory {
            robots: paths.to_vec(),
        };
        let report = verify(plane, &start, &trajectory, &VerifyOptions::default());
        assert!(report.ok, "{:?}", report.violations);
        report.min_clearance_mm
    }

    #[test]
    fn a_large_plane_may_take_a_lead_per_hundred_robots() {
        assert_eq!(most_leads(19), LEADS);
        assert_eq!(most_leads(899), LEADS);
        assert_eq!(most_leads(1000), 10);
        assert_eq!(most_leads(5000), 50);
    }

    /// `two`, robot 0 waiting 5 s and then detouring through alpha 200 on
    /// its way to its target: the paths and the targets.
    fn wait_and_detour() -> (FocalPlane, Vec<RobotTrajectory>, [JointAngles; 2]) {
        let (plane, start, target) = two();
        let detour = [start, JointAngles::new(200.0, 180.0), target];
        let paths = vec![
            through(&plane, 0, &detour, 5.0),
            through(&plane, 1, &[JointAngles::FOLDED], 0.0),
        ];
        (plane, paths, [target, JointAngles::FOLDED])
    }

    #[test]
    fn a_needless_wait_and_detour_are_cut_to_the_straight_move() {
        let (plane, mut paths, targets) = wait_and_detour();
        let (g, target) = (&plane.geometry, targets[0]);
        let mut outcomes: Vec<RobotOutcome> = paths.iter().map(arrived).collect();
        let before = outcomes[0].arrival_s;
        let passes = RefCell::new(Vec::new());
        let taken = shorten(
            &plane,
            &mut paths,
            &mut outcomes,
            &targets,
            MARGIN_MM,
            0.25,
            (900, 0.0),
            &|p| passes.borrow_mut().push(p),
        );
        assert!(taken >= 1);
        // Each pass is told, the first from where the plan stood.
        let passes = passes.into_inner();
        assert!(passes.len() >= 2, "{passes:?}");
        assert_eq!(
            passes[0],
            Progress::Shortening {
                lattice_s: STEP_S,
                latest_s: before,
                lower_bound_s: 0.0
            }
        );
        let straight = (60.0 / g.alpha_speed_dps).max(180.0 / g.beta_speed_dps);
        assert!(before > straight + 20.0, "{before} s");
        assert!(
            (outcomes[0].arrival_s - straight).abs() < 1e-9,
            "{} s",
            outcomes[0].arrival_s
        );
        assert_eq!(paths[0].at(f64::INFINITY), target);
        assert!((paths[0].end_s() - straight).abs() < 1e-9);
        verified(&plane, &paths);
    }

    #[test]
    fn a_plan_ending_at_its_lower_bound_is_left_as_it_is() {
        let (plane, mut paths, targets) = wait_and_detour();
        let before = paths.clone();
        let mut outcomes: Vec<RobotOutcome> = paths.iter().map(arrived).collect();
        let bound = outcomes[0].arrival_s;
        let taken = shorten(
            &plane,
            &mut paths,
            &mut outcomes,
            &targets,
            MARGIN_MM,
            0.25,
            (900, bound),
            &|p| panic!("a pass at the lower bound: {p}"),
        );
        assert_eq!(taken, 0);
        assert!(paths == before);
        assert_eq!(outcomes[0].arrival_s, bound);
    }

    /// Robot 0 of `held` going straight to `target` at once.
    pub(super) fn straight_at_once(
        plane: &FocalPlane,
        paths: &[RobotTrajectory],
        target: JointAngles,
    ) -> RobotTrajectory {
        let g = &plane.geometry;
        finished(
            &paths[0],
            0.0,
            target,
            g.alpha_speed_dps,
            g.beta_speed_dps,
            Finish::Straight,
        )
    }
}
