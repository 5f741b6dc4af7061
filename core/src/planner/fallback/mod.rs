//! Beyond the paper: the fallback that finishes what the potential field
//! leaves undone.
//!
//! CAPF is a local method: robots end up in deadlocks (two arms barring each
//! other's sweep) or oscillate. From the configuration where the field
//! stopped, the fallback takes the stuck robots and every robot that can
//! touch them (the **cluster**, grown ring by ring until an attempt
//! succeeds) and moves them in **waves**: in each wave a set of cluster
//! robots no two of which can touch moves, each along a path searched on a
//! 1-degree grid of its own joint space ([`search`]) around robots that stand
//! still. An attempt has three parts:
//!
//! 1. **fold**: the cluster retracts (beta 180 degrees) from where it stands;
//! 2. **turn**: folded, each robot turns its first arm to where part 3 starts;
//! 3. **deploy**: the retraction *from the targets* (every other robot where
//!    it stands), planned the same way and played backwards, as the SDSS-V
//!    production planner plans from the folded state in reverse.
//!
//! A folded robot is a 15 mm stick through its base, and it can trap an arm
//! that reaches past it; so a robot whose fold disc another arm reaches
//! into folds after that arm, a folded robot may turn to let an arm out
//! ([`dead_end::make_way`]), and a retraction that meets a dead end is
//! tried again in other (seeded) orders. Where no attempt brings a cluster
//! in, a partial one ([`attempt_partly`]) brings in the robots that can go
//! through. Each wave is safe by construction (cells keep a margin to
//! everything standing still, steps near contact are checked in between,
//! and nothing else in reach moves); the whole plan is verified
//! independently anyway.

use std::collections::BTreeSet;

use rustc_hash::FxHashMap;

use crate::focal_plane::FocalPlane;
use crate::robot::JointAngles;
use crate::trajectory::RobotTrajectory;

mod attempt;
mod dead_end;
mod memo;
mod pair;
mod retract;
mod search;
mod sweep;
mod timing;

use attempt::{attempt_partly, find_attempt, straight_waves};
use dead_end::PairMemo;
use retract::advance;
use sweep::Sweep;

/// Orders of precedence tried for a retraction.
const RETRACT_ORDERS: usize = 6;

/// A cluster is grown by at most this many rings of neighbours...
const CLUSTER_GROWTH: usize = 1;
/// ...and attempted only up to this many robots. A 500-robot plane where
/// the field leaves 218 robots short needs one cluster of all 500 (with a
/// limit of 64, 104 robots stayed short; without, all arrive, in 3.6 s of
/// planning now, `csa plan --layout hex:500 --seed 0`); at 5000 robots a
/// limit of 4096 brought no more robots in and took half as long again
/// (`docs/algorithm.md`). Past it, [`Limits::WHOLE`] is what the planner
/// tries next.
const MAX_CLUSTER: usize = 1024;

/// At most this many path searches to find a robot that can make way.
const MAKE_WAY_SEARCHES: usize = 300;

/// What the fallback did.
#[derive(Debug, Default)]
pub(crate) struct Report {
    /// Waves run.
    pub waves: usize,
    /// When the last wave ended (s).
    pub end_s: f64,
    /// Robots still short of their target, with the reason.
    pub unresolved: Vec<(usize, String)>,
}

/// One wave: the robots that move together (no two of them can touch) and
/// each one's path of grid cells.
type Wave = Vec<(usize, Vec<JointAngles>)>;

/// How far [`resolve`] goes: the largest cluster it attempts whole and
/// the most passes it makes over what is still short.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Limits {
    max_cluster: usize,
    passes: usize,
}

impl Limits {
    /// The planner's.
    pub(crate) const DEFAULT: Self = Self {
        max_cluster: MAX_CLUSTER,
        passes: PASSES,
    };

