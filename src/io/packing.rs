//! The versioned packing file: one packing of N identical superellipsoids in a cubic periodic
//! box, as JSON, with the inputs that made it and (optionally) what was measured on it.
//!
//! # Format (version 1)
//! ```json
//! {
//!   "format_version": 1,
//!   "engine_version": "0.1.0",
//!   "shape": {"p": 1.5, "axes": [0.8, 1.0, 1.25]},
//!   "n": 2,
//!   "box_length": 3.5,
//!   "seed": 7,
//!   "protocol": {"name": "protocol1", "params": {"delta_phi": 0.001, "u_tol": 1e-10}},
//!   "particles": [
//!     {"center": [0.5, 1.0, 1.5], "quat_wxyz": [1.0, 0.0, 0.0, 0.0]},
//!     {"center": [2.0, 2.5, 3.0], "quat_wxyz": [0.5, 0.5, 0.5, 0.5]}
//!   ],
//!   "summary": null
//! }
//! ```
//! Written by [`Packing::write`] with the layout above: the top level and the particle list one
//! entry per line, everything deeper on one line. That keeps a 400-particle file readable, greppable
//! and diff-friendly (one particle per line, ~100 bytes each) where serde's pretty printer would
//! spend 14 lines on each particle, and a compact dump would be one unreadable line. Floats are
//! written in their shortest round-trip form, so reading a written file gives the same bits back.
//!
//! Bit-exact reading needs serde_json's `float_roundtrip` feature: without it serde_json parses
//! some 17-digit shortest-form floats one ulp off (e.g. `-0.23351460368845162`). The test
//! `serde_json_parses_floats_exactly` fails, naming the fix, if the feature is off.
//!
//! # Conventions
//! - `quat_wxyz` is a Hamilton quaternion [w, x, y, z] for the active body → lab rotation
//!   (`physics.md`). It need not be unit length (it is normalised by [`Packing::poses`]) but it
//!   must be finite and non-zero.
//! - Centres are stored exactly as given, **not** wrapped into [0, L)³: any finite centre is valid
//!   (the engine works with minimum images, and unwrapped centres keep displacements readable).
//!   [`Packing::wrapped`] gives a copy with centres in [0, L)³; the exporters wrap.
//! - Reading is strict: an unknown field (a typo such as `quat_xyzw`) is an error, not silently
//!   ignored. New fields mean a new `format_version`. Only `protocol.params` and the extra fields of
//!   `summary` are open, so that protocols and analyses can record more without a format change.

use crate::geometry::{Pose, Shape, ShapeError, ShapeSpec};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::io;
use std::path::{Path, PathBuf};

/// The packing-file format this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// One packing: shape, box, particles, and the record of how it was made.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Packing {
    /// Always [`FORMAT_VERSION`] for a file this build writes.
    pub format_version: u32,
    /// [`crate::ENGINE_VERSION`] of the build that made the packing.
    pub engine_version: String,
    /// The (common) particle shape.
    pub shape: ShapeSpec,
    /// Number of particles; must equal `particles.len()` (a cheap check against truncated lists).
    pub n: usize,
    /// Side L of the cubic periodic box [0, L)³.
    pub box_length: f64,
    /// Seed of the random initial state.
    pub seed: u64,
    /// The protocol that made the packing, with its parameters.
    pub protocol: ProtocolRecord,
    /// Centres and orientations.
    pub particles: Vec<Particle>,
    /// What was measured on the packing; `None` for a state that was not analysed.
    pub summary: Option<Summary>,
}

/// Name and parameters of the protocol that made a packing. The parameters are an open JSON object
/// so that each protocol records its own settings (`delta_phi`, `u_tol`, `force_balance_tol`,
/// `minimizer`, …) without a change of file format.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProtocolRecord {
    /// E.g. `"protocol1"` (compression to jamming onset) or `"protocol2"`.
    pub name: String,
    /// The protocol's parameters, by name.
    #[serde(default)]
    pub params: Map<String, Value>,
}

impl ProtocolRecord {
    /// A record with a name and no parameters yet.
    pub fn new(name: impl Into<String>) -> ProtocolRecord {
        ProtocolRecord {
            name: name.into(),
            params: Map::new(),
        }
    }

    /// Adds (or replaces) one parameter; for building a record fluently.
    pub fn with(mut self, key: impl Into<String>, value: impl Into<Value>) -> ProtocolRecord {
        self.params.insert(key.into(), value.into());
        self
    }
}

