//! Safety verification of a trajectory, independent of how it was planned:
//! every pair of robots that can touch (second-arm capsules) and every
//! robot-fiducial pair over the whole motion, joint ranges, joint speeds, the
//! start configuration, and disabled robots standing still.
//!
//! **Sampling.** Each pair is checked by conservative advancement. A point of
//! robot i's capsule at distance rho <= rho_max from the elbow moves at most
//! `v_i = (a |w_alpha| + rho_max (|w_alpha| + |w_beta|)) pi / 180` mm/s, with
//! `a` the first arm and `w` the path's fastest joint speeds (deg/s). So if a
//! pair has clearance `c` at time t, it cannot touch before
//! `t + c / (v_i + v_j)`. The next check is at `t + max(c, step) / (v_i + v_j)`:
//! far apart, the conservative bound lets the check jump ahead; close, no
//! point of either arm moves more than `step` (0.05 mm by default) between two
//! checks. Piecewise-linear paths reach their extreme angles and speeds at
//! their points and segments, which are checked exactly.

use serde::{Deserialize, Serialize};

use crate::focal_plane::{Configuration, FocalPlane};
use crate::robot::JointAngles;
use crate::trajectory::{JointPath, RobotTrajectory, Trajectory};

/// Options of the verification.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct VerifyOptions {
    /// The most any arm point may move between two checks of a close pair (mm).
    pub max_step_mm: f64,
    /// How far a path's first angle may be from the start configuration (deg).
    pub start_tolerance_deg: f64,
}

impl Default for VerifyOptions {
    fn default() -> Self {
        Self {
            max_step_mm: 0.05,
            start_tolerance_deg: 1e-6,
        }
    }
}

/// A joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Joint {
    /// The first arm's joint.
    Alpha,
    /// The second arm's joint.
    Beta,
}

/// One thing wrong with a trajectory. Robots and fiducials by their ids.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Violation {
    /// The trajectory names a robot the plane does not have.
    UnknownRobot {
        /// The id.
        robot: u32,
    },
    /// The trajectory names a robot twice.
    Duplicate {
        /// The id.
        robot: u32,
    },
    /// A path is malformed (no points, times not increasing, not finite).
    BadPath {
        /// The robot.
        robot: u32,
        /// The joint.
        joint: Joint,
        /// Why.
        reason: String,
    },
    /// A disabled robot's path moves.
    DisabledMoves {
        /// The robot.
        robot: u32,
    },
    /// A path does not start at the robot's start angle.
    StartMismatch {
        /// The robot.
        robot: u32,
        /// The joint.
        joint: Joint,
        /// Its start angle (deg).
        expected_deg: f64,
        /// The path's first angle (deg).
        found_deg: f64,
    },
    /// A path leaves its joint range.
    JointRange {
        /// The robot.
        robot: u32,
        /// The joint.
        joint: Joint,
        /// When (s).
        t_s: f64,
        /// The angle there (deg).
        deg: f64,
    },
    /// A path segment is faster than the joint.
    Speed {
        /// The robot.
        robot: u32,
        /// The joint.
        joint: Joint,
        /// When the segment starts (s).
        t_s: f64,
        /// Its speed (deg/s).
        dps: f64,
        /// The joint's speed (deg/s).
        max_dps: f64,
    },
    /// Two robots' arms overlap (first time found).
    Collision {
        /// One robot.
        a: u32,
        /// The other.
        b: u32,
        /// When (s).
        t_s: f64,
        /// The clearance then (mm, negative).
        clearance_mm: f64,
    },
    /// A robot's arm overlaps a fiducial (first time found).
    Fiducial {
        /// The robot.
        robot: u32,
        /// The fiducial.
        fiducial: u32,
        /// When (s).
        t_s: f64,
        /// The clearance then (mm, negative).
        clearance_mm: f64,
    },
}

/// The verdict on a trajectory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VerifyReport {
    /// No violation at all.
    pub ok: bool,
    /// The smallest clearance found over the motion (mm; infinite, `null`
    /// in JSON, when nothing can touch).
    #[serde(with = "unbounded_mm")]
    pub min_clearance_mm: f64,
    /// When (s).
    pub min_clearance_t_s: f64,
    /// Between what, in words ("robots 3 and 5", "robot 3 and fiducial 12").
    pub min_clearance_between: Option<String>,
    /// Everything wrong.
    pub violations: Vec<Violation>,
    /// The trajectory's duration (s).
    pub duration_s: f64,
    /// Clearance evaluations made.
    pub checks: u64,
}