    /// Every cluster attempted whole, however large: for a plane whose
    /// fallback from the start configuration left robots short within
    /// [`Limits::DEFAULT`]. There nearly every robot is in one cluster,
    /// and the partial attempt it gets past [`MAX_CLUSTER`] can leave a
    /// knot of a few robots that no later pass brings in; attempted whole,
    /// all 5000 robots of `hex:5000` seeds 7, 34 and 38 arrived
    /// (`docs/algorithm.md`).
    /// Not the default: on seeds 12, 13 and 28 of the same suite, whose
    /// partial attempts brought every robot in, the whole attempts ended
    /// 1.7 to 4.5 s later.
    pub(crate) const WHOLE: Self = Self {
        max_cluster: usize::MAX,
        passes: PASSES,
    };

    /// Whether these limits can leave a cluster of `plane` unattempted:
    /// it has more working robots than the largest cluster attempted.
    pub(crate) fn bind(&self, plane: &FocalPlane) -> bool {
        plane.robots.iter().filter(|r| r.enabled).count() > self.max_cluster
    }
}

/// Moves the robots not yet at their targets (within `tolerance_deg`) from
/// `angles`, starting at `t0` (s), within `limits`: appends to `paths`,
/// updates `angles`, and sets `arrival_s` of each robot it brings to its
/// target.
#[allow(clippy::too_many_arguments)]
pub(crate) fn resolve(
    plane: &FocalPlane,
    angles: &mut [JointAngles],
    targets: &[JointAngles],
    paths: &mut [RobotTrajectory],
    arrival_s: &mut [Option<f64>],
    t0: f64,
    margin_mm: f64,
    tolerance_deg: f64,
    limits: Limits,
) -> Report {
    let n = plane.len();
    let _memo = memo::install(n);
    let mut r = Resolver {
        plane,
        targets,
        angles,
        paths,
        arrival_s,
        t0,
        margin_mm,
        tolerance_deg,
        limits,
        history: (0..n).map(|_| Vec::new()).collect(),
        pairs: PairMemo::default(),
        barren: Barren::default(),
        report: Report {
            end_s: t0,
            ..Report::default()
        },
    };
    // A cluster too large to attempt whole gets a partial attempt, which
    // leaves the robots it could not bring through where they stand, among
    // neighbours now at their targets: from there their clusters are small
    // enough for a whole attempt (with its make-way, pair and growth
    // moves). So the stuck robots are taken again while a pass moves
    // anyone. With one pass, such a plan from the start configuration left
    // robots short and the one from where the field stopped was kept, the
    // field's 40 s and all (`docs/algorithm.md`).
    for _ in 0..limits.passes {
        let mut stuck = vec![false; n];
        for i in (0..n).filter(|&i| plane.robots[i].enabled && !r.at_target(i)) {
            stuck[i] = true;
        }
        if !stuck.contains(&true) {
            break;
        }
        // Clusters: the stuck robots and every robot that can touch them,
        // split into groups that cannot touch each other; each is
        // attempted on its own, grown by one more ring if it fails.
        let waves_before = r.report.waves;
        r.report.unresolved.clear();
        for seeds in groups(plane, &ring(plane, &stuck)) {
            r.group(seeds);
        }
        if r.report.unresolved.is_empty() || r.report.waves == waves_before {
            break;
        }
    }
    r.report
}

/// [`resolve`]'s inputs and what it has planned so far.
struct Resolver<'a> {
    plane: &'a FocalPlane,
    targets: &'a [JointAngles],
    angles: &'a mut [JointAngles],
    paths: &'a mut [RobotTrajectory],
    arrival_s: &'a mut [Option<f64>],
    t0: f64,
    margin_mm: f64,
    tolerance_deg: f64,
    limits: Limits,
    /// Every robot's fallback moves so far: their sweeps and when they
    /// end (s). A move starts once the robot's own previous move and
    /// every earlier-wave move of a neighbour whose sweep it meets have
    /// ended; a later-wave move that meets it waits for it in turn, so two
    /// moves that meet keep their wave order and all others may overlap
    /// in time.
    history: Vec<Vec<(Sweep, f64)>>,
    /// Attempts that meet the same dead end ask the same pair searches.
    pairs: PairMemo,
    barren: Barren,
    report: Report,
}

