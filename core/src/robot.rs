//! The astrobot: a two-arm (theta-phi, here alpha-beta) SCARA-like positioner.
//!
//! Units throughout: millimetres for lengths, degrees for angles, seconds for
//! time, degrees per second for joint speeds.

use glam::DVec2;
use serde::{Deserialize, Serialize};

/// Slack used when comparing an angle with a joint limit (degrees). It absorbs
/// the rounding of `atan2`/`acos` so that a target exactly at a limit counts
/// as inside.
pub const ANGLE_EPS_DEG: f64 = 1e-9;

/// The inclusive range a joint may take, in degrees.
///
/// Angles are not wrapped by the range itself: a full-turn joint is written
/// `0..=360`, and [`JointRange::wrap`] finds the representative of an angle
/// (modulo 360) that lies inside, if any.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointRange {
    /// Lowest allowed angle (degrees).
    pub min_deg: f64,
    /// Highest allowed angle (degrees).
    pub max_deg: f64,
}

impl JointRange {
    /// A range from `min_deg` to `max_deg` (degrees).
    pub const fn new(min_deg: f64, max_deg: f64) -> Self {
        Self { min_deg, max_deg }
    }

    /// Whether `deg` lies in the range (no wrapping).
    pub fn contains(&self, deg: f64) -> bool {
        deg >= self.min_deg - ANGLE_EPS_DEG && deg <= self.max_deg + ANGLE_EPS_DEG
    }

    /// The angle equal to `deg` modulo 360 that lies in the range, preferring
    /// the lowest such angle; `None` when no turn of `deg` is inside.
    pub fn wrap(&self, deg: f64) -> Option<f64> {
        if !deg.is_finite() {
            return None;
        }
        let turns = ((self.min_deg - ANGLE_EPS_DEG - deg) / 360.0).ceil();
        let candidate = deg + 360.0 * turns;
        self.contains(candidate)
            .then(|| candidate.clamp(self.min_deg, self.max_deg))
    }
}

/// The joint angles of one astrobot (degrees): alpha turns the first arm about
/// the base, beta turns the second arm about the elbow, relative to the first.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointAngles {
    /// First-arm angle (degrees), measured from the focal plane's +x axis.
    pub alpha: f64,
    /// Second-arm angle (degrees), measured from the first arm's direction.
    pub beta: f64,
}

impl JointAngles {
    /// The folded state of the paper's two-phase coordination: alpha 0,
    /// beta 180 degrees, the fibre tucked back over the base.
    pub const FOLDED: Self = Self::new(0.0, 180.0);

    /// Joint angles from alpha and beta (degrees).
    pub const fn new(alpha: f64, beta: f64) -> Self {
        Self { alpha, beta }
    }

    /// Whether both angles are finite numbers.
    pub fn is_finite(&self) -> bool {
        self.alpha.is_finite() && self.beta.is_finite()
    }
}

/// The geometry and drive of one kind of astrobot.
///
/// The second arm carries the fibre at `fibre_mm` in its own frame (x along the
/// arm from the beta axis, y across it). Only the second arm is a collision
/// body: a capsule around the segment from `collision_start_mm` to
/// `collision_end_mm` along the arm's x axis, with radius
/// `collision_buffer_mm`, as in the SDSS-V production collision model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotGeometry {
    /// A short name of the preset or of the user's robot.
    pub name: String,
    /// First-arm length, base to beta axis (mm).
    pub alpha_len_mm: f64,
    /// Fibre position in the second arm's frame (mm).
    pub fibre_mm: DVec2,
    /// Where the collision segment starts along the second arm (mm).
    pub collision_start_mm: f64,
    /// Where the collision segment ends along the second arm (mm).
    pub collision_end_mm: f64,
    /// Capsule radius around the collision segment (mm).
    pub collision_buffer_mm: f64,
    /// Distance between neighbouring bases on the lattice (mm).
    pub pitch_mm: f64,
    /// Allowed alpha angles (degrees).
    pub alpha_range: JointRange,
    /// Allowed beta angles (degrees).
    pub beta_range: JointRange,
    /// Maximum alpha speed (degrees per second).
    pub alpha_speed_dps: f64,
    /// Maximum beta speed (degrees per second).
    pub beta_speed_dps: f64,
}

