//! Forward and inverse kinematics of an astrobot (the paper's eq. 1), and its
//! Jacobian.
//!
//! With `a` the first-arm length and `f` the fibre in the second arm's frame,
//! the fibre sits at `q = b + a u(alpha) + R(alpha + beta) f`, where `u` is the
//! unit vector at an angle and `R` the rotation. For the paper's bench
//! `f = (l2, 0)` and this is eq. 1 exactly.

use std::cell::Cell;

use glam::{DMat2, DVec2};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::collision::Segment;
use crate::robot::{JointAngles, RobotGeometry};

/// Which of the two elbow configurations reaches a point.
///
/// Named by the angle between the first arm and the elbow-to-fibre line:
/// `Left` when it lies in [0, 180] degrees (for a fibre on the arm's axis,
/// beta in [0, 180], SDSS-V's only branch), `Right` when it lies in
/// (180, 360).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Branch {
    /// Elbow angle in [0, 180] degrees.
    Left,
    /// Elbow angle in (180, 360) degrees.
    Right,
}

impl Branch {
    /// Both branches, `Left` first.
    pub const ALL: [Branch; 2] = [Branch::Left, Branch::Right];
}

/// Why inverse kinematics found no joint angles.
#[derive(Clone, Copy, Debug, PartialEq, Error, Serialize, Deserialize)]
pub enum IkError {
    /// The point is outside the patrol annulus.
    #[error(
        "point is {distance_mm:.3} mm from the base, outside the patrol annulus {min_mm:.3}..{max_mm:.3} mm"
    )]
    OutOfReach {
        /// Distance from the base to the point (mm).
        distance_mm: f64,
        /// Inner radius of the annulus (mm).
        min_mm: f64,
        /// Outer radius of the annulus (mm).
        max_mm: f64,
    },
    /// The branch reaches the point only with a joint outside its range.
    #[error(
        "the {branch:?} branch needs alpha {alpha_deg:.3} deg, beta {beta_deg:.3} deg, outside the joint ranges"
    )]
    OutsideJointRange {
        /// The elbow branch that was asked for.
        branch: Branch,
        /// The alpha it would need (degrees, in [0, 360)).
        alpha_deg: f64,
        /// The beta it would need (degrees, in [0, 360)).
        beta_deg: f64,
    },
    /// The point has a NaN or infinite coordinate.
    #[error("point is not finite")]
    NotFinite,
}

/// Where the parts of one astrobot are, in focal-plane coordinates (mm).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// The beta axis at the end of the first arm.
    pub elbow: DVec2,
    /// The fibre.
    pub fibre: DVec2,
    /// The second arm's collision segment (the capsule's axis).
    pub segment: Segment,
}

/// The unit vector at `deg` degrees from the x axis.
///
/// Remembered by the angle's bits, the last one per slot of a small
/// direct-mapped table (hand-written: a memo of a few lines, where a
/// caching crate would bring locks or allocation into the core): the
/// searches and checks ask for the same angles over and over (lattice
/// cells, a neighbour standing still, the same sample times), and two
/// sines and cosines were an eighth of a plan's instructions. Hits are
/// the bits [`unit_of`] gives, so plans do not change. On the bench
/// about 62 % of the calls hit, by `sincos`'s instructions (`valgrind
/// --tool=cachegrind csa experiment bench19 --trials 10 --threads 1`:
/// 10.68e9 -> 10.03e9 instructions in all; `csa plan --layout hex:1000
/// --seed 2 --revisions 0`: 63.16e9 -> 59.73e9).
pub(crate) fn unit(deg: f64) -> DVec2 {
    let bits = deg.to_bits();
    // Fibonacci hashing: the top bits of the product mix every bit of
    // the angle, whose low mantissa bits alone are poorly spread.
    let slot = (bits.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (64 - UNIT_SLOT_BITS)) as usize;
    UNITS.with(|units| {
        let (key, v) = units[slot].get();
        if key == bits {
            return v;
        }
        let v = unit_of(deg);
        units[slot].set((bits, v));
        v
    })
}

/// The table holds 2^this slots: 4096 of 24 bytes, within a core's L2
/// cache. 16384 and 65536 slots took 0.7 % and 1.4 % fewer instructions
/// on the bench, for four and sixteen times the room.
const UNIT_SLOT_BITS: u32 = 12;

/// An empty slot: the angle 0 (bits 0) with its unit vector, which
/// [`unit_of`] gives exactly, so no slot ever answers wrongly.
const UNIT_AT_ZERO: (u64, DVec2) = (0, DVec2::new(1.0, 0.0));

thread_local! {
    /// Per thread, so the core needs no locks (the CLI plans scenarios on
    /// several threads at once).
    static UNITS: [Cell<(u64, DVec2)>; 1 << UNIT_SLOT_BITS] =
        const { [const { Cell::new(UNIT_AT_ZERO) }; 1 << UNIT_SLOT_BITS] };
}

