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
//!
//! A ledger is the files `<stem>.jsonl` and `<stem>.shard-K-of-N.jsonl` of one folder, read as
//! one: a process of a sharded run (`--shard K/N`, e.g. a Slurm array task) appends only to its
//! own file, so that shards sharing a folder never write to the same file.

use anyhow::{bail, Context as _, Result};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use super::batch::Shard;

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
    /// The row's layout version ([`Ledger::open`]); lines written before it existed are 1.
    #[serde(default = "first_layout")]
    layout: u32,
    outcome: Outcome<R>,
}

fn first_layout() -> u32 {
    1
}

/// The ledger of one table kind, read at open; appended to in this process's own file.
pub struct Ledger<R> {
    path: PathBuf,
    layout: u32,
    /// Outcome and engine version by key.
    entries: Mutex<HashMap<String, (Outcome<R>, String)>>,
}

impl<R: Serialize + DeserializeOwned + Clone> Ledger<R> {
    /// Reads every file of the ledger `stem` in `dir` (none yet is an empty ledger); records
    /// go to `<stem>.jsonl`, or to the shard's own file. `layout` is the version of the rows'
    /// fields and of how they are measured (the cache key covers only the engine): lines of
    /// another layout are ignored, so their packings are measured again.
    pub fn open(dir: &Path, stem: &str, shard: Option<Shard>, layout: u32) -> Result<Ledger<R>> {
        let own = match shard {
            None => dir.join(format!("{stem}.jsonl")),
            Some(s) => dir.join(format!("{stem}.shard-{}-of-{}.jsonl", s.index + 1, s.count)),
        };
        let mut files = vec![dir.join(format!("{stem}.jsonl"))];
        if let Ok(listing) = std::fs::read_dir(dir) {
            let mut shards: Vec<PathBuf> = listing
                .flatten()
                .map(|e| e.path())
                .filter(|p| {
                    p.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
                        n.starts_with(&format!("{stem}.shard-")) && n.ends_with(".jsonl")
                    })
                })
                .collect();
            shards.sort();
            files.extend(shards);
        }
        let mut entries = HashMap::new();
        let mut other_layout = 0;
        for f in &files {
            other_layout += read_file(f, *f == own, layout, &mut entries)?;
        }
        if other_layout > 0 {
            eprintln!(
                "note: ledger {stem}: {other_layout} rows of another row layout ignored (their \
                 packings are measured again)"
            );
        }
        Ok(Ledger {
            path: own,
            layout,
            entries: Mutex::new(entries),
        })
    }

    /// The outcome recorded under `key`, if any.
    pub fn get(&self, key: &str) -> Option<Outcome<R>> {
        let entries = self.entries.lock().expect("ledger lock");
        entries.get(key).map(|(o, _)| o.clone())
    }

    /// Every row recorded, with the engine version that made it, in no particular order (rows
    /// of other engines included: for comparing a new engine with the committed record).
    pub fn rows(&self) -> Vec<(R, String)> {
        let entries = self.entries.lock().expect("ledger lock");
        entries
            .values()
            .filter_map(|(o, engine)| match o {
                Outcome::Row(r) => Some((r.clone(), engine.clone())),
                Outcome::Failure(_) => None,
            })
            .collect()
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
            layout: self.layout,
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
        entries.insert(line.key, (line.outcome, line.engine));
        Ok(())
    }
}

