//! The layout file: CSV with the header `id,x_mm,y_mm,kind`.
//!
//! `kind` is `robot`, `fiducial` or `disabled`. Columns may come in any order;
//! lines starting with `#` are comments. Every rejected line is reported with
//! its line number (1 is the header) and the reason.

use std::collections::HashMap;
use std::fmt::Write as _;

use glam::DVec2;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::{Layout, Site, SiteKind};
use crate::grid::Grid;
use crate::table::{self, NumberProblem};

/// The columns of a layout file.
pub const COLUMNS: [&str; 4] = ["id", "x_mm", "y_mm", "kind"];

/// Default smallest distance between two sites (mm): closer sites are a typo.
pub const DEFAULT_MIN_SPACING_MM: f64 = 20.0;

/// Options for reading a layout file.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParseOptions {
    /// Two sites closer than this (mm) are rejected.
    pub min_spacing_mm: f64,
}

impl Default for ParseOptions {
    fn default() -> Self {
        Self {
            min_spacing_mm: DEFAULT_MIN_SPACING_MM,
        }
    }
}

/// A rejected layout file: where and why.
#[derive(Clone, Debug, PartialEq, Error, Serialize, Deserialize)]
#[error("layout line {line}: {kind}")]
pub struct LayoutError {
    /// 1-based line number in the file (1 is the header).
    pub line: u64,
    /// What is wrong there.
    pub kind: LayoutErrorKind,
}

/// What is wrong with one line of a layout file.
#[derive(Clone, Debug, PartialEq, Error, Serialize, Deserialize)]
pub enum LayoutErrorKind {
    /// The file has no header line.
    #[error("the file is empty; expected the header id,x_mm,y_mm,kind")]
    Empty,
    /// The header lacks a column or has one we do not know.
    #[error("header {found:?}: expected the columns id,x_mm,y_mm,kind ({problem})")]
    Header {
        /// The header as found.
        found: String,
        /// Which column is missing, unknown or repeated.
        problem: String,
    },
    /// A line has the wrong number of fields.
    #[error("expected {expected} fields, found {found}")]
    FieldCount {
        /// Fields in the header.
        expected: usize,
        /// Fields on this line.
        found: usize,
    },
    /// A coordinate is not a number.
    #[error("{column} = {value:?} is not a number")]
    NotANumber {
        /// The column.
        column: String,
        /// What was there.
        value: String,
    },
    /// A coordinate is NaN or infinite.
    #[error("{column} = {value:?} is not finite")]
    NotFinite {
        /// The column.
        column: String,
        /// What was there.
        value: String,
    },
    /// The id is not a whole number from 0 to 4294967295.
    #[error("id {value:?} is not a whole number from 0 to 4294967295")]
    BadId {
        /// What was there.
        value: String,
    },
    /// The id was used on an earlier line.
    #[error("id {id} is already used on line {first_line}")]
    DuplicateId {
        /// The repeated id.
        id: u32,
        /// Where it was first used.
        first_line: u64,
    },
    /// The kind is not one of robot, fiducial, disabled.
    #[error("unknown kind {value:?}; expected robot, fiducial or disabled")]
    UnknownKind {
        /// What was there.
        value: String,
    },
    /// Two sites are closer than the minimum spacing.
    #[error(
        "site {id} is {distance_mm:.3} mm from site {other_id} (line {other_line}), closer than the minimum spacing of {min_mm} mm"
    )]
    TooClose {
        /// This line's site.
        id: u32,
        /// The site it is too close to.
        other_id: u32,
        /// Where that site is.
        other_line: u64,
        /// Their distance (mm).
        distance_mm: f64,
        /// The minimum spacing (mm).
        min_mm: f64,
    },
    /// The file has a header but no site.
    #[error("the file has no sites")]
    NoSites,
    /// The CSV itself could not be read (for example invalid UTF-8).
    #[error("unreadable CSV: {0}")]
    Syntax(String),
}

fn error(line: u64, kind: LayoutErrorKind) -> LayoutError {
    LayoutError { line, kind }
}

impl Layout {
    /// Reads a layout file with the default options (20 mm minimum spacing).
    pub fn from_csv(text: &str) -> Result<Self, LayoutError> {
        Self::from_csv_with(text, &ParseOptions::default())
    }