/// One particle: centre (lab frame) and orientation quaternion [w, x, y, z] (body → lab).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Particle {
    pub center: [f64; 3],
    pub quat_wxyz: [f64; 4],
}

impl From<&Pose> for Particle {
    fn from(p: &Pose) -> Particle {
        Particle {
            center: p.center.into(),
            quat_wxyz: p.wxyz(),
        }
    }
}

/// What was measured on a packing. The named fields are the ones every jammed packing has; any
/// further measurement (order parameters, N_q, …) goes into `extra`, which is written as further
/// fields of the same JSON object and read back into `extra`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Packing fraction φ = N V / L³.
    pub phi: f64,
    /// Mean contact number z = 2 N_c / N′ over non-rattlers (0 when every particle is a rattler).
    pub z: f64,
    /// Number of contacts N_c (pairs with η < 1) among non-rattlers.
    pub n_contacts: usize,
    /// Number of rattlers N_r (fewer than 4 contacts, removed iteratively).
    pub n_rattlers: usize,
    /// Energy per particle U/N.
    pub u_per_particle: f64,
    /// Pressure (units of ε / length³).
    pub pressure: f64,
    /// Whether the minimum was confirmed (gradient norm, second minimiser; `physics.md`).
    pub confirmed: bool,
    /// Wall-clock time of the run that made the packing, in seconds.
    pub wall_s: f64,
    /// Number of energy (and gradient) evaluations the run used.
    pub energy_evaluations: usize,
    /// Further measurements, by name.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

/// Why a packing could not be read, validated or written. Each variant names what is wrong.
#[derive(Debug, thiserror::Error)]
pub enum PackingError {
    #[error("cannot read packing file {path}")]
    Read { path: PathBuf, source: io::Error },
    #[error("cannot write packing file {path}: {cause:#}")]
    Write { path: PathBuf, cause: anyhow::Error },
    #[error("the packing file is empty")]
    Empty,
    #[error(
        "the packing file is truncated: the JSON ends early (line {line}, column {column}); \
         an interrupted write or copy?"
    )]
    Truncated { line: usize, column: usize },
    #[error("malformed JSON at line {line}, column {column}: {message}")]
    Malformed {
        line: usize,
        column: usize,
        message: String,
    },
    #[error("a packing file holds one JSON object; this one holds a {0}")]
    NotAnObject(&'static str),
    #[error("the packing file has no format_version field (is it a packing file?)")]
    MissingFormatVersion,
    #[error(
        "format_version {found} is not supported: this build reads format version {supported}"
    )]
    UnsupportedFormatVersion { found: String, supported: u32 },
    #[error("the file does not follow packing format {FORMAT_VERSION} at line {line}, column {column}: {message}")]
    Schema {
        line: usize,
        column: usize,
        message: String,
    },
    #[error("the file does not follow packing format {FORMAT_VERSION}: {0}")]
    SchemaOf(String),
    #[error("n = {n} but the file lists {particles} particles")]
    CountMismatch { n: usize, particles: usize },
    #[error("box_length {0} must be finite and positive")]
    BadBox(f64),
    #[error("unsupported shape: {0}")]
    Shape(#[from] ShapeError),
    #[error("particle {index}: centre {center:?} is not finite")]
    NonFiniteCenter { index: usize, center: [f64; 3] },
    #[error("particle {index}: quaternion {quat:?} is not finite or is zero")]
    BadQuaternion { index: usize, quat: [f64; 4] },
    #[error("summary.{field} = {value} is not finite (JSON cannot hold it)")]
    NonFiniteSummary { field: &'static str, value: f64 },
    #[error("summary.extra has a field `{0}` that is a named summary field")]
    SummaryFieldClash(String),
    #[error("format_version {0} cannot be written: this build writes version {FORMAT_VERSION}")]
    WrongVersionForWrite(u32),
    #[error(
        "box_length {0} cannot be written as a normal float32 (GSD stores the box and the \
         positions in float32)"
    )]
    BoxNotFloat32(f64),
    #[error("{n} particles are more than the {max} a GSD file can count (uint32)")]
    TooManyParticles { n: usize, max: usize },
    #[error("serialising the packing: {0}")]
    Serialize(serde_json::Error),
    #[error(
        "the packing's content does not match its checksum (the file says {found}, its content \
         hashes to {computed}): it was edited or corrupted after it was written"
    )]
    ChecksumMismatch { found: String, computed: String },
    #[error("checksum {0:?} is not of the form \"blake3:<64 hex digits>\"")]
    BadChecksum(String),
}

