//! The region a robot's arm sweeps along a move, and whether two moves
//! keep clear of each other whatever their timing.

use glam::DVec2;

use crate::collision::Capsule;
use crate::focal_plane::FocalPlane;
use crate::robot::JointAngles;

/// Every `STRIDE`th cell of a move is kept (and the last)...
const STRIDE: usize = 4;
/// ...and an arm point moves at most this far between two kept cells
/// (mm): 0.65 mm per diagonal grid step of 1 degree (22.4 mm and 15 mm
/// from the two axes).
const STRIDE_MM: f64 = 0.65 * STRIDE as f64;

/// The capsules a move passes through, sampled, with their bounding box.
pub(super) struct Sweep {
    capsules: Vec<Capsule>,
    lo: DVec2,
    hi: DVec2,
}

impl Sweep {
    /// The sweep of robot `i` along `cells`.
    pub(super) fn new(plane: &FocalPlane, i: usize, cells: &[JointAngles]) -> Self {
        let last = cells.len() - 1;
        let capsules: Vec<Capsule> = (0..cells.len())
            .filter(|&k| k % STRIDE == 0 || k == last)
            .map(|k| plane.capsule(i, cells[k]))
            .collect();
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        for c in &capsules {
            for p in [c.segment.a, c.segment.b] {
                lo = lo.min(p - c.radius_mm);
                hi = hi.max(p + c.radius_mm);
            }
        }
        Self { capsules, lo, hi }
    }

    /// Whether no pose of one move comes within `margin_mm` of any pose of
    /// the other. Between kept cells a pose is within `STRIDE_MM / 2` of a
    /// kept one, so kept poses must be `STRIDE_MM` further apart.
    pub(super) fn clear_of(&self, other: &Sweep, margin_mm: f64) -> bool {
        let gap = margin_mm + STRIDE_MM;
        let apart = self.lo.x > other.hi.x + gap
            || other.lo.x > self.hi.x + gap
            || self.lo.y > other.hi.y + gap
            || other.lo.y > self.hi.y + gap;
        apart
            || self
                .capsules
                .iter()
                .all(|a| other.capsules.iter().all(|b| a.clearance(b) >= gap))
    }
}
