//! Helpers shared by the CSV readers (layout and catalog files).

/// Why a field is not a usable number.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum NumberProblem {
    /// Not a number at all (or empty).
    NotANumber,
    /// NaN or infinite.
    NotFinite,
}

/// Parses a finite number.
pub(crate) fn finite(text: &str) -> Result<f64, NumberProblem> {
    let value = text.parse::<f64>().map_err(|_| NumberProblem::NotANumber)?;
    if value.is_finite() {
        Ok(value)
    } else {
        Err(NumberProblem::NotFinite)
    }
}

/// A CSV reader as both files use it: trimmed fields, `#` comments, and
/// records of any length (the callers report a wrong field count themselves,
/// with the line number).
pub(crate) fn reader(text: &str) -> csv::Reader<&[u8]> {
    csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .flexible(true)
        .from_reader(text.as_bytes())
}

/// The 1-based line on which a record starts.
pub(crate) fn line_of(record: &csv::StringRecord) -> u64 {
    record.position().map_or(0, |p| p.line())
}