/// The top-level field of a packing file that holds [`content_checksum`] of the rest.
pub const CHECKSUM_KEY: &str = "checksum";

/// `"blake3:<hex>"` of the canonical JSON (sorted keys, shortest round-trip numbers, no
/// whitespace) of a packing's content, every field but the checksum: a change of any value
/// changes it, a change of layout or key order does not.
pub fn content_checksum(content: &Value) -> Result<String, PackingError> {
    let canonical = crate::io::cache::canonical_json(content).map_err(PackingError::Serialize)?;
    Ok(format!(
        "blake3:{}",
        blake3::hash(canonical.as_bytes()).to_hex()
    ))
}

/// What a packing file holds: the packing's fields, then its checksum.
#[derive(Serialize)]
struct WithChecksum<'a> {
    #[serde(flatten)]
    packing: &'a Packing,
    checksum: String,
}

fn schema_error(e: serde_json::Error) -> PackingError {
    let (line, column, message) = split_position(&e);
    PackingError::Schema {
        line,
        column,
        message,
    }
}

/// The named fields of [`Summary`] (which `extra` must not repeat: they would be written twice).
const SUMMARY_FIELDS: [&str; 9] = [
    "phi",
    "z",
    "n_contacts",
    "n_rattlers",
    "u_per_particle",
    "pressure",
    "confirmed",
    "wall_s",
    "energy_evaluations",
];

/// Quaternions shorter than this are rejected as zero (the threshold of [`Pose::from_wxyz`]).
const MIN_QUAT_NORM: f64 = 1e-150;

impl Packing {
    /// A packing of `poses` in a box of side `box_length`, stamped with the current format and
    /// engine versions, without a summary.
    pub fn new(
        shape: &Shape,
        box_length: f64,
        seed: u64,
        protocol: ProtocolRecord,
        poses: &[Pose],
    ) -> Packing {
        Packing {
            format_version: FORMAT_VERSION,
            engine_version: crate::ENGINE_VERSION.to_string(),
            shape: shape.spec(),
            n: poses.len(),
            box_length,
            seed,
            protocol,
            particles: poses.iter().map(Particle::from).collect(),
            summary: None,
        }
    }

    /// This packing with `summary` attached.
    pub fn with_summary(mut self, summary: Summary) -> Packing {
        self.summary = Some(summary);
        self
    }

    /// Parses and validates a packing file's text. Errors say what is wrong and where: malformed
    /// or truncated JSON (line and column), a missing or unsupported `format_version` (checked
    /// before the rest, so a newer file is reported as such rather than as a schema mismatch),
    /// fields that do not match the format, and the checks of [`Packing::validate`].
    pub fn from_json(text: &str) -> Result<Packing, PackingError> {
        if text.trim().is_empty() {
            return Err(PackingError::Empty);
        }
        let value: Value = serde_json::from_str(text).map_err(syntax_error)?;
        let object = match &value {
            Value::Object(m) => m,
            other => return Err(PackingError::NotAnObject(json_kind(other))),
        };
        match object.get("format_version") {
            None => return Err(PackingError::MissingFormatVersion),
            Some(v) if v.as_u64() == Some(FORMAT_VERSION as u64) => {}
            Some(v) => {
                return Err(PackingError::UnsupportedFormatVersion {
                    found: v.to_string(),
                    supported: FORMAT_VERSION,
                })
            }
        }
        let mut value = value;
        let checksum = match &mut value {
            Value::Object(m) => m.remove(CHECKSUM_KEY),
            _ => None,
        };
        if checksum.is_none() {
            // A file written before checksums (or by hand): read it like any other.
            let packing: Packing = serde_json::from_str(text).map_err(schema_error)?;
            packing.validate()?;
            return Ok(packing);
        }
        // Without the checksum field, which the struct does not have. On a schema error, parse
        // the text for the error's line and column: the text's parse stops at the first problem
        // in file order, which is the real one unless it reaches the checksum field first.
        let packing: Packing = match serde_json::from_value(value.clone()) {
            Ok(p) => p,
            Err(e) => {
                return Err(match serde_json::from_str::<Packing>(text) {
                    Err(t) if !t.to_string().starts_with("unknown field `checksum`") => {
                        schema_error(t)
                    }
                    _ => PackingError::SchemaOf(e.to_string()),
                })
            }
        };
        packing.validate()?;
        let found = match checksum {
            Some(Value::String(s)) => s,
            Some(other) => return Err(PackingError::BadChecksum(other.to_string())),
            None => unreachable!("checked above"),
        };
        if !found
            .strip_prefix("blake3:")
            .is_some_and(|h| h.len() == 64 && h.chars().all(|c| c.is_ascii_hexdigit()))
        {
            return Err(PackingError::BadChecksum(found));
        }
        let computed = content_checksum(&value)?;
        if computed != found {
            return Err(PackingError::ChecksumMismatch { found, computed });
        }
        Ok(packing)
    }

