//! A content-addressed cache of computed results, so that a stage is recomputed only when one of
//! its inputs, or the engine, changed.
//!
//! # Keys
//! A [`CacheKey`] is the blake3 hash of (a fixed domain tag, the engine version, a `kind` naming the
//! computation, and the canonical JSON of the inputs), each length-prefixed. Canonical JSON is
//! serde's JSON of the inputs with every object's keys sorted and no whitespace, so it depends on
//! field *names* and values, not on field order or on `HashMap` iteration order (nor on whether
//! serde_json's `preserve_order` feature is enabled somewhere in the build). Floats are written in
//! their shortest round-trip form, so two inputs get one key only if they are bit-identical (up to
//! −0.0 vs 0.0, which JSON keeps apart too). Non-finite floats become `null` in serde's JSON, so
//! inputs should be finite.
//!
//! # Entries
//! One file per key, sharded by the first two hex digits: `root/ab/abcdef….jsonl`. Two lines:
//! ```text
//! {"format":"superjam-cache-entry","version":1,"key":"abcdef…","kind":"protocol1","engine_version":"0.1.0","payload_len":17,"payload_blake3":"9f86…"}
//! {"phi":0.6412,"z":6.0}
//! ```
//! The first line is a header with the key and the length and blake3 hash of the payload (the
//! second line's bytes); the payload is the value's compact JSON. Entries are written to a
//! uniquely named temporary file beside the entry, synced, then renamed over it: a reader sees
//! the old entry or the new one, never a mixture, and concurrent writers of one key (threads or
//! processes) cannot corrupt it: the last rename wins, and each candidate is complete.
//!
//! # Corrupt entries
//! An entry that fails its checks (empty, no or unreadable header, another key's header, wrong
//! payload length, i.e. truncated, or wrong payload hash) is **quarantined and reported as a
//! miss**: [`Cache::get`] prints a warning to stderr, moves the file to `root/quarantine/` (kept for
//! inspection, never read again) and returns `Ok(None)`, so that the caller recomputes and
//! overwrites it. [`Cache::lookup`] does the same but returns [`Lookup::Corrupt`] with the reason,
//! for callers that want to count or report. An entry that is intact but does not deserialise as
//! the requested type is **not** corruption: it is a typed error ([`CacheError::Decode`]), because
//! it means a result type changed without a change of key (bump [`crate::ENGINE_VERSION`]) or the
//! wrong type was asked for, which recomputing would hide.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::fmt;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Domain tag hashed into every key; change it only to invalidate every cache at once.
const KEY_DOMAIN: &str = "superjam-cache-key-v1";
/// `format` field of an entry's header.
const ENTRY_FORMAT: &str = "superjam-cache-entry";
/// `version` field of an entry's header.
const ENTRY_VERSION: u32 = 1;
/// Name of the folder (under the root) that receives corrupt entries.
const QUARANTINE: &str = "quarantine";

/// The address of one cached result: a blake3 hash, shown as 64 hex digits.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct CacheKey {
    hash: [u8; 32],
    kind: String,
    engine_version: String,
}

impl CacheKey {
    /// The key of the computation `kind` (e.g. `"protocol1"`) on `inputs`, for this engine.
    pub fn new<K: Serialize + ?Sized>(kind: &str, inputs: &K) -> Result<CacheKey, CacheError> {
        CacheKey::with_engine_version(crate::ENGINE_VERSION, kind, inputs)
    }

    /// As [`CacheKey::new`] for another engine version (for tests and for reading old caches).
    pub fn with_engine_version<K: Serialize + ?Sized>(
        engine_version: &str,
        kind: &str,
        inputs: &K,
    ) -> Result<CacheKey, CacheError> {
        let canonical = canonical_json(inputs).map_err(CacheError::Key)?;
        let mut h = blake3::Hasher::new();
        for part in [KEY_DOMAIN, engine_version, kind, canonical.as_str()] {
            h.update(&(part.len() as u64).to_le_bytes());
            h.update(part.as_bytes());
        }
        Ok(CacheKey {
            hash: *h.finalize().as_bytes(),
            kind: kind.to_string(),
            engine_version: engine_version.to_string(),
        })
    }

