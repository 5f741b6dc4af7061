//! Retraction: the waves that bring a cluster's robots to beta 180
//! degrees, each robot along a searched path around the ones standing
//! still; where a robot cannot go, a folded neighbour makes way, or two
//! arms barring each other retract together ([`super::pair`]), a third arm
//! in the way of one of them stepping aside first.

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use super::pair;
use super::search::{Goal, reachable_without, search};
use super::sweep::Sweep;
use super::{MAKE_WAY_SEARCHES, RETRACT_ORDERS, Wave};
use crate::collision::point_segment_distance;
use crate::focal_plane::FocalPlane;
use crate::robot::JointAngles;

/// What a retraction is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Scope {
    /// Every robot of the cluster, or the attempt fails: it stops at the
    /// first sign of a dead end (and another order is tried).
    Whole,
    /// As many robots as it can (a partial attempt): it goes on while
    /// anybody can move.
    AsMany,
}

/// [`retract`], tried again with the robots in other (seeded, so
/// reproducible) orders of precedence when an order leads to a dead end,
/// and last with no first arm turning towards its aim.
pub(super) fn retract_retrying(
    plane: &FocalPlane,
    angles: &mut [JointAngles],
    cluster: &[usize],
    aim: &[f64],
    margin_mm: f64,
    pairs: &mut PairMemo,
) -> Option<Vec<Wave>> {
    let mut order = cluster.to_vec();
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed);
    let still: Vec<f64> = angles.iter().map(|a| a.alpha).collect();
    for attempt in 0..=RETRACT_ORDERS {
        // Last, every robot folds where its first arm stands: the turns
        // towards the aims are what can close the way (`csa plan --layout
        // hex:500 --seed 220 --revisions 0`: 49.0 s of coordination, after
        // straight waves and a second attempt, and 39.5 s this way).
        let (by, towards) = if attempt < RETRACT_ORDERS {
            (&order[..], aim)
        } else {
            (cluster, &still[..])
        };
        let mut trial = angles.to_vec();
        if let (waves, true) = retract(
            plane,
            &mut trial,
            by,
            towards,
            margin_mm,
            Scope::Whole,
            pairs,
        ) {
            angles.copy_from_slice(&trial);
            return Some(waves);
        }
        order.shuffle(&mut rng);
    }
    None
}

