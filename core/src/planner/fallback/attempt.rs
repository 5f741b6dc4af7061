//! The fold-and-deploy attempts on a cluster: whole ([`attempt`]), on a
//! cluster grown ring by ring until one succeeds ([`find_attempt`]), and
//! partial ([`attempt_partly`]), for the robots that can go through; and
//! the straight waves tried before a cluster is attempted again.

use crate::focal_plane::FocalPlane;
use crate::robot::JointAngles;

use super::dead_end::PairMemo;
use super::retract::{Scope, advance, retract, retract_retrying, wave};
use super::search::Goal;
use super::{CLUSTER_GROWTH, Wave, ring};

/// The cluster grown from `seeds` (one ring at most, of `max_cluster`
/// robots at most) whose fold-and-deploy attempt succeeds, with its waves.
pub(super) fn find_attempt(
    plane: &FocalPlane,
    angles: &[JointAngles],
    targets: &[JointAngles],
    seeds: &[usize],
    max_cluster: usize,
    margin_mm: f64,
    pairs: &mut PairMemo,
) -> Option<(Vec<usize>, Vec<Wave>)> {
    let n = plane.len();
    let mut members = vec![false; n];
    for &i in seeds {
        members[i] = true;
    }
    let mut tried: Option<Vec<usize>> = None;
    for _ in 0..=CLUSTER_GROWTH {
        let cluster: Vec<usize> = (0..n)
            .filter(|&i| members[i] && plane.robots[i].enabled)
            .collect();
        // An attempt is a function of the cluster and the angles alone: a
        // ring that adds nobody (the cluster is the whole plane, or all it
        // could touch) would fail again the same way, 20 s of searches on
        // `csa plan --layout hex:500 --seed 220`.
        if cluster.len() > max_cluster || tried.as_ref() == Some(&cluster) {
            return None;
        }
        if let Some(waves) = attempt(plane, angles, targets, &cluster, margin_mm, pairs) {
            return Some((cluster, waves));
        }
        members = ring(plane, &members);
        tried = Some(cluster);
    }
    None
}

/// Waves that send robots of `cluster` straight to their targets while any
/// can go (possibly none).
pub(super) fn straight_waves(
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
pub(super) fn attempt(
    plane: &FocalPlane,
    angles: &[JointAngles],
    targets: &[JointAngles],
    cluster: &[usize],
    margin_mm: f64,
    pairs: &mut PairMemo,
) -> Option<Vec<Wave>> {
    let deploy_aim = deploy_aim(plane, angles, targets);
    let mut back = at_targets(angles, cluster, targets);
    let unfold = retract_retrying(plane, &mut back, cluster, &deploy_aim, margin_mm, pairs)?;
    let fold_aim: Vec<f64> = back.iter().map(|a| a.alpha).collect();
    let mut out = angles.to_vec();
    let fold = retract_retrying(plane, &mut out, cluster, &fold_aim, margin_mm, pairs)?;
    let (turn, stuck) = turns(plane, &out, &back, cluster, margin_mm);
    stuck.is_empty().then(|| join(fold, turn, unfold))
}

/// `world` with the robots of `going` at their targets.
pub(super) fn at_targets(
    world: &[JointAngles],
    going: &[usize],
    targets: &[JointAngles],
) -> Vec<JointAngles> {
    let mut out = world.to_vec();
    for &i in going {
        out[i] = targets[i];
    }
    out
}

/// Where each robot's retraction from its target aims its first arm
/// (degrees): towards the alpha it starts from, by as much as its second
/// arm's travel covers in time.
pub(super) fn deploy_aim(
    plane: &FocalPlane,
    angles: &[JointAngles],
    targets: &[JointAngles],
) -> Vec<f64> {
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
pub(super) fn join(fold: Vec<Wave>, turn: Vec<Wave>, unfold: Vec<Wave>) -> Vec<Wave> {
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
pub(super) fn turns(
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
pub(super) struct Partial {
    pub(super) waves: Vec<Wave>,
    pub(super) left_out: Vec<(usize, String)>,
}

/// As [`attempt`], for a cluster whose whole attempt fails: the robots
/// that can retract both from their targets and from `angles` go
/// through, the others stay where the fold leaves them and the deploy is
/// planned around them (again, without whoever cannot retract then,
/// until nobody drops out).
pub(super) fn attempt_partly(
    plane: &FocalPlane,
    angles: &[JointAngles],
    targets: &[JointAngles],
    cluster: &[usize],
    margin_mm: f64,
    pairs: &mut PairMemo,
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
        pairs,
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
    let (fold, _) = retract(
        plane,
        &mut out,
        &going,
        &fold_aim,
        margin_mm,
        Scope::AsMany,
        pairs,
    );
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
            pairs,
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