/// [`unit()`] worked out.
fn unit_of(deg: f64) -> DVec2 {
    // libm rather than the platform's: the same bits natively and in Wasm,
    // so that a seed gives the same plan everywhere. `sincos` shares one
    // argument reduction between the two, with the same kernels as `sin`
    // and `cos` alone (the same bits; the plan digest test holds).
    let (sin, cos) = libm::sincos(deg.to_radians());
    DVec2::new(cos, sin)
}

fn perp(v: DVec2) -> DVec2 {
    DVec2::new(-v.y, v.x)
}

impl RobotGeometry {
    /// The pose of a robot with its base at `base` (mm) and joints at `angles`.
    #[inline]
    pub fn pose(&self, base: DVec2, angles: JointAngles) -> Pose {
        let first = unit(angles.alpha);
        let elbow = base + self.alpha_len_mm * first;
        let along = unit(angles.alpha + angles.beta);
        let across = perp(along);
        let fibre = elbow + self.fibre_mm.x * along + self.fibre_mm.y * across;
        let segment = self.segment_of(base, first, along);
        Pose {
            elbow,
            fibre,
            segment,
        }
    }

    /// The length of the second arm's collision segment (mm).
    pub fn collision_len_mm(&self) -> f64 {
        self.collision_end_mm - self.collision_start_mm
    }

    /// The collision segment of a robot with its base at `base` (mm), from
    /// the unit vectors of its first arm (`alpha`) and of its second arm
    /// (`alpha + beta`): for callers that have them at hand.
    #[inline]
    pub(crate) fn segment_of(&self, base: DVec2, first: DVec2, second: DVec2) -> Segment {
        let elbow = base + self.alpha_len_mm * first;
        Segment::new(
            elbow + self.collision_start_mm * second,
            elbow + self.collision_end_mm * second,
        )
    }

    /// How far any point of the collision segment can move when the joints
    /// turn by at most `alpha_deg` and `beta_deg` (mm; per second for
    /// speeds in degrees per second): `alpha_len |da| + rho (|da| + |db|)`
    /// in radians, rho the segment's farthest point from the elbow (the
    /// arcs, which bound the chords).
    pub fn arm_travel_mm(&self, alpha_deg: f64, beta_deg: f64) -> f64 {
        let rho = self
            .collision_start_mm
            .abs()
            .max(self.collision_end_mm.abs());
        (self.alpha_len_mm * alpha_deg + rho * (alpha_deg + beta_deg)).to_radians()
    }

    /// The fibre position (mm) of a robot with its base at `base`.
    #[inline]
    pub fn fibre(&self, base: DVec2, angles: JointAngles) -> DVec2 {
        self.pose(base, angles).fibre
    }

    /// The beta axis position (mm) of a robot with its base at `base`.
    #[inline]
    pub fn elbow(&self, base: DVec2, angles: JointAngles) -> DVec2 {
        base + self.alpha_len_mm * unit(angles.alpha)
    }

    /// The Jacobian of the fibre position with respect to (alpha, beta), in
    /// mm per degree: column 0 is d(fibre)/d(alpha), column 1 is
    /// d(fibre)/d(beta). Its determinant vanishes at beta = 0 and 180 degrees
    /// (for a fibre on the arm's axis), the singularities the planner handles.
    pub fn jacobian(&self, angles: JointAngles) -> DMat2 {
        let pose = self.pose(DVec2::ZERO, angles);
        let d_beta = perp(pose.fibre - pose.elbow);
        let d_alpha = perp(pose.elbow) + d_beta;
        DMat2::from_cols(d_alpha, d_beta) * 1f64.to_radians()
    }

