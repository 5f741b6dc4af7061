//! The check every change of the shortener passes: the robot on its new
//! path keeps the margin from each robot it can touch, on their paths, and
//! from the fiducials near it, sampled at steps the clearance cannot
//! cross ([`Shortener::clear`]).

use std::cell::Cell;

use crate::robot::JointAngles;
use crate::trajectory::{JointPath, RobotTrajectory};

use super::super::sampling::{Mover, first_loss, held_between, keeps_margin};
use super::{MIN_STEP_MM, Shortener, speed_of};

impl Shortener<'_> {
    /// Whether robot `i` on `path` keeps the margin from every robot it
    /// can touch (on their paths) and every fiducial near it, from `t1`
    /// (s) on. The clearance changes at most as fast as the two capsules'
    /// points move, so sampling at steps it cannot cross proves it in
    /// between (at least half the margin, or the margin less
    /// [`MIN_STEP_MM`]).
    pub(super) fn clear(
        &self,
        paths: &[RobotTrajectory],
        i: usize,
        path: &RobotTrajectory,
        t1: f64,
    ) -> bool {
        let plane = self.plane;
        let margin_mm = self.margin_mm;
        let end_i = path.end_s();
        let me = Mover {
            end_s: end_i,
            speed_mm_s: speed_of(plane, path),
        };
        // The robot that barred the last change is the likeliest to bar
        // this one: checked first, a failing change fails fast; first of
        // all where it barred it: less than [`held_between`] there, and
        // the full check would fail too.
        let first = self
            .blocker
            .get()
            .filter(|(k, _)| plane.neighbours(i).contains(k));
        if let Some((k, t)) = first.filter(|&(_, t)| t >= t1) {
            let c = plane
                .capsule(i, path.at(t))
                .clearance(&plane.capsule(k, paths[k].at(t)));
            if c < held_between(margin_mm, MIN_STEP_MM) {
                self.barring.borrow_mut().push(k);
                return false;
            }
        }
        let first = first.map(|(k, _)| k);
        first
            .into_iter()
            .chain(
                plane
                    .neighbours(i)
                    .iter()
                    .copied()
                    .filter(|&k| Some(k) != first),
            )
            .all(|k| {
                let lost = self.loss_with(paths, i, path, me, t1, k);
                if let Some(t) = lost {
                    self.blocker.set(Some((k, t)));
                    self.barring.borrow_mut().push(k);
                }
                lost.is_none()
            })
            && plane.fiducials_near(i).iter().all(|&f| {
                let circle = plane.fiducials[f].circle;
                let mine = Cursor::new(path);
                keeps_margin(t1, me, Mover::STILL, margin_mm, MIN_STEP_MM, |t| {
                    plane.capsule(i, mine.at(t)).clearance_to_circle(&circle)
                })
            })
    }

    /// The first time (s) from `t1` on that robot `i` on `path` comes
    /// closer than the margin to neighbour `k` on its path, if it does
    /// (sampled as in [`Self::clear`]); `me` bounds robot i's motion on
    /// `path`, worked out once by the caller for all its neighbours.
    pub(super) fn loss_with(
        &self,
        paths: &[RobotTrajectory],
        i: usize,
        path: &RobotTrajectory,
        me: Mover,
        t1: f64,
        k: usize,
    ) -> Option<f64> {
        let plane = self.plane;
        let end_i = me.end_s;
        let end_k = paths[k].end_s();
        let (mine, theirs) = (Cursor::new(path), Cursor::new(&paths[k]));
        // Past the end of its path a robot stands still: its capsule once
        // (the same bits as every time).
        let (mine_still, theirs_still) = (
            plane.capsule(i, path.at(end_i)),
            plane.capsule(k, paths[k].at(end_k)),
        );
        let them = Mover {
            end_s: end_k,
            speed_mm_s: self.speed[k],
        };
        first_loss(t1, me, them, self.margin_mm, MIN_STEP_MM, |t| {
            let c_i = if t >= end_i {
                mine_still
            } else {
                plane.capsule(i, mine.at(t))
            };
            let c_k = if t >= end_k {
                theirs_still
            } else {
                plane.capsule(k, theirs.at(t))
            };
            c_i.clearance(&c_k)
        })
    }
}

/// A robot's angles at times that only increase: each joint's segment is
/// found from the last one on, not searched for from the start (the field's
/// paths have a point every sub-step).
struct Cursor<'t> {
    path: &'t RobotTrajectory,
    at: Cell<[usize; 2]>,
}

impl<'t> Cursor<'t> {
    fn new(path: &'t RobotTrajectory) -> Self {
        Self {
            path,
            at: Cell::new([0, 0]),
        }
    }

    /// The angles at `t` (s), no earlier than the last asked for.
    fn at(&self, t: f64) -> JointAngles {
        let mut at = self.at.get();
        let mut angle = |k: usize, joint: &JointPath| {
            let p = &joint.points;
            while at[k] + 1 < p.len() && p[at[k] + 1].0 <= t {
                at[k] += 1;
            }
            let (t0, a0) = p[at[k]];
            match p.get(at[k] + 1) {
                Some(&(t1, a1)) if t > t0 => a0 + (a1 - a0) * (t - t0) / (t1 - t0),
                _ => a0,
            }
        };
        let angles = JointAngles::new(angle(0, &self.path.alpha), angle(1, &self.path.beta));
        self.at.set(at);
        angles
    }
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::super::tests::{held, shortener, straight_at_once};

    /// What bars a change is named, so that it is not tried again until
    /// that robot's path changes; a change that keeps clear names nobody.
    #[test]
    fn the_robot_barring_a_change_is_named() {
        let (plane, paths, [target, _]) = held();
        let s = shortener(&plane, &paths);
        let at_once = straight_at_once(&plane, &paths, target);
        assert!(!s.clear(&paths, 0, &at_once, 0.0));
        assert_eq!(s.barring.take(), vec![1]);
        assert!(s.clear(&paths, 0, &paths[0], 0.0));
        assert!(s.barring.take().is_empty());
    }
}
