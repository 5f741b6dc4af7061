//! Straight finishes and waits pulled in: a robot's path cut short where
//! it waits for nothing, or left at some step for a straight line to its
//! target (both joints at once, or one after the other), each taken only
//! where [`Shortener::clear`] says it keeps the margin.

use crate::robot::JointAngles;
use crate::trajectory::{JointPath, RobotTrajectory};

use super::super::sampling::held_between;
use super::{MIN_GAIN_S, MIN_STEP_MM, Shortener, TIME_EPS_S, up_to};

impl Shortener<'_> {
    /// The latest wait of robot `i` (both joints still) that can be cut
    /// short, everything after it coming earlier by the cut (s): the
    /// longest cut on the grid that keeps the margin: the new path, when
    /// the wait ended and the cut (s).
    pub(super) fn pull_in(
        &self,
        paths: &[RobotTrajectory],
        i: usize,
    ) -> Option<(RobotTrajectory, f64, f64)> {
        let own = &paths[i];
        let cut = |k: usize| k as f64 * self.step_s;
        let try_cut = |h0: f64, h1: f64, k: usize| {
            let path = pulled_in(own, h0, h1, cut(k));
            self.clear(paths, i, &path, h0).then_some(path)
        };
        for (h0, h1) in waits(own).into_iter().rev() {
            let steps = ((h1 - h0) / self.step_s).floor() as usize;
            // Where not even a step can be cut, the wait is taken to be
            // needed; otherwise the longest cut is bisected for (the
            // clearance is not monotone in the cut, so this may miss a
            // longer one, never take an unsafe one).
            let Some(mut ok) = (steps >= 1).then(|| try_cut(h0, h1, 1)).flatten() else {
                continue;
            };
            let (mut lo, mut hi) = (1, steps + 1);
            if let Some(path) = (steps > 1).then(|| try_cut(h0, h1, steps)).flatten() {
                return Some((path, h1, cut(steps)));
            }
            hi = hi.min(steps);
            while hi - lo > 1 {
                let mid = (lo + hi) / 2;
                match try_cut(h0, h1, mid) {
                    Some(path) => (ok, lo) = (path, mid),
                    None => hi = mid,
                }
            }
            return Some((ok, h1, cut(lo)));
        }
        None
    }

    /// The earliest-arriving finish of robot `i` that keeps the margin,
    /// if one arrives at least [`MIN_GAIN_S`] before `due` (s), with its
    /// arrival (s).
    pub(super) fn finish(
        &self,
        paths: &[RobotTrajectory],
        i: usize,
        target: JointAngles,
        due: f64,
    ) -> Option<(RobotTrajectory, f64)> {
        let g = &self.plane.geometry;
        let own = &paths[i];
        // Leave on the step grid (the field's paths have a point every
        // sub-step: too many to try each), before it is due.
        let last = own.end_s().min(due);
        let mut options: Vec<(f64, f64, Finish)> = (0..)
            .map(|k| k as f64 * self.step_s)
            .take_while(|&t| t < last)
            .flat_map(|t| {
                let from = own.at(t);
                let (da, db) = (
                    (target.alpha - from.alpha).abs() / g.alpha_speed_dps,
                    (target.beta - from.beta).abs() / g.beta_speed_dps,
                );
                // One joint after the other only where both move (else it
                // is the straight finish).
                let staged = da > 0.0 && db > 0.0;
                [
                    (t + da.max(db), t, Finish::Straight),
                    (t + da + db, t, Finish::AlphaFirst),
                    (t + da + db, t, Finish::BetaFirst),
                ]
                .into_iter()
                .filter(move |o| staged || o.2 == Finish::Straight)
            })
            .filter(|&(arrive, _, _)| arrive < due - MIN_GAIN_S)
            .collect();
        // Earliest arrival first; then the earliest departure, the straight
        // finish before the staged ones.
        options.sort_by(|a, b| {
            a.0.total_cmp(&b.0)
                .then(a.1.total_cmp(&b.1))
                .then(a.2.cmp(&b.2))
        });
        // A finish standing on the target when a neighbour is too close to
        // it there (after it left its path) fails the check: such options
        // are not checked.
        let held = options
            .first()
            .and_then(|o| self.target_held(paths, i, target, o.0, due));
        if let Some((_, k)) = held {
            self.barring.borrow_mut().push(k);
        }
        options.into_iter().find_map(|(_, t1, how)| {
            let path = finished(own, t1, target, g.alpha_speed_dps, g.beta_speed_dps, how);
            if held.is_some_and(|(t, _)| t >= t1 && path.at(t) == target) {
                return None;
            }
            let arrival = path.end_s();
            self.clear(paths, i, &path, t1).then_some((path, arrival))
        })
    }

    /// The latest time (s), from `from` to `until`, on the step grid or
    /// for good, at which robot `i` standing at `target` would be closer
    /// than [`held_between`] to a neighbour on its path, and that
    /// neighbour: every change that has it standing there by then fails
    /// [`Self::clear`] (a clearance under that at any moment fails it).
    fn target_held(
        &self,
        paths: &[RobotTrajectory],
        i: usize,
        target: JointAngles,
        from: f64,
        until: f64,
    ) -> Option<(f64, usize)> {
        let plane = self.plane;
        let there = plane.capsule(i, target);
        let floor = held_between(self.margin_mm, MIN_STEP_MM);
        let nbrs = plane.neighbours(i);
        let too_close =
            |k: usize, t: f64| there.clearance(&plane.capsule(k, paths[k].at(t))) < floor;
        if let Some(&k) = nbrs.iter().find(|&&k| too_close(k, f64::INFINITY)) {
            return Some((f64::INFINITY, k));
        }
        let moving_until = nbrs.iter().map(|&k| paths[k].end_s()).fold(0.0, f64::max);
        let last = (until.min(moving_until) / self.step_s).floor();
        let first = (from / self.step_s).floor().max(0.0);
        (first as u64..=last.max(first) as u64)
            .rev()
            .map(|k| k as f64 * self.step_s)
            .find_map(|t| {
                nbrs.iter()
                    .find(|&&k| t < paths[k].end_s() && too_close(k, t))
                    .map(|&k| (t, k))
            })
    }
}