impl Resolver<'_> {
    /// Whether robot `i` stands at its target in `angles`.
    fn at_target_in(&self, i: usize, angles: &[JointAngles]) -> bool {
        let t = self.targets[i];
        (angles[i].alpha - t.alpha).abs() < self.tolerance_deg
            && (angles[i].beta - t.beta).abs() < self.tolerance_deg
    }

    fn at_target(&self, i: usize) -> bool {
        self.at_target_in(i, self.angles)
    }

    /// Schedules `waves` and marks every robot they bring to its target
    /// as arrived at the end of its own last move.
    fn apply(&mut self, waves: &[Wave]) {
        self.report.waves += waves.len();
        schedule(
            self.plane,
            waves,
            self.paths,
            self.angles,
            &mut self.history,
            self.t0,
            self.margin_mm,
            &mut self.report,
        );
        for (i, _) in waves.iter().flatten() {
            if self.at_target(*i) {
                self.arrival_s[*i] = Some(self.paths[*i].end_s());
            }
        }
    }

    /// The cluster's whole attempt ([`find_attempt`]) from where the
    /// robots stand.
    fn find_attempt(&mut self, seeds: &[usize]) -> Option<(Vec<usize>, Vec<Wave>)> {
        find_attempt(
            self.plane,
            self.angles,
            self.targets,
            seeds,
            self.limits.max_cluster,
            self.margin_mm,
            &mut self.pairs,
        )
    }

    /// One group of a pass: its whole attempt, else straight waves and the
    /// whole attempt again, else a partial attempt if that brings in more;
    /// the robots still short go to the report with the reason.
    fn group(&mut self, seeds: Vec<usize>) {
        let plane = self.plane;
        // What came to nothing before comes to nothing again.
        if let Some((reads, why)) = self.barren.get(&seeds)
            && *reads == reads_of(plane, self.angles, &seeds)
        {
            self.report.unresolved.extend(why.iter().cloned());
            return;
        }
        let group_start = self.report.waves;
        let enabled: Vec<usize> = seeds
            .iter()
            .copied()
            .filter(|&i| plane.robots[i].enabled)
            .collect();
        let mut found = self.find_attempt(&seeds);
        // No fold-and-deploy from here: send whoever can go straight to
        // its target, then try again from the new configuration. Not for a
        // cluster too large to attempt whole: the partial attempt that
        // follows folds those robots again (`csa plan --layout hex:5000
        // --seed 0`: 61.8 s of coordination and 5000 of 5000 robots without
        // the straight waves, 79.3 s and 4998 with them).
        if found.is_none() && enabled.len() <= self.limits.max_cluster {
            let direct = straight_waves(plane, self.angles, self.targets, &enabled, self.margin_mm);
            if !direct.is_empty() {
                self.apply(&direct);
                found = self.find_attempt(&seeds);
            }
        }
        if let Some((_, waves)) = found {
            self.apply(&waves);
            return;
        }
        // No attempt brings the whole cluster in (or it is too large to
        // try): bring in whom a partial one can, if that is more.
        let mut partial = attempt_partly(
            plane,
            self.angles,
            self.targets,
            &enabled,
            self.margin_mm,
            &mut self.pairs,
        );
        let mut after = self.angles.to_vec();
        for wave in &partial.waves {
            advance(&mut after, wave);
        }
        let arrived =
            |a: &[JointAngles]| enabled.iter().filter(|&&i| self.at_target_in(i, a)).count();
        if arrived(&after) > arrived(self.angles) {
            self.apply(&partial.waves);
        } else {
            // Its reasons are of a configuration not taken.
            partial.left_out.clear();
        }
        let mut why = Vec::new();
        for &i in &seeds {
            if plane.robots[i].enabled && !self.at_target(i) {
                let reason = match partial.left_out.iter().position(|(j, _)| *j == i) {
                    Some(k) => partial.left_out.swap_remove(k).1,
                    None => "deadlocked, and no collision-free way to its target was found \
                             with the robots around it folded and redeployed"
                        .to_string(),
                };
                why.push((i, reason));
            }
        }
        if self.report.waves == group_start {
            let reads = reads_of(plane, self.angles, &seeds);
            self.barren.insert(seeds, (reads, why.clone()));
        }
        self.report.unresolved.extend(why);
    }
}