    /// The 64 lowercase hex digits of the hash.
    pub fn hex(&self) -> String {
        blake3::Hash::from_bytes(self.hash).to_hex().to_string()
    }

    /// The computation this key names.
    pub fn kind(&self) -> &str {
        &self.kind
    }

    /// The engine version hashed into the key.
    pub fn engine_version(&self) -> &str {
        &self.engine_version
    }
}

impl fmt::Display for CacheKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.hex())
    }
}

/// The canonical JSON of a value: serde's JSON with object keys sorted at every level and no
/// whitespace. Independent of field order and of map iteration order.
pub fn canonical_json<K: Serialize + ?Sized>(value: &K) -> Result<String, serde_json::Error> {
    let v = serde_json::to_value(value)?;
    let mut out = String::new();
    write_canonical(&v, &mut out);
    Ok(out)
}

fn write_canonical(v: &Value, out: &mut String) {
    match v {
        Value::Object(m) => {
            let mut keys: Vec<&String> = m.keys().collect();
            keys.sort();
            out.push('{');
            for (i, k) in keys.into_iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                out.push_str(&Value::String(k.clone()).to_string());
                out.push(':');
                write_canonical(&m[k], out);
            }
            out.push('}');
        }
        Value::Array(a) => {
            out.push('[');
            for (i, x) in a.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                write_canonical(x, out);
            }
            out.push(']');
        }
        scalar => out.push_str(&scalar.to_string()),
    }
}

/// Why a cache operation failed (corrupt entries are not errors; see the module docs).
#[derive(Debug, thiserror::Error)]
pub enum CacheError {
    #[error("cache key inputs cannot be serialised: {0}")]
    Key(serde_json::Error),
    #[error("cache entry {key}: the value cannot be serialised")]
    Encode {
        key: String,
        source: serde_json::Error,
    },
    #[error(
        "cache entry {path} is intact but does not decode as the requested type (did a result \
         type change without a new ENGINE_VERSION?)"
    )]
    Decode {
        path: PathBuf,
        source: serde_json::Error,
    },
    #[error("cache I/O on {path}")]
    Io { path: PathBuf, source: io::Error },
}

/// What is wrong with a corrupt entry.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum Corruption {
    #[error("the entry is empty")]
    Empty,
    #[error("the header line is incomplete (no newline)")]
    NoHeader,
    #[error("the header is not a cache-entry header: {0}")]
    BadHeader(String),
    #[error("the header names key {found}, not this key")]
    KeyMismatch { found: String },
    #[error("the payload has {found} bytes where the header says {expected} (truncated?)")]
    LengthMismatch { expected: usize, found: usize },
    #[error("the payload's blake3 hash does not match the header")]
    ChecksumMismatch,
}

/// The outcome of [`Cache::lookup`].
#[derive(Debug, PartialEq)]
pub enum Lookup<T> {
    /// An intact entry, decoded.
    Hit(T),
    /// No entry.
    Miss,
    /// A corrupt entry, now moved to `moved_to` (`None` if another reader moved it first).
    Corrupt {
        reason: Corruption,
        moved_to: Option<PathBuf>,
    },
}

/// What [`Cache::merge_from`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MergeStats {
    /// Entries copied.
    pub copied: usize,
    /// Entries already present with the same bytes.
    pub present: usize,
    /// Entries present that differ only in timing ([`TIMING_KEYS`]): the same result,
    /// computed twice (kept, not overwritten).
    pub present_timing_differs: usize,
    /// Index entries (kind `*-index`: the sweep counts a chain has checkpoints at) present with
    /// other counts: replaced by the union of both, since each shard extends a chain as far as
    /// its own stages asked.
    pub indexes_merged: usize,
    /// Entries present with different results (kept, not overwritten).
    pub conflicts: usize,
    /// Corrupt source entries skipped.
    pub corrupt: usize,
}

/// First line of an entry file.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Header {
    format: String,
    version: u32,
    key: String,
    kind: String,
    engine_version: String,
    payload_len: usize,
    payload_blake3: String,
}

/// A content-addressed store of JSON-serialisable values under one root folder.
#[derive(Clone, Debug)]
pub struct Cache {
    root: PathBuf,
}

