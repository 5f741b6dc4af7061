//! The seed paper's trajectory format: per astrobot, two arrays of joint
//! velocity commands (degrees per second), one per temporal step, with the
//! start angles so that a file stands on its own.
//!
//! ```yaml
//! # csa trajectory: joint velocity commands (deg/s), one per time step
//! time_step_s: 0.25
//! astrobots:
//!   - id: 7
//!     start_deg: [0.0, 180.0]
//!     alpha_dps: [12.0, 12.0, 6.0]
//!     beta_dps: [-4.0, 0.0, 0.0]
//! ```
//!
//! Written and read here rather than with a YAML crate: the format is a
//! fixed shape of flat number arrays, and the maintained serde YAML crates
//! of the past (serde_yaml) are archived; a reader of exactly this shape
//! can name the line of every mistake.

use std::fmt::Write;

use super::{JointPath, RobotTrajectory, Trajectory, TrajectoryFileError};
use crate::robot::JointAngles;

impl Trajectory {
    /// The trajectory as velocity commands at `step_s` (s), every robot's
    /// path sampled at multiples of the step: between samples each joint
    /// moves at the step's mean speed. That is the trajectory the file
    /// describes; [`Trajectory::resampled`] gives it back for verification.
    pub fn to_paper_yaml(&self, start: &[(u32, JointAngles)], step_s: f64) -> String {
        let steps = (self.duration_s() / step_s).ceil() as usize;
        let mut out =
            String::from("# csa trajectory: joint velocity commands (deg/s), one per time step\n");
        let _ = writeln!(out, "time_step_s: {step_s}");
        out.push_str("astrobots:\n");
        for &(id, angles) in start {
            let robot = self.robots.iter().find(|r| r.robot == id);
            let rates = |joint: fn(&RobotTrajectory) -> &JointPath| -> String {
                let v: Vec<String> = (0..steps)
                    .map(|k| match robot {
                        Some(r) => {
                            let p = joint(r);
                            let (a, b) = (p.at(k as f64 * step_s), p.at((k + 1) as f64 * step_s));
                            format!("{}", (b - a) / step_s)
                        }
                        None => "0".to_string(),
                    })
                    .collect();
                v.join(", ")
            };
            let _ = writeln!(out, "  - id: {id}");
            let _ = writeln!(out, "    start_deg: [{}, {}]", angles.alpha, angles.beta);
            let _ = writeln!(out, "    alpha_dps: [{}]", rates(|r| &r.alpha));
            let _ = writeln!(out, "    beta_dps: [{}]", rates(|r| &r.beta));
        }
        out
    }

    /// Every robot's path sampled at multiples of `step_s` (s): what a
    /// controller following the velocity commands of
    /// [`Trajectory::to_paper_yaml`] does.
    pub fn resampled(&self, step_s: f64) -> Trajectory {
        let steps = (self.duration_s() / step_s).ceil() as usize;
        let sample = |p: &JointPath| JointPath {
            points: (0..=steps)
                .map(|k| (k as f64 * step_s, p.at(k as f64 * step_s)))
                .collect(),
        };
        Trajectory {
            robots: self
                .robots
                .iter()
                .map(|r| RobotTrajectory {
                    robot: r.robot,
                    alpha: sample(&r.alpha),
                    beta: sample(&r.beta),
                })
                .collect(),
        }
    }

