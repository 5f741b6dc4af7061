//! A plan as a file: what was planned (the plane's robots, start, targets,
//! coordination, parameters) with the plan itself, so that anyone can
//! verify it again later against the plane it was made for (`csa check`,
//! the gateway).

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::{CapfParams, Coordination, Plan};
use crate::focal_plane::{Configuration, FocalPlane};

/// The `format` tag of a plan file.
pub const PLAN_FORMAT: &str = "csa-plan";
/// The plan file version this build writes and reads.
pub const PLAN_VERSION: u32 = 1;

/// The first fields of a plan file, read before the rest.
#[derive(Deserialize)]
struct Header {
    format: Option<String>,
    version: Option<u32>,
}

/// A plan with its inputs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanDocument {
    /// Always [`PLAN_FORMAT`].
    pub format: String,
    /// [`PLAN_VERSION`].
    pub version: u32,
    /// Positioner ids in plane order: the plane the plan was made for.
    pub robots: Vec<u32>,
    /// Direct or two-phase.
    pub coordination: Coordination,
    /// The field's parameters (before any modification round).
    pub params: CapfParams,
    /// Start angles, plane order (deg).
    pub start: Configuration,
    /// Target angles, plane order (deg).
    pub targets: Configuration,
    /// The trajectory, its outcome and its verification.
    pub plan: Plan,
}

/// A plan file that cannot be used.
#[derive(Clone, Debug, PartialEq, Error, Serialize, Deserialize)]
pub enum DocumentError {
    /// Not a plan file's JSON.
    #[error("not a csa plan file: {0}")]
    Format(String),
    /// Written by another version.
    #[error("plan file version {found}; this build reads version {PLAN_VERSION}")]
    Version {
        /// The file's version.
        found: u32,
    },
    /// Made for another plane.
    #[error("the plan was made for another plane: {0}")]
    Plane(String),
}

impl PlanDocument {
    /// The document of `plan`, made on `plane` from `start` to `targets`.
    pub fn new(
        plane: &FocalPlane,
        start: &Configuration,
        targets: &Configuration,
        coordination: Coordination,
        params: &CapfParams,
        plan: Plan,
    ) -> Self {
        Self {
            format: PLAN_FORMAT.into(),
            version: PLAN_VERSION,
            robots: plane.robots.iter().map(|r| r.id).collect(),
            coordination,
            params: *params,
            start: start.clone(),
            targets: targets.clone(),
            plan,
        }
    }

    /// The file's text (JSON).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("plain data serialises")
    }

    /// Whether `text` is JSON that names a format at all (a plan file, good
    /// or bad, rather than a controller file, whose keys are positioner ids).
    pub fn names_a_format(text: &str) -> bool {
        serde_json::from_str::<Header>(text).is_ok_and(|h| h.format.is_some())
    }

    /// Reads a plan file, checking its format, version and shape.
    pub fn from_json(text: &str) -> Result<Self, DocumentError> {
        let header: Header =
            serde_json::from_str(text).map_err(|e| DocumentError::Format(e.to_string()))?;
        if header.format.as_deref() != Some(PLAN_FORMAT) {
            return Err(DocumentError::Format(format!(
                "\"format\" is not {PLAN_FORMAT:?}"
            )));
        }
        match header.version {
            Some(PLAN_VERSION) => {}
            Some(found) => return Err(DocumentError::Version { found }),
            None => return Err(DocumentError::Format("no \"version\"".into())),
        }
        let doc: Self =
            serde_json::from_str(text).map_err(|e| DocumentError::Format(e.to_string()))?;
        let n = doc.robots.len();
        for (what, len) in [
            ("start", doc.start.angles.len()),
            ("targets", doc.targets.angles.len()),
        ] {
            if len != n {
                return Err(DocumentError::Format(format!(
                    "{what} has {len} robots, \"robots\" {n}"
                )));
            }
        }
        for r in &doc.plan.trajectory.robots {
            for (joint, path) in [("alpha", &r.alpha), ("beta", &r.beta)] {
                path.check().map_err(|reason| {
                    DocumentError::Format(format!("robot {} {joint}: {reason}", r.robot))
                })?;
            }
        }
        Ok(doc)
    }

    /// Whether the document was made for `plane` (the same positioner ids
    /// in the same order).
    pub fn check_plane(&self, plane: &FocalPlane) -> Result<(), DocumentError> {
        let ids: Vec<u32> = plane.robots.iter().map(|r| r.id).collect();
        if ids == self.robots {
            return Ok(());
        }
        if ids.len() != self.robots.len() {
            return Err(DocumentError::Plane(format!(
                "{} robots in the file, {} on the plane",
                self.robots.len(),
                ids.len()
            )));
        }
        let (file, here) = ids
            .iter()
            .zip(&self.robots)
            .find(|(a, b)| a != b)
            .map(|(a, b)| (*b, *a))
            .expect("the lists differ");
        Err(DocumentError::Plane(format!(
            "robot {file} in the file where the plane has robot {here}"
        )))
    }
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::*;
    use crate::layout::Layout;
    use crate::robot::{JointAngles, RobotGeometry};

    fn lone_plan() -> (FocalPlane, PlanDocument) {
        let plane = FocalPlane::new(&Layout::hex(1, 22.4), RobotGeometry::paper_bench());
        let start = Configuration::folded(1);
        let targets = Configuration {
            angles: vec![JointAngles::new(40.0, 120.0)],
        };
        let params = CapfParams::default();
        let p = super::super::plan(&plane, &start, &targets, Coordination::Direct, &params)
            .expect("a lone robot plans");
        let doc = PlanDocument::new(&plane, &start, &targets, Coordination::Direct, &params, p);
        (plane, doc)
    }

    #[test]
    fn a_plan_file_round_trips() {
        let (plane, doc) = lone_plan();
        let back = PlanDocument::from_json(&doc.to_json()).unwrap();
        assert_eq!(back, doc);
        back.check_plane(&plane).unwrap();
    }

    #[test]
    fn other_files_and_planes_are_refused() {
        let (_, doc) = lone_plan();
        let text = doc.to_json();
        assert!(matches!(
            PlanDocument::from_json(r#"{"1":{"alpha":[],"beta":[]}}"#),
            Err(DocumentError::Format(_))
        ));
        let v2 = text.replace("\"version\":1", "\"version\":2");
        assert_eq!(
            PlanDocument::from_json(&v2),
            Err(DocumentError::Version { found: 2 })
        );
        let seven = FocalPlane::new(&Layout::bench19(), RobotGeometry::paper_bench());
        assert!(matches!(
            doc.check_plane(&seven),
            Err(DocumentError::Plane(m)) if m.contains("1 robots in the file, 19 on the plane")
        ));
    }
}