/// The waits of a path: the intervals (s) when neither joint moves and a
/// move follows, at least [`MIN_GAIN_S`] long, in time order.
fn waits(path: &RobotTrajectory) -> Vec<(f64, f64)> {
    let mut moving: Vec<(f64, f64)> = [&path.alpha, &path.beta]
        .into_iter()
        .flat_map(|j| {
            j.points
                .windows(2)
                .filter(|w| w[1].1 != w[0].1)
                .map(|w| (w[0].0, w[1].0))
        })
        .collect();
    moving.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut waits = Vec::new();
    let mut still_from = 0.0;
    for (a, b) in moving {
        if a - still_from >= MIN_GAIN_S {
            waits.push((still_from, a));
        }
        still_from = f64::max(still_from, b);
    }
    waits
}

/// `own` with its wait from `h0` to `h1` (s) cut by `cut` (s): everything
/// after the wait `cut` earlier.
fn pulled_in(own: &RobotTrajectory, h0: f64, h1: f64, cut: f64) -> RobotTrajectory {
    let joint = |path: &JointPath| {
        let held = path.at(h0);
        let mut points = up_to(path, h0);
        if h1 - cut > h0 + TIME_EPS_S {
            points.push((h1 - cut, held));
        }
        points.extend(
            path.points
                .iter()
                .filter(|p| p.0 > h1 + TIME_EPS_S)
                .map(|&(t, a)| (t - cut, a)),
        );
        JointPath { points }
    };
    RobotTrajectory {
        robot: own.robot,
        alpha: joint(&own.alpha),
        beta: joint(&own.beta),
    }
}

/// How a finish goes to the target, each joint at its full speed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(super) enum Finish {
    /// Both joints at once.
    Straight,
    /// The first arm turns, then the second moves: a robot folded next to
    /// a neighbour still deploying turns to its target's alpha while the
    /// neighbour clears the room it deploys into.
    AlphaFirst,
    /// The second arm moves, then the first turns.
    BetaFirst,
}

