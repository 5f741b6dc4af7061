//! Retraction: the waves that bring a cluster's robots to beta 180
//! degrees, each robot along a searched path around the ones standing
//! still; where a robot cannot go, a folded neighbour makes way, or two
//! arms barring each other retract together, a third arm in the way of
//! one of them stepping aside first ([`super::dead_end`]).

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use super::dead_end::{Near, PairMemo, aside_for_pair, barring_pair, make_way};
use super::search::{Goal, search};
use super::sweep::Sweep;
use super::{RETRACT_ORDERS, Wave};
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
}
