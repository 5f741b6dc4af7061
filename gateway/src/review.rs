//! The gateway's own verification of a submitted plan. It trusts nothing in
//! the file: the hash is recomputed, the plane and start are the bench's,
//! and the safety check is run again with `csa-core` (the file's own
//! verification and outcome are ignored).

use csa_core::api::PlanReview;
use csa_core::robot::JointAngles;
use csa_core::verify::{VerifyOptions, Violation, verify};
use csa_core::{Configuration, FocalPlane, PlanDocument};

use crate::accounts::sha256_hex;

/// How far a plan's start may be from the bench's configuration (deg).
pub const START_TOLERANCE_DEG: f64 = 0.1;
/// How close to its target a robot must end to count as arrived (deg).
pub const ARRIVAL_TOLERANCE_DEG: f64 = 0.1;

/// A plan that passed: its document, hash and review.
pub struct Reviewed {
    /// The plan file, read.
    pub document: PlanDocument,
    /// SHA-256 of the text.
    pub sha256: String,
    /// What the gateway found.
    pub review: PlanReview,
}

/// Reviews the plan file `text`, said by the client to hash to `claimed`,
/// against the bench's `plane` and its current configuration `bench`.
/// The error says why the plan is refused.
pub fn review(
    plane: &FocalPlane,
    bench: &Configuration,
    text: &str,
    claimed: &str,
) -> Result<Reviewed, String> {
    let sha256 = sha256_hex(text.as_bytes());
    if claimed != sha256 {
        return Err(format!(
            "the plan's SHA-256 is {sha256} but the message says {claimed}: the plan changed on the way"
        ));
    }
    let document = PlanDocument::from_json(text).map_err(|e| e.to_string())?;
    let known: std::collections::HashSet<u32> = plane.robots.iter().map(|r| r.id).collect();
    let unknown: Vec<u32> = document
        .robots
        .iter()
        .chain(document.plan.trajectory.robots.iter().map(|r| &r.robot))
        .copied()
        .filter(|id| !known.contains(id))
        .collect();
    if !unknown.is_empty() {
        return Err(format!("the bench has no robot {unknown:?}"));
    }
    document
        .check_plane(plane)
        .map_err(|e| format!("{e} (the bench's layout)"))?;
    for (i, (planned, now)) in document.start.angles.iter().zip(&bench.angles).enumerate() {
        if !within(*planned, *now, START_TOLERANCE_DEG) {
            return Err(format!(
                "the plan starts robot {} at alpha {:.3}, beta {:.3} deg but the bench has it at alpha {:.3}, beta {:.3} deg (more than {START_TOLERANCE_DEG} deg off)",
                plane.robots[i].id, planned.alpha, planned.beta, now.alpha, now.beta
            ));
        }
    }
    let options = VerifyOptions {
        start_tolerance_deg: START_TOLERANCE_DEG,
        ..VerifyOptions::default()
    };
    let trajectory = &document.plan.trajectory;
    let verification = verify(plane, bench, trajectory, &options);
    if !verification.ok {
        let shown: Vec<String> = verification
            .violations
            .iter()
            .take(5)
            .map(describe)
            .collect();
        return Err(format!(
            "unsafe: {} violation(s): {}",
            verification.violations.len(),
            shown.join("; ")
        ));
    }
    let duration_s = trajectory.duration_s();
    // Where each robot ends: its path's end, or where it stands.
    let mut end = bench.angles.clone();
    for t in &trajectory.robots {
        if let Some(i) = plane.index_of(t.robot) {
            end[i] = t.at(duration_s);
        }
    }
    let mut short = Vec::new();
    for (i, r) in plane.robots.iter().enumerate() {
        if r.enabled && !within(end[i], document.targets.angles[i], ARRIVAL_TOLERANCE_DEG) {
            short.push(r.id);
        }
    }
    let mut warnings = Vec::new();
    if !short.is_empty() {
        warnings.push(format!(
            "{} robot(s) do not reach their targets: {short:?}",
            short.len()
        ));
    }
    if document.plan.outcome.fallback_waves > 0 {
        warnings.push(format!(
            "the planner needed its fallback ({} waves{}) beyond the potential field",
            document.plan.outcome.fallback_waves,
            if document.plan.outcome.fallback_from_start {
                ", planned from the start configuration"
            } else {
                ""
            }
        ));
    }
    let review = PlanReview {
        robots: plane.len(),
        arrived: plane.len() - short.len(),
        modification_rounds: document.plan.outcome.modification_rounds as u32,
        duration_s,
        warnings,
        verification,
    };
    Ok(Reviewed {
        document,
        sha256,
        review,
    })
}

/// Whether both joints of `a` and `b` are within `tolerance` (deg); never
/// for a NaN.
fn within(a: JointAngles, b: JointAngles, tolerance: f64) -> bool {
    let off = (a.alpha - b.alpha).abs().max((a.beta - b.beta).abs());
    off <= tolerance
}

/// One violation in words.
pub fn describe(v: &Violation) -> String {
    match v {
        Violation::UnknownRobot { robot } => format!("robot {robot} is not on the bench"),
        Violation::Duplicate { robot } => format!("robot {robot} appears twice"),
        Violation::BadPath {
            robot,
            joint,
            reason,
        } => format!("robot {robot} {joint:?}: {reason}"),
        Violation::DisabledMoves { robot } => format!("robot {robot} is disabled but moves"),
        Violation::StartMismatch {
            robot,
            joint,
            expected_deg,
            found_deg,
        } => format!(
            "robot {robot} {joint:?} starts at {found_deg:.3} deg, the bench is at {expected_deg:.3} deg"
        ),
        Violation::JointRange {
            robot,
            joint,
            t_s,
            deg,
        } => format!("robot {robot} {joint:?} at {deg:.3} deg at {t_s:.2} s is out of range"),
        Violation::Speed {
            robot,
            joint,
            t_s,
            dps,
            max_dps,
        } => format!(
            "robot {robot} {joint:?} moves at {dps:.2} deg/s at {t_s:.2} s (limit {max_dps:.2})"
        ),
        Violation::Collision {
            a,
            b,
            t_s,
            clearance_mm,
        } => format!("robots {a} and {b} collide at {t_s:.2} s ({clearance_mm:.3} mm)"),
        Violation::Fiducial {
            robot,
            fiducial,
            t_s,
            clearance_mm,
        } => format!("robot {robot} hits fiducial {fiducial} at {t_s:.2} s ({clearance_mm:.3} mm)"),
    }
}

/// A passing review of a one-robot, one-second plan, for tests.
#[cfg(test)]
pub fn sample_review() -> PlanReview {
    PlanReview {
        verification: csa_core::verify::VerifyReport {
            ok: true,
            min_clearance_mm: 1.0,
            min_clearance_t_s: 0.0,
            min_clearance_between: None,
            violations: vec![],
            duration_s: 1.0,
            checks: 1,
        },
        robots: 1,
        arrived: 1,
        modification_rounds: 0,
        duration_s: 1.0,
        warnings: vec![],
    }
}
