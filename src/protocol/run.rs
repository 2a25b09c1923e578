//! One packing from a request: the initial state (random and dilute, or Protocol 2's
//! thermalised state at φ_i), Protocol 1's compression, and the packing file with its summary. `pipeline::packing_cache` runs requests through the content-addressed cache, so that
//! finished packings are never recomputed and an interrupted batch resumes where it stopped.

use super::compress::{jam, Jammed, Progress};
use super::init::{random_dilute, InitError};
use super::params::JamParams;
use super::relax::ProtocolError;
use super::thermal::{thermalise, ThermalError, ThermalParams};
use crate::energy::System;
use crate::geometry::order::global_order;
use crate::geometry::{Pose, Shape, ShapeSpec};
use crate::io::{Cache, Packing, ProtocolRecord, Summary};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// Everything that determines a packing (and its cache key).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PackRequest {
    pub shape: ShapeSpec,
    pub n: usize,
    pub seed: u64,
    pub params: JamParams,
    /// Protocol 2: start from a thermalised state at φ_i instead of the random dilute one.
    /// Absent for Protocol 1 (whose requests, and so cache keys, keep their form).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thermal: Option<ThermalParams>,
}

impl PackRequest {
    /// The protocol's name, as packing files record it.
    pub fn protocol_name(&self) -> &'static str {
        if self.thermal.is_some() {
            "protocol2"
        } else {
            "protocol1"
        }
    }
}

/// Why a packing could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PackError {
    #[error(transparent)]
    Shape(#[from] crate::geometry::ShapeError),
    #[error(transparent)]
    Init(#[from] InitError),
    #[error(transparent)]
    Protocol(#[from] ProtocolError),
    #[error(transparent)]
    Thermal(#[from] ThermalError),
}

/// Runs the request without a cache ([`pack_in`]).
pub fn pack(req: &PackRequest, progress: impl FnMut(&Progress)) -> Result<Packing, PackError> {
    pack_in(req, None, progress)
}

/// Runs the request: its start (`start`), then the compression to jamming; returns the
/// packing with its summary. Protocol 2's chain checkpoints go to `cache` when one is given.
pub fn pack_in(
    req: &PackRequest,
    cache: Option<&Cache>,
    progress: impl FnMut(&Progress),
) -> Result<Packing, PackError> {
    let t0 = std::time::Instant::now();
    let shape = Shape::try_from(req.shape)?;
    let (start, mut extra) = start(req, &shape, cache)?;
    let j = jam(start, &req.params, progress)?;
    let poses: Vec<Pose> = j
        .system
        .centers
        .iter()
        .zip(&j.system.orientations)
        .map(|(c, q)| Pose::new(*c, *q))
        .collect();
    let params = serde_json::to_value(req.params).expect("parameters serialise");
    let mut record = ProtocolRecord::new(req.protocol_name());
    if let Value::Object(m) = params {
        record.params = m;
    }
    if let Some(thermal) = &req.thermal {
        record = record
            .with("phi_i", thermal.phi_i)
            .with("mc_sweeps", thermal.sweeps)
            .with(
                "mc",
                serde_json::to_value(thermal.mc).expect("parameters serialise"),
            );
        let (s2, c4) = global_order(&shape, &j.system.orientations);
        extra.insert("s2".into(), s2.into());
        extra.insert("c4".into(), c4.into());
    }
    record_run(&j, &mut extra);
    let summary = Summary {
        phi: j.phi,
        z: j.network.z,
        n_contacts: j.network.n_contacts,
        n_rattlers: j.network.n_rattlers,
        u_per_particle: j.u_per_particle,
        pressure: j.pressure,
        confirmed: j.confirmed,
        wall_s: t0.elapsed().as_secs_f64(),
        energy_evaluations: j.energy_evaluations as usize,
        extra,
    };
    Ok(Packing::new(&shape, j.system.pbc.length(), req.seed, record, &poses).with_summary(summary))
}

/// The start of the compression: Protocol 1's random dilute state, or Protocol 2's state
/// thermalised at φ_i, with what the summary records of it (the chain's order and acceptances).
fn start(
    req: &PackRequest,
    shape: &Shape,
    cache: Option<&Cache>,
) -> Result<(System, Map<String, Value>), PackError> {
    let mut extra = Map::new();
    let Some(thermal) = &req.thermal else {
        let s = random_dilute(shape, req.n, req.params.compression.phi_init, req.seed)?;
        return Ok((s, extra));
    };
    let t = thermalise(shape, req.n, req.seed, &req.params, thermal, cache, |_| {})?;
    let system = t.system();
    let (s2, c4) = global_order(shape, &system.orientations);
    extra.insert("s2_thermal".into(), s2.into());
    extra.insert("c4_thermal".into(), c4.into());
    let st = t.mc.stats();
    // acceptances of the production chain (none when every sweep was a tuning one)
    for (key, acc, trials) in [
        (
            "mc_acceptance_translation",
            st.translation_accepted,
            st.translation_trials,
        ),
        (
            "mc_acceptance_rotation",
            st.rotation_accepted,
            st.rotation_trials,
        ),
    ] {
        if trials > 0 {
            extra.insert(key.into(), (acc as f64 / trials as f64).into());
        }
    }
    extra.insert("mc_unsettled_pairs".into(), st.unsettled_pairs.into());
    if let Some((z, _)) = t.mc.compressibility() {
        extra.insert("mc_compressibility".into(), z.into());
    }
    Ok((system, extra))
}

/// The compression's counts and events, as the summary records them.
fn record_run(j: &Jammed, extra: &mut Map<String, Value>) {
    extra.insert("n_contacts_iso".into(), j.network.n_contacts_iso.into());
    extra.insert("n_contacts_all".into(), j.network.n_contacts_all.into());
    extra.insert("force_balance".into(), j.force_balance.into());
    extra.insert("compression_steps".into(), j.steps.into());
    extra.insert("confirm_evaluations".into(), j.confirm_evaluations.into());
    extra.insert("rejected_hypostatic".into(), j.rejected_hypostatic.into());
    extra.insert("branch_restarts".into(), j.branch_restarts.into());
    extra.insert("fast_retreats".into(), j.fast_retreats.into());
    extra.insert("unresolved_onset".into(), j.unresolved_onset.into());
    extra.insert("decided_by".into(), j.decided_by.label().into());
    extra.insert("cusp_verdicts".into(), j.cusp_verdicts.into());
    let c = &j.system.counters;
    extra.insert("contact_fallbacks".into(), c.fallbacks.into());
    extra.insert(
        "preconditioner_builds".into(),
        c.preconditioner_builds.into(),
    );
    extra.insert(
        "preconditioner_failures".into(),
        c.preconditioner_failures.into(),
    );
    if let Some(a) = &j.at_u_tol {
        extra.insert(
            "at_u_tol".into(),
            serde_json::to_value(a).expect("record serialises"),
        );
    }
}
