//! superjam: jammed packings of frictionless 3D superellipsoids.
//!
//! Module map (dependencies run down the list, never up):
//! - [`geometry`]: one superellipsoid — shape descriptors (V, S, 𝒜, β, d_f), implicit and support
//!   functions, pose, curvature.
//! - [`contact`]: a posed pair — the contact scale factor η, tangency point and normal, with a
//!   certificate of convergence.
//! - [`energy`]: the pair energy U = (1 − η²)²/2 with its exact force and torque.
//! - [`analysis`]: after `protocol` — the dynamical matrix, quartic modes (two counts), order
//!   parameters and contact curvature of a packing.
//! - [`pipeline`]: studies built on the engine (the contact-solver stability and speed charts).
//! - [`plot`]: the shared plotting style (bundled font, PNG and SVG).
//! - [`render`]: pictures of packings, the exact surfaces ray cast.
//! - [`cli`]: the `superjam` command line.
//! - [`io_util`]: atomic file writes and CSV tables.
//!
//! Conventions follow `physics.md`: n points from j toward i, r_ij = r_i − r_j, quaternions are
//! Hamilton, active body → lab, stored as `quat_wxyz`.

pub mod analysis;
pub mod cli;
pub mod contact;
pub mod energy;
pub mod geometry;
pub mod io;
pub mod io_util;
pub mod minimize;
pub mod pipeline;
pub mod plot;
pub mod protocol;
pub mod render;

/// Version of the numerical engine, part of every cache key: the crate version and a
/// fingerprint of the numerical sources and dependency versions (see `build.rs`), so that any
/// change that can alter a computed number invalidates cached results.
pub const ENGINE_VERSION: &str =
    concat!(env!("CARGO_PKG_VERSION"), "+", env!("SUPERJAM_ENGINE_HASH"));
