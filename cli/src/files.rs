//! Output files, written so that a failure leaves no partial file.

use std::path::{Path, PathBuf};

/// Writes `text` to `path` whole or not at all (a temporary file renamed).
pub fn write_atomically(path: &Path, text: &str) -> Result<(), String> {
    let name = path.display();
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(format!(".tmp-{}", std::process::id()));
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, text)
        .and_then(|()| std::fs::rename(&tmp, path))
        .map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            format!("{name}: {e}")
        })
}
