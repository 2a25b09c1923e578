//! Protocol 2's start (section 2.2): a hard-particle configuration at the intermediate packing
//! fraction φ_i, thermalised by N_s sweeps of Monte Carlo ([`super::mc`]), which then goes to
//! Protocol 1's compression in place of the random dilute state.
//!
//! Getting to φ_i: Protocol 1's random dilute start is compressed with the soft potential to
//! 0.9 φ_i (each step minimised, the last overlaps removed exactly by a tiny affine
//! expansion), and from there by the Monte Carlo itself ([`HardMc::compress_to`]): sweeps
//! alternate with affine compressions that halve the closest pair's gap, so the state reaching
//! φ_i has relaxed as a fluid, with step sizes that fit it. The soft compression alone, all
//! the way to φ_i, leaves near-contacts everywhere, so the steps tuned there come out far too
//! small; the Monte Carlo compression alone is limited by the closest of N²/2 pairs (the
//! measurements: docs/decisions/0001). Above the shape's jamming density either stage stops
//! with an error.
//!
//! The chain's checkpoints go to the content-addressed cache under the chain's identity and
//! sweep count ([`chain_key`]): a request for more sweeps of the same chain continues from the
//! longest cached prefix (the chain is a pure function of its identity), and an interrupted
//! chain from its last checkpoint.

use super::compress::set_phi;
use super::init::{random_dilute, InitError};
use super::mc::{HardMc, McError, McParams, McState};
use super::params::JamParams;
use super::relax::{relax, ProtocolError};
use crate::energy::System;
use crate::geometry::{PeriodicBox, Shape, ShapeSpec};
use crate::io::{Cache, CacheError, CacheKey};
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Protocol 2's settings beyond Protocol 1's.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ThermalParams {
    /// Packing fraction φ_i of the thermalised state.
    pub phi_i: f64,
    /// Monte Carlo sweeps N_s (tuning included).
    pub sweeps: u64,
    pub mc: McParams,
}

/// Sweeps between two checkpoints of a chain in the cache.
pub const CHECKPOINT_SWEEPS: u64 = 1000;

