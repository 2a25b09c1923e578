//! Packing-generation protocols: they drive the generic minimisers on the system energy.
//!
//! - `params`: the settings of the compression to jamming, grouped by phase;
//! - `relax`: one minimisation to a verdict (unjammed, jammed or unresolved);
//! - `compress`: Protocol 1, the compression to jamming onset as phases;
//! - `policy`: the small decisions those phases take; `search`: narrowing the bracket around onset;
//! - `objective`: the system energy as a minimiser objective, with its stop tests;
//! - `init`: the random dilute start; `mc`: hard-particle Monte Carlo; `thermal`: Protocol 2's
//!   thermalised start at φ_i; `run`: one packing from a request, either start then the compression.

pub mod compress;
pub mod init;
pub mod mc;
pub mod objective;
pub mod params;
pub mod policy;
pub mod relax;
pub mod run;
pub mod search;
pub mod thermal;