    /// Reads and validates a packing file (see [`Packing::from_json`]).
    pub fn read(path: impl AsRef<Path>) -> Result<Packing, PackingError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| PackingError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Packing::from_json(&text)
    }

    /// The file text (validated first, so that no unreadable file is ever written).
    pub fn to_json(&self) -> Result<String, PackingError> {
        if self.format_version != FORMAT_VERSION {
            return Err(PackingError::WrongVersionForWrite(self.format_version));
        }
        self.validate()?;
        let value = serde_json::to_value(self).map_err(PackingError::Serialize)?;
        let checksum = content_checksum(&value)?;
        let mut out = Vec::with_capacity(256 + 110 * self.particles.len());
        let mut ser = serde_json::Serializer::with_formatter(&mut out, LineFormatter::new(2));
        WithChecksum {
            packing: self,
            checksum,
        }
        .serialize(&mut ser)
        .map_err(PackingError::Serialize)?;
        out.push(b'\n');
        Ok(String::from_utf8(out).expect("serde_json writes UTF-8"))
    }

    /// Validates and writes the packing atomically (temporary file, then rename): a reader never
    /// sees a half-written file, and an interrupted write leaves the previous file intact.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<(), PackingError> {
        let path = path.as_ref();
        let text = self.to_json()?;
        crate::io::files::write_atomic(path, text.as_bytes()).map_err(|cause| PackingError::Write {
            path: path.to_path_buf(),
            cause,
        })
    }

    /// Checks everything the type cannot: n = particles.len(), a finite positive box, a shape in
    /// the supported range, finite centres, finite non-zero quaternions, a finite summary.
    pub fn validate(&self) -> Result<(), PackingError> {
        if self.n != self.particles.len() {
            return Err(PackingError::CountMismatch {
                n: self.n,
                particles: self.particles.len(),
            });
        }
        if !(self.box_length.is_finite() && self.box_length > 0.0) {
            return Err(PackingError::BadBox(self.box_length));
        }
        Shape::try_from(self.shape)?;
        for (index, p) in self.particles.iter().enumerate() {
            if p.center.iter().any(|x| !x.is_finite()) {
                return Err(PackingError::NonFiniteCenter {
                    index,
                    center: p.center,
                });
            }
            let norm = p.quat_wxyz.iter().map(|x| x * x).sum::<f64>().sqrt();
            if !(norm.is_finite() && norm > MIN_QUAT_NORM) {
                return Err(PackingError::BadQuaternion {
                    index,
                    quat: p.quat_wxyz,
                });
            }
        }
        if let Some(s) = &self.summary {
            for (field, value) in [
                ("phi", s.phi),
                ("z", s.z),
                ("u_per_particle", s.u_per_particle),
                ("pressure", s.pressure),
                ("wall_s", s.wall_s),
            ] {
                if !value.is_finite() {
                    return Err(PackingError::NonFiniteSummary { field, value });
                }
            }
            if let Some(k) = s
                .extra
                .keys()
                .find(|k| SUMMARY_FIELDS.contains(&k.as_str()))
            {
                return Err(PackingError::SummaryFieldClash(k.clone()));
            }
        }
        Ok(())
    }

    /// The validated shape.
    pub fn shape(&self) -> Result<Shape, ShapeError> {
        Shape::try_from(self.shape)
    }

    /// Packing fraction φ = N V / L³. An error only for an unsupported shape, which
    /// [`Packing::read`] already excludes.
    pub fn phi(&self) -> Result<f64, ShapeError> {
        Ok(self.particles.len() as f64 * self.shape()?.volume() / self.box_length.powi(3))
    }

    /// The particles as poses, quaternions normalised.
    ///
    /// # Panics
    /// On a zero or non-finite quaternion or centre, which [`Packing::read`] and
    /// [`Packing::from_json`] exclude; use [`Packing::try_poses`] on a packing built by hand.
    pub fn poses(&self) -> Vec<Pose> {
        self.try_poses()
            .unwrap_or_else(|e| panic!("invalid packing: {e}"))
    }

    /// The particles as poses (quaternions normalised), or the first invalid particle.
    pub fn try_poses(&self) -> Result<Vec<Pose>, PackingError> {
        self.particles
            .iter()
            .enumerate()
            .map(|(index, p)| {
                Pose::from_wxyz(p.center, p.quat_wxyz).map_err(|e| match e {
                    crate::geometry::PoseError::NonFiniteCenter(center) => {
                        PackingError::NonFiniteCenter { index, center }
                    }
                    crate::geometry::PoseError::BadQuaternion(quat) => {
                        PackingError::BadQuaternion { index, quat }
                    }
                })
            })
            .collect()
    }

    /// A copy with every centre wrapped into [0, L)³ (orientations untouched).
    pub fn wrapped(&self) -> Packing {
        let mut p = self.clone();
        for q in &mut p.particles {
            q.center = q.center.map(|x| wrap(x, self.box_length));
        }
        p
    }
}

