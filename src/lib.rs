//! superjam: jammed packings of frictionless 3D superellipsoids.
//!
//! Module map (dependencies run down the list, never up):
//! - [`geometry`]: one superellipsoid — shape descriptors (V, S, 𝒜, β, d_f), implicit and support
//!   functions, pose, curvature, order parameters of orientations.
//! - [`contact`]: a posed pair — the contact scale factor η, tangency point and normal, with a
//!   certificate of convergence.
//! - [`energy`]: the pair energy U = (1 − η²)²/2 with its exact force and torque; the periodic
//!   system's energy, gradient and contact network.
//! - [`minimize`]: generic L-BFGS and FIRE over a manifold objective.
//! - [`protocol`]: initial states, Protocol 1 (compression to jamming onset), the hard-particle
//!   Monte Carlo and the thermalised start of Protocol 2, one packing from a request.
//! - [`analysis`]: the dynamical matrix, quartic modes (two counts), order parameters and contact
//!   curvature of a packing.
//! - [`io`]: the versioned packing file, exporters (OVITO XYZ, GSD, LAMMPS), the cache, and
//!   the atomic file writes and CSV tables every writer uses.
//! - [`render`]: pictures of packings, the exact surfaces ray cast.
//! - [`pipeline`]: the paper's figures as stages, and the studies built on the engine.
//! - [`plot`]: the shared plotting style (bundled font, PNG and SVG).
//! - [`cli`]: the `superjam` command line.
//!
//! Features: `app` (default) adds [`cli`], [`pipeline`], [`plot`] and [`render`] with their
//! dependencies (clap, plotters, indicatif, image); without it the crate is the engine alone.
//!
//! Conventions follow `docs/physics.md`: n points from j toward i, r_ij = r_i − r_j, quaternions
//! are Hamilton, active body → lab, stored as `quat_wxyz`.

pub mod analysis;
#[cfg(feature = "app")]
pub mod cli;
pub mod contact;
pub mod energy;
pub mod geometry;
pub mod io;
pub mod minimize;
#[cfg(feature = "app")]
pub mod pipeline;
#[cfg(feature = "app")]
pub mod plot;
pub mod protocol;
#[cfg(feature = "app")]
pub mod render;

/// Version of the numerical engine, part of every cache key: the crate version and a
/// fingerprint of the numerical sources and dependency versions (see `build.rs`), so that any
/// change that can alter a computed number invalidates cached results.
pub const ENGINE_VERSION: &str =
    concat!(env!("CARGO_PKG_VERSION"), "+", env!("SUPERJAM_ENGINE_HASH"));
