//! The ledger: a committed, append-only record of each finished packing's table row (or of the
//! protocol's failure to make it), keyed by the packing's cache key. The packing cache is local
//! and git-ignored; the ledger is what a production spread over several runs, on fresh machines,
//! keeps: a packing whose row is in the ledger is never recomputed for its table (stages that
//! need the packing itself recompute only those few: the protocol is deterministic).
//!
//! One JSON line per packing, appended as it finishes, so that a run can be committed in chunks
//! while it goes on. A last line cut short by an interrupted write is dropped (with a warning)
//! and recomputed; any other line that does not parse is an error naming the line. The cache key
//! carries the engine version, so a new engine finds no rows and recomputes.

use anyhow::{bail, Context as _, Result};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// What the ledger holds for one packing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome<R> {
    Row(R),
    /// The protocol's error, in full.
    Failure(String),
}

#[derive(Serialize, Deserialize)]
struct Line<R> {
    key: String,
    engine: String,
    outcome: Outcome<R>,
}

/// The ledger file of one table kind, read at open and appended to.
pub struct Ledger<R> {
    path: PathBuf,
    entries: Mutex<HashMap<String, Outcome<R>>>,
}

impl<R: Serialize + DeserializeOwned + Clone> Ledger<R> {
    /// Reads the ledger at `path` (none yet is an empty ledger).
    pub fn open(path: &Path) -> Result<Ledger<R>> {
        let mut entries = HashMap::new();
        if path.exists() {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading ledger {}", path.display()))?;
            let complete = text.ends_with('\n');
            let lines: Vec<&str> = text.lines().collect();
            for (k, line) in lines.iter().enumerate() {
                match serde_json::from_str::<Line<R>>(line) {
                    Ok(l) => {
                        entries.insert(l.key, l.outcome);
                    }
                    Err(_) if k + 1 == lines.len() && !complete => {
                        eprintln!(
                            "warning: ledger {}: the last line is cut short (an interrupted \
                             write); its packing will be recomputed",
                            path.display()
                        );
                        let keep = text.len() - line.len();
                        crate::io::files::replace_file(path, &text.as_bytes()[..keep])
                            .with_context(|| format!("repairing ledger {}", path.display()))?;
                    }
                    Err(e) => bail!(
                        "ledger {} line {} is malformed ({e}); restore the file from git",
                        path.display(),
                        k + 1
                    ),
                }
            }
        }
        Ok(Ledger {
            path: path.to_path_buf(),
            entries: Mutex::new(entries),
        })
    }

    /// The outcome recorded under `key`, if any.
    pub fn get(&self, key: &str) -> Option<Outcome<R>> {
        self.entries.lock().expect("ledger lock").get(key).cloned()
    }

    /// Records `outcome` under `key` unless it is there already: one line, written by one call
    /// and flushed, so that a crash leaves at most a cut last line.
    pub fn record(&self, key: &str, outcome: Outcome<R>) -> Result<()> {
        let mut entries = self.entries.lock().expect("ledger lock");
        if entries.contains_key(key) {
            return Ok(());
        }
        let line = Line {
            key: key.to_string(),
            engine: crate::ENGINE_VERSION.to_string(),
            outcome,
        };
        let mut text = serde_json::to_string(&line).context("ledger line")?;
        text.push('\n');
        if let Some(dir) = self.path.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let mut f: File = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.path)
            .with_context(|| format!("opening ledger {}", self.path.display()))?;
        f.write_all(text.as_bytes())
            .and_then(|_| f.sync_data())
            .with_context(|| format!("appending to ledger {}", self.path.display()))?;
        entries.insert(line.key, line.outcome);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows survive a reopen; a cut last line is dropped and can be recorded again; a malformed
    /// line elsewhere is an error naming it.
    #[test]
    fn records_reopens_and_detects_damage() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("l.jsonl");
        let l = Ledger::<f64>::open(&path).unwrap();
        l.record("a", Outcome::Row(1.5)).unwrap();
        l.record("b", Outcome::Failure("no onset".into())).unwrap();
        l.record("a", Outcome::Row(9.0)).unwrap(); // already there: kept as it was
        let l = Ledger::<f64>::open(&path).unwrap();
        assert_eq!(l.get("a"), Some(Outcome::Row(1.5)));
        assert_eq!(l.get("b"), Some(Outcome::Failure("no onset".into())));
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::write(&path, &text[..text.len() - 5]).unwrap();
        let l = Ledger::<f64>::open(&path).unwrap();
        assert_eq!(l.get("b"), None);
        l.record("b", Outcome::Row(2.0)).unwrap();
        assert_eq!(
            Ledger::<f64>::open(&path).unwrap().get("b"),
            Some(Outcome::Row(2.0))
        );
        std::fs::write(&path, format!("garbage\n{text}")).unwrap();
        let e = Ledger::<f64>::open(&path).err().unwrap().to_string();
        assert!(e.contains("line 1 is malformed"), "{e}");
    }
}