/// x wrapped into [0, L); the result is < L even when x is a tiny negative number (where
/// x + L rounds to L).
pub(crate) fn wrap(x: f64, l: f64) -> f64 {
    let w = x - l * (x / l).floor();
    if w >= l {
        w - l
    } else if w < 0.0 {
        0.0
    } else {
        w
    }
}

fn json_kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "boolean",
        Value::Number(_) => "number",
        Value::String(_) => "string",
        Value::Array(_) => "array",
        Value::Object(_) => "object",
    }
}

/// serde_json's message without its " at line L column C" suffix, with the position.
fn split_position(e: &serde_json::Error) -> (usize, usize, String) {
    let full = e.to_string();
    let suffix = format!(" at line {} column {}", e.line(), e.column());
    let message = full.strip_suffix(&suffix).unwrap_or(&full).to_string();
    (e.line(), e.column(), message)
}

/// A JSON syntax error as a typed error: an unexpected end of input means a truncated file.
fn syntax_error(e: serde_json::Error) -> PackingError {
    let (line, column, message) = split_position(&e);
    if e.is_eof() {
        PackingError::Truncated { line, column }
    } else {
        PackingError::Malformed {
            line,
            column,
            message,
        }
    }
}

/// A JSON formatter that puts each element of the outer `pretty_depth` levels of containers on its
/// own indented line and writes anything deeper on one line (`, ` and `: ` separators).
struct LineFormatter {
    depth: usize,
    pretty_depth: usize,
    has_value: bool,
}

impl LineFormatter {
    fn new(pretty_depth: usize) -> LineFormatter {
        LineFormatter {
            depth: 0,
            pretty_depth,
            has_value: false,
        }
    }

    fn pretty(&self) -> bool {
        self.depth <= self.pretty_depth
    }

    fn newline_indent<W: ?Sized + io::Write>(&self, w: &mut W, depth: usize) -> io::Result<()> {
        w.write_all(b"\n")?;
        for _ in 0..depth {
            w.write_all(b"  ")?;
        }
        Ok(())
    }

    fn begin<W: ?Sized + io::Write>(&mut self, w: &mut W, open: &[u8]) -> io::Result<()> {
        self.depth += 1;
        self.has_value = false;
        w.write_all(open)
    }

    fn end<W: ?Sized + io::Write>(&mut self, w: &mut W, close: &[u8]) -> io::Result<()> {
        let was_pretty = self.pretty();
        self.depth -= 1;
        if was_pretty && self.has_value {
            self.newline_indent(w, self.depth)?;
        }
        w.write_all(close)
    }

    fn element<W: ?Sized + io::Write>(&mut self, w: &mut W, first: bool) -> io::Result<()> {
        if self.pretty() {
            if !first {
                w.write_all(b",")?;
            }
            self.newline_indent(w, self.depth)
        } else if first {
            Ok(())
        } else {
            w.write_all(b", ")
        }
    }
}

