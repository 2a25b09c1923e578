//! Packing-generation protocols: they drive the generic minimisers on the system energy.
//! `init`: the random dilute initial state; `compress`: Protocol 1 (athermal quasistatic
//! compression to jamming onset); `search`: narrowing the bracket around onset; `mc`: hard-particle
//! Monte Carlo; `thermal`: Protocol 2's thermalised start at φ_i.

pub mod compress;
pub mod init;
pub mod mc;
pub mod objective;
pub mod run;
pub mod search;
pub mod thermal;
