//! Ways out of a retraction's dead end, where no robot left to retract
//! finds a path with the others standing still: a neighbour moves aside
//! ([`make_way`]), two arms barring each other retract together
//! ([`barring_pair`], a search of the pair's joint space in
//! [`super::pair`]), or a third arm in the way of one of them steps aside
//! first ([`aside_for_pair`]).

use super::pair;
use super::retract::fold_disc_mm;
use super::search::{Goal, reachable_without, search};
use super::{MAKE_WAY_SEARCHES, Wave};
use crate::collision::point_segment_distance;
use crate::focal_plane::FocalPlane;
use crate::robot::JointAngles;

/// When no robot of `stuck` can retract: a neighbour in `cluster` moves to
/// a nearby pose (its arms turned by up to 120 and 60 degrees, folded or
/// not) from where it no longer bars one of them; the nearest such pose
/// whose path goes no long way round ([`PATIENCE_S`]), or else the
/// quickest to reach of those found within [`MAKE_WAY_SEARCHES`], `None`
/// if there is none. With the stuck robot it is for. `wide`: poses up to
/// 180 degrees away, and only for neighbours that are not folded.
///
/// Played backwards in a deploy, the move aside is the neighbour's last
/// move to its target, around the robot it made way for, which stands at
/// its own target by then: the nearest pose alone took `hex:1000` seed 0's
/// robot 761 out 60 degrees along a path 9.7 s longer than the straight
/// turn, and it arrived last, at 49.5 s (43.5 s with this rule, `csa plan
/// --layout hex:1000 --seed 0 --revisions 0`).
pub(super) fn make_way(
    plane: &FocalPlane,
    angles: &[JointAngles],
    stuck: &[usize],
    cluster: &[bool],
    near: &Near,
    margin_mm: f64,
    wide: bool,
) -> Option<(usize, usize, Vec<JointAngles>)> {
    let g = &plane.geometry;
    let reach = fold_disc_mm(plane) + margin_mm + g.collision_end_mm;
    // Candidate moves (degrees), nearest first.
    let offsets = aside_offsets(wide);
    let mut budget = MAKE_WAY_SEARCHES;
    let mut trial = angles.to_vec();
    // The quickest move aside found so far, taken if none is direct.
    let mut best: Option<(f64, usize, usize, Vec<JointAngles>)> = None;
    'search: for &i in stuck {
        let arm = plane.capsule(i, angles[i]).segment;
        for &j in plane.neighbours(i) {
            if !cluster[j]
                || near.0[j]
                || (wide && angles[j].beta == 180.0)
                || point_segment_distance(plane.robots[j].base, arm) > reach
                || !reachable_without(plane, i, angles, Goal::Retracted, margin_mm, &[j])
            {
                continue;
            }
            let here = angles[j];
            for &(da, db) in &offsets {
                // A folded neighbour may unfold part way too: turning alone,
                // its stick (7.6 mm past the base) can stay where the arm
                // it traps needs to pass (bench seed 13: the last robot of
                // a retraction from the targets, 0.12 mm from a folded
                // stick). It retracts again in a later wave.
                let goal = JointAngles::new(here.alpha + da, here.beta + db);
                if !aside_pose_clear(plane, angles, j, goal, margin_mm) {
                    continue;
                }
                if budget == 0 {
                    break 'search;
                }
                budget -= 1;
                trial[j] = goal;
                let frees = search(plane, i, &trial, Goal::Retracted, margin_mm).is_some();
                trial[j] = here;
                if !frees {
                    continue;
                }
                if let Some(path) = search(plane, j, angles, Goal::Exact(goal), margin_mm) {
                    if detour_s(plane, &path) <= PATIENCE_S {
                        return Some((i, j, path));
                    }
                    let s = path_s(plane, &path);
                    if best.as_ref().is_none_or(|(b, ..)| s < *b) {
                        best = Some((s, i, j, path));
                    }
                }
            }
        }
    }
    best.map(|(_, i, j, path)| (i, j, path))
}

/// A path longer than the straight line between its ends by more than this
/// (s at full speed) goes a long way round an arm standing still.
const PATIENCE_S: f64 = 2.0;