impl Cache {
    /// A cache rooted at `root` (e.g. `data/cache`); folders are created on first write.
    pub fn new(root: impl Into<PathBuf>) -> Cache {
        Cache { root: root.into() }
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Where the entry for `key` lives: `root/ab/abcdef….jsonl`.
    pub fn path_for(&self, key: &CacheKey) -> PathBuf {
        let hex = key.hex();
        self.root.join(&hex[..2]).join(format!("{hex}.jsonl"))
    }

    /// The folder that receives corrupt entries.
    pub fn quarantine_dir(&self) -> PathBuf {
        self.root.join(QUARANTINE)
    }

    /// The cached value for `key`, or `None` if there is none or the entry was corrupt (then
    /// quarantined, with a warning on stderr). Errors: I/O other than a missing file, and an
    /// intact entry that does not decode as `T`.
    pub fn get<T: DeserializeOwned>(&self, key: &CacheKey) -> Result<Option<T>, CacheError> {
        match self.lookup(key)? {
            Lookup::Hit(v) => Ok(Some(v)),
            Lookup::Miss => Ok(None),
            Lookup::Corrupt { reason, moved_to } => {
                let whence = match moved_to {
                    Some(p) => format!("moved to {}", p.display()),
                    None => "already moved by another reader".to_string(),
                };
                eprintln!(
                    "warning: corrupt cache entry {} ({reason}); {whence}; it will be recomputed",
                    self.path_for(key).display()
                );
                Ok(None)
            }
        }
    }

    /// As [`Cache::get`], but a corrupt entry is reported as [`Lookup::Corrupt`] (after being
    /// quarantined) instead of a warning.
    pub fn lookup<T: DeserializeOwned>(&self, key: &CacheKey) -> Result<Lookup<T>, CacheError> {
        let path = self.path_for(key);
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Lookup::Miss),
            Err(source) => return Err(CacheError::Io { path, source }),
        };
        let payload = match check_entry(&bytes, key) {
            Ok(p) => p,
            Err(reason) => {
                let moved_to = self.quarantine(key, &path)?;
                return Ok(Lookup::Corrupt { reason, moved_to });
            }
        };
        serde_json::from_slice(payload)
            .map(Lookup::Hit)
            .map_err(|source| CacheError::Decode { path, source })
    }

    /// Stores `value` under `key`, atomically (see the module docs); returns the entry's path.
    pub fn put<T: Serialize + ?Sized>(
        &self,
        key: &CacheKey,
        value: &T,
    ) -> Result<PathBuf, CacheError> {
        let payload = serde_json::to_vec(value).map_err(|source| CacheError::Encode {
            key: key.hex(),
            source,
        })?;
        let bytes = entry_bytes(&key.hex(), &key.kind, &key.engine_version, &payload);
        let path = self.path_for(key);
        write_unique_then_rename(&path, &bytes)?;
        Ok(path)
    }

    /// The cached value for `key`, or `compute()`'s result, stored before it is returned.
    pub fn get_or_compute<T, E, F>(&self, key: &CacheKey, compute: F) -> Result<T, E>
    where
        T: Serialize + DeserializeOwned,
        E: From<CacheError>,
        F: FnOnce() -> Result<T, E>,
    {
        if let Some(v) = self.get(key)? {
            return Ok(v);
        }
        let v = compute()?;
        self.put(key, &v)?;
        Ok(v)
    }

    /// Copies every intact entry of `src` that this cache lacks (for merging the caches of
    /// shards run apart). Entries are checked before they are copied: a corrupt one is counted
    /// and skipped (left in place), and an entry this cache holds with different bytes is
    /// counted as a conflict and not overwritten (the engine is deterministic, so a conflict
    /// means two engine builds disagree).
    pub fn merge_from(&self, src: &Cache) -> Result<MergeStats, CacheError> {
        let mut stats = MergeStats::default();
        let io_err = |p: &Path| {
            let p = p.to_path_buf();
            move |source| CacheError::Io { path: p, source }
        };
        let mut shards: Vec<PathBuf> = std::fs::read_dir(&src.root)
            .map_err(io_err(&src.root))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.is_dir()
                    && p.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.len() == 2 && n.chars().all(|c| c.is_ascii_hexdigit()))
            })
            .collect();
        shards.sort();
        for dir in shards {
            let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
                .map_err(io_err(&dir))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "jsonl"))
                .collect();
            files.sort();
            for file in files {
                let hex = file
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .unwrap_or_default()
                    .to_string();
                let bytes = std::fs::read(&file).map_err(io_err(&file))?;
                if hex.len() != 64 || check_entry_hex(&bytes, &hex).is_err() {
                    stats.corrupt += 1;
                    continue;
                }
                let dest = self.root.join(&hex[..2]).join(format!("{hex}.jsonl"));
                match std::fs::read(&dest) {
                    Ok(existing) if check_entry_hex(&existing, &hex).is_ok() => {
                        if existing == bytes {
                            stats.present += 1;
                        } else if same_but_timing(&existing, &bytes, &hex) {
                            stats.present_timing_differs += 1;
                        } else if let Some(union) = index_union(&existing, &bytes, &hex) {
                            if union == existing {
                                stats.present += 1;
                            } else {
                                write_unique_then_rename(&dest, &union)?;
                                stats.indexes_merged += 1;
                            }
                        } else {
                            stats.conflicts += 1;
                        }
                        continue;
                    }
                    _ => {}
                }
                write_unique_then_rename(&dest, &bytes)?;
                stats.copied += 1;
            }
        }
        Ok(stats)
    }

    /// Moves a corrupt entry to the quarantine folder under a unique name; `None` if it was
    /// already gone.
    fn quarantine(&self, key: &CacheKey, path: &Path) -> Result<Option<PathBuf>, CacheError> {
        let dir = self.quarantine_dir();
        std::fs::create_dir_all(&dir).map_err(|source| CacheError::Io {
            path: dir.clone(),
            source,
        })?;
        let dest = dir.join(format!("{}.{}.jsonl", key.hex(), unique_suffix()));
        match std::fs::rename(path, &dest) {
            Ok(()) => Ok(Some(dest)),
            Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(None),
            Err(source) => Err(CacheError::Io {
                path: path.to_path_buf(),
                source,
            }),
        }
    }
}