/// Waves that bring every robot of `cluster` to beta 180 degrees from
/// `angles` (updated), each turning its first arm towards `aim` (degrees,
/// by robot) on the way where that pays, greedily: each wave moves every
/// robot that finds a path. With `false` when some robot cannot retract
/// (the waves up to there, `angles` where they leave the robots). Its
/// pair searches are remembered in `pairs`.
pub(super) fn retract(
    plane: &FocalPlane,
    angles: &mut [JointAngles],
    cluster: &[usize],
    aim: &[f64],
    margin_mm: f64,
    scope: Scope,
    pairs: &mut PairMemo,
) -> (Vec<Wave>, bool) {
    // The loop is a function of the cluster's angles: when they come back
    // to where they were, it would go round for ever (a neighbour making
    // way and turning back, 2000 waves until the limit on a 500-robot
    // plane, `csa plan --layout hex:500 --seed 0`). The first time, the
    // robots stop turning towards their aim (turning on the way can take
    // a robot back into the room just made); the second, this order fails.
    let mut seen = rustc_hash::FxHashSet::default();
    let mut plain = false;
    // The robots the last make-way moves were for, and those they no
    // longer serve.
    let mut served: Vec<usize> = Vec::new();
    let mut first: Vec<usize> = Vec::new();
    let mut banned = vec![false; plane.len()];
    let mut waves = Vec::new();
    let mut in_cluster = vec![false; plane.len()];
    for &i in cluster {
        in_cluster[i] = true;
    }
    loop {
        let todo: Vec<usize> = cluster
            .iter()
            .copied()
            .filter(|&i| angles[i].beta != 180.0)
            .collect();
        if waves.len() > 20 + 4 * cluster.len() {
            return (waves, false);
        }
        if todo.is_empty() {
            return (waves, true);
        }
        if !seen.insert(fingerprint(cluster, angles)) {
            match (plain, scope, served.is_empty()) {
                (false, _, _) => plain = true,
                // A robot that neighbours keep making way for in vain
                // would keep the others waiting for ever: make-way moves
                // skip it from now on.
                (true, Scope::AsMany, false) => {
                    for &i in &served {
                        banned[i] = true;
                    }
                }
                (true, _, _) => return (waves, false),
            }
            served.clear();
            seen.clear();
        }
        let fold = |i: usize| {
            if plain {
                Goal::Retracted
            } else {
                Goal::FoldTowards(aim[i])
            }
        };
        // A robot whose fold disc another arm reaches into waits for that
        // arm to retract first: its folded second arm, pointing anywhere,
        // could trap it (unless nobody can move otherwise).
        let disc = fold_disc_mm(plane) + margin_mm;
        let free_disc: Vec<usize> = todo
            .iter()
            .copied()
            .filter(|&j| {
                plane.neighbours(j).iter().all(|&k| {
                    angles[k].beta == 180.0
                        || point_segment_distance(
                            plane.robots[j].base,
                            plane.capsule(k, angles[k]).segment,
                        ) >= disc
                })
            })
            .collect();
        // The robots neighbours just made way for go first: otherwise a
        // neighbour may take the room back before its robot moves.
        let firsts: Vec<usize> = std::mem::take(&mut first)
            .into_iter()
            .filter(|i| todo.contains(i))
            .collect();
        let mut moves = wave(plane, angles, &firsts, fold, margin_mm);
        if moves.is_empty() {
            moves = wave(plane, angles, &free_disc, fold, margin_mm);
        }
        // Nobody free to go: one robot folds across an arm that reaches
        // into its disc, provided that arm can still retract afterwards,
        // at every stuck spot at once (see `Near`).
        if moves.is_empty() {
            let mut near = Near::new(plane.len());
            // Angles do not change within the wave, so a robot that cannot
            // fold across for one spot cannot for the next either.
            let mut unable = vec![false; plane.len()];
            let mut trial = angles.to_vec();
            while let Some((j, path)) = fold_across(
                plane,
                angles,
                &mut trial,
                &near.outside(&todo),
                &mut unable,
                disc,
                (!plain).then_some(aim),
                margin_mm,
            ) {
                near.mark(plane, j);
                moves.push((j, path));
            }
        }
        if moves.is_empty() {
            moves = wave(plane, angles, &todo, fold, margin_mm);
        }
        if moves.is_empty() {
            // Nearby poses first, then farther ones for neighbours that are
            // not folded (two unfolded arms barring each other: one goes
            // well out of the other's way); at every stuck spot at once.
            let mut near = Near::new(plane.len());
            let mut aside = Vec::new();
            loop {
                let servable: Vec<usize> = near
                    .outside(&todo)
                    .into_iter()
                    .filter(|&i| !banned[i])
                    .collect();
                let aside_for = |wide| {
                    make_way(
                        plane,
                        angles,
                        &servable,
                        &in_cluster,
                        &near,
                        margin_mm,
                        wide,
                    )
                };
                let Some((i, j, path)) = aside_for(false).or_else(|| aside_for(true)) else {
                    break;
                };
                near.mark(plane, i);
                near.mark(plane, j);
                first.push(i);
                aside.push((j, path));
            }
            moves = if !aside.is_empty() {
                served.clone_from(&first);
                aside
            } else {
                // No neighbour can step aside either (two arms barring
                // each other's retraction, bench-like pairs on a 500-robot
                // plane): those that can retract part way do, each beta a
                // grid step or more nearer 180 degrees, which may free the
                // other.
                let part = wave(plane, angles, &todo, |_| Goal::Partly, margin_mm);
                if part.is_empty() {
                    // Two arms each in the other's way: a search over
                    // both at once.
                    let pair = barring_pair(plane, angles, &todo, margin_mm, pairs).or_else(|| {
                        aside_for_pair(plane, angles, &todo, &in_cluster, margin_mm, pairs)
                    });
                    let Some(pair) = pair else {
                        return (waves, false);
                    };
                    for wave in pair {
                        advance(angles, &wave);
                        waves.push(wave);
                    }
                    continue;
                }
                part
            };
        }
        advance(angles, &moves);
        waves.push(moves);
    }
}

