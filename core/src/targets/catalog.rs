//! Sky catalogs: CSV with the columns `ra,dec` (degrees) and optionally `id`,
//! `priority` and `magnitude`, in any order; `#` starts a comment.
//!
//! A catalog is read whole or not at all: every malformed row is an error
//! naming its line. Projecting it onto a focal plane reports how many rows
//! were dropped and why.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::{Field, Target};
use crate::focal_plane::{Configuration, FocalPlane};
use crate::reachability::{ReachOptions, Reachability};
use crate::table::{self, NumberProblem};

/// One catalog row.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CatalogEntry {
    /// The row's id, or its line number when the catalog has no `id` column.
    pub id: u64,
    /// Right ascension (degrees, 0 to 360).
    pub ra_deg: f64,
    /// Declination (degrees, -90 to 90).
    pub dec_deg: f64,
    /// Priority (1 when the catalog has none).
    pub priority: f64,
    /// Magnitude, if given.
    pub magnitude: Option<f64>,
}

/// The rows of a catalog, in file order.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Catalog {
    /// The rows.
    pub entries: Vec<CatalogEntry>,
}

/// A rejected catalog: where and why.
#[derive(Clone, Debug, PartialEq, Error, Serialize, Deserialize)]
#[error("catalog line {line}: {kind}")]
pub struct CatalogError {
    /// 1-based line number (1 is the header).
    pub line: u64,
    /// What is wrong there.
    pub kind: CatalogErrorKind,
}

/// What is wrong with a catalog line.
#[derive(Clone, Debug, PartialEq, Error, Serialize, Deserialize)]
pub enum CatalogErrorKind {
    /// No header line.
    #[error("the file is empty; expected a header with at least ra,dec")]
    Empty,
    /// The header has an unknown, repeated or missing column.
    #[error("header: {0}; the columns are ra, dec and optionally id, priority, magnitude")]
    Header(String),
    /// Wrong number of fields.
    #[error("expected {expected} fields, found {found}")]
    FieldCount {
        /// Fields in the header.
        expected: usize,
        /// Fields on this line.
        found: usize,
    },
    /// A required value is empty.
    #[error("{0} is missing")]
    Missing(String),
    /// A value is not a number.
    #[error("{column} = {value:?} is not a number")]
    NotANumber {
        /// The column.
        column: String,
        /// What was there.
        value: String,
    },
    /// A value is NaN or infinite.
    #[error("{column} = {value:?} is not finite")]
    NotFinite {
        /// The column.
        column: String,
        /// What was there.
        value: String,
    },
    /// Declination outside [-90, 90].
    #[error("dec = {0} is outside -90..90 degrees")]
    DecOutOfRange(f64),
    /// Right ascension outside [0, 360].
    #[error("ra = {0} is outside 0..360 degrees")]
    RaOutOfRange(f64),
    /// Negative priority.
    #[error("priority = {0} is negative")]
    NegativePriority(f64),
    /// The id is not a whole number.
    #[error("id {0:?} is not a whole number from 0 to 2^64 - 1")]
    BadId(String),
    /// The id was used before.
    #[error("id {id} is already used on line {first_line}")]
    DuplicateId {
        /// The id.
        id: u64,
        /// Its first line.
        first_line: u64,
    },
    /// A header but no rows.
    #[error("the catalog has no rows")]
    NoRows,
    /// The CSV itself is unreadable.
    #[error("unreadable CSV: {0}")]
    Syntax(String),
}

fn error(line: u64, kind: CatalogErrorKind) -> CatalogError {
    CatalogError { line, kind }
}

const KNOWN: [&str; 5] = ["ra", "dec", "id", "priority", "magnitude"];

/// How many catalog rows became targets, and why the others did not.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CatalogReport {
    /// Rows in the catalog.
    pub rows: usize,
    /// Rows farther from the field centre than the field radius (or with no
    /// projection at all).
    pub outside_field: usize,
    /// Rows inside the field that no working robot can reach.
    pub unreachable: usize,
    /// Rows kept as targets.
    pub kept: usize,
}