/// An entry's bytes: the header line for `hex`, `kind`, `engine_version` and `payload`, then the
/// payload line.
fn entry_bytes(hex: &str, kind: &str, engine_version: &str, payload: &[u8]) -> Vec<u8> {
    let header = Header {
        format: ENTRY_FORMAT.to_string(),
        version: ENTRY_VERSION,
        key: hex.to_string(),
        kind: kind.to_string(),
        engine_version: engine_version.to_string(),
        payload_len: payload.len(),
        payload_blake3: blake3::hash(payload).to_hex().to_string(),
    };
    let mut bytes = serde_json::to_vec(&header).expect("a header always serialises");
    bytes.push(b'\n');
    bytes.extend_from_slice(payload);
    bytes.push(b'\n');
    bytes
}

/// For two intact entries of an index key (kind ending in `-index`, payload a list of
/// integers), the entry holding the sorted union of both lists; `None` for any other entry.
fn index_union(a: &[u8], b: &[u8], hex: &str) -> Option<Vec<u8>> {
    let nl = a.iter().position(|&c| c == b'\n')?;
    let header: Header = serde_json::from_slice(&a[..nl]).ok()?;
    if !header.kind.ends_with("-index") {
        return None;
    }
    let list = |bytes: &[u8]| -> Option<Vec<u64>> {
        serde_json::from_slice(check_entry_hex(bytes, hex).ok()?).ok()
    };
    let mut all = list(a)?;
    all.extend(list(b)?);
    all.sort_unstable();
    all.dedup();
    let payload = serde_json::to_vec(&all).expect("a list of integers serialises");
    Some(entry_bytes(
        hex,
        &header.kind,
        &header.engine_version,
        &payload,
    ))
}

/// Fields of a cached result that measure how long it took, not what it is: two entries that
/// differ only in these hold the same result (the engine is deterministic, the clock is not).
pub const TIMING_KEYS: [&str; 1] = ["wall_s"];