/// Verifies `trajectory` on `plane` from `start`.
pub fn verify(
    plane: &FocalPlane,
    start: &Configuration,
    trajectory: &Trajectory,
    options: &VerifyOptions,
) -> VerifyReport {
    let mut violations = Vec::new();
    let motions = motions(plane, start, trajectory, options, &mut violations);
    let g = &plane.geometry;
    // Speed bound of every capsule point of each robot (mm/s).
    let speed: Vec<f64> = motions
        .iter()
        .map(|m| {
            m.map_or(0.0, |r| {
                g.arm_travel_mm(r.alpha.max_speed_dps(), r.beta.max_speed_dps())
            })
        })
        .collect();
    let angles_at = |i: usize, t: f64| motions[i].map_or(start.angles[i], |r| r.at(t));
    let duration = trajectory.duration_s();
    let mut min = (f64::INFINITY, 0.0, None);
    let mut checks = 0u64;

    let mut sweep =
        |v: f64, clearance: &dyn Fn(f64) -> f64, what: &dyn Fn() -> String| -> Option<(f64, f64)> {
            let mut t = 0.0;
            let mut first_overlap = None;
            loop {
                let c = clearance(t);
                checks += 1;
                if c < min.0 {
                    min = (c, t, Some(what()));
                }
                if c < 0.0 && first_overlap.is_none() {
                    first_overlap = Some((t, c));
                }
                if t >= duration || v == 0.0 {
                    return first_overlap;
                }
                t = (t + c.max(options.max_step_mm) / v).min(duration);
            }
        };

    for &(a, b) in plane.robot_pairs() {
        let clearance = |t: f64| {
            plane
                .capsule(a, angles_at(a, t))
                .clearance(&plane.capsule(b, angles_at(b, t)))
        };
        let what = || plane.describe(crate::focal_plane::Contact::Robots { a, b });
        if let Some((t_s, clearance_mm)) = sweep(speed[a] + speed[b], &clearance, &what) {
            violations.push(Violation::Collision {
                a: plane.robots[a].id,
                b: plane.robots[b].id,
                t_s,
                clearance_mm,
            });
        }
    }
    for (robot, &v) in speed.iter().enumerate() {
        for &f in plane.fiducials_near(robot) {
            let circle = plane.fiducials[f].circle;
            let clearance = |t: f64| {
                plane
                    .capsule(robot, angles_at(robot, t))
                    .clearance_to_circle(&circle)
            };
            let what =
                || plane.describe(crate::focal_plane::Contact::Fiducial { robot, fiducial: f });
            if let Some((t_s, clearance_mm)) = sweep(v, &clearance, &what) {
                violations.push(Violation::Fiducial {
                    robot: plane.robots[robot].id,
                    fiducial: plane.fiducials[f].id,
                    t_s,
                    clearance_mm,
                });
            }
        }
    }
    VerifyReport {
        ok: violations.is_empty(),
        min_clearance_mm: min.0,
        min_clearance_t_s: min.1,
        min_clearance_between: min.2,
        violations,
        duration_s: duration,
        checks,
    }
}

/// Each robot's trajectory (by plane index, `None` for robots that stay),
/// after the checks that need no geometry: known ids, well-formed paths,
/// start angles, disabled robots, joint ranges and speeds.
fn motions<'t>(
    plane: &FocalPlane,
    start: &Configuration,
    trajectory: &'t Trajectory,
    options: &VerifyOptions,
    violations: &mut Vec<Violation>,
) -> Vec<Option<&'t RobotTrajectory>> {
    assert_eq!(
        start.angles.len(),
        plane.len(),
        "one start angle pair per robot"
    );
    let g = &plane.geometry;
    let mut motions: Vec<Option<&RobotTrajectory>> = vec![None; plane.len()];
    for r in &trajectory.robots {
        let Some(i) = plane.index_of(r.robot) else {
            violations.push(Violation::UnknownRobot { robot: r.robot });
            continue;
        };
        if motions[i].is_some() {
            violations.push(Violation::Duplicate { robot: r.robot });
            continue;
        }
        let s: JointAngles = start.angles[i];
        let joints = [
            (
                Joint::Alpha,
                &r.alpha,
                s.alpha,
                g.alpha_range,
                g.alpha_speed_dps,
            ),
            (Joint::Beta, &r.beta, s.beta, g.beta_range, g.beta_speed_dps),
        ];
        let mut usable = true;
        for (joint, path, expected_deg, range, max_dps) in joints {
            if let Err(reason) = path.check() {
                violations.push(Violation::BadPath {
                    robot: r.robot,
                    joint,
                    reason,
                });
                usable = false;
                continue;
            }
            let found_deg = path.points[0].1;
            if (found_deg - expected_deg).abs() > options.start_tolerance_deg {
                violations.push(Violation::StartMismatch {
                    robot: r.robot,
                    joint,
                    expected_deg,
                    found_deg,
                });
            }
            if !plane.robots[i].enabled && moves(path, expected_deg, options.start_tolerance_deg) {
                violations.push(Violation::DisabledMoves { robot: r.robot });
            }
            if let Some(&(t_s, deg)) = path.points.iter().find(|&&(_, a)| !range.contains(a)) {
                violations.push(Violation::JointRange {
                    robot: r.robot,
                    joint,
                    t_s,
                    deg,
                });
            }
            // A relative slack absorbs the rounding of times written to files.
            let too_fast = path.points.windows(2).find_map(|w| {
                let dps = ((w[1].1 - w[0].1) / (w[1].0 - w[0].0)).abs();
                (dps > max_dps * (1.0 + 1e-9)).then_some((w[0].0, dps))
            });
            if let Some((t_s, dps)) = too_fast {
                violations.push(Violation::Speed {
                    robot: r.robot,
                    joint,
                    t_s,
                    dps,
                    max_dps,
                });
            }
        }
        if usable {
            motions[i] = Some(r);
        }
    }
    motions
}

fn moves(path: &JointPath, at_deg: f64, tolerance_deg: f64) -> bool {
    path.points
        .iter()
        .any(|&(_, a)| (a - at_deg).abs() > tolerance_deg)
}

/// A clearance that is infinite when nothing can touch: JSON has no
/// infinity, so it is written as `null` and read back as infinity.
pub(crate) mod unbounded_mm {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_none()
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
    }
}