/// Groups of [`resolve`] whose pass moved nobody, by their robots: what
/// their attempts read ([`reads_of`]) and why each robot stays.
type Barren = FxHashMap<Vec<usize>, (Vec<u64>, Vec<(usize, String)>)>;

/// The most passes of [`resolve`] over what is still short.
const PASSES: usize = 3;

/// The angles an attempt on the group `seeds` reads (their bits): of the
/// robots of the cluster grown by [`CLUSTER_GROWTH`] and of every robot
/// that can touch one of those, which stand still around its moves.
// A set of the robots reached rather than [`ring`]'s flags: a few dozen
// robots of a plane of thousands, read for every barren group of a pass.
fn reads_of(plane: &FocalPlane, angles: &[JointAngles], seeds: &[usize]) -> Vec<u64> {
    let mut reach: BTreeSet<usize> = seeds.iter().copied().collect();
    for _ in 0..=CLUSTER_GROWTH {
        let grown: Vec<usize> = reach
            .iter()
            .flat_map(|&i| plane.neighbours(i).iter().copied())
            .collect();
        reach.extend(grown);
    }
    reach
        .into_iter()
        .flat_map(|i| [angles[i].alpha.to_bits(), angles[i].beta.to_bits()])
        .collect()
}

/// Appends `waves` to the paths, each move as early as the sweeps allow
/// (see `history` in [`resolve`]).
#[allow(clippy::too_many_arguments)]
fn schedule(
    plane: &FocalPlane,
    waves: &[Wave],
    paths: &mut [RobotTrajectory],
    angles: &mut [JointAngles],
    history: &mut [Vec<(Sweep, f64)>],
    t0: f64,
    margin_mm: f64,
    report: &mut Report,
) {
    for wave in waves {
        for (i, cells) in wave {
            let sweep = Sweep::new(plane, *i, cells);
            let own = history[*i].last().map_or(t0, |m| m.1);
            // When each neighbour's last move that meets this one's sweep
            // ends.
            let waits: Vec<f64> = plane
                .neighbours(*i)
                .iter()
                .map(|&k| {
                    history[k]
                        .iter()
                        .filter(|m| !m.0.clear_of(&sweep, margin_mm))
                        .map(|m| m.1)
                        .fold(f64::NEG_INFINITY, f64::max)
                })
                .collect();
            let sweep_start = waits.iter().copied().fold(own, f64::max);
            let start = timing::earliest_start(plane, *i, cells, paths, &waits, own, sweep_start);
            let end = run_move(plane, *i, cells, paths, angles, start);
            report.end_s = report.end_s.max(end);
            history[*i].push((sweep, end));
        }
    }
}

/// Whether the fallback should start from the start configuration rather
/// than from where the field left the robots `short`: when the clusters it
/// would fold (the robots short and every robot that can touch one) hold
/// at least half of the working robots. Then the field's motion is mostly
/// folded away again, and dropping it saves its time (`docs/algorithm.md`:
/// 100 bench scenarios, mean coordination 45.2 s with this rule, 47.7 s
/// when the clusters must hold every robot, 78.8 s never). A plane beyond
/// one cluster gets a partial attempt from there ([`attempt_partly`]):
/// from a configuration drawn like the targets rather than one the field
/// jammed, more robots can retract (`csa plan --layout hex:5000 --seed 0`:
/// 4992 of 5000 arrive against 4899 from where the field stopped).
pub(crate) fn from_start_pays(plane: &FocalPlane, short: &[bool]) -> bool {
    let working = plane.robots.iter().filter(|r| r.enabled).count();
    let folded = ring(plane, short)
        .iter()
        .zip(&plane.robots)
        .filter(|(m, r)| **m && r.enabled)
        .count();
    2 * folded >= working
}

/// The robots marked and every robot that can touch one of them.
fn ring(plane: &FocalPlane, marked: &[bool]) -> Vec<bool> {
    let mut out = marked.to_vec();
    for (i, _) in marked.iter().enumerate().filter(|(_, m)| **m) {
        for &k in plane.neighbours(i) {
            out[k] = true;
        }
    }
    out
}

