//! The results file: JSON lines, a header first and then one record per
//! scenario in the order they finished. An interrupted run leaves whole
//! lines (and at most one cut line at the end, dropped on resume), so a
//! rerun with the same options picks up where it stopped.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::Path;
use std::sync::Mutex;

use csa_core::planner::CapfParams;
use serde::{Deserialize, Serialize};

use super::record::Record;
use super::suite::{Case, Shard};

/// What a results file holds: the run's definition. Two files merge, and a
/// file resumes, only under the same header (shards aside).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Always `csa-experiment`.
    pub format: String,
    /// The file layout's version.
    pub version: u32,
    /// The suite.
    pub suite: String,
    /// Its cases.
    pub cases: Vec<Case>,
    /// Scenarios per case.
    pub trials: u64,
    /// The first seed; case scenarios use seeds `first_seed..first_seed + trials`.
    pub first_seed: u64,
    /// `plan` or `condition`.
    pub mode: String,
    /// The field's parameters.
    pub params: CapfParams,
    /// The most revisions of an assignment whose plan left robots short
    /// (0: none; files from before revisions have none).
    #[serde(default)]
    pub revisions: usize,
    /// The smallest distance between adjacent fibres, in the scenarios'
    /// draws and in the assignment (mm; files from before it was an option
    /// used 5 mm, the default then).
    #[serde(default = "default_envelope_mm")]
    pub envelope_mm: f64,
    /// The slice of the suite this file holds (none: all of it).
    pub shard: Option<Shard>,
}

/// The spacing of results files written before it was recorded (mm): the
/// default of the time, not today's `DEFAULT_ENVELOPE_MM`.
fn default_envelope_mm() -> f64 {
    5.0
}

/// The format tag of a results file.
pub const FORMAT: &str = "csa-experiment";

impl Header {
    /// Every job of the suite: (case index, seed), in the order shards count.
    pub fn jobs(&self) -> impl Iterator<Item = (u64, usize, u64)> + '_ {
        (0..self.cases.len()).flat_map(move |c| {
            (0..self.trials).map(move |k| (c as u64 * self.trials + k, c, self.first_seed + k))
        })
    }

    /// Sorts `records` in suite order: by case, then seed.
    pub fn sort(&self, records: &mut [Record]) {
        records.sort_by_key(|r| (self.cases.iter().position(|c| c.name == r.case), r.seed));
    }

    /// The same run, sharding aside.
    pub fn same_run(&self, other: &Self) -> bool {
        Self {
            shard: None,
            ..self.clone()
        } == Self {
            shard: None,
            ..other.clone()
        }
    }
}

/// Reads a results file: its header and records. A cut last line (an
/// interrupted write) is reported as the byte length of the whole lines so
/// that the caller can drop it.
pub fn read(path: &Path) -> Result<(Header, Vec<Record>, u64), String> {
    let name = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{name}: {e}"))?;
    let mut lines = text.split_inclusive('\n').enumerate();
    let (_, first) = lines
        .next()
        .ok_or_else(|| format!("{name}: empty; not a csa experiment file"))?;
    let header: Header = serde_json::from_str(first)
        .ok()
        .filter(|h: &Header| h.format == FORMAT)
        .ok_or_else(|| format!("{name}: line 1 is not a csa experiment header"))?;
    let mut records = Vec::new();
    let mut whole = first.len() as u64;
    for (i, line) in lines {
        match serde_json::from_str::<Record>(line) {
            Ok(r) if line.ends_with('\n') => {
                records.push(r);
                whole += line.len() as u64;
            }
            // The last line, cut by an interruption.
            _ if whole + line.len() as u64 == text.len() as u64 => break,
            Err(e) => return Err(format!("{name}: line {}: {e}", i + 1)),
            Ok(_) => unreachable!("only the last line can lack its newline"),
        }
    }
    Ok((header, records, whole))
}

/// Appends records to a results file, one whole line per write.
pub struct Writer {
    file: Mutex<File>,
}

impl Writer {
    /// A new file with `header` (replacing none: the caller checked), or an
    /// existing one cut to `keep` bytes (its whole lines) to append to.
    pub fn open(path: &Path, header: &Header, keep: Option<u64>) -> Result<Self, String> {
        let name = path.display();
        let err = |e: std::io::Error| format!("{name}: {e}");
        let file = match keep {
            Some(len) => {
                let file = OpenOptions::new().write(true).open(path).map_err(err)?;
                file.set_len(len).map_err(err)?;
                OpenOptions::new().append(true).open(path).map_err(err)?
            }
            None => {
                let mut file = File::create(path).map_err(err)?;
                let line = serde_json::to_string(header).expect("plain data serialises");
                writeln!(file, "{line}").map_err(err)?;
                file
            }
        };
        Ok(Self {
            file: Mutex::new(file),
        })
    }

    /// Appends one record as one line.
    pub fn append(&self, record: &Record) -> std::io::Result<()> {
        let mut line = serde_json::to_string(record).expect("plain data serialises");
        line.push('\n');
        let mut file = self.file.lock().expect("a writer never panics holding it");
        file.write_all(line.as_bytes())?;
        file.flush()
    }
}

/// Writes a whole results file (merged, sorted) atomically.
pub fn write_all(path: &Path, header: &Header, records: &[Record]) -> Result<(), String> {
    let mut text = serde_json::to_string(header).expect("plain data serialises");
    text.push('\n');
    for r in records {
        text.push_str(&serde_json::to_string(r).expect("plain data serialises"));
        text.push('\n');
    }
    crate::files::write_atomically(path, &text)
}