/// Default capsule radius of the second arm (mm), the SDSS-V default.
pub const DEFAULT_COLLISION_BUFFER_MM: f64 = 2.0;

impl RobotGeometry {
    /// The seed paper's 19-robot bench (its Table 1): alpha arm 7.4 mm, beta
    /// arm 15 mm with the fibre at its tip, pitch 22.4 mm.
    ///
    /// The paper gives neither joint ranges nor speeds. We take full turns on
    /// both joints, so both elbow branches are available as the paper's
    /// kinematics assume, and the SDSS-V output speed of 12 deg/s
    /// (`shared/reference/hardware.md`), since the bench uses the same drives.
    pub fn paper_bench() -> Self {
        Self {
            name: "paper-bench".into(),
            alpha_len_mm: 7.4,
            fibre_mm: DVec2::new(15.0, 0.0),
            collision_start_mm: 0.0,
            collision_end_mm: 15.0,
            collision_buffer_mm: DEFAULT_COLLISION_BUFFER_MM,
            pitch_mm: 22.4,
            alpha_range: JointRange::new(0.0, 360.0),
            beta_range: JointRange::new(0.0, 360.0),
            alpha_speed_dps: 12.0,
            beta_speed_dps: 12.0,
        }
    }

    /// The production SDSS-V robot: alpha 7.4 mm, the BOSS fibre at
    /// (14.965, -0.376) mm in the beta frame, the collision segment from the
    /// beta axis to 14.7 mm, alpha 0..360 and beta 0..180 degrees, 12 deg/s.
    pub fn sdss_v() -> Self {
        Self {
            name: "sdss-v".into(),
            alpha_len_mm: 7.4,
            fibre_mm: DVec2::new(14.965, -0.376),
            collision_start_mm: 0.0,
            collision_end_mm: 14.7,
            collision_buffer_mm: DEFAULT_COLLISION_BUFFER_MM,
            pitch_mm: 22.4,
            alpha_range: JointRange::new(0.0, 360.0),
            beta_range: JointRange::new(0.0, 180.0),
            alpha_speed_dps: 12.0,
            beta_speed_dps: 12.0,
        }
    }

    /// A preset by name: `paper-bench` (or `bench`) and `sdss-v`.
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "paper-bench" | "bench" => Some(Self::paper_bench()),
            "sdss-v" | "sdssv" => Some(Self::sdss_v()),
            _ => None,
        }
    }

    /// The distance from the beta axis to the fibre (mm): the second arm's
    /// effective kinematic length.
    pub fn beta_len_mm(&self) -> f64 {
        self.fibre_mm.length()
    }

    /// The closest the fibre comes to the base (mm): the patrol annulus'
    /// inner radius.
    pub fn min_reach_mm(&self) -> f64 {
        (self.beta_len_mm() - self.alpha_len_mm).abs()
    }

    /// The farthest the fibre reaches from the base (mm): the patrol
    /// annulus' outer radius.
    pub fn max_reach_mm(&self) -> f64 {
        self.alpha_len_mm + self.beta_len_mm()
    }

    /// The farthest any point of the collision capsule's segment gets from
    /// the base (mm), the buffer not included.
    pub fn max_segment_extent_mm(&self) -> f64 {
        self.alpha_len_mm
            + self
                .collision_start_mm
                .abs()
                .max(self.collision_end_mm.abs())
    }

    /// The time (s) to move from `from` to `to` with both joints at full
    /// speed (the slower joint sets the pace): a robot's kinematic lower
    /// bound, and a grid path's time step by step.
    pub fn move_time_s(&self, from: JointAngles, to: JointAngles) -> f64 {
        ((to.alpha - from.alpha).abs() / self.alpha_speed_dps)
            .max((to.beta - from.beta).abs() / self.beta_speed_dps)
    }

    /// Whether every number is finite and physically meaningful; the reason
    /// when not.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("alpha_len_mm", self.alpha_len_mm),
            ("pitch_mm", self.pitch_mm),
            ("alpha_speed_dps", self.alpha_speed_dps),
            ("beta_speed_dps", self.beta_speed_dps),
            ("beta_len_mm", self.beta_len_mm()),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(format!("{name} must be a positive number, got {value}"));
            }
        }
        if !(self.collision_buffer_mm.is_finite() && self.collision_buffer_mm >= 0.0) {
            return Err(format!(
                "collision_buffer_mm must be zero or more, got {}",
                self.collision_buffer_mm
            ));
        }
        if !(self.collision_start_mm.is_finite()
            && self.collision_end_mm.is_finite()
            && self.collision_start_mm <= self.collision_end_mm)
        {
            return Err("the collision segment must run forward along the arm".into());
        }
        for (name, range) in [("alpha", self.alpha_range), ("beta", self.beta_range)] {
            if !(range.min_deg.is_finite()
                && range.max_deg.is_finite()
                && range.min_deg <= range.max_deg)
            {
                return Err(format!("{name} range is empty or not finite"));
            }
        }
        Ok(())
    }
}