    /// The joint angles that put the fibre on `point` with the given elbow
    /// branch, alpha and beta wrapped into the joint ranges.
    pub fn inverse(
        &self,
        base: DVec2,
        point: DVec2,
        branch: Branch,
    ) -> Result<JointAngles, IkError> {
        if !point.is_finite() {
            return Err(IkError::NotFinite);
        }
        let a = self.alpha_len_mm;
        let l = self.beta_len_mm();
        let d = point - base;
        let r = d.length();
        let (min_mm, max_mm) = (self.min_reach_mm(), self.max_reach_mm());
        // Relative slack so that a point computed by `fibre` at full extension
        // (or full fold) still counts as reachable.
        let slack = 1e-9 * max_mm;
        if r < min_mm - slack || r > max_mm + slack {
            return Err(IkError::OutOfReach {
                distance_mm: r,
                min_mm,
                max_mm,
            });
        }
        // Law of cosines for the elbow angle of the effective arm (a, l).
        let cos_elbow = ((r * r - a * a - l * l) / (2.0 * a * l)).clamp(-1.0, 1.0);
        let elbow = match branch {
            Branch::Left => libm::acos(cos_elbow),
            Branch::Right => -libm::acos(cos_elbow),
        };
        let alpha =
            libm::atan2(d.y, d.x) - libm::atan2(l * libm::sin(elbow), a + l * libm::cos(elbow));
        // The fibre is off the arm's axis by this angle, seen from the elbow.
        let offset = libm::atan2(self.fibre_mm.y, self.fibre_mm.x);
        let beta = elbow - offset;
        let alpha_deg = alpha.to_degrees().rem_euclid(360.0);
        let beta_deg = beta.to_degrees().rem_euclid(360.0);
        match (
            self.alpha_range.wrap(alpha_deg),
            self.beta_range.wrap(beta_deg),
        ) {
            (Some(alpha), Some(beta)) => Ok(JointAngles { alpha, beta }),
            _ => Err(IkError::OutsideJointRange {
                branch,
                alpha_deg,
                beta_deg,
            }),
        }
    }

    /// Both branches' solutions for `point`, `Left` first.
    pub fn inverse_both(&self, base: DVec2, point: DVec2) -> [Result<JointAngles, IkError>; 2] {
        Branch::ALL.map(|b| self.inverse(base, point, b))
    }

    /// Whether the angles lie within both joint ranges.
    pub fn in_joint_ranges(&self, angles: JointAngles) -> bool {
        self.alpha_range.contains(angles.alpha) && self.beta_range.contains(angles.beta)
    }
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::*;

    /// Remembered or worked out, a unit vector has the same bits, for
    /// angles that share a slot and for the angle the empty slots hold.
    #[test]
    fn remembered_unit_vectors_are_the_ones_worked_out() {
        let bits = |v: DVec2| (v.x.to_bits(), v.y.to_bits());
        assert_eq!(bits(unit_of(0.0)), bits(UNIT_AT_ZERO.1));
        let angles: Vec<f64> = (0..20_000)
            .map(|k| -370.0 + f64::from(k) * 0.037)
            .chain([0.0, -0.0, 90.0, 180.0, 359.999_999])
            .collect();
        for _ in 0..2 {
            for &deg in &angles {
                assert_eq!(bits(unit(deg)), bits(unit_of(deg)), "{deg} degrees");
            }
        }
        assert!(unit(f64::NAN).x.is_nan());
    }

    #[test]
    fn folded_fibre_sits_at_the_inner_radius() {
        let g = RobotGeometry::paper_bench();
        let f = g.fibre(DVec2::ZERO, JointAngles::FOLDED);
        assert!((f - DVec2::new(-7.6, 0.0)).length() < 1e-12);
    }

    #[test]
    fn extended_arm_points_along_alpha() {
        let g = RobotGeometry::paper_bench();
        let f = g.fibre(DVec2::new(1.0, 2.0), JointAngles::new(90.0, 0.0));
        assert!((f - DVec2::new(1.0, 24.4)).length() < 1e-12);
    }

    #[test]
    fn out_of_reach_is_reported() {
        let g = RobotGeometry::paper_bench();
        for p in [DVec2::new(3.0, 0.0), DVec2::new(0.0, 30.0)] {
            assert!(matches!(
                g.inverse(DVec2::ZERO, p, Branch::Left),
                Err(IkError::OutOfReach { .. })
            ));
        }
        assert_eq!(
            g.inverse(DVec2::ZERO, DVec2::new(f64::NAN, 0.0), Branch::Left),
            Err(IkError::NotFinite)
        );
    }

    #[test]
    fn sdss_v_right_branch_is_outside_the_beta_range() {
        let g = RobotGeometry::sdss_v();
        let p = DVec2::new(12.0, 5.0);
        assert!(g.inverse(DVec2::ZERO, p, Branch::Left).is_ok());
        assert!(matches!(
            g.inverse(DVec2::ZERO, p, Branch::Right),
            Err(IkError::OutsideJointRange {
                branch: Branch::Right,
                ..
            })
        ));
    }

    #[test]
    fn jacobian_is_singular_when_folded_or_extended() {
        let g = RobotGeometry::paper_bench();
        for beta in [0.0, 180.0] {
            let det = g.jacobian(JointAngles::new(37.0, beta)).determinant();
            assert!(det.abs() < 1e-12, "det {det} at beta {beta}");
        }
        // det = l1 l2 sin(beta), in mm^2 per rad^2; ours is per deg^2.
        let det = g.jacobian(JointAngles::new(10.0, 90.0)).determinant();
        let expected = 7.4 * 15.0 * 1f64.to_radians().powi(2);
        assert!((det - expected).abs() < 1e-12);
    }
}