    /// Reads the paper's format: the trajectory (velocity commands
    /// integrated from the start angles) and each robot's start angles.
    pub fn from_paper_yaml(
        text: &str,
    ) -> Result<(Trajectory, Vec<(u32, JointAngles)>), TrajectoryFileError> {
        let bad = |line: usize, why: &str| {
            TrajectoryFileError::Format(format!("line {}: {why}", line + 1))
        };
        let mut step_s = None;
        let mut robots: Vec<Entry> = Vec::new();
        let mut in_list = false;
        for (n, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim_end();
            if line.trim().is_empty() {
                continue;
            }
            let content = line.trim_start();
            let (key, value) = content
                .trim_start_matches("- ")
                .split_once(':')
                .ok_or_else(|| bad(n, "expected `key: value`"))?;
            let (key, value) = (key.trim(), value.trim());
            if content.starts_with("- ") {
                if !in_list || key != "id" {
                    return Err(bad(n, "a list entry must start with `- id:`"));
                }
                let id = value
                    .parse()
                    .map_err(|_| bad(n, &format!("{value:?} is not a positioner id")))?;
                if robots.iter().any(|r| r.0 == id) {
                    return Err(bad(n, &format!("astrobot {id} appears twice")));
                }
                robots.push((id, None, None, None));
                continue;
            }
            match (key, in_list) {
                ("time_step_s", false) => {
                    let s: f64 = value
                        .parse()
                        .map_err(|_| bad(n, "time_step_s is not a number"))?;
                    if !(s.is_finite() && s > 0.0) {
                        return Err(bad(n, "time_step_s must be a positive number"));
                    }
                    step_s = Some(s);
                }
                ("astrobots", false) if value.is_empty() => in_list = true,
                ("start_deg" | "alpha_dps" | "beta_dps", true) => {
                    let entry = robots
                        .last_mut()
                        .ok_or_else(|| bad(n, "a field before any `- id:`"))?;
                    let numbers = numbers(value).map_err(|why| bad(n, &why))?;
                    match key {
                        "start_deg" => {
                            let [a, b] = numbers[..] else {
                                return Err(bad(n, "start_deg needs two angles"));
                            };
                            entry.1 = Some([a, b]);
                        }
                        "alpha_dps" => entry.2 = Some(numbers),
                        _ => entry.3 = Some(numbers),
                    }
                }
                _ => return Err(bad(n, &format!("unexpected key {key:?}"))),
            }
        }
        let step_s = step_s.ok_or_else(|| TrajectoryFileError::Format("no time_step_s".into()))?;
        let mut out = Trajectory::default();
        let mut starts = Vec::new();
        for (id, start, alpha, beta) in robots {
            let missing =
                |what: &str| TrajectoryFileError::Format(format!("astrobot {id} has no {what}"));
            let [a0, b0] = start.ok_or_else(|| missing("start_deg"))?;
            let integrate = |v: Vec<f64>| {
                let mut angle = 0.0;
                JointPath {
                    points: std::iter::once(0.0)
                        .chain(v.into_iter().map(|rate| {
                            angle += rate * step_s;
                            angle
                        }))
                        .enumerate()
                        .map(|(k, d)| (k as f64 * step_s, d))
                        .collect(),
                }
            };
            let mut alpha = integrate(alpha.ok_or_else(|| missing("alpha_dps"))?);
            let mut beta = integrate(beta.ok_or_else(|| missing("beta_dps"))?);
            for (p, s) in [(&mut alpha, a0), (&mut beta, b0)] {
                for point in &mut p.points {
                    point.1 += s;
                }
            }
            starts.push((id, JointAngles::new(a0, b0)));
            out.robots.push(RobotTrajectory {
                robot: id,
                alpha,
                beta,
            });
        }
        Ok((out, starts))
    }
}

/// One astrobot as read: id, start angles, alpha and beta commands.
type Entry = (u32, Option<[f64; 2]>, Option<Vec<f64>>, Option<Vec<f64>>);

/// A flow sequence of finite numbers: `[1, -2.5, 3e-2]`.
fn numbers(value: &str) -> Result<Vec<f64>, String> {
    let inner = value
        .strip_prefix('[')
        .and_then(|v| v.strip_suffix(']'))
        .ok_or_else(|| format!("expected a [list] of numbers, got {value:?}"))?;
    if inner.trim().is_empty() {
        return Ok(Vec::new());
    }
    inner
        .split(',')
        .map(|x| {
            let x = x.trim();
            x.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("{x:?} is not a finite number"))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::*;

    #[test]
    fn velocity_commands_round_trip() {
        let t = Trajectory {
            robots: vec![RobotTrajectory {
                robot: 7,
                alpha: JointPath {
                    points: vec![(0.0, 0.0), (0.75, 9.0)],
                },
                beta: JointPath {
                    points: vec![(0.0, 180.0), (0.25, 177.0), (0.5, 177.0)],
                },
            }],
        };
        let start = [(7, JointAngles::new(0.0, 180.0)), (9, JointAngles::FOLDED)];
        let text = t.to_paper_yaml(&start, 0.25);
        assert!(text.contains("alpha_dps: [12, 12, 12]"), "{text}");
        assert!(text.contains("beta_dps: [-12, 0, 0]"), "{text}");
        let (back, starts) = Trajectory::from_paper_yaml(&text).unwrap();
        assert_eq!(starts.to_vec(), start.to_vec());
        let r = &back.robots[0];
        for k in 0..=3 {
            let s = f64::from(k) * 0.25;
            assert!((r.alpha.at(s) - t.robots[0].alpha.at(s)).abs() < 1e-9);
            assert!((r.beta.at(s) - t.robots[0].beta.at(s)).abs() < 1e-9);
        }
        // The robot without a path holds still.
        assert!(back.robots[1].alpha.points.iter().all(|p| p.1 == 0.0));
    }

    #[test]
    fn bad_files_name_the_line() {
        let cases = [
            ("time_step_s: 0\n", "line 1: time_step_s must be"),
            ("time_step_s: 0.25\nastrobots:\n  - id: x\n", "line 3"),
            (
                "time_step_s: 0.25\nastrobots:\n  - id: 1\n    alpha_dps: [1, NaN]\n",
                "line 4: \"NaN\" is not a finite number",
            ),
            (
                "time_step_s: 0.25\nastrobots:\n  - id: 1\n    alpha_dps: [1]\n    beta_dps: [1]\n",
                "astrobot 1 has no start_deg",
            ),
            ("astrobots:\n", "no time_step_s"),
            ("colour: blue\n", "line 1: unexpected key"),
        ];
        for (text, expected) in cases {
            let e = Trajectory::from_paper_yaml(text).unwrap_err().to_string();
            assert!(e.contains(expected), "{text:?}: {e}");
        }
    }
}