impl Default for RobotGeometry {
    fn default() -> Self {
        Self::paper_bench()
    }
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::*;

    /// The slower joint sets the pace, whichever way each one turns.
    #[test]
    fn a_move_takes_its_slower_joint_s_time() {
        let g = RobotGeometry {
            beta_speed_dps: 6.0,
            ..RobotGeometry::paper_bench()
        };
        let (a, b) = (JointAngles::new(100.0, 90.0), JointAngles::new(40.0, 120.0));
        assert_eq!(g.move_time_s(a, b), 5.0);
        assert_eq!(g.move_time_s(b, a), 5.0);
        assert_eq!(g.move_time_s(a, JointAngles::new(40.0, 90.0)), 5.0);
        assert_eq!(g.move_time_s(a, JointAngles::new(100.0, 120.0)), 5.0);
        assert_eq!(g.move_time_s(a, JointAngles::new(106.0, 120.0)), 5.0);
        assert_eq!(g.move_time_s(a, a), 0.0);
    }

    #[test]
    fn bench_annulus_matches_the_paper() {
        let g = RobotGeometry::paper_bench();
        assert!((g.min_reach_mm() - 7.6).abs() < 1e-12);
        assert!((g.max_reach_mm() - 22.4).abs() < 1e-12);
        assert_eq!(g.max_reach_mm(), g.pitch_mm);
        g.validate().unwrap();
        RobotGeometry::sdss_v().validate().unwrap();
    }

    #[test]
    fn wrap_finds_the_turn_inside_the_range() {
        let r = JointRange::new(0.0, 360.0);
        assert_eq!(r.wrap(-90.0), Some(270.0));
        assert_eq!(r.wrap(725.0), Some(5.0));
        assert_eq!(r.wrap(360.0), Some(0.0));
        let half = JointRange::new(0.0, 180.0);
        assert_eq!(half.wrap(-10.0), None);
        assert_eq!(half.wrap(180.0 + 1e-12), Some(180.0));
        assert_eq!(half.wrap(f64::NAN), None);
        let offset = JointRange::new(-180.0, 180.0);
        assert_eq!(offset.wrap(270.0), Some(-90.0));
    }

    #[test]
    fn presets_by_name() {
        assert_eq!(RobotGeometry::preset("bench").unwrap().name, "paper-bench");
        assert_eq!(RobotGeometry::preset("sdss-v").unwrap().name, "sdss-v");
        assert!(RobotGeometry::preset("desi").is_none());
    }

    #[test]
    fn validation_names_the_bad_field() {
        let mut g = RobotGeometry::paper_bench();
        g.alpha_speed_dps = f64::NAN;
        assert!(g.validate().unwrap_err().contains("alpha_speed_dps"));
    }
}