/// The marked robots split into groups no two of which can touch (the
/// connected components of the neighbour graph restricted to them).
fn groups(plane: &FocalPlane, marked: &[bool]) -> Vec<Vec<usize>> {
    let mut seen = vec![false; marked.len()];
    let mut out = Vec::new();
    for start in 0..marked.len() {
        if !marked[start] || seen[start] {
            continue;
        }
        seen[start] = true;
        let mut group = vec![start];
        let mut k = 0;
        while k < group.len() {
            for &j in plane.neighbours(group[k]) {
                if marked[j] && !seen[j] {
                    seen[j] = true;
                    group.push(j);
                }
            }
            k += 1;
        }
        group.sort_unstable();
        out.push(group);
    }
    out
}

/// Appends robot `i`'s move along `cells` to its path from time `t` (s),
/// at full speed; returns when it stops.
fn run_move(
    plane: &FocalPlane,
    i: usize,
    cells: &[JointAngles],
    paths: &mut [RobotTrajectory],
    angles: &mut [JointAngles],
    t: f64,
) -> f64 {
    let path = &mut paths[i];
    // From where the path really stands (dropped steps leave it up to 1e-3
    // degrees from the planned cell).
    let from = path.at(f64::INFINITY);
    let mv = timing::timed_move(plane, i, from, cells, t);
    for (p, m) in [(&mut path.alpha, mv.alpha), (&mut path.beta, mv.beta)] {
        if p.end_s() < t {
            p.points.push(m.points[0]);
        }
        p.points.extend_from_slice(&m.points[1..]);
    }
    angles[i] = path.at(f64::INFINITY);
    path.end_s().max(t)
}