/// Robot `i`'s path up to `t1` (s), then to `target` as `how` says, each
/// joint at its full speed (degrees per second).
pub(super) fn finished(
    own: &RobotTrajectory,
    t1: f64,
    target: JointAngles,
    alpha_dps: f64,
    beta_dps: f64,
    how: Finish,
) -> RobotTrajectory {
    let from = own.at(t1);
    let (da, db) = (
        (target.alpha - from.alpha).abs() / alpha_dps,
        (target.beta - from.beta).abs() / beta_dps,
    );
    // When each joint starts after t1 (s).
    let (wait_a, wait_b) = match how {
        Finish::Straight => (0.0, 0.0),
        Finish::AlphaFirst => (0.0, da),
        Finish::BetaFirst => (db, 0.0),
    };
    let joint = |path: &JointPath, from: f64, to: f64, d: f64, wait: f64| {
        let mut points = up_to(path, t1);
        if to != from {
            if wait > TIME_EPS_S {
                points.push((t1 + wait, from));
            }
            points.push((t1 + wait + d.max(TIME_EPS_S), to));
        }
        JointPath { points }
    };
    RobotTrajectory {
        robot: own.robot,
        alpha: joint(&own.alpha, from.alpha, target.alpha, da, wait_a),
        beta: joint(&own.beta, from.beta, target.beta, db, wait_b),
    }
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::super::tests::{
        MARGIN_MM, held, shortener, straight_at_once, through, two, verified,
    };
    use super::*;

    #[test]
    fn a_wait_for_a_neighbour_in_the_way_is_cut_only_as_far_as_it_is_clear() {
        // Only robot 0's wait is cut (robot 1's own could be too:
        // `shorten` would cut both).
        let (plane, paths, [target, _]) = held();
        let folded_s = paths[1].end_s();
        let s = shortener(&plane, &paths);
        let (path, wait_end, cut) = s.pull_in(&paths, 0).expect("some of the wait can go");
        assert_eq!(wait_end, folded_s);
        assert!(cut > 0.0 && cut < folded_s, "cut {cut} s of {folded_s} s");
        assert!((path.end_s() - (paths[0].end_s() - cut)).abs() < 1e-9);
        let shortened = vec![path, paths[1].clone()];
        assert!(verified(&plane, &shortened) >= MARGIN_MM / 2.0);
        // Robot 0 cannot be at its target before robot 1 has left it.
        let at_target = plane.capsule(0, target);
        let left_s = (0..)
            .map(|k| f64::from(k) * 0.01)
            .find(|&t| plane.capsule(1, paths[1].at(t)).clearance(&at_target) > 0.0)
            .unwrap();
        assert!(left_s > 20.0);
        assert!(shortened[0].end_s() >= left_s);
    }

    /// A neighbour over the target until it folds holds it: a finish
    /// standing there before then fails the check, and is not checked.
    #[test]
    fn a_target_is_held_until_the_neighbour_over_it_folds() {
        let (plane, paths, [target, _]) = held();
        let s = shortener(&plane, &paths);
        let (t, k) = s
            .target_held(&paths, 0, target, 0.0, paths[0].end_s())
            .expect("held");
        assert_eq!(k, 1);
        assert!(t >= 20.0 && t < paths[1].end_s(), "{t} s");
        let early = straight_at_once(&plane, &paths, target);
        assert!(early.end_s() <= t);
        assert!(!s.clear(&paths, 0, &early, 0.0));
        // Once robot 1 is folded, nothing holds it.
        let folded = paths[1].end_s();
        assert_eq!(s.target_held(&paths, 0, target, folded, 100.0), None);
    }

    #[test]
    fn a_staged_finish_moves_one_joint_then_the_other() {
        let (plane, start, target) = two();
        let g = &plane.geometry;
        let own = through(&plane, 0, &[start], 0.0);
        let (da, db) = (60.0 / g.alpha_speed_dps, 180.0 / g.beta_speed_dps);
        // How, where it is when the first joint is done, and its arrival.
        let cases = [
            (Finish::Straight, None, 2.0 + da.max(db)),
            (
                Finish::AlphaFirst,
                Some((da, JointAngles::new(60.0, 180.0))),
                2.0 + da + db,
            ),
            (
                Finish::BetaFirst,
                Some((db, JointAngles::new(0.0, 0.0))),
                2.0 + da + db,
            ),
        ];
        for (how, halfway, arrival) in cases {
            let path = finished(&own, 2.0, target, g.alpha_speed_dps, g.beta_speed_dps, how);
            assert_eq!(path.at(2.0), start);
            if let Some((after, angles)) = halfway {
                assert_eq!(path.at(2.0 + after), angles, "{how:?}");
            }
            assert!((path.end_s() - arrival).abs() < 1e-9, "{how:?}");
            assert_eq!(path.at(f64::INFINITY), target);
            assert!(path.alpha.max_speed_dps() <= g.alpha_speed_dps * (1.0 + 1e-9));
            assert!(path.beta.max_speed_dps() <= g.beta_speed_dps * (1.0 + 1e-9));
        }
    }
}
