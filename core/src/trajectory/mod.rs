//! Trajectories: each robot's joint angles over time, as piecewise-linear
//! paths, and the positioner controller's JSON format.
//!
//! A path is a list of (time s, angle deg) points with strictly increasing
//! times from 0; between points the joint moves at constant speed, and after
//! the last point it holds. A robot absent from a trajectory stays at its
//! start angles.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::robot::JointAngles;

mod paper;

/// One joint's path: (time s, angle deg) points, times strictly increasing
/// and the first at 0.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointPath {
    /// The points.
    pub points: Vec<(f64, f64)>,
}

impl JointPath {
    /// A joint that stays at `deg` from time 0.
    pub fn hold(deg: f64) -> Self {
        Self {
            points: vec![(0.0, deg)],
        }
    }

    /// The angle (degrees) at time `t` (s): linear between points, the first
    /// point's angle before it, the last one's after.
    pub fn at(&self, t: f64) -> f64 {
        angle_at(&self.points, t)
    }

    /// The time of the last point (s).
    pub fn end_s(&self) -> f64 {
        self.points.last().map_or(0.0, |p| p.0)
    }

    /// The fastest segment's speed (degrees per second).
    pub fn max_speed_dps(&self) -> f64 {
        self.points
            .windows(2)
            .map(|w| ((w[1].1 - w[0].1) / (w[1].0 - w[0].0)).abs())
            .fold(0.0, f64::max)
    }

    /// Why the path is unusable, if it is.
    pub fn check(&self) -> Result<(), String> {
        let Some(&(t0, _)) = self.points.first() else {
            return Err("no points".into());
        };
        if t0 != 0.0 {
            return Err(format!("the first point is at {t0} s, not 0"));
        }
        for (k, &(t, a)) in self.points.iter().enumerate() {
            if !(t.is_finite() && a.is_finite()) {
                return Err(format!("point {k} is not finite"));
            }
        }
        if let Some(k) = self.points.windows(2).position(|w| w[1].0 <= w[0].0) {
            return Err(format!("times do not increase at point {}", k + 1));
        }
        Ok(())
    }
}

/// The angle (degrees) at time `t` (s) on a path's `points` (time s,
/// angle deg; at least one): linear between points, the first point's
/// angle before it, the last one's after.
pub(crate) fn angle_at(points: &[(f64, f64)], t: f64) -> f64 {
    let p = points;
    match p.partition_point(|&(pt, _)| pt <= t) {
        0 => p[0].1,
        k if k == p.len() => p[k - 1].1,
        k => {
            let ((t0, a0), (t1, a1)) = (p[k - 1], p[k]);
            a0 + (a1 - a0) * (t - t0) / (t1 - t0)
        }
    }
}

/// One robot's trajectory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotTrajectory {
    /// The positioner id.
    pub robot: u32,
    /// The alpha joint's path.
    pub alpha: JointPath,
    /// The beta joint's path.
    pub beta: JointPath,
}

impl RobotTrajectory {
    /// The joint angles at time `t` (s).
    pub fn at(&self, t: f64) -> JointAngles {
        JointAngles::new(self.alpha.at(t), self.beta.at(t))
    }

    /// When the later joint's path ends (s).
    pub fn end_s(&self) -> f64 {
        self.alpha.end_s().max(self.beta.end_s())
    }
}

/// The trajectories of the robots that move.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// One entry per moving robot.
    pub robots: Vec<RobotTrajectory>,
}

/// A controller trajectory file that cannot be read.
#[derive(Clone, Debug, PartialEq, Error, Serialize, Deserialize)]
pub enum TrajectoryFileError {
    /// Not the expected JSON.
    #[error("not a controller trajectory: {0}")]
    Format(String),
    /// A key is not a positioner id.
    #[error("{0:?} is not a positioner id")]
    BadId(String),
    /// A path is unusable.
    #[error("positioner {robot} {joint}: {reason}")]
    BadPath {
        /// The positioner.
        robot: u32,
        /// `alpha` or `beta`.
        joint: String,
        /// Why.
        reason: String,
    },
}

/// The controller's per-positioner entry: points as `[deg, s]`.
#[derive(Serialize, Deserialize)]
struct ControllerEntry {
    alpha: Vec<[f64; 2]>,
    beta: Vec<[f64; 2]>,
}