impl serde_json::ser::Formatter for LineFormatter {
    fn begin_array<W: ?Sized + io::Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.begin(w, b"[")
    }
    fn end_array<W: ?Sized + io::Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.end(w, b"]")
    }
    fn begin_array_value<W: ?Sized + io::Write>(
        &mut self,
        w: &mut W,
        first: bool,
    ) -> io::Result<()> {
        self.element(w, first)
    }
    fn end_array_value<W: ?Sized + io::Write>(&mut self, _w: &mut W) -> io::Result<()> {
        self.has_value = true;
        Ok(())
    }
    fn begin_object<W: ?Sized + io::Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.begin(w, b"{")
    }
    fn end_object<W: ?Sized + io::Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.end(w, b"}")
    }
    fn begin_object_key<W: ?Sized + io::Write>(
        &mut self,
        w: &mut W,
        first: bool,
    ) -> io::Result<()> {
        self.element(w, first)
    }
    fn begin_object_value<W: ?Sized + io::Write>(&mut self, w: &mut W) -> io::Result<()> {
        w.write_all(b": ")
    }
    fn end_object_value<W: ?Sized + io::Write>(&mut self, _w: &mut W) -> io::Result<()> {
        self.has_value = true;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two() -> Packing {
        let shape = Shape::new(1.5, [0.8, 1.0, 1.25]).unwrap();
        let poses = [
            Pose::from_wxyz([0.5, 1.0, 1.5], [1.0, 0.0, 0.0, 0.0]).unwrap(),
            Pose::from_wxyz([2.0, 2.5, 3.0], [0.5, 0.5, 0.5, 0.5]).unwrap(),
        ];
        let protocol = ProtocolRecord::new("protocol1")
            .with("delta_phi", 1e-3)
            .with("u_tol", 1e-10);
        Packing::new(&shape, 3.5, 7, protocol, &poses)
    }

    /// The exact text of a small file: pins the layout and the field order of format 1.
    #[test]
    fn file_layout_is_pinned() {
        let mut p = two();
        p.engine_version = "0.1.0".into();
        let expected = r#"{
  "format_version": 1,
  "engine_version": "0.1.0",
  "shape": {
    "p": 1.5,
    "axes": [0.8, 1.0, 1.25]
  },
  "n": 2,
  "box_length": 3.5,
  "seed": 7,
  "protocol": {
    "name": "protocol1",
    "params": {"delta_phi": 0.001, "u_tol": 1e-10}
  },
  "particles": [
    {"center": [0.5, 1.0, 1.5], "quat_wxyz": [1.0, 0.0, 0.0, 0.0]},
    {"center": [2.0, 2.5, 3.0], "quat_wxyz": [0.5, 0.5, 0.5, 0.5]}
  ],
  "summary": null,
  "checksum": "blake3:302279716216bb21533135474c69ee4aad4f81d7db2fd1d99cbbaeb8c538bd7d"
}
"#;
        assert_eq!(p.to_json().unwrap(), expected);
        assert_eq!(Packing::from_json(expected).unwrap(), p);
        // A file written before checksums reads the same.
        let old = expected.replace(
            ",\n  \"checksum\": \"blake3:302279716216bb21533135474c69ee4aad4f81d7db2fd1d99cbbaeb8c538bd7d\"",
            "",
        );
        assert!(!old.contains("checksum"));
        assert_eq!(Packing::from_json(&old).unwrap(), p);
    }

    #[test]
    fn summary_extra_fields_round_trip() {
        let mut extra = Map::new();
        extra.insert("s2".into(), 0.04.into());
        let p = two().with_summary(Summary {
            phi: 0.64,
            z: 6.0,
            n_contacts: 1198,
            n_rattlers: 7,
            u_per_particle: 1.2e-10,
            pressure: 3e-5,
            confirmed: true,
            wall_s: 12.5,
            energy_evaluations: 40000,
            extra,
        });
        let text = p.to_json().unwrap();
        assert!(text.contains(r#""s2": 0.04"#), "{text}");
        assert_eq!(Packing::from_json(&text).unwrap(), p);
    }

    /// Shortest round-trip decimals must parse back to the same bits, or a packing read from a
    /// file differs from the one written in the last bit (and so do cache payloads).
    #[test]
    fn serde_json_parses_floats_exactly() {
        for s in [
            "-0.23351460368845162",
            "1.8067115276478902",
            "0.22134371556512014",
            "0.9531859406533109",
            "2.2250738585072014e-308",
        ] {
            let exact: f64 = s.parse().unwrap();
            let parsed: f64 = serde_json::from_str(s).unwrap();
            assert_eq!(
                parsed.to_bits(),
                exact.to_bits(),
                "serde_json parsed {s} as {parsed:?}: enable serde_json's `float_roundtrip` \
                 feature in Cargo.toml"
            );
        }
    }

    #[test]
    fn wrap_stays_in_box() {
        assert_eq!(wrap(-1e-17, 2.0), 0.0);
        assert_eq!(wrap(2.0, 2.0), 0.0);
        assert_eq!(wrap(-0.5, 2.0), 1.5);
        assert_eq!(wrap(5.25, 2.0), 1.25);
        assert_eq!(wrap(1.0, 2.0), 1.0);
    }
}