/// Why no thermalised start could be made.
#[derive(Debug, thiserror::Error)]
pub enum ThermalError {
    #[error("φ_i = {0} must be in (0, 1)")]
    BadPhi(f64),
    #[error("the soft compression jammed at φ = {phi:.6}, short of φ_i: φ_i is at or above jamming onset for this shape (choose φ_i below the shape's Protocol 1 φ_J)")]
    Jammed { phi: f64 },
    #[error(transparent)]
    Init(#[from] InitError),
    #[error(transparent)]
    Protocol(#[from] ProtocolError),
    #[error(transparent)]
    Mc(#[from] McError),
    #[error(transparent)]
    Cache(#[from] CacheError),
}

/// Everything that determines a chain, but its length.
#[derive(Clone, Debug, PartialEq, Serialize)]
struct ChainId<'a> {
    shape: ShapeSpec,
    n: usize,
    seed: u64,
    phi_i: f64,
    mc: &'a McParams,
    /// The soft compression's settings.
    protocol1: &'a JamParams,
}

/// The cache key of the chain's checkpoint after `sweeps` sweeps.
pub fn chain_key(
    shape: &Shape,
    n: usize,
    seed: u64,
    params: &JamParams,
    thermal: &ThermalParams,
    sweeps: u64,
) -> Result<CacheKey, CacheError> {
    CacheKey::new(
        "mc-chain",
        &(chain_id(shape, n, seed, params, thermal), sweeps),
    )
}

/// The cache key of the chain's index: the sweep counts it has checkpoints at. A hint to find
/// the longest prefix (a lost update costs a recomputation, never a wrong state: the
/// checkpoints themselves are content-addressed).
fn index_key(
    shape: &Shape,
    n: usize,
    seed: u64,
    params: &JamParams,
    thermal: &ThermalParams,
) -> Result<CacheKey, CacheError> {
    CacheKey::new("mc-chain-index", &chain_id(shape, n, seed, params, thermal))
}

fn chain_id<'a>(
    shape: &Shape,
    n: usize,
    seed: u64,
    params: &'a JamParams,
    thermal: &'a ThermalParams,
) -> ChainId<'a> {
    ChainId {
        shape: shape.spec(),
        n,
        seed,
        phi_i: thermal.phi_i,
        mc: &thermal.mc,
        protocol1: params,
    }
}

/// Sweeps the compression to φ_i may take before it is given up.
pub const MAX_COMPRESSION_SWEEPS: u64 = 200_000;

/// Fraction of φ_i reached by the soft compression; the Monte Carlo compresses the rest.
pub const SOFT_FRACTION: f64 = 0.9;

/// A hard-particle chain at exactly `phi_i`, before its first sweep (module docs): Protocol 1's
/// random dilute start, compressed with the soft potential to [`SOFT_FRACTION`] φ_i, then by
/// Monte Carlo ([`HardMc::compress_to`]) to φ_i. A φ_i below Protocol 1's initial φ is a
/// random start there.
pub fn start_at(
    shape: &Shape,
    n: usize,
    phi_i: f64,
    seed: u64,
    params: &JamParams,
    mc: McParams,
) -> Result<HardMc, ThermalError> {
    if !(phi_i > 0.0 && phi_i < 1.0) {
        return Err(ThermalError::BadPhi(phi_i));
    }
    let system = if phi_i <= params.compression.phi_init {
        random_dilute(shape, n, phi_i, seed)?
    } else {
        soft_start(
            shape,
            n,
            (SOFT_FRACTION * phi_i).max(params.compression.phi_init),
            seed,
            params,
        )?
    };
    let mut chain = HardMc::new(
        *shape,
        system.pbc.length(),
        &system.centers,
        &system.orientations,
        seed,
        mc,
    )?;
    let length = (n as f64 * shape.volume() / phi_i).cbrt();
    if length < chain.box_length() {
        chain.compress_to(length, MAX_COMPRESSION_SWEEPS)?;
    }
    Ok(chain)
}

/// Overlap left after the soft start's expansion: every pair ends with η ≥ 1 + this.
const EXPANSION_MARGIN: f64 = 1e-9;

/// An overlap-free configuration at exactly `phi`: Protocol 1's dilute start compressed with
/// the soft potential in its fast steps to φ(1 + 1e-3), each step minimised to U/N < U_tol,
/// then expanded affinely to φ. Scaling the centres by s scales every pair's η by s (η scales
/// the particles about their own centres), so the expansion removes the residual overlaps
/// (1 − η ≲ 1e-4) exactly when s η_min ≥ 1 + margin.
fn soft_start(
    shape: &Shape,
    n: usize,
    phi: f64,
    seed: u64,
    params: &JamParams,
) -> Result<System, ThermalError> {
    let mut system = random_dilute(shape, n, params.compression.phi_init, seed)?;
    let target = phi * (1.0 + 1e-3);
    let mut at = system.phi();
    loop {
        let r = relax(&mut system, &params.minimisers, &params.criterion, None)?;
        if r.jammed {
            return Err(ThermalError::Jammed { phi: system.phi() });
        }
        if at >= target {
            break;
        }
        at = (at + params.compression.fast_delta_phi).min(target);
        set_phi(&mut system, at);
    }
    let contacts = system.contacts().map_err(ProtocolError::from)?;
    let eta_min = contacts.iter().map(|c| c.eta).fold(1.0, f64::min);
    if (target / phi).cbrt() * eta_min < 1.0 + EXPANSION_MARGIN {
        return Err(ThermalError::Jammed { phi: system.phi() });
    }
    set_phi(&mut system, phi);
    system.wrap_centers();
    Ok(system)
}

/// The thermalised chain after `thermal.sweeps` sweeps: from the cache's longest prefix of the
/// same chain if there is one (`cache`), else from a new overlap-free start. Checkpoints every
/// [`CHECKPOINT_SWEEPS`] and at the end. `each` is called after every sweep (progress).
pub fn thermalise(
    shape: &Shape,
    n: usize,
    seed: u64,
    params: &JamParams,
    thermal: &ThermalParams,
    cache: Option<&Cache>,
    mut each: impl FnMut(&HardMc),
) -> Result<Thermalised, ThermalError> {
    let key = |s: u64| chain_key(shape, n, seed, params, thermal, s);
    let index = index_key(shape, n, seed, params, thermal)?;
    let mut stored: Vec<u64> = match cache {
        Some(c) => c.get(&index)?.unwrap_or_default(),
        None => vec![],
    };
    // store a checkpoint and note it in the index
    let save = |c: &Cache, state: &McState, stored: &mut Vec<u64>| -> Result<(), CacheError> {
        c.put(&key(state.sweeps)?, state)?;
        if let Err(k) = stored.binary_search(&state.sweeps) {
            stored.insert(k, state.sweeps);
            c.put(&index, stored)?;
        }
        Ok(())
    };
    let mut resumed = None;
    if let Some(c) = cache {
        // the longest indexed prefix, then the regular checkpoints below the target
        let indexed = stored
            .iter()
            .rev()
            .copied()
            .filter(|&s| s <= thermal.sweeps);
        let below = (0..=thermal.sweeps / CHECKPOINT_SWEEPS)
            .rev()
            .map(|k| k * CHECKPOINT_SWEEPS);
        for s in indexed.chain(below) {
            if let Some(state) = c.get::<McState>(&key(s)?)? {
                resumed = Some(state);
                break;
            }
        }
    }
    let mut mc = match &resumed {
        Some(state) => HardMc::resume(state, thermal.mc)?,
        None => {
            let mc = start_at(shape, n, thermal.phi_i, seed, params, thermal.mc)?;
            if let Some(c) = cache {
                save(c, &mc.state(), &mut stored)?;
            }
            mc
        }
    };
    let resumed_from = resumed.map(|s| s.sweeps);
    let mut failure = None;
    mc.run_to(thermal.sweeps, |m| {
        each(m);
        let s = m.sweeps();
        if let Some(c) = cache {
            if failure.is_none() && (s.is_multiple_of(CHECKPOINT_SWEEPS) || s == thermal.sweeps) {
                if let Err(e) = save(c, &m.state(), &mut stored) {
                    failure = Some(e);
                }
            }
        }
    });
    if let Some(e) = failure {
        return Err(e.into());
    }
    let (overlaps, unsettled) = mc.overlaps_from_scratch();
    if overlaps > 0 {
        // never expected: every accepted move was certified
        return Err(McError::Overlapping {
            overlaps,
            unsettled,
        }
        .into());
    }
    Ok(Thermalised { mc, resumed_from })
}

/// A thermalised chain and where it started from.
#[derive(Clone, Debug)]
pub struct Thermalised {
    pub mc: HardMc,
    /// The sweep count of the cached checkpoint it continued from (`None`: a new chain).
    pub resumed_from: Option<u64>,
}

impl Thermalised {
    /// The chain's configuration as a soft-potential system, Protocol 1's input.
    pub fn system(&self) -> System {
        let centers: Vec<Vector3<f64>> = self.mc.poses().iter().map(|p| p.center).collect();
        let orient: Vec<UnitQuaternion<f64>> =
            self.mc.poses().iter().map(|p| p.orientation).collect();
        let pbc = PeriodicBox::new(self.mc.box_length()).expect("the chain's box is valid");
        System::new(*self.mc.shape(), pbc, centers, orient)
    }
}
