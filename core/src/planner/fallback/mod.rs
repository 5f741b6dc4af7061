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
//! that reaches past it; so a robot whose fold disc another arm reaches into
//! folds after that arm, a folded robot may turn to let an arm out
//! ([`make_way`]), and a retraction that meets a dead end is tried again in
//! other (seeded) orders. Where no attempt brings a cluster in, a partial
//! one ([`attempt_partly`]) brings in the robots that can go through.
//! Each wave is safe by construction (cells keep a
//! margin to everything standing still, steps near contact are checked in
//! between, and nothing else in reach moves); the whole plan is verified
//! independently anyway.

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use crate::collision::point_segment_distance;
use crate::focal_plane::FocalPlane;
use crate::robot::JointAngles;
use crate::trajectory::RobotTrajectory;

mod pair;
mod search;
mod sweep;
mod timing;

use search::{Goal, forget, reachable_without, search};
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
/// (`docs/algorithm.md`).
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

/// Moves the robots not yet at their targets (within `tolerance_deg`) from
/// `angles`, starting at `t0` (s): appends to `paths`, updates `angles`, and
/// sets `arrival_s` of each robot it brings to its target.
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
) -> Report {
    let n = plane.len();
    let pending: Vec<usize> = (0..n)
        .filter(|&i| {
            plane.robots[i].enabled
                && ((angles[i].alpha - targets[i].alpha).abs() >= tolerance_deg
                    || (angles[i].beta - targets[i].beta).abs() >= tolerance_deg)
        })
        .collect();
    // What `search` remembers is of this plane only.
    forget();
    let mut report = Report {
        end_s: t0,
        ..Report::default()
    };
    if pending.is_empty() {
        return report;
    }
    // Clusters: the stuck robots and every robot that can touch them, split
    // into groups that cannot touch each other; each is attempted on its
    // own, grown by one more ring if it fails.
    let mut stuck = vec![false; n];
    for &i in &pending {
        stuck[i] = true;
    }
    // Every robot's fallback moves so far: their sweeps and when they end
    // (s). A move starts once the robot's own previous move and every
    // earlier-wave move of a neighbour whose sweep it meets have ended; a
    // later-wave move that meets it waits for it in turn, so two moves that
    // meet keep their wave order and all others may overlap in time.
    let mut history: Vec<Vec<(Sweep, f64)>> = (0..n).map(|_| Vec::new()).collect();
    let at_target = |i: usize, a: &[JointAngles]| {
        (a[i].alpha - targets[i].alpha).abs() < tolerance_deg
            && (a[i].beta - targets[i].beta).abs() < tolerance_deg
    };
    // Schedules waves and marks every robot they bring to its target as
    // arrived at the end of its own last move.
    let apply = |waves: &[Wave],
                 paths: &mut [RobotTrajectory],
                 angles: &mut [JointAngles],
                 history: &mut [Vec<(Sweep, f64)>],
                 arrival_s: &mut [Option<f64>],
                 report: &mut Report| {
        report.waves += waves.len();
        schedule(plane, waves, paths, angles, history, t0, margin_mm, report);
        for (i, _) in waves.iter().flatten() {
            if at_target(*i, angles) {
                arrival_s[*i] = Some(paths[*i].end_s());
            }
        }
    };
    for seeds in groups(plane, &ring(plane, &stuck)) {
        let enabled: Vec<usize> = seeds
            .iter()
            .copied()
            .filter(|&i| plane.robots[i].enabled)
            .collect();
        let mut found = find_attempt(plane, angles, targets, &seeds, margin_mm);
        if found.is_none() {
            // No fold-and-deploy from here: send whoever can go straight to
            // its target, then try again from the new configuration.
            let direct = straight_waves(plane, angles, targets, &enabled, margin_mm);
            if !direct.is_empty() {
                apply(&direct, paths, angles, &mut history, arrival_s, &mut report);
                found = find_attempt(plane, angles, targets, &seeds, margin_mm);
            }
        }
        if let Some((_, waves)) = found {
            apply(&waves, paths, angles, &mut history, arrival_s, &mut report);
            continue;
        }
        // No attempt brings the whole cluster in (or it is too large to
        // try): bring in whom a partial one can, if that is more.
        let mut partial = attempt_partly(plane, angles, targets, &enabled, margin_mm);
        let mut after = angles.to_vec();
        for wave in &partial.waves {
            advance(&mut after, wave);
        }
        let arrived = |a: &[JointAngles]| enabled.iter().filter(|&&i| at_target(i, a)).count();
        if arrived(&after) > arrived(angles) {
            apply(
                &partial.waves,
                paths,
                angles,
                &mut history,
                arrival_s,
                &mut report,
            );
        } else {
            // Its reasons are of a configuration not taken.
            partial.left_out.clear();
        }
        for &i in &seeds {
            if plane.robots[i].enabled && !at_target(i, angles) {
                let reason = match partial.left_out.iter().position(|(j, _)| *j == i) {
                    Some(k) => partial.left_out.swap_remove(k).1,
                    None => "deadlocked, and no collision-free way to its target was found \
                             with the robots around it folded and redeployed"
                        .to_string(),
                };
                report.unresolved.push((i, reason));
            }
        }
    }
    forget();
    report
}

