//! Files: the versioned packing file, exporters for OVITO, GSD and LAMMPS, the content-addressed
//! cache.
//!
//! - [`packing`]: [`Packing`], one packing as a versioned, validated JSON file.
//! - [`export`]: a packing as OVITO extended XYZ (superquadrics) or a LAMMPS data file
//!   (`atom_style ellipsoid`).
//! - [`gsd`]: a packing as a one-frame GSD file (HOOMD schema, float32, shapes in
//!   `particles/type_shapes`).
//! - [`cache`]: [`Cache`], results stored by a blake3 hash of their inputs and the engine
//!   version, with checksummed entries (a corrupt entry is quarantined and recomputed).
//! - [`files`]: the one atomic file write, and CSV tables.

pub mod cache;
pub mod export;
pub mod files;
pub mod gsd;
pub mod packing;

pub use cache::{canonical_json, Cache, CacheError, CacheKey, Corruption, Lookup, MergeStats};
pub use export::{
    lammps_data, ovito_xyz, write_lammps_data, write_ovito_xyz, ExportWarning, OVITO_COLUMNS,
};
pub use gsd::{gsd_bytes, write_gsd};
pub use packing::{Packing, PackingError, Particle, ProtocolRecord, Summary, FORMAT_VERSION};