/// The waves of the first pair of neighbours of `todo`, each the only
/// robot in the other's way, that retract together
/// ([`pair::retract_pair`]). The filter is sound: if robot i could not
/// retract even with j gone, no motion of j lets it, and the pair search
/// (up to 200,000 states) would fail.
fn barring_pair(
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
fn aside_for_pair(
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
/// again by every order [`retract_retrying`] tries, and by every attempt
/// of the fallback that meets the same dead end. `csa plan --layout
/// hex:500 --seed 360 --revisions 0` (two robots left short) made 50 pair
/// searches, 10 of them different, 84 s of its 195 s; remembered within
/// each retry of orders, 165 s (the same plan). Bench seed 194 (`csa plan
/// --seed 194 --revisions 0`) asked the same failing search 14 times
/// across attempts; one memo for all of them (`super::resolve`'s).
pub(super) type PairMemo = rustc_hash::FxHashMap<Vec<u64>, Option<Vec<Wave>>>;

/// Puts each robot that moves in `wave` at the end of its path.
pub(super) fn advance(angles: &mut [JointAngles], wave: &Wave) {
    for (i, cells) in wave {
        angles[*i] = *cells.last().expect("a path has its end");
    }
}

/// A robot of `todo` that can retract and leaves every arm reaching into
/// its fold disc a way to retract as well: when aiming (`aim`, degrees by
/// robot), the first whose retraction leaves its first arm nearly as near
/// its aim as a free one would, or else the least far of the first
/// [`LOOK_AT`] ([`detour_deg`]); otherwise the first. Robots marked in
/// `unable` are skipped, and those found unable are marked; `trial` is a
/// copy of `angles` (and is left as one).
///
/// Why the least detour: in a retraction from the targets, the robot
/// folding across is the one deploying last, amid neighbours already at
/// their targets, and the first such robot may have to swing its first
/// arm far round them (bench seed 0: robot 1 from alpha 220 to 62 and
/// back, 38.7 s of coordination, 29.8 s with this choice, `csa plan
/// --seed 0`).
#[allow(clippy::too_many_arguments)]
fn fold_across(
    plane: &FocalPlane,
    angles: &[JointAngles],
    trial: &mut [JointAngles],
    todo: &[usize],
    unable: &mut [bool],
    disc: f64,
    aim: Option<&[f64]>,
    margin_mm: f64,
) -> Option<(usize, Vec<JointAngles>)> {
    let mut best: Option<(f64, usize, Vec<JointAngles>)> = None;
    let mut looked = 0;
    for &j in todo {
        if unable[j] {
            continue;
        }
        let Some(path) = search(plane, j, angles, Goal::Retracted, margin_mm) else {
            unable[j] = true;
            continue;
        };
        trial[j] = *path.last().expect("a path has its end");
        let keeps_way = plane.neighbours(j).iter().all(|&k| {
            angles[k].beta == 180.0
                || point_segment_distance(plane.robots[j].base, plane.capsule(k, angles[k]).segment)
                    >= disc
                || search(plane, k, trial, Goal::Retracted, margin_mm).is_some()
        });
        trial[j] = angles[j];
        if !keeps_way {
            unable[j] = true;
            continue;
        }
        let Some(aim) = aim else {
            return Some((j, path));
        };
        let detour = detour_deg(plane, &path, aim[j]);
        if detour <= FREE_ENOUGH_DEG {
            return Some((j, path));
        }
        if best.as_ref().is_none_or(|b| detour < b.0) {
            best = Some((detour, j, path));
        }
        looked += 1;
        if looked == LOOK_AT {
            break;
        }
    }
    best.map(|(_, j, path)| (j, path))
}

/// A retraction folding across that leaves the first arm at most this
/// much (degrees) farther from its aim than a free one is taken without
/// looking further.
const FREE_ENOUGH_DEG: f64 = 10.0;

/// How many robots able to fold across are compared at most: 4 gave the
/// same mean coordination on 100 bench scenarios as comparing them all
/// (31.94 s), and 500 robots (`csa plan --layout hex:500 --seed 0`)
/// planned in 3.2 s instead of 4.6 s, the same plan.
const LOOK_AT: usize = 4;

/// How many degrees farther from `aim` a retraction along `path` leaves
/// the first arm than one with nobody around would: that one turns the
/// first arm towards the aim for as long as the second arm folds.
fn detour_deg(plane: &FocalPlane, path: &[JointAngles], aim: f64) -> f64 {
    let g = &plane.geometry;
    let (from, to) = (path[0], *path.last().expect("a path has its end"));
    let free_turn = (180.0 - from.beta).abs() * g.alpha_speed_dps / g.beta_speed_dps;
    let free_left = ((aim - from.alpha).abs() - free_turn).max(0.0);
    (aim - to.alpha).abs() - free_left
}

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
fn make_way(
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
struct Near(Vec<bool>);

impl Near {
    fn new(n: usize) -> Self {
        Self(vec![false; n])
    }

    fn mark(&mut self, plane: &FocalPlane, j: usize) {
        self.0[j] = true;
        for &k in plane.neighbours(j) {
            self.0[k] = true;
            for &l in plane.neighbours(k) {
                self.0[l] = true;
            }
        }
    }

    fn outside(&self, robots: &[usize]) -> Vec<usize> {
        robots.iter().copied().filter(|&i| !self.0[i]).collect()
    }
}

/// One wave: among `candidates` (in order of precedence), the robots that
/// find a path to their goal with everything else standing still, each
/// keeping clear of the sweeps of the neighbours already in the wave.
pub(super) fn wave(
    plane: &FocalPlane,
    angles: &[JointAngles],
    candidates: &[usize],
    goal: impl Fn(usize) -> Goal,
    margin_mm: f64,
) -> Vec<(usize, Vec<JointAngles>)> {
    let mut moves: Vec<(usize, Vec<JointAngles>)> = Vec::new();
    let mut sweeps: Vec<Sweep> = Vec::new();
    for &i in candidates {
        let Some(path) = search(plane, i, angles, goal(i), margin_mm) else {
            continue;
        };
        // Neighbours move in the same wave only when their sweeps keep
        // clear: each path was searched with the other standing at its
        // start, which its sweep contains.
        let sweep = Sweep::new(plane, i, &path);
        let clash = moves
            .iter()
            .zip(&sweeps)
            .any(|((k, _), s)| plane.neighbours(i).contains(k) && !s.clear_of(&sweep, margin_mm));
        if !clash {
            moves.push((i, path));
            sweeps.push(sweep);
        }
    }
    moves
}

/// The cluster's angles as two 64-bit hashes (FNV-1a, and FNV-1a with
/// another offset and multiplier): what [`retract`] remembers of each wave
/// to see a cycle. The angles themselves took memory in the waves times
/// the cluster, and a 20,000-robot plane (`csa plan --layout hex:20000
/// --seed 0`) ran out of 24 GB. A false cycle (two different wave states
/// with equal hashes) would only end a retraction early, never make a
/// plan unsafe.
fn fingerprint(cluster: &[usize], angles: &[JointAngles]) -> (u64, u64) {
    let mut h = (0xcbf2_9ce4_8422_2325_u64, 0x6c62_272e_07bb_0142_u64);
    for &i in cluster {
        for x in [angles[i].alpha.to_bits(), angles[i].beta.to_bits()] {
            for b in x.to_le_bytes() {
                h.0 = (h.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
                h.1 = (h.1 ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3 ^ 0x2_0000);
            }
        }
    }
    h
}

/// How far from its base a folded robot's capsule reaches, plus the
/// capsule of an arm touching it (mm): the radius of its fold disc.
pub(super) fn fold_disc_mm(plane: &FocalPlane) -> f64 {
    let g = &plane.geometry;
    g.alpha_len_mm.max(g.collision_end_mm - g.alpha_len_mm) + 2.0 * g.collision_buffer_mm
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::*;
    use rand::RngExt;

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

    /// Two copies of one dead end far apart on a plane (two unfolded arms,
    /// each reaching into the other's fold disc, among folded robots)
    /// retract in as many waves as one alone: each is resolved where it is
    /// without waiting for the other (one fold across each per wave used
    /// to take twice the waves). The waves, run one after the other,
    /// verify.
    #[test]
    fn far_apart_dead_ends_are_resolved_in_the_same_waves() {
        let layout = crate::layout::Layout::named("hex:500").unwrap().unwrap();
        let plane = FocalPlane::new(&layout, crate::robot::RobotGeometry::paper_bench());
        assert!(plane.fiducials.is_empty());
        let base = |i: usize| plane.robots[i].base;
        let a = (0..plane.len())
            .min_by(|&x, &y| base(x).length().total_cmp(&base(y).length()))
            .unwrap();
        let b = plane.adjacent(a)[0];
        // The same robot 100 mm or more away: a lattice translation that
        // maps a's neighbours and theirs onto robots too.
        let at = |p: glam::DVec2| (0..plane.len()).find(|&k| base(k).distance(p) < 1e-6);
        let copy = |i: usize, d: glam::DVec2| at(base(i) + d);
        let ring2: Vec<usize> = std::iter::once(a)
            .chain(plane.neighbours(a).iter().copied())
            .flat_map(|k| plane.neighbours(k).iter().copied())
            .collect();
        let d = (0..plane.len())
            .map(|k| base(k) - base(a))
            .find(|d| d.length() > 100.0 && ring2.iter().all(|&k| copy(k, *d).is_some()))
            .unwrap();
        let (a2, b2) = (copy(a, d).unwrap(), copy(b, d).unwrap());
        let margin = 0.1;
        let disc = fold_disc_mm(&plane) + margin;
        let folded = vec![JointAngles::new(0.0, 180.0); plane.len()];
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let retraction = |angles: &[JointAngles], cluster: &[usize]| {
            let mut angles = angles.to_vec();
            let aim: Vec<f64> = angles.iter().map(|x| x.alpha).collect();
            let (waves, done) = retract(
                &plane,
                &mut angles,
                cluster,
                &aim,
                margin,
                Scope::Whole,
                &mut PairMemo::default(),
            );
            (waves, done)
        };
        let mut found = 0;
        for _ in 0..4000 {
            let mut one = folded.clone();
            for i in [a, b] {
                one[i] =
                    JointAngles::new(rng.random_range(0.0..360.0), rng.random_range(0.0..360.0));
            }
            let reaches = |i: usize, j: usize| {
                point_segment_distance(base(j), plane.capsule(i, one[i]).segment) < disc
            };
            let clear = [a, b].iter().all(|&i| {
                plane.neighbours(i).iter().all(|&k| {
                    plane
                        .capsule(i, one[i])
                        .clearance(&plane.capsule(k, one[k]))
                        >= margin
                })
            });
            if !(clear && reaches(a, b) && reaches(b, a)) {
                continue;
            }
            let (waves, done) = retraction(&one, &[a, b]);
            if !done {
                continue;
            }
            let mut two = one.clone();
            two[a2] = one[a];
            two[b2] = one[b];
            let (both, done) = retraction(&two, &[a, b, a2, b2]);
            assert!(done, "{:?} {:?}", one[a], one[b]);
            assert_eq!(both.len(), waves.len(), "{:?} {:?}", one[a], one[b]);
            let (_, report) = super::super::tests::run_and_verify(&plane, &two, &both);
            assert!(report.ok, "{:?}", report.violations);
            found += 1;
            if found == 5 {
                break;
            }
        }
        assert_eq!(found, 5);
    }

    #[test]
    fn a_detour_is_what_a_retraction_leaves_of_its_aim_beyond_a_free_one() {
        let plane = FocalPlane::bench19();
        let a = |alpha, beta| JointAngles::new(alpha, beta);
        // From beta 60 a free fold turns the first arm by up to 120
        // degrees (equal joint speeds): an aim 100 degrees away is reached.
        assert_eq!(
            detour_deg(&plane, &[a(200.0, 60.0), a(300.0, 180.0)], 300.0),
            0.0
        );
        // One 200 degrees away keeps 80 degrees left, free or not.
        assert_eq!(
            detour_deg(&plane, &[a(100.0, 60.0), a(220.0, 180.0)], 300.0),
            0.0
        );
        // A fold straight in, the first arm still: 100 degrees short of
        // what a free one leaves.
        assert_eq!(
            detour_deg(&plane, &[a(200.0, 60.0), a(200.0, 180.0)], 300.0),
            100.0
        );
        // Swinging the wrong way round a neighbour (bench seed 0's robot 1,
        // from its target, alpha 220 to 62 against an aim of 356).
        let d = detour_deg(&plane, &[a(219.7, 9.6), a(62.0, 180.0)], 355.7);
        assert!((d - 293.7).abs() < 0.1, "{d}");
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