/// How long (s) `path` takes at full speed.
fn path_s(plane: &FocalPlane, path: &[JointAngles]) -> f64 {
    let g = &plane.geometry;
    path.windows(2).map(|w| g.move_time_s(w[0], w[1])).sum()
}

/// How much longer (s) `path` takes at full speed than the straight line
/// between its ends.
fn detour_s(plane: &FocalPlane, path: &[JointAngles]) -> f64 {
    match (path.first(), path.last()) {
        (Some(&a), Some(&b)) => path_s(plane, path) - plane.geometry.move_time_s(a, b),
        _ => 0.0,
    }
}

/// The moves a neighbour making way tries (degrees, alpha and beta),
/// nearest first: nearby poses, or (`wide`) farther ones.
fn aside_offsets(wide: bool) -> Vec<(f64, f64)> {
    let mut offsets: Vec<(f64, f64)> = Vec::new();
    let (na, nb, step) = if wide { (12, 12, 15.0) } else { (6, 3, 20.0) };
    for da in (-na..=na).map(|k| f64::from(k) * step) {
        for db in (-nb..=nb).map(|k| f64::from(k) * step) {
            if da != 0.0 || db != 0.0 {
                offsets.push((da, db));
            }
        }
    }
    offsets.sort_by(|x, y| (x.0.abs() + x.1.abs()).total_cmp(&(y.0.abs() + y.1.abs())));
    offsets
}

/// Whether robot `j` at `goal` is within its joint ranges and keeps
/// `margin_mm` (mm) from its neighbours as they stand.
fn aside_pose_clear(
    plane: &FocalPlane,
    angles: &[JointAngles],
    j: usize,
    goal: JointAngles,
    margin_mm: f64,
) -> bool {
    let g = &plane.geometry;
    if !(g.alpha_range.contains(goal.alpha) && g.beta_range.contains(goal.beta)) {
        return false;
    }
    let c = plane.capsule(j, goal);
    plane
        .neighbours(j)
        .iter()
        .all(|&k| c.clearance(&plane.capsule(k, angles[k])) >= margin_mm)
}

/// The robots within two neighbours of those chosen for a wave's dead
/// ends so far: a choice made for robot j reads the angles of j's
/// neighbours and of theirs, so a robot outside every chosen one's mark
/// can be chosen in the same wave without invalidating any earlier choice.
pub(super) struct Near(Vec<bool>);

impl Near {
    pub(super) fn new(n: usize) -> Self {
        Self(vec![false; n])
    }

    pub(super) fn mark(&mut self, plane: &FocalPlane, j: usize) {
        self.0[j] = true;
        for &k in plane.neighbours(j) {
            self.0[k] = true;
            for &l in plane.neighbours(k) {
                self.0[l] = true;
            }
        }
    }

    pub(super) fn outside(&self, robots: &[usize]) -> Vec<usize> {
        robots.iter().copied().filter(|&i| !self.0[i]).collect()
    }
}

/// The waves of the first pair of neighbours of `todo`, each the only
/// robot in the other's way, that retract together
/// ([`pair::retract_pair`]). The filter is sound: if robot i could not
/// retract even with j gone, no motion of j lets it, and the pair search
/// (up to 200,000 states) would fail.
pub(super) fn barring_pair(
    plane: &FocalPlane,
    angles: &[JointAngles],
    todo: &[usize],
    margin_mm: f64,
    pairs: &mut PairMemo,
) -> Option<Vec<Wave>> {
    todo.iter().find_map(|&i| {
        plane
            .neighbours(i)
            .iter()
            .filter(|&&j| {
                j > i && todo.contains(&j) && bar_each_other(plane, angles, i, j, margin_mm, None)
            })
            .find_map(|&j| pair_search(plane, angles, i, j, margin_mm, pairs))
    })
}

/// Whether robots `i` and `j` could each retract were the other (and
/// `absent`, a third) not there.
fn bar_each_other(
    plane: &FocalPlane,
    angles: &[JointAngles],
    i: usize,
    j: usize,
    margin_mm: f64,
    absent: Option<usize>,
) -> bool {
    let without = |r: usize, other: usize| {
        // `other` twice when there is no third: the same set.
        let gone = [other, absent.unwrap_or(other)];
        reachable_without(plane, r, angles, Goal::Retracted, margin_mm, &gone)
    };
    without(i, j) && without(j, i)
}

