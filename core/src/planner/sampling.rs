//! Conservative advancement over time: whether the clearance between two
//! moving things stays above a margin, sampled only where it could first
//! have changed by enough to matter. Used by the fallback's scheduling in
//! time and by the straight finishes; the verifier has its own, which
//! records the smallest clearance rather than stopping at a margin.

use crate::collision::{greatest, least};

/// One of the two things: when its path ends (s), after which it stands
/// still for good, and the top speed of any of its points until then
/// (mm/s).
#[derive(Clone, Copy, Debug)]
pub(super) struct Mover {
    pub end_s: f64,
    pub speed_mm_s: f64,
}

impl Mover {
    /// Something that never moves (a fiducial).
    pub const STILL: Self = Self {
        end_s: f64::NEG_INFINITY,
        speed_mm_s: 0.0,
    };

    /// Its speed bound from `t` (s) on: zero once its path has ended.
    fn speed_from(self, t: f64) -> f64 {
        if t < self.end_s { self.speed_mm_s } else { 0.0 }
    }
}

/// Whether `clearance(t)` (mm) is at least `margin_mm` at every time from
/// `t0` (s) on, for `a` and `b` moving as bounded. The next sample is
/// where the clearance could first have lost half the margin at both
/// speeds (but at least `min_step_mm` of motion), so in between it keeps
/// at least half the margin (or the margin less `min_step_mm`); past both
/// ends nothing moves and the last sample stands.
pub(super) fn keeps_margin(
    t0: f64,
    a: Mover,
    b: Mover,
    margin_mm: f64,
    min_step_mm: f64,
    clearance: impl Fn(f64) -> f64,
) -> bool {
    first_loss(t0, a, b, margin_mm, min_step_mm, clearance).is_none()
}

/// The least clearance (mm) that [`keeps_margin`] passing from some time
/// on proves at every moment from then on: half the margin, or the margin
/// less `min_step_mm` where that is smaller. A clearance under this at any
/// moment after the start means the check fails.
pub(super) fn held_between(margin_mm: f64, min_step_mm: f64) -> f64 {
    (margin_mm / 2.0).min(margin_mm - min_step_mm)
}

/// [`keeps_margin`], telling where it fails: the first sample (s) whose
/// clearance is under `margin_mm`, if any.
pub(super) fn first_loss(
    t0: f64,
    a: Mover,
    b: Mover,
    margin_mm: f64,
    min_step_mm: f64,
    clearance: impl Fn(f64) -> f64,
) -> Option<f64> {
    let end = a.end_s.max(b.end_s);
    let mut t = t0;
    loop {
        let c = clearance(t);
        if c < margin_mm {
            return Some(t);
        }
        let v = a.speed_from(t) + b.speed_from(t);
        if t >= end || v == 0.0 {
            return None;
        }
        t = least(t + greatest(c - margin_mm / 2.0, min_step_mm) / v, end);
    }
}

/// A rounding hair (mm): a bound of a clearance this much over what the
/// clearance must keep proves it of the clearance as worked out too
/// (their rounding errors are some 1e-15 mm at these sizes).
pub(super) const HAIR_MM: f64 = 1e-9;

/// Whether `clearance(t)` (mm) is surely at least `margin_mm` at every
/// moment from `t0` to `t1` (s), given its values `c0` and `c1` there:
/// over any span the clearance is at least half the sum of its ends less
/// how far the two things' points move in all within it (`moved(a, b)`,
/// mm), and a span this does not settle is halved, at most `depth` times.
/// A rounding hair over the margin is asked for, so that every sample
/// [`first_loss`] could take in the span keeps the margin too: `true`
/// gives the answer it would, with a few samples instead of one per
/// stretch it could lose half the margin in. `false` proves nothing.
pub(super) fn proven_clear(
    (t0, c0): (f64, f64),
    (t1, c1): (f64, f64),
    depth: u32,
    margin_mm: f64,
    moved: &impl Fn(f64, f64) -> f64,
    clearance: &impl Fn(f64) -> f64,
) -> bool {
    if (c0 + c1 - moved(t0, t1)) / 2.0 >= margin_mm + HAIR_MM {
        return true;
    }
    if depth == 0 || least(c0, c1) < margin_mm {
        return false;
    }
    let tm = (t0 + t1) / 2.0;
    let cm = clearance(tm);
    proven_clear((t0, c0), (tm, cm), depth - 1, margin_mm, moved, clearance)
        && proven_clear((tm, cm), (t1, c1), depth - 1, margin_mm, moved, clearance)
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::*;

    /// Two points closing at 1 mm/s each from 10 mm apart until t = 4 s:
    /// 2 mm left. A margin of 1 mm holds, one of 3 mm does not, and the
    /// samples never skip past the moment it is lost.
    #[test]
    fn the_margin_is_checked_where_it_could_be_lost() {
        let gap = |t: f64| 10.0 - 2.0 * t.min(4.0);
        let m = Mover {
            end_s: 4.0,
            speed_mm_s: 1.0,
        };
        assert!(keeps_margin(0.0, m, m, 1.0, 0.0, gap));
        assert!(!keeps_margin(0.0, m, m, 3.0, 0.0, gap));
        // The first sample under the margin comes after the margin is lost
        // (3.5 s), and still keeps half of it.
        let lost = first_loss(0.0, m, m, 3.0, 0.0, gap).expect("the margin is lost");
        assert!(
            lost >= 3.5 && gap(lost) < 3.0 && gap(lost) >= held_between(3.0, 0.0),
            "{lost} s"
        );
        // Once one has stopped, only the other closes the gap.
        let still = Mover {
            end_s: 0.0,
            speed_mm_s: 1.0,
        };
        let gap = |t: f64| 10.0 - t.min(4.0);
        assert!(keeps_margin(0.0, m, still, 5.5, 0.0, gap));
        assert!(!keeps_margin(0.0, m, still, 6.5, 0.0, gap));
    }

    /// Two points closing at 1 mm/s each, then keeping 1.5 mm apart from
    /// 1 s to 3 s, then parting: a flat bottom the ends alone cannot see.
    /// Halving proves a 1 mm margin once the spans are short enough, never
    /// a margin over the least gap, and where it proves one, conservative
    /// advancement keeps it too.
    #[test]
    fn halving_proves_a_margin_the_ends_cannot() {
        let gap = |t: f64| 1.5 + 2.0 * ((t - 2.0).abs() - 1.0).max(0.0);
        let moved = |a: f64, b: f64| 2.0 * (b - a);
        let ends = ((0.0, gap(0.0)), (4.0, gap(4.0)));
        let proven = |depth, margin| proven_clear(ends.0, ends.1, depth, margin, &moved, &gap);
        assert!(!proven(2, 1.0));
        assert!(proven(4, 1.0));
        assert!(!proven(10, 1.6));
        let m = Mover {
            end_s: 4.0,
            speed_mm_s: 1.0,
        };
        assert!(keeps_margin(0.0, m, m, 1.0, 0.0, gap));
    }
}
