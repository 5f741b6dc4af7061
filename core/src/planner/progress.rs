//! How far a plan has got, reported while it is made.
//!
//! A plan of a few thousand robots takes tens of seconds and one of 20,000
//! some minutes (`docs/results/bench.md`), most of it in the fallback and
//! the shortening: an operator waiting on one wants to see which stage it
//! is in and how late the plan ends so far. The planner calls an observer
//! ([`super::Job::observe`], [`super::plan_observed`]) at each stage and
//! after each pass of the shortening; the observer only watches, so a plan
//! is the same with or without one.

use std::fmt;

/// A stage of a plan, in the order they come ([`super::plan_observed`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Progress {
    /// The completeness condition per neighbourhood on the targets, with
    /// its modification rounds.
    Condition,
    /// The cooperative artificial potential field coordinating the robots.
    Field,
    /// The fallback (folds and redeploys along searched paths) for the
    /// `short` working robots the field left short of their targets.
    Fallback {
        /// Robots the field left short.
        short: usize,
    },
    /// A pass of the shortening on the lattice of `lattice_s` (s): the
    /// latest arrival so far (s; infinite while a robot is short) against
    /// the plan's kinematic lower bound (s).
    Shortening {
        /// The time step of the detours' lattice (s): 0.5, or 0.25 on the
        /// second shortening of a large plane.
        lattice_s: f64,
        /// The latest arrival so far (s).
        latest_s: f64,
        /// The kinematic lower bound (s).
        lower_bound_s: f64,
    },
    /// The independent safety verification of the whole trajectory.
    Verification,
    /// Revision `n` (from 1) of the assignment: the robot-target pairs
    /// left short are struck and the targets assigned and planned again.
    Revision {
        /// Which revision.
        n: usize,
    },
}

impl fmt::Display for Progress {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Progress::Condition => write!(f, "completeness condition and modification rounds"),
            Progress::Field => write!(f, "coordinating by the field"),
            Progress::Fallback { short } => {
                write!(f, "fallback for {short} robot(s) the field left short")
            }
            Progress::Shortening {
                lattice_s,
                latest_s,
                lower_bound_s,
            } => {
                write!(f, "shortening on the {lattice_s} s lattice: ")?;
                if latest_s.is_finite() {
                    write!(
                        f,
                        "ends at {latest_s:.2} s, {:.2}x its lower bound",
                        latest_s / lower_bound_s
                    )
                } else {
                    write!(f, "a robot still short")
                }
            }
            Progress::Verification => write!(f, "verifying the whole trajectory"),
            Progress::Revision { n } => write!(f, "revision {n} of the assignment: planning again"),
        }
    }
}

/// An observer that ignores what it is told.
pub(super) fn unobserved(_: Progress) {}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::*;

    #[test]
    fn a_shortening_pass_names_where_the_plan_ends_and_its_ratio() {
        let p = Progress::Shortening {
            lattice_s: 0.5,
            latest_s: 36.0,
            lower_bound_s: 30.0,
        };
        assert_eq!(
            p.to_string(),
            "shortening on the 0.5 s lattice: ends at 36.00 s, 1.20x its lower bound"
        );
        let short = Progress::Shortening {
            lattice_s: 0.25,
            latest_s: f64::INFINITY,
            lower_bound_s: 30.0,
        };
        assert!(short.to_string().contains("a robot still short"), "{short}");
    }
}