/// [`pair::retract_pair`] of robots `i` and `j` from `angles`, remembered
/// in `pairs`.
fn pair_search(
    plane: &FocalPlane,
    angles: &[JointAngles],
    i: usize,
    j: usize,
    margin_mm: f64,
    pairs: &mut PairMemo,
) -> Option<Vec<Wave>> {
    // The pair search reads the two robots' angles and their neighbours'
    // (and the margin): nothing else.
    let key: Vec<u64> = [i, j]
        .iter()
        .chain(plane.neighbours(i))
        .chain(plane.neighbours(j))
        .flat_map(|&k| [angles[k].alpha.to_bits(), angles[k].beta.to_bits()])
        .chain([i as u64, j as u64, margin_mm.to_bits()])
        .collect();
    pairs
        .entry(key)
        .or_insert_with(|| pair::retract_pair(plane, angles, i, j, margin_mm))
        .clone()
}

/// The most pair searches [`aside_for_pair`] makes for one dead end: one
/// that fails fills its 200,000 states (a few seconds).
const ASIDE_PAIR_SEARCHES: usize = 4;

/// Two arms barring each other with a third in the way of one of them
/// (`csa plan --layout hex:500 --seed 781`, the start: robot 421 fully
/// extended, its fibre 1.7 mm from robot 420's base, and robot 353's
/// nearly folded arm across its fold as well; neither 420 nor 353 gone
/// alone lets it retract, so neither [`make_way`] nor [`barring_pair`]
/// applies). The third robot k, of the cluster, steps aside to one of
/// [`make_way`]'s wide poses where that leaves the two barring only each
/// other, then the two retract together: k's move, then the pair's waves.
/// It retracts again in a later wave. Tried only where nothing else moves,
/// so no other plan changes.
pub(super) fn aside_for_pair(
    plane: &FocalPlane,
    angles: &[JointAngles],
    todo: &[usize],
    cluster: &[bool],
    margin_mm: f64,
    pairs: &mut PairMemo,
) -> Option<Vec<Wave>> {
    let offsets = aside_offsets(true);
    let mut budget = MAKE_WAY_SEARCHES;
    let mut pair_budget = ASIDE_PAIR_SEARCHES;
    let mut trial = angles.to_vec();
    for &i in todo {
        for &j in plane.neighbours(i) {
            if j < i || !todo.contains(&j) {
                continue;
            }
            // A robot beside both is tried once: a second try would find
            // the same and only spend the budget.
            let thirds = plane.neighbours(i).iter().chain(
                plane
                    .neighbours(j)
                    .iter()
                    .filter(|k| !plane.neighbours(i).contains(k)),
            );
            for &k in thirds {
                if k == i || k == j || !cluster[k] {
                    continue;
                }
                // Sound, as in `barring_pair`: if the two could not retract
                // with k gone as well, no pose of k helps.
                if !bar_each_other(plane, angles, i, j, margin_mm, Some(k)) {
                    continue;
                }
                let here = angles[k];
                for &(da, db) in &offsets {
                    let goal = JointAngles::new(here.alpha + da, here.beta + db);
                    if !aside_pose_clear(plane, angles, k, goal, margin_mm) {
                        continue;
                    }
                    if budget == 0 {
                        return None;
                    }
                    budget -= 1;
                    trial[k] = goal;
                    let frees = bar_each_other(plane, &trial, i, j, margin_mm, None);
                    let found = frees
                        .then(|| search(plane, k, angles, Goal::Exact(goal), margin_mm))
                        .flatten()
                        .and_then(|path| {
                            if pair_budget == 0 {
                                return None;
                            }
                            pair_budget -= 1;
                            let waves = pair_search(plane, &trial, i, j, margin_mm, pairs)?;
                            Some(std::iter::once(vec![(k, path)]).chain(waves).collect())
                        });
                    trial[k] = here;
                    if found.is_some() {
                        return found;
                    }
                    if frees && pair_budget == 0 {
                        return None;
                    }
                }
            }
        }
    }
    None
}