/// The cluster grown from `seeds` (one ring at most) whose fold-and-deploy
/// attempt succeeds, with its waves.
fn find_attempt(
    plane: &FocalPlane,
    angles: &[JointAngles],
    targets: &[JointAngles],
    seeds: &[usize],
    margin_mm: f64,
) -> Option<(Vec<usize>, Vec<Wave>)> {
    let n = plane.len();
    let mut members = vec![false; n];
    for &i in seeds {
        members[i] = true;
    }
    for _ in 0..=CLUSTER_GROWTH {
        let cluster: Vec<usize> = (0..n)
            .filter(|&i| members[i] && plane.robots[i].enabled)
            .collect();
        if cluster.len() > MAX_CLUSTER {
            return None;
        }
        if let Some(waves) = attempt(plane, angles, targets, &cluster, margin_mm) {
            return Some((cluster, waves));
        }
        members = ring(plane, &members);
    }
    None
}

/// Waves that send robots of `cluster` straight to their targets while any
/// can go (possibly none).
fn straight_waves(
    plane: &FocalPlane,
    angles: &[JointAngles],
    targets: &[JointAngles],
    cluster: &[usize],
    margin_mm: f64,
) -> Vec<Wave> {
    let mut now = angles.to_vec();
    let mut waves = Vec::new();
    for _ in 0..cluster.len() {
        let todo: Vec<usize> = cluster
            .iter()
            .copied()
            .filter(|&i| now[i] != targets[i])
            .collect();
        let moves = wave(plane, &now, &todo, |i| Goal::Exact(targets[i]), margin_mm);
        if moves.is_empty() {
            break;
        }
        advance(&mut now, &moves);
        waves.push(moves);
    }
    waves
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

/// The fallback's waves for `cluster`, every other robot standing still:
/// retract the cluster from `angles`, turn the retracted robots to where
/// the retraction from the targets ends, then play that retraction
/// backwards. `None` when some step finds no path.
///
/// A robot's own motion is then its fold, its folded turn and its deploy
/// one after the other, where going straight would move both joints at
/// once. So each retraction turns the first arm on its way where it can
/// ([`Goal::FoldTowards`]): the one from the targets towards the start's
/// alpha, by as much as its second arm's travel covers in time, and the
/// one from `angles` towards wherever the first ended. On 100 bench
/// scenarios this took the mean coordination from 45.2 s to 34.8 s
/// (`docs/algorithm.md`).
fn attempt(
    plane: &FocalPlane,
    angles: &[JointAngles],
    targets: &[JointAngles],
    cluster: &[usize],
    margin_mm: f64,
) -> Option<Vec<Wave>> {
    let deploy_aim = deploy_aim(plane, angles, targets);
    let mut back = at_targets(angles, cluster, targets);
    let unfold = retract_retrying(plane, &mut back, cluster, &deploy_aim, margin_mm)?;
    let fold_aim: Vec<f64> = back.iter().map(|a| a.alpha).collect();
    let mut out = angles.to_vec();
    let fold = retract_retrying(plane, &mut out, cluster, &fold_aim, margin_mm)?;
    let (turn, stuck) = turns(plane, &out, &back, cluster, margin_mm);
    stuck.is_empty().then(|| join(fold, turn, unfold))
}

/// `world` with the robots of `going` at their targets.
fn at_targets(world: &[JointAngles], going: &[usize], targets: &[JointAngles]) -> Vec<JointAngles> {
    let mut out = world.to_vec();
    for &i in going {
        out[i] = targets[i];
    }
    out
}

/// Where each robot's retraction from its target aims its first arm
/// (degrees): towards the alpha it starts from, by as much as its second
/// arm's travel covers in time.
fn deploy_aim(plane: &FocalPlane, angles: &[JointAngles], targets: &[JointAngles]) -> Vec<f64> {
    let g = &plane.geometry;
    targets
        .iter()
        .zip(angles)
        .map(|(t, a)| {
            let covered = (180.0 - t.beta).abs() * g.alpha_speed_dps / g.beta_speed_dps;
            t.alpha + (a.alpha - t.alpha).clamp(-covered, covered)
        })
        .collect()
}

/// The fold's waves, the turns, and the retraction from the targets
/// (`unfold`) played backwards: the deploy.
fn join(fold: Vec<Wave>, turn: Vec<Wave>, unfold: Vec<Wave>) -> Vec<Wave> {
    let mut waves = fold;
    waves.extend(turn);
    waves.extend(unfold.into_iter().rev().map(|wave| {
        wave.into_iter()
            .map(|(i, mut cells)| {
                cells.reverse();
                (i, cells)
            })
            .collect()
    }));
    waves
}

/// Waves turning the retracted robots of `cluster` from `out` to `back`
/// (between two retracted states only alpha turns), and the robots that
/// find no way.
fn turns(
    plane: &FocalPlane,
    out: &[JointAngles],
    back: &[JointAngles],
    cluster: &[usize],
    margin_mm: f64,
) -> (Vec<Wave>, Vec<usize>) {
    let mut now = out.to_vec();
    let mut waves = Vec::new();
    loop {
        let todo: Vec<usize> = cluster
            .iter()
            .copied()
            .filter(|&i| (now[i].alpha - back[i].alpha).abs() > 1e-6)
            .collect();
        let moves = wave(plane, &now, &todo, |i| Goal::Exact(back[i]), margin_mm);
        if moves.is_empty() {
            return (waves, todo);
        }
        advance(&mut now, &moves);
        waves.push(moves);
    }
}

/// What a partial attempt brings in: its waves (none when nobody goes
/// through), and why each robot of the cluster left out stays.
struct Partial {
    waves: Vec<Wave>,
    left_out: Vec<(usize, String)>,
}

/// As [`attempt`], for a cluster whose whole attempt fails: the robots
/// that can retract both from their targets and from `angles` go
/// through, the others stay where the fold leaves them and the deploy is
/// planned around them (again, without whoever cannot retract then,
/// until nobody drops out).
fn attempt_partly(
    plane: &FocalPlane,
    angles: &[JointAngles],
    targets: &[JointAngles],
    cluster: &[usize],
    margin_mm: f64,
) -> Partial {
    let mut left_out = Vec::new();
    // Keeps the robots of `going` for which `keep` holds, and says why
    // the others stay; whether any did.
    let mut leave_out = |going: &mut Vec<usize>, keep: &dyn Fn(usize) -> Result<(), String>| {
        let before = going.len();
        going.retain(|&i| match keep(i) {
            Ok(()) => true,
            Err(why) => {
                left_out.push((i, why));
                false
            }
        });
        going.len() < before
    };
    let deploy_aim = deploy_aim(plane, angles, targets);
    let mut probe = at_targets(angles, cluster, targets);
    let _ = retract(
        plane,
        &mut probe,
        cluster,
        &deploy_aim,
        margin_mm,
        Scope::AsMany,
    );
    let mut going = cluster.to_vec();
    leave_out(&mut going, &|i| {
        (probe[i].beta == 180.0).then_some(()).ok_or_else(|| {
            "no way found to retract from its target with the robots around it at theirs"
                .to_string()
        })
    });
    let fold_aim: Vec<f64> = probe.iter().map(|a| a.alpha).collect();
    let mut out = angles.to_vec();
    let (fold, _) = retract(plane, &mut out, &going, &fold_aim, margin_mm, Scope::AsMany);
    leave_out(&mut going, &|i| {
        (out[i].beta == 180.0)
            .then_some(())
            .ok_or_else(|| "no way found to retract from where it stands".to_string())
    });
    loop {
        if going.is_empty() {
            return Partial {
                waves: Vec::new(),
                left_out,
            };
        }
        let mut back = at_targets(&out, &going, targets);
        // A target too near a robot that stays is no start for the
        // retraction (a search may leave a start inside the margin, and
        // played backwards that would end in a collision).
        let mut staying = vec![true; plane.len()];
        for &i in &going {
            staying[i] = false;
        }
        let near_staying =
            |i: usize| {
                let here = plane.capsule(i, back[i]);
                match plane.neighbours(i).iter().find(|&&k| {
                    staying[k] && here.clearance(&plane.capsule(k, back[k])) < margin_mm
                }) {
                    Some(&k) => Err(format!(
                        "its target is within {margin_mm} mm of robot {}, which stays where it is",
                        plane.robots[k].id
                    )),
                    None => Ok(()),
                }
            };
        if leave_out(&mut going, &near_staying) {
            continue;
        }
        let (unfold, _) = retract(
            plane,
            &mut back,
            &going,
            &deploy_aim,
            margin_mm,
            Scope::AsMany,
        );
        let retracted = |i: usize| {
            (back[i].beta == 180.0).then_some(()).ok_or_else(|| {
                "no way found to retract from its target around the robots that stay".to_string()
            })
        };
        if leave_out(&mut going, &retracted) {
            continue;
        }
        // Whoever cannot turn stays folded where the fold left it.
        let (turn, stuck) = turns(plane, &out, &back, &going, margin_mm);
        if stuck.is_empty() {
            return Partial {
                waves: join(fold, turn, unfold),
                left_out,
            };
        }
        leave_out(&mut going, &|i| {
            (!stuck.contains(&i)).then_some(()).ok_or_else(|| {
                "no way found to turn, folded, to where its deploy starts".to_string()
            })
        });
    }
}

/// What a retraction is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Scope {
    /// Every robot of the cluster, or the attempt fails: it stops at the
    /// first sign of a dead end (and another order is tried).
    Whole,
    /// As many robots as it can (a partial attempt): it goes on while
    /// anybody can move.
    AsMany,
}

