//! Collision geometry: the second arm as a capsule, fixed fiducials as circles,
//! and exact distances between them (mm).
//!
//! These are the inner loop of assignment, planning and verification, so they
//! are small branch-light functions on `DVec2` with no allocation.

use glam::DVec2;
use serde::{Deserialize, Serialize};

/// A line segment in the focal plane (mm).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// One end.
    pub a: DVec2,
    /// The other end.
    pub b: DVec2,
}

impl Segment {
    /// The segment from `a` to `b` (mm).
    pub const fn new(a: DVec2, b: DVec2) -> Self {
        Self { a, b }
    }
}

/// The point of segment `s` closest to `p`.
#[inline]
pub fn closest_point(p: DVec2, s: Segment) -> DVec2 {
    let ab = s.b - s.a;
    let len2 = ab.length_squared();
    let t = if len2 > 0.0 {
        ((p - s.a).dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    s.a + t * ab
}

/// The distance (mm) from point `p` to segment `s`.
#[inline]
pub fn point_segment_distance(p: DVec2, s: Segment) -> f64 {
    (p - closest_point(p, s)).length()
}

/// A closest pair of points of two segments, one on each: as for
/// [`segment_distance`], an endpoint and its projection on the other segment
/// (for crossing segments, a pair at the smallest endpoint distance).
pub fn closest_points(s: Segment, t: Segment) -> (DVec2, DVec2) {
    [
        (s.a, closest_point(s.a, t)),
        (s.b, closest_point(s.b, t)),
        (closest_point(t.a, s), t.a),
        (closest_point(t.b, s), t.b),
    ]
    .into_iter()
    .min_by(|x, y| {
        x.0.distance_squared(x.1)
            .total_cmp(&y.0.distance_squared(y.1))
    })
    .expect("four candidates")
}

#[inline]
fn orient(a: DVec2, b: DVec2, c: DVec2) -> f64 {
    (b - a).perp_dot(c - a)
}

/// Whether two segments, each `len` mm long, are certainly `d` mm apart
/// or more: each point of a segment lies within `len / 2` of its
/// midpoint, so the segments are at least the midpoints' distance less
/// `len` apart. A cheap test before [`segment_distance`], which it skips
/// only where that one's answer is known (with 1e-9 mm to spare for
/// rounding): half the field's time went to exact distances between arms
/// far apart.
#[inline]
pub fn segments_apart(s: Segment, t: Segment, len: f64, d: f64) -> bool {
    let reach = len + d + 1e-9;
    ((s.a + s.b) - (t.a + t.b)).length_squared() >= 4.0 * reach * reach
}

/// The exact distance (mm) between two segments in the plane.
///
/// In 2D the closest pair of points of two non-crossing segments always
/// includes an endpoint, so the distance is zero for a proper crossing and
/// otherwise the least of the four endpoint-to-segment distances. Touching
/// and collinear overlaps put an endpoint on the other segment, so they come
/// out as zero through the same minimum.
#[inline]
pub fn segment_distance(s: Segment, t: Segment) -> f64 {
    let d1 = orient(s.a, s.b, t.a);
    let d2 = orient(s.a, s.b, t.b);
    let d3 = orient(t.a, t.b, s.a);
    let d4 = orient(t.a, t.b, s.b);
    if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
        return 0.0;
    }
    // The same arithmetic as four `point_segment_distance` calls, with each
    // segment's direction computed once and one square root for the least
    // (a square root is monotone and correctly rounded: the same bits).
    let squared = |p: DVec2, q: Segment, ab: DVec2, len2: f64| {
        let t = if len2 > 0.0 {
            ((p - q.a).dot(ab) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (p - (q.a + t * ab)).length_squared()
    };
    let (sd, td) = (s.b - s.a, t.b - t.a);
    let (sl, tl) = (sd.length_squared(), td.length_squared());
    least(
        least(squared(s.a, t, td, tl), squared(s.b, t, td, tl)),
        least(squared(t.a, s, sd, sl), squared(t.b, s, sd, sl)),
    )
    .sqrt()
}

/// The lesser of `a` and `b`: for numbers the same as [`f64::min`] (but
/// for which zero of two it gives), in one instruction where `min`,
/// which must pass over a NaN, takes five (`segment_distance` is a sixth
/// of a plan's instructions; 19.94e9 -> 19.47e9 on 20 bench plans, the
/// same plans). For distances and clearances, which are never NaN:
/// angles and layouts are checked where they come in.
#[inline]
pub(crate) fn least(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// The greater of `a` and `b`, as [`least`] is the lesser: for numbers
/// the same as [`f64::max`].
#[inline]
pub(crate) fn greatest(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// A capsule: every point within `radius_mm` of a segment.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Capsule {
    /// The capsule's axis.
    pub segment: Segment,
    /// Its radius (mm): the collision buffer.
    pub radius_mm: f64,
}

impl Capsule {
    /// The gap (mm) between two capsules; negative when they overlap.
    #[inline]
    pub fn clearance(&self, other: &Capsule) -> f64 {
        segment_distance(self.segment, other.segment) - self.radius_mm - other.radius_mm
    }

    /// The gap (mm) between this capsule and a circle; negative on overlap.
    #[inline]
    pub fn clearance_to_circle(&self, circle: &Circle) -> f64 {
        point_segment_distance(circle.centre, self.segment) - self.radius_mm - circle.radius_mm
    }
}

/// A circle in the focal plane: how fixed fiducials are modelled.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Circle {
    /// Centre (mm).
    pub centre: DVec2,
    /// Radius (mm).
    pub radius_mm: f64,
}

/// The gap (mm) that robots at rest keep between arms, and from fiducials,
/// beyond their collision buffers: the start of a scenario and every
/// assigned target configuration. The planner holds a robot rather than let
/// it come closer than this while moving, so it must be able to reach rest
/// configurations with this gap.
pub const REST_CLEARANCE_MM: f64 = 0.5;

/// Default radius of a fixed fiducial's collision circle (mm), from the
/// SDSS-V fiducial buffer.
pub const DEFAULT_FIDUCIAL_RADIUS_MM: f64 = 1.5;

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;

    #[test]
    fn least_and_greatest_are_min_and_max_for_numbers() {
        let values = [
            -7.5,
            -1e-300,
            0.0,
            1e-300,
            0.25,
            4.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for a in values {
            for b in values {
                assert_eq!(least(a, b).to_bits(), a.min(b).to_bits(), "{a} {b}");
                assert_eq!(greatest(a, b).to_bits(), a.max(b).to_bits(), "{a} {b}");
            }
        }
    }

    #[test]
    fn segments_apart_by_their_midpoints_are_apart() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let len = 10.0;
        let (mut apart_seen, mut near_seen) = (0, 0);
        for _ in 0..20_000 {
            let mut seg = || {
                let a = DVec2::new(rng.random_range(-30.0..30.0), rng.random_range(-30.0..30.0));
                let dir = rng.random_range(0.0..360.0_f64).to_radians();
                Segment::new(a, a + len * DVec2::new(dir.cos(), dir.sin()))
            };
            let (s, t) = (seg(), seg());
            let d = rng.random_range(0.0..8.0);
            if segments_apart(s, t, len, d) {
                assert!(segment_distance(s, t) >= d);
                apart_seen += 1;
            } else if segment_distance(s, t) < d {
                near_seen += 1;
            }
        }
        assert!(
            apart_seen > 1000 && near_seen > 100,
            "{apart_seen} {near_seen}"
        );
    }

    fn seg(ax: f64, ay: f64, bx: f64, by: f64) -> Segment {
        Segment::new(DVec2::new(ax, ay), DVec2::new(bx, by))
    }

    #[test]
    fn crossing_touching_and_collinear_segments() {
        assert_eq!(
            segment_distance(seg(0., 0., 2., 2.), seg(0., 2., 2., 0.)),
            0.0
        );
        assert_eq!(
            segment_distance(seg(0., 0., 1., 0.), seg(1., 0., 1., 5.)),
            0.0
        );
        assert_eq!(
            segment_distance(seg(0., 0., 3., 0.), seg(1., 0., 5., 0.)),
            0.0
        );
        assert_eq!(
            segment_distance(seg(0., 0., 1., 0.), seg(3., 0., 5., 0.)),
            2.0
        );
    }

    #[test]
    fn parallel_and_degenerate_segments() {
        assert_eq!(
            segment_distance(seg(0., 0., 4., 0.), seg(1., 3., 2., 3.)),
            3.0
        );
        assert_eq!(
            segment_distance(seg(0., 0., 0., 0.), seg(3., 4., 3., 4.)),
            5.0
        );
        assert_eq!(
            point_segment_distance(DVec2::new(5.0, 1.0), seg(0., 0., 4., 0.)),
            2f64.sqrt()
        );
    }

    #[test]
    fn capsule_and_circle_clearances() {
        let c1 = Capsule {
            segment: seg(0., 0., 10., 0.),
            radius_mm: 2.0,
        };
        let c2 = Capsule {
            segment: seg(0., 5., 10., 5.),
            radius_mm: 2.0,
        };
        assert!((c1.clearance(&c2) - 1.0).abs() < 1e-12);
        let f = Circle {
            centre: DVec2::new(5.0, -3.0),
            radius_mm: 1.5,
        };
        assert!((c1.clearance_to_circle(&f) + 0.5).abs() < 1e-12);
    }
}
