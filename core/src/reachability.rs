//! Reachability: for each target, the working robots that can put their fibre
//! on it, and with which joint angles (one entry per elbow branch), within
//! the joint ranges and clear of fiducials and disabled robots.

use serde::{Deserialize, Serialize};

use crate::collision::REST_CLEARANCE_MM;
use crate::focal_plane::{Configuration, FocalPlane};
use crate::kinematics::Branch;
use crate::robot::JointAngles;
use crate::targets::Target;

/// One way for a robot to reach a target.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reach {
    /// Index of the robot in the focal plane.
    pub robot: usize,
    /// The elbow branch.
    pub branch: Branch,
    /// The joint angles that put the fibre on the target (degrees).
    pub angles: JointAngles,
}

/// Options of the reachability pass.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ReachOptions {
    /// The paper's constraint for disabled robots (section 3.4): a working
    /// robot adjacent to a disabled one takes no target on the disabled
    /// robot's side, i.e. closer to the disabled robot's base than to its own.
    pub disabled_far_side: bool,
}

/// Every way every target can be reached.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Reachability {
    /// For each target (in the order given), its reaches.
    pub per_target: Vec<Vec<Reach>>,
    /// Targets no working robot reaches although a disabled robot's patrol
    /// annulus covers them: the paper's orphan targets.
    pub orphans: Vec<usize>,
}

impl Reachability {
    /// Reachability of `targets` on `plane`, disabled robots standing still
    /// at their angles in `start`.
    pub fn compute(
        plane: &FocalPlane,
        start: &Configuration,
        targets: &[Target],
        options: &ReachOptions,
    ) -> Self {
        let g = &plane.geometry;
        let (r_min, r_max) = (g.min_reach_mm(), g.max_reach_mm());
        let mut per_target = Vec::with_capacity(targets.len());
        let mut orphans = Vec::new();
        for (t, target) in targets.iter().enumerate() {
            let mut reaches = Vec::new();
            let mut near_disabled = false;
            for i in plane.robots_within(target.pos, r_max) {
                let robot = plane.robots[i];
                if robot.base.distance(target.pos) < r_min {
                    continue;
                }
                if !robot.enabled {
                    near_disabled = true;
                    continue;
                }
                if options.disabled_far_side && on_a_disabled_side(plane, i, target) {
                    continue;
                }
                for branch in Branch::ALL {
                    let Ok(angles) = g.inverse(robot.base, target.pos, branch) else {
                        continue;
                    };
                    if clear_of_obstacles(plane, start, i, angles) {
                        reaches.push(Reach {
                            robot: i,
                            branch,
                            angles,
                        });
                    }
                }
            }
            // Robots in index order, so results do not depend on the grid.
            reaches.sort_by_key(|r| (r.robot, r.branch == Branch::Right));
            if reaches.is_empty() && near_disabled {
                orphans.push(t);
            }
            per_target.push(reaches);
        }
        Self {
            per_target,
            orphans,
        }
    }

    /// Targets that no working robot can reach (indices).
    pub fn unreachable(&self) -> impl Iterator<Item = usize> + '_ {
        self.per_target
            .iter()
            .enumerate()
            .filter(|(_, r)| r.is_empty())
            .map(|(t, _)| t)
    }
}

/// Whether `target` lies on the side of a disabled robot adjacent to robot
/// `i`: closer to that robot's base than to `i`'s.
fn on_a_disabled_side(plane: &FocalPlane, i: usize, target: &Target) -> bool {
    let base = plane.robots[i].base;
    plane.adjacent(i).iter().any(|&k| {
        let other = plane.robots[k];
        !other.enabled
            && target.pos.distance_squared(other.base) < target.pos.distance_squared(base)
    })
}

/// Whether robot `i` at `angles` keeps [`REST_CLEARANCE_MM`] from every
/// fiducial and every disabled robot (at its start angles).
pub(crate) fn clear_of_obstacles(
    plane: &FocalPlane,
    start: &Configuration,
    i: usize,
    angles: JointAngles,
) -> bool {
    let capsule = plane.capsule(i, angles);
    plane
        .fiducials_near(i)
        .iter()
        .all(|&f| capsule.clearance_to_circle(&plane.fiducials[f].circle) >= REST_CLEARANCE_MM)
        && plane
            .neighbours(i)
            .iter()
            .filter(|&&k| !plane.robots[k].enabled)
            .all(|&k| capsule.clearance(&plane.capsule(k, start.angles[k])) >= REST_CLEARANCE_MM)
}