    /// Reads a layout file.
    pub fn from_csv_with(text: &str, options: &ParseOptions) -> Result<Self, LayoutError> {
        let mut reader = table::reader(text);
        let header = reader
            .headers()
            .map_err(|e| error(1, LayoutErrorKind::Syntax(e.to_string())))?
            .clone();
        let header_line = header.position().map_or(1, |p| p.line().max(1));
        if header.is_empty() || header.iter().all(str::is_empty) {
            return Err(error(header_line, LayoutErrorKind::Empty));
        }
        let columns = column_indices(&header).map_err(|problem| {
            error(
                header_line,
                LayoutErrorKind::Header {
                    found: header.iter().collect::<Vec<_>>().join(","),
                    problem,
                },
            )
        })?;

        let mut sites = Vec::new();
        let mut lines = Vec::new();
        let mut first_line_of: HashMap<u32, u64> = HashMap::new();
        for record in reader.records() {
            let record = record.map_err(|e| {
                let line = e.position().map_or(0, |p| p.line());
                error(line, LayoutErrorKind::Syntax(e.to_string()))
            })?;
            let line = table::line_of(&record);
            if record.len() != header.len() {
                return Err(error(
                    line,
                    LayoutErrorKind::FieldCount {
                        expected: header.len(),
                        found: record.len(),
                    },
                ));
            }
            let site = parse_site(&record, &columns).map_err(|kind| error(line, kind))?;
            if let Some(&first_line) = first_line_of.get(&site.id) {
                return Err(error(
                    line,
                    LayoutErrorKind::DuplicateId {
                        id: site.id,
                        first_line,
                    },
                ));
            }
            first_line_of.insert(site.id, line);
            sites.push(site);
            lines.push(line);
        }
        if sites.is_empty() {
            return Err(error(header_line + 1, LayoutErrorKind::NoSites));
        }
        check_spacing(&sites, &lines, options.min_spacing_mm)?;
        Ok(Layout { sites })
    }

    /// Writes the layout file: the header, then one line per site in order.
    /// Coordinates are written in Rust's shortest round-trip form, so reading
    /// the text back gives the same layout bit for bit.
    pub fn to_csv(&self) -> String {
        let mut out = String::with_capacity(32 * (self.sites.len() + 1));
        out.push_str("id,x_mm,y_mm,kind\n");
        for s in &self.sites {
            let _ = writeln!(out, "{},{},{},{}", s.id, s.pos.x, s.pos.y, s.kind.as_str());
        }
        out
    }
}

/// Where each of [`COLUMNS`] is in the header.
fn column_indices(header: &::csv::StringRecord) -> Result<[usize; 4], String> {
    let mut found = [usize::MAX; 4];
    for (i, name) in header.iter().enumerate() {
        match COLUMNS.iter().position(|c| *c == name) {
            Some(c) if found[c] != usize::MAX => return Err(format!("column {name} repeated")),
            Some(c) => found[c] = i,
            None => return Err(format!("unknown column {name:?}")),
        }
    }
    if let Some(c) = found.iter().position(|&i| i == usize::MAX) {
        return Err(format!("missing column {}", COLUMNS[c]));
    }
    Ok(found)
}

fn parse_site(record: &::csv::StringRecord, columns: &[usize; 4]) -> Result<Site, LayoutErrorKind> {
    let field = |c: usize| &record[columns[c]];
    let id_text = field(0);
    let id = id_text.parse::<u32>().map_err(|_| LayoutErrorKind::BadId {
        value: id_text.to_string(),
    })?;
    let coordinate = |c: usize| -> Result<f64, LayoutErrorKind> {
        let text = field(c);
        let (column, value) = (COLUMNS[c].to_string(), text.to_string());
        table::finite(text).map_err(|problem| match problem {
            NumberProblem::NotANumber => LayoutErrorKind::NotANumber { column, value },
            NumberProblem::NotFinite => LayoutErrorKind::NotFinite { column, value },
        })
    };
    let pos = DVec2::new(coordinate(1)?, coordinate(2)?);
    let kind_text = field(3);
    let kind = SiteKind::parse(kind_text).ok_or_else(|| LayoutErrorKind::UnknownKind {
        value: kind_text.to_string(),
    })?;
    Ok(Site { id, pos, kind })
}

/// Rejects the first site (in file order) closer than `min_mm` to an earlier
/// one. A grid of `min_mm` cells keeps this linear in the number of sites,
/// which matters for 20,000-robot planes.
fn check_spacing(sites: &[Site], lines: &[u64], min_mm: f64) -> Result<(), LayoutError> {
    if min_mm.is_nan() || min_mm <= 0.0 {
        return Ok(());
    }
    let points: Vec<DVec2> = sites.iter().map(|s| s.pos).collect();
    let grid = Grid::new(&points, min_mm);
    for (i, site) in sites.iter().enumerate() {
        // The nearest of the earlier sites that are too close (the earliest
        // among equals), so the message does not depend on the grid.
        let closest_earlier = grid
            .near(site.pos)
            .filter(|&j| j < i && site.pos.distance(sites[j].pos) < min_mm)
            .min_by(|&a, &b| {
                let (da, db) = (
                    site.pos.distance(sites[a].pos),
                    site.pos.distance(sites[b].pos),
                );
                da.total_cmp(&db).then(a.cmp(&b))
            });
        if let Some(j) = closest_earlier {
            return Err(error(
                lines[i],
                LayoutErrorKind::TooClose {
                    id: site.id,
                    other_id: sites[j].id,
                    other_line: lines[j],
                    distance_mm: site.pos.distance(sites[j].pos),
                    min_mm,
                },
            ));
        }
    }
    Ok(())
}
