//! Packing-generation protocols: they drive the generic minimisers on the system energy.
//! `init`: the random dilute initial state; `compress`: Protocol 1 (athermal quasistatic
//! compression to jamming onset); `search`: narrowing the bracket around onset.

pub mod compress;
pub mod init;
pub mod objective;
pub mod run;
pub mod search;