/// [`retract`], tried again with the robots in other (seeded, so
/// reproducible) orders of precedence when an order leads to a dead end.
fn retract_retrying(
    plane: &FocalPlane,
    angles: &mut [JointAngles],
    cluster: &[usize],
    aim: &[f64],
    margin_mm: f64,
) -> Option<Vec<Wave>> {
    let mut order = cluster.to_vec();
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed);
    for _ in 0..RETRACT_ORDERS {
        let mut trial = angles.to_vec();
        if let (waves, true) = retract(plane, &mut trial, &order, aim, margin_mm, Scope::Whole) {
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
/// (the waves up to there, `angles` where they leave the robots).
fn retract(
    plane: &FocalPlane,
    angles: &mut [JointAngles],
    cluster: &[usize],
    aim: &[f64],
    margin_mm: f64,
    scope: Scope,
) -> (Vec<Wave>, bool) {
    // The loop is a function of the cluster's angles: when they come back
    // to where they were, it would go round for ever (a neighbour making
    // way and turning back, 2000 waves until the limit on a 500-robot
    // plane, `csa plan --layout hex:500 --seed 0`). The first time, the
    // robots stop turning towards their aim (turning on the way can take
    // a robot back into the room just made); the second, this order fails.
    let mut seen = std::collections::HashSet::new();
    let mut plain = false;
    // The robot the last make-way move was for, and those it no longer
    // serves.
    let mut served = None;
    let mut first = None;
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
        let here: Vec<u64> = cluster
            .iter()
            .flat_map(|&i| [angles[i].alpha.to_bits(), angles[i].beta.to_bits()])
            .collect();
        if !seen.insert(here) {
            match (plain, scope, served) {
                (false, _, _) => plain = true,
                // A robot that neighbours keep making way for in vain
                // would keep the others waiting for ever: make-way moves
                // skip it from now on.
                (true, Scope::AsMany, Some(i)) => banned[i] = true,
                (true, _, _) => return (waves, false),
            }
            served = None;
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
        // The robot a neighbour just made way for goes first: otherwise
        // the neighbour may take the room back before it moves.
        let mut moves = match first.take() {
            Some(i) if todo.contains(&i) => wave(plane, angles, &[i], fold, margin_mm),
            _ => Vec::new(),
        };
        if moves.is_empty() {
            moves = wave(plane, angles, &free_disc, fold, margin_mm);
        }
        // Nobody free to go: one robot folds across an arm that reaches
        // into its disc, provided that arm can still retract afterwards.
        if moves.is_empty() {
            moves = fold_across(plane, angles, &todo, disc, margin_mm)
                .into_iter()
                .collect();
        }
        if moves.is_empty() {
            moves = wave(plane, angles, &todo, fold, margin_mm);
        }
        if moves.is_empty() {
            let servable: Vec<usize> = todo.iter().copied().filter(|&i| !banned[i]).collect();
            // Nearby poses first, then farther ones for neighbours that are
            // not folded (two unfolded arms barring each other: one goes
            // well out of the other's way).
            let aside = make_way(plane, angles, &servable, &in_cluster, margin_mm, false)
                .or_else(|| make_way(plane, angles, &servable, &in_cluster, margin_mm, true));
            moves = match aside {
                Some((i, aside)) => {
                    served = Some(i);
                    first = Some(i);
                    aside
                }
                // No neighbour can step aside either (two arms barring
                // each other's retraction, bench-like pairs on a 500-robot
                // plane): those that can retract part way do, each beta a
                // grid step or more nearer 180 degrees, which may free the
                // other.
                None => {
                    let part = wave(plane, angles, &todo, |_| Goal::Partly, margin_mm);
                    if part.is_empty() {
                        // Two arms each in the other's way: a search over
                        // both at once.
                        let Some(pair) = barring_pair(plane, angles, &todo, margin_mm) else {
                            return (waves, false);
                        };
                        for wave in pair {
                            advance(angles, &wave);
                            waves.push(wave);
                        }
                        continue;
                    }
                    part
                }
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
) -> Option<Vec<Wave>> {
    let bars =
        |i: usize, j: usize| reachable_without(plane, i, angles, Goal::Retracted, margin_mm, j);
    todo.iter().find_map(|&i| {
        plane
            .neighbours(i)
            .iter()
            .filter(|&&j| j > i && todo.contains(&j) && bars(i, j) && bars(j, i))
            .find_map(|&j| pair::retract_pair(plane, angles, i, j, margin_mm))
    })
}

/// Puts each robot that moves in `wave` at the end of its path.
fn advance(angles: &mut [JointAngles], wave: &Wave) {
    for (i, cells) in wave {
        angles[*i] = *cells.last().expect("a path has its end");
    }
}

/// The first robot of `todo` that can retract and leaves every arm
/// reaching into its fold disc a way to retract as well.
fn fold_across(
    plane: &FocalPlane,
    angles: &[JointAngles],
    todo: &[usize],
    disc: f64,
    margin_mm: f64,
) -> Option<(usize, Vec<JointAngles>)> {
    let mut trial = angles.to_vec();
    for &j in todo {
        let Some(path) = search(plane, j, angles, Goal::Retracted, margin_mm) else {
            continue;
        };
        trial[j] = *path.last().expect("a path has its end");
        let keeps_way = plane.neighbours(j).iter().all(|&k| {
            angles[k].beta == 180.0
                || point_segment_distance(plane.robots[j].base, plane.capsule(k, angles[k]).segment)
                    >= disc
                || search(plane, k, &trial, Goal::Retracted, margin_mm).is_some()
        });
        trial[j] = angles[j];
        if keeps_way {
            return Some((j, path));
        }
    }
    None
}

/// When no robot of `stuck` can retract: a neighbour in `cluster` moves to
/// a nearby pose (its arms turned by up to 120 and 60 degrees, folded or
/// not) from where it no longer bars one of them; the nearest such pose
/// found, `None` if there is none within [`MAKE_WAY_SEARCHES`]. With the
/// stuck robot it is for. `wide`: poses up to 180 degrees away, and only
/// for neighbours that are not folded.
fn make_way(
    plane: &FocalPlane,
    angles: &[JointAngles],
    stuck: &[usize],
    cluster: &[bool],
    margin_mm: f64,
    wide: bool,
) -> Option<(usize, Wave)> {
    let g = &plane.geometry;
    let reach = fold_disc_mm(plane) + margin_mm + g.collision_end_mm;
    // Candidate moves (degrees), nearest first.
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
    let mut budget = MAKE_WAY_SEARCHES;
    let mut trial = angles.to_vec();
    for &i in stuck {
        let arm = plane.capsule(i, angles[i]).segment;
        for &j in plane.neighbours(i) {
            if !cluster[j]
                || (wide && angles[j].beta == 180.0)
                || point_segment_distance(plane.robots[j].base, arm) > reach
                || !reachable_without(plane, i, angles, Goal::Retracted, margin_mm, j)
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
                if !(g.alpha_range.contains(goal.alpha) && g.beta_range.contains(goal.beta)) {
                    continue;
                }
                let c = plane.capsule(j, goal);
                if plane
                    .neighbours(j)
                    .iter()
                    .any(|&k| c.clearance(&plane.capsule(k, angles[k])) < margin_mm)
                {
                    continue;
                }
                if budget == 0 {
                    return None;
                }
                budget -= 1;
                trial[j] = goal;
                let frees = search(plane, i, &trial, Goal::Retracted, margin_mm).is_some();
                trial[j] = here;
                if !frees {
                    continue;
                }
                if let Some(path) = search(plane, j, angles, Goal::Exact(goal), margin_mm) {
                    return Some((i, vec![(j, path)]));
                }
            }
        }
    }
    None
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

/// One wave: among `candidates` (in order of precedence), the robots that
/// find a path to their goal with everything else standing still, each
/// keeping clear of the sweeps of the neighbours already in the wave.
fn wave(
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

/// How far from its base a folded robot's capsule reaches, plus the
/// capsule of an arm touching it (mm): the radius of its fold disc.
fn fold_disc_mm(plane: &FocalPlane) -> f64 {
    let g = &plane.geometry;
    g.alpha_len_mm.max(g.collision_end_mm - g.alpha_len_mm) + 2.0 * g.collision_buffer_mm
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::*;
    use crate::assignment::{AssignmentOptions, assign};
    use crate::focal_plane::Configuration;
    use crate::trajectory::Trajectory;
    use crate::verify::{VerifyOptions, verify};
    use crate::{Scenario, ScenarioSpec};

    /// The waves from `start`, each starting when the one before has
    /// ended: where the robots end, and the verifier's report on their
    /// paths.
    fn run_and_verify(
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
            let Partial { waves, left_out } =
                attempt_partly(&plane, &start, &targets, &cluster, margin);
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
        forget();
        let (waves, done) = retract(&plane, &mut angles, &cluster, &aim, 0.1, Scope::AsMany);
        forget();
        assert!(
            done,
            "3945 at {:?}, 4166 at {:?}",
            angles[3945], angles[4166]
        );
        let (_, report) = run_and_verify(&plane, &start, &waves);
        assert!(report.ok, "{:?}", report.violations);
    }
}