/// Adds the lines of layout `layout` of the ledger file `path` (if it exists) to `entries`;
/// returns how many lines of another layout it skipped. A last line cut short by an interrupted
/// write is skipped; in this process's own file (`own`) it is also cut off the file, and a last
/// line that parses but lacks its newline gets one, so that the next record starts a line.
/// Another process's file is never rewritten (its writer may be mid-line). Any other bad line is
/// an error naming it.
fn read_file<R: DeserializeOwned>(
    path: &Path,
    own: bool,
    layout: u32,
    entries: &mut HashMap<String, (Outcome<R>, String)>,
) -> Result<usize> {
    if !path.exists() {
        return Ok(0);
    }
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading ledger {}", path.display()))?;
    let complete = text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    let mut other = 0;
    for (k, line) in lines.iter().enumerate() {
        let last_cut = k + 1 == lines.len() && !complete;
        let parsed = serde_json::from_str::<serde_json::Value>(line)
            .map_err(anyhow::Error::from)
            .and_then(|v| {
                let l = v.get("layout").and_then(|x| x.as_u64()).unwrap_or(1) as u32;
                if l != layout {
                    return Ok(None);
                }
                Ok(Some(serde_json::from_value::<Line<R>>(v)?))
            });
        match parsed {
            Ok(Some(l)) => {
                entries.insert(l.key, (l.outcome, l.engine));
                if last_cut && own {
                    let mut f = OpenOptions::new()
                        .append(true)
                        .open(path)
                        .with_context(|| format!("opening ledger {}", path.display()))?;
                    f.write_all(b"\n")
                        .with_context(|| format!("repairing ledger {}", path.display()))?;
                }
            }
            Ok(None) => other += 1,
            Err(_) if last_cut => {
                eprintln!(
                    "warning: ledger {}: the last line is cut short (an interrupted write); its \
                     packing will be recomputed",
                    path.display()
                );
                if own {
                    let keep = text.len() - line.len();
                    crate::io::files::replace_file(path, &text.as_bytes()[..keep])
                        .with_context(|| format!("repairing ledger {}", path.display()))?;
                }
            }
            Err(e) => bail!(
                "ledger {} line {} is malformed ({e}); restore the file from git",
                path.display(),
                k + 1
            ),
        }
    }
    Ok(other)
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
        let open = || Ledger::<f64>::open(dir.path(), "l", None, 1);
        let l = open().unwrap();
        l.record("a", Outcome::Row(1.5)).unwrap();
        l.record("b", Outcome::Failure("no onset".into())).unwrap();
        l.record("a", Outcome::Row(9.0)).unwrap(); // already there: kept as it was
        let l = open().unwrap();
        assert_eq!(l.get("a"), Some(Outcome::Row(1.5)));
        assert_eq!(l.get("b"), Some(Outcome::Failure("no onset".into())));
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::write(&path, &text[..text.len() - 5]).unwrap();
        let l = open().unwrap();
        assert_eq!(l.get("b"), None);
        l.record("b", Outcome::Row(2.0)).unwrap();
        assert_eq!(open().unwrap().get("b"), Some(Outcome::Row(2.0)));
        std::fs::write(&path, format!("garbage\n{text}")).unwrap();
        let e = open().err().unwrap().to_string();
        assert!(e.contains("line 1 is malformed"), "{e}");
        // a last line without its newline gets one before the next record
        std::fs::write(&path, text.trim_end()).unwrap();
        let l = open().unwrap();
        l.record("c", Outcome::Row(3.0)).unwrap();
        let l = open().unwrap();
        assert_eq!(
            (l.get("b"), l.get("c")),
            (
                Some(Outcome::Failure("no onset".into())),
                Some(Outcome::Row(3.0))
            )
        );
        // rows of another layout are ignored
        assert_eq!(
            Ledger::<f64>::open(dir.path(), "l", None, 2)
                .unwrap()
                .get("a"),
            None
        );
    }

    /// Shards append to their own files; every reader sees them all.
    #[test]
    fn shards_write_their_own_files_and_read_all() {
        let dir = tempfile::tempdir().unwrap();
        let shard = |index| Some(Shard { index, count: 2 });
        Ledger::<f64>::open(dir.path(), "l", shard(0), 1)
            .unwrap()
            .record("a", Outcome::Row(1.0))
            .unwrap();
        Ledger::<f64>::open(dir.path(), "l", shard(1), 1)
            .unwrap()
            .record("b", Outcome::Row(2.0))
            .unwrap();
        assert!(dir.path().join("l.shard-1-of-2.jsonl").exists());
        assert!(dir.path().join("l.shard-2-of-2.jsonl").exists());
        assert!(!dir.path().join("l.jsonl").exists());
        let all = Ledger::<f64>::open(dir.path(), "l", None, 1).unwrap();
        assert_eq!(all.get("a"), Some(Outcome::Row(1.0)));
        assert_eq!(all.get("b"), Some(Outcome::Row(2.0)));
    }
}