impl Trajectory {
    /// The time when the last robot stops (s).
    pub fn duration_s(&self) -> f64 {
        self.robots
            .iter()
            .map(RobotTrajectory::end_s)
            .fold(0.0, f64::max)
    }

    /// The positioner controller's JSON:
    /// `{"<positioner id>": {"alpha": [[deg, s], ...], "beta": [[deg, s], ...]}}`.
    pub fn to_controller_json(&self) -> String {
        let entries: BTreeMap<String, ControllerEntry> = self
            .robots
            .iter()
            .map(|r| {
                let flip = |p: &JointPath| p.points.iter().map(|&(t, a)| [a, t]).collect();
                (
                    r.robot.to_string(),
                    ControllerEntry {
                        alpha: flip(&r.alpha),
                        beta: flip(&r.beta),
                    },
                )
            })
            .collect();
        serde_json::to_string(&entries).expect("numbers and strings serialise")
    }

    /// Reads the positioner controller's JSON, checking every path.
    pub fn from_controller_json(text: &str) -> Result<Self, TrajectoryFileError> {
        let entries: BTreeMap<String, ControllerEntry> =
            serde_json::from_str(text).map_err(|e| TrajectoryFileError::Format(e.to_string()))?;
        let mut robots = Vec::with_capacity(entries.len());
        for (key, entry) in entries {
            let robot: u32 = key
                .parse()
                .map_err(|_| TrajectoryFileError::BadId(key.clone()))?;
            let path = |joint: &str, points: Vec<[f64; 2]>| {
                let path = JointPath {
                    points: points.into_iter().map(|[a, t]| (t, a)).collect(),
                };
                path.check()
                    .map(|()| path)
                    .map_err(|reason| TrajectoryFileError::BadPath {
                        robot,
                        joint: joint.into(),
                        reason,
                    })
            };
            robots.push(RobotTrajectory {
                robot,
                alpha: path("alpha", entry.alpha)?,
                beta: path("beta", entry.beta)?,
            });
        }
        Ok(Self { robots })
    }
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::*;

    fn path(points: &[(f64, f64)]) -> JointPath {
        JointPath {
            points: points.to_vec(),
        }
    }

    #[test]
    fn interpolates_and_holds() {
        let p = path(&[(0.0, 10.0), (2.0, 30.0), (3.0, 30.0)]);
        assert_eq!(p.at(-1.0), 10.0);
        assert_eq!(p.at(1.0), 20.0);
        assert_eq!(p.at(2.5), 30.0);
        assert_eq!(p.at(99.0), 30.0);
        assert_eq!(p.max_speed_dps(), 10.0);
        assert_eq!(p.end_s(), 3.0);
    }

    #[test]
    fn controller_json_round_trip() {
        let t = Trajectory {
            robots: vec![RobotTrajectory {
                robot: 7,
                alpha: path(&[(0.0, 0.0), (1.5, 90.0)]),
                beta: path(&[(0.0, 180.0), (0.5, 170.25)]),
            }],
        };
        let json = t.to_controller_json();
        assert_eq!(
            json,
            r#"{"7":{"alpha":[[0.0,0.0],[90.0,1.5]],"beta":[[180.0,0.0],[170.25,0.5]]}}"#
        );
        assert_eq!(Trajectory::from_controller_json(&json).unwrap(), t);
        assert_eq!(t.duration_s(), 1.5);
    }

    #[test]
    fn bad_files_name_the_problem() {
        let cases = [
            (
                r#"{"x":{"alpha":[[0,0]],"beta":[[0,0]]}}"#,
                "not a positioner id",
            ),
            (r#"{"3":{"alpha":[[0,1]],"beta":[[0,0]]}}"#, "first point"),
            (
                r#"{"3":{"alpha":[[0,0],[5,0]],"beta":[[0,0]]}}"#,
                "do not increase",
            ),
            (r#"{"3":{"alpha":[],"beta":[[0,0]]}}"#, "no points"),
            (r#"{"3":{"alpha":[[0,0]]}}"#, "not a controller trajectory"),
            ("[1,2]", "not a controller trajectory"),
        ];
        for (text, expected) in cases {
            let e = Trajectory::from_controller_json(text)
                .unwrap_err()
                .to_string();
            assert!(e.contains(expected), "{text}: {e}");
        }
    }
}
