//! Small file utilities shared by every writer: the atomic write (temporary file, then rename)
//! and CSV tables.

use anyhow::{Context, Result};
use serde::Serialize;
use std::io::Write;
use std::path::Path;

/// Writes `bytes` to `path` atomically, the project's one way of writing a file: a uniquely
/// named temporary file beside it (`tempfile`, so that concurrent writers, threads or
/// processes, never share one), synced, then renamed over `path`. A reader never sees a
/// half-written file, and an interrupted write leaves the old file intact (the temporary one is
/// removed when the write fails).
pub fn replace_file(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir)?;
    let mut tmp = tempfile::Builder::new()
        .prefix(".superjam-")
        .suffix(".tmp")
        .tempfile_in(dir)?;
    tmp.write_all(bytes)?;
    tmp.as_file().sync_all()?;
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

/// [`replace_file`] with an error that names the file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    replace_file(path, bytes).with_context(|| format!("writing {}", path.display()))
}

/// Serialises `rows` as CSV (header from the field names) and writes it atomically.
pub fn write_csv<T: Serialize>(path: &Path, rows: &[T]) -> Result<()> {
    let mut w = csv::Writer::from_writer(vec![]);
    for r in rows {
        w.serialize(r)?;
    }
    let bytes = w.into_inner().context("flushing CSV")?;
    write_atomic(path, &bytes)
}

/// Reads a CSV table written by [`write_csv`]; a missing file or a malformed row is an error
/// naming the file (and the row).
pub fn read_csv<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Vec<T>> {
    let mut r =
        csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
    let mut out = Vec::new();
    for (k, row) in r.deserialize().enumerate() {
        out.push(row.with_context(|| format!("{}: row {}", path.display(), k + 1))?);
    }
    Ok(out)
}