/// Whether two intact entries of key `hex` hold the same JSON payload once every
/// [`TIMING_KEYS`] field (at any depth) is removed.
fn same_but_timing(a: &[u8], b: &[u8], hex: &str) -> bool {
    fn strip(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                m.retain(|k, _| !TIMING_KEYS.contains(&k.as_str()));
                m.values_mut().for_each(strip);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let parse = |bytes: &[u8]| {
        let payload = check_entry_hex(bytes, hex).ok()?;
        let mut v: serde_json::Value = serde_json::from_slice(payload).ok()?;
        strip(&mut v);
        Some(v)
    };
    match (parse(a), parse(b)) {
        (Some(x), Some(y)) => x == y,
        _ => false,
    }
}

/// Checks an entry's bytes against `key`; returns the payload.
fn check_entry<'a>(bytes: &'a [u8], key: &CacheKey) -> Result<&'a [u8], Corruption> {
    check_entry_hex(bytes, &key.hex())
}

/// Checks an entry's bytes against the key with hex digits `hex`; returns the payload.
fn check_entry_hex<'a>(bytes: &'a [u8], hex: &str) -> Result<&'a [u8], Corruption> {
    if bytes.is_empty() {
        return Err(Corruption::Empty);
    }
    let nl = bytes
        .iter()
        .position(|&b| b == b'\n')
        .ok_or(Corruption::NoHeader)?;
    let header: Header =
        serde_json::from_slice(&bytes[..nl]).map_err(|e| Corruption::BadHeader(e.to_string()))?;
    if header.format != ENTRY_FORMAT || header.version != ENTRY_VERSION {
        return Err(Corruption::BadHeader(format!(
            "format {:?} version {}",
            header.format, header.version
        )));
    }
    if header.key != hex {
        return Err(Corruption::KeyMismatch { found: header.key });
    }
    let rest = &bytes[nl + 1..];
    // The payload is followed by exactly one newline.
    let found = rest.len().saturating_sub(1);
    if rest.last() != Some(&b'\n') || found != header.payload_len {
        return Err(Corruption::LengthMismatch {
            expected: header.payload_len,
            found: rest.len(),
        });
    }
    let payload = &rest[..found];
    if blake3::hash(payload).to_hex().as_str() != header.payload_blake3 {
        return Err(Corruption::ChecksumMismatch);
    }
    Ok(payload)
}

/// A suffix unique across threads and processes (and, with the clock, across machines sharing
/// a folder): process id, a per-process counter, nanoseconds.
fn unique_suffix() -> String {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    format!("{}-{n}-{nanos}", std::process::id())
}