/// Pair searches ([`pair::retract_pair`]) already made, by what they read:
/// a search of up to 200,000 states that fails at a dead end is asked
/// again by every order [`super::retract::retract_retrying`] tries, and by every attempt
/// of the fallback that meets the same dead end. `csa plan --layout
/// hex:500 --seed 360 --revisions 0` (two robots left short) made 50 pair
/// searches, 10 of them different, 84 s of its 195 s; remembered within
/// each retry of orders, 165 s (the same plan). Bench seed 194 (`csa plan
/// --seed 194 --revisions 0`) asked the same failing search 14 times
/// across attempts; one memo for all of them (`super::resolve`'s).
pub(super) type PairMemo = rustc_hash::FxHashMap<Vec<u64>, Option<Vec<Wave>>>;

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::super::retract::advance;
    use super::*;

    /// A path out and back is as long as its two legs, and goes round by
    /// all of it; a straight one by nothing.
    #[test]
    fn a_path_out_and_back_goes_round_by_its_whole_length() {
        let plane = FocalPlane::new(
            &crate::layout::Layout::hex(1, 22.4),
            crate::robot::RobotGeometry::paper_bench(),
        );
        let line = |from: f64, to: f64| -> Vec<JointAngles> {
            let n = (to - from).abs() as usize;
            (0..=n)
                .map(|k| JointAngles::new(from + (to - from) * k as f64 / n as f64, 90.0))
                .collect()
        };
        let straight = line(100.0, 160.0);
        assert!((path_s(&plane, &straight) - 5.0).abs() < 1e-9);
        assert!(detour_s(&plane, &straight).abs() < 1e-9);
        let mut round = line(100.0, 160.0);
        round.extend(line(160.0, 130.0).into_iter().skip(1));
        assert!((path_s(&plane, &round) - 7.5).abs() < 1e-9);
        assert!((detour_s(&plane, &round) - 5.0).abs() < 1e-9);
        assert!(detour_s(&plane, &round) > PATIENCE_S);
    }

    /// The start of `hex:500` seed 781: robot 421 fully extended, its
    /// fibre 1.7 mm from robot 420's base, and robot 353's nearly folded
    /// arm across its fold too. Neither 420 nor 353 gone alone lets 421
    /// retract, so no single neighbour making way and no pair search
    /// frees it (the plan left 420 and 421 short); 353 stepping aside,
    /// then 420 and 421 retracting together, does, and the waves verify.
    #[test]
    fn a_third_arm_steps_aside_for_a_barring_pair() {
        let layout = crate::layout::Layout::named("hex:500").unwrap().unwrap();
        let plane = FocalPlane::new(&layout, crate::robot::RobotGeometry::paper_bench());
        let spec = crate::scenario::ScenarioSpec::uniform(&plane, 781);
        let start = crate::scenario::Scenario::generate(&plane, &spec)
            .unwrap()
            .start
            .angles;
        let [a, b, c] = [420, 421, 353].map(|id| plane.index_of(id).unwrap());
        let margin = 0.1;
        let retracts = |absent: &[usize]| {
            reachable_without(&plane, b, &start, Goal::Retracted, margin, absent)
        };
        assert!(!retracts(&[a]) && !retracts(&[c]));
        assert!(retracts(&[a, c]));
        let mut pairs = PairMemo::default();
        assert!(barring_pair(&plane, &start, &[a, b], margin, &mut pairs).is_none());
        let mut cluster = vec![false; plane.len()];
        cluster[c] = true;
        let waves = aside_for_pair(&plane, &start, &[a, b], &cluster, margin, &mut pairs).unwrap();
        assert_eq!(waves[0].len(), 1);
        assert_eq!(waves[0][0].0, c);
        let mut angles = start.clone();
        for wave in &waves {
            advance(&mut angles, wave);
        }
        assert!(angles[a].beta == 180.0 && angles[b].beta == 180.0);
        let (_, report) = super::super::tests::run_and_verify(&plane, &start, &waves);
        assert!(report.ok, "{:?}", report.violations);
    }
}