#[cfg(test)]
pub(super) mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::attempt::Partial;
    use super::retract::{Scope, retract};
    use super::*;
    use crate::assignment::{AssignmentOptions, assign};
    use crate::focal_plane::Configuration;
    use crate::trajectory::Trajectory;
    use crate::verify::{VerifyOptions, verify};
    use crate::{Scenario, ScenarioSpec};

    /// The limits bind on a plane with more working robots than their
    /// largest cluster, and [`Limits::WHOLE`] never does.
    #[test]
    fn limits_bind_past_their_largest_cluster() {
        let layout = crate::layout::Layout::hex(19, 22.4);
        let mut plane = FocalPlane::new(&layout, crate::robot::RobotGeometry::paper_bench());
        assert!(!Limits::DEFAULT.bind(&plane));
        assert!(!Limits::WHOLE.bind(&plane));
        let small = Limits {
            max_cluster: 18,
            passes: PASSES,
        };
        assert!(small.bind(&plane));
        plane.robots[4].enabled = false;
        assert!(!small.bind(&plane));
    }

    /// The waves from `start`, each starting when the one before has
    /// ended: where the robots end, and the verifier's report on their
    /// paths.
    pub(super) fn run_and_verify(
        plane: &FocalPlane,
        start: &[JointAngles],
        waves: &[Wave],
    ) -> (Vec<JointAngles>, crate::verify::VerifyReport) {
        let mut angles = start.to_vec();
        let mut paths: Vec<RobotTrajectory> = (0..plane.len())
            .map(|r| timing::timed_move(plane, r, start[r], &[start[r]], 0.0))
            .collect();
        let mut t = 0.0_f64;
        for wave in waves {
            let mut end = t;
            for (i, cells) in wave {
                end = end.max(run_move(plane, *i, cells, &mut paths, &mut angles, t));
            }
            t = end;
        }
        let report = verify(
            plane,
            &Configuration {
                angles: start.to_vec(),
            },
            &Trajectory { robots: paths },
            &VerifyOptions::default(),
        );
        (angles, report)
    }

    /// A partial attempt around a robot that stays at its start: the
    /// robots whose targets it stands on do not go (each with the
    /// reason), others arrive, and its waves, run one after the other,
    /// verify.
    #[test]
    fn a_partial_attempt_goes_round_a_robot_that_stays() {
        let plane = FocalPlane::bench19();
        let margin = 0.1;
        let (mut cases, mut arrived) = (0, 0);
        for seed in 0..8 {
            let s = Scenario::generate(&plane, &ScenarioSpec::uniform(&plane, seed)).unwrap();
            let a = assign(&plane, &s.start, &s.targets, &AssignmentOptions::default()).unwrap();
            let targets = a.final_configuration().angles;
            let start = s.start.angles.clone();
            let barred = |k: usize, j: usize| {
                plane
                    .capsule(j, targets[j])
                    .clearance(&plane.capsule(k, start[k]))
                    < margin
            };
            // The robot that stays: the one whose start bars most targets.
            let bars = |k: usize| {
                plane
                    .neighbours(k)
                    .iter()
                    .filter(|&&j| barred(k, j))
                    .count()
            };
            let k = (0..plane.len()).max_by_key(|&k| bars(k)).unwrap();
            if bars(k) == 0 {
                continue;
            }
            let cluster: Vec<usize> = (0..plane.len()).filter(|&i| i != k).collect();
            let Partial { waves, left_out } = attempt_partly(
                &plane,
                &start,
                &targets,
                &cluster,
                margin,
                &mut PairMemo::default(),
            );
            if waves.is_empty() {
                continue;
            }
            cases += 1;
            let (angles, report) = run_and_verify(&plane, &start, &waves);
            let at_target = |i: usize| {
                (angles[i].alpha - targets[i].alpha).abs() < 0.01
                    && (angles[i].beta - targets[i].beta).abs() < 0.01
            };
            assert_eq!(angles[k], start[k], "seed {seed}: robot {k} stays");
            for &j in plane.neighbours(k) {
                assert!(!(barred(k, j) && at_target(j)), "seed {seed}: robot {j}");
            }
            // Everyone left out is told why, and nobody else.
            for &i in &cluster {
                let told = left_out.iter().filter(|(j, _)| *j == i).count();
                assert_eq!(told, usize::from(!at_target(i)), "seed {seed}: robot {i}");
            }
            arrived += cluster.iter().filter(|&&i| at_target(i)).count();
            assert!(report.ok, "seed {seed}: {:?}", report.violations);
        }
        assert!(cases > 0 && arrived > 0, "{cases} cases, {arrived} arrived");
    }

    /// Where the first pass of the fallback on `hex:5000` seed 4 (a
    /// partial attempt from the start configuration, `csa plan --layout
    /// hex:5000 --seed 4 --revisions 0`) left robots 3205 and 3404 unable
    /// to retract from where they stood, and 3405 and 3610 with targets
    /// too near them, among neighbours at their targets (`testdata/`:
    /// every robot within three rings of them, the plane here; an
    /// attempt reads no farther). From there, where the second pass
    /// starts, the whole attempts of their small clusters bring all four
    /// in, and the waves verify.
    #[test]
    fn a_later_pass_brings_in_what_a_partial_attempt_left_out() {
        let full = crate::layout::Layout::named("hex:5000").unwrap().unwrap();
        let fixture = include_str!("testdata/left_out_hex5000_seed4.csv");
        let rows: Vec<Vec<f64>> = fixture
            .lines()
            .filter(|l| !l.starts_with('#'))
            .skip(1)
            .map(|line| line.split(',').map(|x| x.parse().unwrap()).collect())
            .collect();
        let layout = crate::layout::Layout {
            sites: rows.iter().map(|v| full.sites[v[0] as usize]).collect(),
        };
        let plane = FocalPlane::new(&layout, crate::robot::RobotGeometry::paper_bench());
        let angles_of = |k: usize| -> Vec<JointAngles> {
            rows.iter()
                .map(|v| JointAngles::new(v[k], v[k + 1]))
                .collect()
        };
        let (mut angles, targets) = (angles_of(1), angles_of(3));
        // The four, by their index here.
        let short: Vec<usize> = [3205, 3404, 3405, 3610]
            .iter()
            .map(|&r| rows.iter().position(|v| v[0] as usize == r).unwrap())
            .collect();
        let tolerance = 0.01;
        let at_target = |a: &[JointAngles], i: usize| {
            (a[i].alpha - targets[i].alpha).abs() < tolerance
                && (a[i].beta - targets[i].beta).abs() < tolerance
        };
        for i in 0..plane.len() {
            assert_eq!(at_target(&angles, i), !short.contains(&i), "robot {i}");
        }
        let start = angles.clone();
        let standing = Configuration {
            angles: start.clone(),
        };
        if let Err(problem) = plane.check_configuration(&standing) {
            panic!("{problem:?}");
        }
        let mut paths: Vec<RobotTrajectory> = (0..plane.len())
            .map(|r| timing::timed_move(&plane, r, start[r], &[start[r]], 0.0))
            .collect();
        let mut arrival = vec![None; plane.len()];
        let report = resolve(
            &plane,
            &mut angles,
            &targets,
            &mut paths,
            &mut arrival,
            0.0,
            0.1,
            tolerance,
            Limits::DEFAULT,
        );
        assert!(report.unresolved.is_empty(), "{:?}", report.unresolved);
        for i in short {
            assert!(at_target(&angles, i), "robot {i} at {:?}", angles[i]);
        }
        let verified = verify(
            &plane,
            &Configuration { angles: start },
            &Trajectory { robots: paths },
            &VerifyOptions::default(),
        );
        assert!(verified.ok, "{:?}", verified.violations);
    }

    /// Where a retraction of the whole `hex:5000` plane from its targets
    /// (seed 0) came to a dead end: robots 3945 and 4166 unfolded, each
    /// the only robot in the other's way, among folded neighbours.
    const BARRING_PAIR: [(usize, f64, f64); 24] = [
        (3521, 153.21060573348288, 180.0),
        (3522, 45.7547814727596, 180.0),
        (3523, 311.0372496077371, 180.0),
        (3729, 185.45793830467125, 180.0),
        (3730, 300.0318164404343, 180.0),
        (3731, 123.38142593395438, 180.0),
        (3732, 225.15023902487346, 180.0),
        (3943, 222.51759627334576, 180.0),
        (3944, 184.43025814588842, 180.0),
        (3945, 359.45507084830535, 285.2648350975052),
        (3946, 254.92412580504515, 180.0),
        (3947, 248.0017033560962, 180.0),
        (4164, 328.11948814202304, 180.0),
        (4165, 0.05230990270640845, 180.0),
        (4166, 128.04643965428914, 57.85281803229081),
        (4167, 195.1977746686603, 180.0),
        (4168, 56.125455389640365, 180.0),
        (4391, 133.20009649732626, 180.0),
        (4392, 354.9372672159763, 180.0),
        (4393, 171.24014617256393, 180.0),
        (4394, 46.90855394974248, 180.0),
        (4624, 59.04675341276415, 180.0),
        (4625, 136.12086851203824, 180.0),
        (4626, 120.57692552336886, 180.0),
    ];

    /// The pair retracts: making way for one of the two used to hand the
    /// room back before it moved (a cycle), and the nearby poses alone did
    /// not free it. The waves, run one after the other, verify.
    #[test]
    fn two_arms_barring_each_other_retract() {
        let layout = crate::layout::Layout::named("hex:5000").unwrap().unwrap();
        let plane = FocalPlane::new(&layout, crate::robot::RobotGeometry::paper_bench());
        let mut angles = vec![JointAngles::new(0.0, 180.0); plane.len()];
        for &(i, alpha, beta) in &BARRING_PAIR {
            angles[i] = JointAngles::new(alpha, beta);
        }
        let start = angles.clone();
        let cluster: Vec<usize> = BARRING_PAIR.iter().map(|f| f.0).collect();
        let aim: Vec<f64> = angles.iter().map(|a| a.alpha).collect();
        let (waves, done) = retract(
            &plane,
            &mut angles,
            &cluster,
            &aim,
            0.1,
            Scope::AsMany,
            &mut PairMemo::default(),
        );
        assert!(
            done,
            "3945 at {:?}, 4166 at {:?}",
            angles[3945], angles[4166]
        );
        let (_, report) = run_and_verify(&plane, &start, &waves);
        assert!(report.ok, "{:?}", report.violations);
    }
}
