//! One packing from a request: the initial state, Protocol 1, and the packing file with its
//! summary. `pipeline::cached` runs requests through the content-addressed cache, so that
//! finished packings are never recomputed and an interrupted batch resumes where it stopped.

use super::compress::{jam, Progress, Protocol1Params, ProtocolError};
use super::init::{random_dilute, InitError};
use crate::geometry::{Pose, Shape, ShapeSpec};
use crate::io::{Packing, ProtocolRecord, Summary};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// Everything that determines a packing (and its cache key).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PackRequest {
    pub shape: ShapeSpec,
    pub n: usize,
    pub seed: u64,
    pub params: Protocol1Params,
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
}

/// Runs the request: Protocol 1 from a random dilute state, returning the packing with summary.
pub fn pack(req: &PackRequest, progress: impl FnMut(&Progress)) -> Result<Packing, PackError> {
    let t0 = std::time::Instant::now();
    let shape = Shape::try_from(req.shape)?;
    let start = random_dilute(&shape, req.n, req.params.phi_init, req.seed)?;
    let j = jam(start, &req.params, progress)?;
    let poses: Vec<Pose> = j
        .system
        .centers
        .iter()
        .zip(&j.system.orient)
        .map(|(c, q)| Pose::new(*c, *q))
        .collect();
    let params = serde_json::to_value(req.params).expect("parameters serialise");
    let mut record = ProtocolRecord::new("protocol1");
    if let Value::Object(m) = params {
        record.params = m;
    }
    let mut extra = Map::new();
    extra.insert("n_contacts_iso".into(), j.network.n_contacts_iso.into());
    extra.insert("n_contacts_all".into(), j.network.n_contacts_all.into());
    extra.insert("force_balance".into(), j.force_balance.into());
    extra.insert("compression_steps".into(), j.steps.into());
    extra.insert("confirm_evaluations".into(), j.confirm_evaluations.into());
    extra.insert("rejected_hypostatic".into(), j.rejected_hypostatic.into());
    extra.insert("branch_restarts".into(), j.branch_restarts.into());
    extra.insert("fast_retreats".into(), j.fast_retreats.into());
    extra.insert("unresolved_onset".into(), j.unresolved_onset.into());
    extra.insert(
        "contact_fallbacks".into(),
        j.system.counters.fallbacks.into(),
    );
    extra.insert(
        "preconditioner_builds".into(),
        j.system.counters.preconditioner_builds.into(),
    );
    extra.insert(
        "preconditioner_failures".into(),
        j.system.counters.preconditioner_failures.into(),
    );
    if let Some(a) = &j.at_u_tol {
        extra.insert(
            "at_u_tol".into(),
            serde_json::to_value(a).expect("record serialises"),
        );
    }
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