/// Writes an entry atomically (`files::replace_file`: a unique temporary file, synced, then
/// renamed over `path`).
fn write_unique_then_rename(path: &Path, bytes: &[u8]) -> Result<(), CacheError> {
    crate::io::files::replace_file(path, bytes).map_err(|source| CacheError::Io {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::{BTreeMap, HashMap};

    #[derive(Clone, Serialize)]
    struct Inputs {
        p: f64,
        axes: [f64; 3],
        n: usize,
        seed: u64,
        minimizer: String,
    }

    fn inputs() -> Inputs {
        Inputs {
            p: 1.5,
            axes: [0.8, 1.0, 1.25],
            n: 400,
            seed: 7,
            minimizer: "lbfgs".into(),
        }
    }

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    struct Result1 {
        phi: f64,
        z: f64,
        contacts: Vec<u32>,
    }

    fn result(phi: f64) -> Result1 {
        Result1 {
            phi,
            z: 6.0,
            contacts: vec![1, 2, 3],
        }
    }

    fn key(kind: &str) -> CacheKey {
        CacheKey::with_engine_version("test-engine", kind, &inputs()).unwrap()
    }

    /// The canonical form and the hash are part of the cache's contract: if either changes, every
    /// existing entry silently becomes unreachable. This pins both.
    #[test]
    fn canonical_form_and_key_are_pinned() {
        assert_eq!(
            canonical_json(&inputs()).unwrap(),
            r#"{"axes":[0.8,1.0,1.25],"minimizer":"lbfgs","n":400,"p":1.5,"seed":7}"#
        );
        let k = key("protocol1");
        assert_eq!(k.hex().len(), 64);
        // Reproduced independently with Python's `blake3` package over the same length-prefixed
        // parts (u64 little-endian lengths).
        assert_eq!(
            k.hex(),
            "5436cb1c7d33526e9ee5c24c70e1fb2197a82809154f1bdbb726ad1a1bd7bcc0"
        );
    }

    #[test]
    fn key_changes_with_every_input_kind_and_engine() {
        let base = key("protocol1");
        let mut variants: Vec<CacheKey> = Vec::new();
        let mut push = |f: &dyn Fn(&mut Inputs)| {
            let mut i = inputs();
            f(&mut i);
            variants.push(CacheKey::with_engine_version("test-engine", "protocol1", &i).unwrap());
        };
        push(&|i| i.p = 1.5000000000000002);
        push(&|i| i.axes[2] = 1.26);
        push(&|i| i.n = 401);
        push(&|i| i.seed = 8);
        push(&|i| i.minimizer = "fire".into());
        variants.push(key("protocol2"));
        variants
            .push(CacheKey::with_engine_version("test-engine-2", "protocol1", &inputs()).unwrap());
        for (i, v) in variants.iter().enumerate() {
            assert_ne!(v.hex(), base.hex(), "variant {i}");
            for w in &variants[..i] {
                assert_ne!(v.hex(), w.hex());
            }
        }
        // The same inputs give the same key; the default engine is the crate's.
        assert_eq!(key("protocol1"), base);
        assert_eq!(
            CacheKey::new("protocol1", &inputs()).unwrap(),
            CacheKey::with_engine_version(crate::ENGINE_VERSION, "protocol1", &inputs()).unwrap()
        );
    }

    #[test]
    fn key_ignores_map_order() {
        let mut h = HashMap::new();
        let mut b = BTreeMap::new();
        for (i, name) in ["zeta", "alpha", "mid", "beta", "omega"].iter().enumerate() {
            h.insert(name.to_string(), i);
            b.insert(name.to_string(), i);
        }
        let kh = CacheKey::new("k", &h).unwrap();
        assert_eq!(kh, CacheKey::new("k", &b).unwrap());
        // Nested objects are sorted too.
        let v1: Value =
            serde_json::from_str(r#"{"b": {"y": 1, "x": [2, {"d": 0, "c": 1}]}, "a": 0}"#).unwrap();
        let v2: Value =
            serde_json::from_str(r#"{"a": 0, "b": {"x": [2, {"c": 1, "d": 0}], "y": 1}}"#).unwrap();
        assert_eq!(canonical_json(&v1).unwrap(), canonical_json(&v2).unwrap());
        assert_eq!(
            canonical_json(&v1).unwrap(),
            r#"{"a":0,"b":{"x":[2,{"c":1,"d":0}],"y":1}}"#
        );
    }

    #[test]
    fn put_then_get_and_layout() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::new(dir.path().join("cache"));
        let k = key("protocol1");
        assert_eq!(cache.get::<Result1>(&k).unwrap(), None);
        let path = cache.put(&k, &result(0.64)).unwrap();
        let hex = k.hex();
        assert_eq!(
            path,
            dir.path()
                .join("cache")
                .join(&hex[..2])
                .join(format!("{hex}.jsonl"))
        );
        assert_eq!(cache.get::<Result1>(&k).unwrap(), Some(result(0.64)));
        // Overwrite.
        cache.put(&k, &result(0.65)).unwrap();
        assert_eq!(cache.get::<Result1>(&k).unwrap(), Some(result(0.65)));
        // Two lines, the first a header naming the key.
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 2);
        let h: Value = serde_json::from_str(lines[0]).unwrap();
        assert_eq!(h["key"], hex);
        assert_eq!(h["kind"], "protocol1");
        assert_eq!(h["engine_version"], "test-engine");
        assert_eq!(lines[1], r#"{"phi":0.65,"z":6.0,"contacts":[1,2,3]}"#);
        // No temporary files left behind.
        let names: Vec<_> = std::fs::read_dir(path.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1, "{names:?}");
    }

    /// Cached floats come back bit for bit (shortest round-trip JSON both ways).
    #[test]
    fn payload_floats_round_trip_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::new(dir.path());
        let k = key("floats");
        let mut x = 0.123_456_789_f64;
        let values: Vec<f64> = (0..2000)
            .map(|i| {
                x = (x * 3.9 * (1.0 - x)).abs(); // logistic map: digits everywhere
                x * 10f64.powi(i % 40 - 20) * if i % 3 == 0 { -1.0 } else { 1.0 }
            })
            .collect();
        cache.put(&k, &values).unwrap();
        let back: Vec<f64> = cache.get(&k).unwrap().unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back), bits(&values));
    }

    #[test]
    fn get_or_compute_computes_once() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::new(dir.path());
        let k = key("k");
        let mut calls = 0;
        for _ in 0..3 {
            let v: Result<Result1, CacheError> = cache.get_or_compute(&k, || {
                calls += 1;
                Ok(result(0.5))
            });
            assert_eq!(v.unwrap(), result(0.5));
        }
        assert_eq!(calls, 1);
    }

    /// Every kind of damage is detected, quarantined and reported as a miss; the slot then works.
    #[test]
    fn corrupt_entries_are_quarantined_and_missed() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::new(dir.path());
        let k = key("protocol1");
        let other = key("other");
        let good = {
            let p = cache.put(&k, &result(0.64)).unwrap();
            std::fs::read(p).unwrap()
        };
        let other_entry = {
            let p = cache.put(&other, &result(0.64)).unwrap();
            std::fs::read(p).unwrap()
        };
        let nl = good.iter().position(|&b| b == b'\n').unwrap();
        let mut flipped = good.clone();
        flipped[nl + 5] ^= 0x01; // one bit of the payload
        type Case = (&'static str, Vec<u8>, fn(&Corruption) -> bool);
        let cases: Vec<Case> = vec![
            ("empty", vec![], |c| matches!(c, Corruption::Empty)),
            ("truncated payload", good[..good.len() - 7].to_vec(), |c| {
                matches!(c, Corruption::LengthMismatch { .. })
            }),
            ("no final newline", good[..good.len() - 1].to_vec(), |c| {
                matches!(c, Corruption::LengthMismatch { .. })
            }),
            ("truncated header", good[..nl / 2].to_vec(), |c| {
                matches!(c, Corruption::NoHeader)
            }),
            ("payload bit flip", flipped, |c| {
                matches!(c, Corruption::ChecksumMismatch)
            }),
            ("garbage", b"not a cache entry\n{}\n".to_vec(), |c| {
                matches!(c, Corruption::BadHeader(_))
            }),
            ("another key's entry", other_entry, |c| {
                matches!(c, Corruption::KeyMismatch { .. })
            }),
        ];
        let path = cache.path_for(&k);
        for (i, (name, bytes, expect)) in cases.into_iter().enumerate() {
            std::fs::write(&path, &bytes).unwrap();
            match cache.lookup::<Result1>(&k).unwrap() {
                Lookup::Corrupt { reason, moved_to } => {
                    assert!(expect(&reason), "{name}: {reason}");
                    let q = moved_to.expect("quarantined");
                    assert!(q.starts_with(cache.quarantine_dir()));
                    assert_eq!(std::fs::read(&q).unwrap(), bytes, "{name}");
                }
                other => panic!("{name}: {other:?}"),
            }
            assert!(!path.exists(), "{name}: entry still in place");
            assert_eq!(
                std::fs::read_dir(cache.quarantine_dir()).unwrap().count(),
                i + 1
            );
            // The slot is a plain miss now, and a fresh put is read back.
            assert_eq!(cache.get::<Result1>(&k).unwrap(), None);
            cache.put(&k, &result(0.64)).unwrap();
            assert_eq!(cache.get::<Result1>(&k).unwrap(), Some(result(0.64)));
        }
        // `get` reports corruption as a miss (with a warning on stderr).
        std::fs::write(&path, b"").unwrap();
        assert_eq!(cache.get::<Result1>(&k).unwrap(), None);
    }

    /// An intact entry read as the wrong type is an error, and the entry is left alone.
    #[test]
    fn wrong_type_is_a_decode_error() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::new(dir.path());
        let k = key("protocol1");
        cache.put(&k, &result(0.64)).unwrap();
        let err = cache.get::<Vec<String>>(&k).unwrap_err();
        assert!(matches!(err, CacheError::Decode { .. }), "{err}");
        assert_eq!(cache.get::<Result1>(&k).unwrap(), Some(result(0.64)));
    }

    /// Two threads writing one key while a third reads: every read is a miss (before the first
    /// write) or one of the two complete values, never corrupt; no temporary file survives.
    #[test]
    fn concurrent_writers_of_one_key() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::new(dir.path());
        let k = key("protocol1");
        // Large payloads make a torn write likely if the writes were not atomic.
        let big = |phi: f64| Result1 {
            phi,
            z: 6.0,
            contacts: (0..20_000).collect(),
        };
        let (a, b) = (big(0.1), big(0.2));
        std::thread::scope(|s| {
            for v in [&a, &b] {
                let (cache, k) = (&cache, &k);
                s.spawn(move || {
                    for _ in 0..40 {
                        cache.put(k, v).unwrap();
                    }
                });
            }
            let (cache, k, a, b) = (&cache, &k, &a, &b);
            s.spawn(move || {
                for _ in 0..200 {
                    match cache.lookup::<Result1>(k).unwrap() {
                        Lookup::Miss => {}
                        Lookup::Hit(v) => assert!(v == *a || v == *b),
                        Lookup::Corrupt { reason, .. } => panic!("torn entry: {reason}"),
                    }
                }
            });
        });
        let v = cache.get::<Result1>(&k).unwrap().unwrap();
        assert!(v == a || v == b);
        assert!(!cache.quarantine_dir().exists());
        let shard = cache.path_for(&k).parent().unwrap().to_path_buf();
        let names: Vec<_> = std::fs::read_dir(shard)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1, "{names:?}");
    }

    /// Shards that computed the same packing twice agree in everything but the wall time: the
    /// merge counts that as present, not as a conflict; any other difference is a conflict.
    #[test]
    fn merge_ignores_timing_only() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (
            Cache::new(dir.path().join("a")),
            Cache::new(dir.path().join("b")),
        );
        let entry = |phi: f64, wall: f64| serde_json::json!({"phi": phi, "summary": {"z": 6.0, "wall_s": wall}, "n": [1, 2]});
        let (same, other) = (key("protocol1"), key("protocol2"));
        a.put(&same, &entry(0.64, 1.5)).unwrap();
        b.put(&same, &entry(0.64, 2.5)).unwrap();
        a.put(&other, &entry(0.64, 1.5)).unwrap();
        b.put(&other, &entry(0.65, 1.5)).unwrap();
        let s = a.merge_from(&b).unwrap();
        assert_eq!(
            (s.copied, s.present, s.present_timing_differs, s.conflicts),
            (0, 0, 1, 1)
        );
        // The destination keeps its own entry.
        let kept: serde_json::Value = a.get(&same).unwrap().unwrap();
        assert_eq!(kept["summary"]["wall_s"], 1.5);
    }

    /// Two shards' indexes of one chain (the sweep counts each checkpointed) merge to their
    /// union; any other entry that differs is still a conflict.
    #[test]
    fn merge_unites_chain_indexes() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (
            Cache::new(dir.path().join("a")),
            Cache::new(dir.path().join("b")),
        );
        let index = key("mc-chain-index");
        a.put(&index, &[0u64, 100]).unwrap();
        b.put(&index, &[0u64, 400]).unwrap();
        let s = a.merge_from(&b).unwrap();
        assert_eq!((s.indexes_merged, s.conflicts), (1, 0));
        assert_eq!(a.get::<Vec<u64>>(&index).unwrap(), Some(vec![0, 100, 400]));
        let again = a.merge_from(&b).unwrap();
        assert_eq!(
            (again.present, again.indexes_merged, again.conflicts),
            (1, 0, 0)
        );
        assert_eq!(a.get::<Vec<u64>>(&index).unwrap(), Some(vec![0, 100, 400]));
    }
}