impl Catalog {
    /// Reads a catalog file.
    pub fn from_csv(text: &str) -> Result<Self, CatalogError> {
        let mut reader = table::reader(text);
        let header = reader
            .headers()
            .map_err(|e| error(1, CatalogErrorKind::Syntax(e.to_string())))?
            .clone();
        let header_line = header.position().map_or(1, |p| p.line().max(1));
        if header.iter().all(str::is_empty) {
            return Err(error(header_line, CatalogErrorKind::Empty));
        }
        let mut index = [None; 5];
        for (i, name) in header.iter().enumerate() {
            let name = name.to_ascii_lowercase();
            let k = KNOWN.iter().position(|c| *c == name).ok_or_else(|| {
                error(
                    header_line,
                    CatalogErrorKind::Header(format!("unknown column {name:?}")),
                )
            })?;
            if index[k].replace(i).is_some() {
                return Err(error(
                    header_line,
                    CatalogErrorKind::Header(format!("column {name} repeated")),
                ));
            }
        }
        for (k, name) in KNOWN.iter().enumerate().take(2) {
            if index[k].is_none() {
                return Err(error(
                    header_line,
                    CatalogErrorKind::Header(format!("missing column {name}")),
                ));
            }
        }

        let mut entries = Vec::new();
        let mut first_line_of: HashMap<u64, u64> = HashMap::new();
        for record in reader.records() {
            let record = record.map_err(|e| {
                let line = e.position().map_or(0, |p| p.line());
                error(line, CatalogErrorKind::Syntax(e.to_string()))
            })?;
            let line = table::line_of(&record);
            if record.len() != header.len() {
                return Err(error(
                    line,
                    CatalogErrorKind::FieldCount {
                        expected: header.len(),
                        found: record.len(),
                    },
                ));
            }
            let entry = parse_entry(&record, &index, line).map_err(|kind| error(line, kind))?;
            if let Some(&first_line) = first_line_of.get(&entry.id) {
                return Err(error(
                    line,
                    CatalogErrorKind::DuplicateId {
                        id: entry.id,
                        first_line,
                    },
                ));
            }
            first_line_of.insert(entry.id, line);
            entries.push(entry);
        }
        if entries.is_empty() {
            return Err(error(header_line + 1, CatalogErrorKind::NoRows));
        }
        Ok(Self { entries })
    }

    /// The catalog's rows that some working robot of `plane` can reach
    /// (disabled robots standing at their `start` angles), projected onto the
    /// focal plane, with how many rows were dropped and why.
    pub fn reachable_targets(
        &self,
        field: &Field,
        plane: &FocalPlane,
        start: &Configuration,
        options: &ReachOptions,
    ) -> (Vec<Target>, CatalogReport) {
        let (inside, mut report) = self.project(field);
        let reach = Reachability::compute(plane, start, &inside, options);
        let kept: Vec<Target> = inside
            .iter()
            .zip(&reach.per_target)
            .filter(|(_, r)| !r.is_empty())
            .map(|(t, _)| *t)
            .collect();
        report.unreachable = inside.len() - kept.len();
        report.kept = kept.len();
        (kept, report)
    }

    /// The catalog's rows inside the field, projected onto the focal plane,
    /// and how many fell outside.
    pub fn project(&self, field: &Field) -> (Vec<Target>, CatalogReport) {
        let mut report = CatalogReport {
            rows: self.entries.len(),
            ..CatalogReport::default()
        };
        let mut targets = Vec::with_capacity(self.entries.len());
        for e in &self.entries {
            let inside = field.separation_deg(e.ra_deg, e.dec_deg) <= field.radius_deg;
            match field.project(e.ra_deg, e.dec_deg).filter(|_| inside) {
                Some(pos) => targets.push(Target {
                    id: e.id,
                    pos,
                    priority: e.priority,
                    magnitude: e.magnitude,
                }),
                None => report.outside_field += 1,
            }
        }
        report.kept = targets.len();
        (targets, report)
    }
}

fn parse_entry(
    record: &csv::StringRecord,
    index: &[Option<usize>; 5],
    line: u64,
) -> Result<CatalogEntry, CatalogErrorKind> {
    let number = |k: usize| -> Result<Option<f64>, CatalogErrorKind> {
        let Some(i) = index[k] else { return Ok(None) };
        let text = &record[i];
        if text.is_empty() {
            return Err(CatalogErrorKind::Missing(KNOWN[k].to_string()));
        }
        let (column, value) = (KNOWN[k].to_string(), text.to_string());
        table::finite(text)
            .map(Some)
            .map_err(|problem| match problem {
                NumberProblem::NotANumber => CatalogErrorKind::NotANumber { column, value },
                NumberProblem::NotFinite => CatalogErrorKind::NotFinite { column, value },
            })
    };
    let ra_deg = number(0)?.expect("ra column checked");
    let dec_deg = number(1)?.expect("dec column checked");
    if !(0.0..=360.0).contains(&ra_deg) {
        return Err(CatalogErrorKind::RaOutOfRange(ra_deg));
    }
    if !(-90.0..=90.0).contains(&dec_deg) {
        return Err(CatalogErrorKind::DecOutOfRange(dec_deg));
    }
    let id = match index[2] {
        Some(i) if record[i].is_empty() => return Err(CatalogErrorKind::Missing("id".into())),
        Some(i) => record[i]
            .parse::<u64>()
            .map_err(|_| CatalogErrorKind::BadId(record[i].to_string()))?,
        None => line,
    };
    let priority = number(3)?.unwrap_or(1.0);
    if priority < 0.0 {
        return Err(CatalogErrorKind::NegativePriority(priority));
    }
    // An unknown magnitude is common in catalogs: an empty field is allowed.
    let magnitude = match index[4] {
        Some(i) if record[i].is_empty() => None,
        _ => number(4)?,
    };
    Ok(CatalogEntry {
        id,
        ra_deg: ra_deg.rem_euclid(360.0),
        dec_deg,
        priority,
        magnitude,
    })
}
