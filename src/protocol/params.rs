//! The settings of the compression to jamming ([`JamParams`]: Protocol 1, and Protocol 2 after
//! its start), grouped by what uses them. The paper's settings are the defaults, and
//! [`JamParams::for_shape`] is the one source of the per-shape ones, which the CLI and every
//! pipeline stage read. Why each setting exists is in `docs/protocol.md`.
//!
//! The groups are flattened in serde, so packing files and cache requests keep one flat object
//! of named fields; a field added later carries `#[serde(default)]` with the value the older
//! files were computed with, so that they still read.

use super::objective::BalanceTest;
use super::search::SearchMethod;
use crate::energy::GaussNewtonParams;
use crate::geometry::Shape;
use crate::minimize::{Algorithm, FireParams, LbfgsParams};
use serde::{Deserialize, Serialize};

/// Everything the compression to jamming takes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JamParams {
    #[serde(flatten)]
    pub compression: Compression,
    #[serde(flatten)]
    pub criterion: Criterion,
    #[serde(flatten)]
    pub onset: Onset,
    #[serde(flatten)]
    pub minimisers: Minimisers,
}

/// The compression phases before onset is bracketed (the fast phase and the walk).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Compression {
    /// Packing fraction of the initial dilute state. Default 0.1.
    pub phi_init: f64,
    /// Compression step Δφ of the walk to onset. Default 1e-3 (paper).
    pub delta_phi: f64,
    /// Step of the fast phase, until the first jammed state; equal to `delta_phi` to skip that
    /// phase. Default 1e-2.
    pub fast_delta_phi: f64,
    /// The fast phase's early verdict on a step past onset, or `None` to wait for force
    /// balance Δ there too. Default on ([`BalanceTest::overshoot`]).
    #[serde(default)]
    pub overshoot: Option<BalanceTest>,
    /// Each step of the walk starts from the extrapolation of the two packings before it
    /// instead of an affine rescaling of the last. Default false; [`JamParams::for_shape`]
    /// turns it on where [`walk_predictor_pays`].
    #[serde(default)]
    pub walk_predictor: bool,
    /// Largest number of minimisations (compression and search steps). Default 2000.
    pub max_steps: usize,
}

/// The jammed criterion of section 2.2: U/N > U_tol with ⟨|Σ_j f_ij|⟩/⟨|f_ij|⟩ < Δ.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Criterion {
    /// Energy tolerance per particle U_tol (units of ε). Default 1e-10 (paper).
    pub u_tol: f64,
    /// Force-balance threshold Δ. Default 1e-4 (paper).
    pub force_balance_tol: f64,
    /// A minimisation stops at the first point its minimiser accepts where the criterion holds,
    /// instead of at the gradient tolerance that bounds it. Not for spheres. Default true.
    #[serde(default)]
    pub stop_at_balance: bool,
    /// A minimisation that meets neither U_tol nor Δ in all its rounds is judged by the
    /// cusp-limited verdict (`policy::cusp_limited`: aligned faces of p > 1, whose torque
    /// balance double precision cannot reach) instead of failing. Default true; files written
    /// before it existed read as false, which was their behaviour.
    #[serde(default)]
    pub cusp_limited: bool,
}

/// The search for onset once it is bracketed, and the descent beyond the paper's packing.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Onset {
    /// How the bracket is narrowed. Default: the safeguarded secant.
    #[serde(default)]
    pub search: SearchMethod,
    /// Energy per particle of the reported sphere onset packing: the search goes on from the
    /// U_tol packing to a jammed one with `onset_u_tol` < U/N < 2 `onset_u_tol`, or to the
    /// first certified isostatic one. Default 1e-16; equal to U_tol to stop at the paper's.
    pub onset_u_tol: f64,
    /// Descend to `onset_u_tol` for every shape, not only spheres. Default false.
    #[serde(default)]
    pub onset_all_shapes: bool,
}

/// The minimisers and their limits.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Minimisers {
    /// Main minimiser. Default L-BFGS (paper) with [`PROTOCOL_LBFGS_MEMORY`] pairs.
    pub minimizer: Algorithm,
    /// Takes over when the main one stalls, and confirms the final minimum. Default FIRE.
    pub confirm: Algorithm,
    /// L-BFGS's initial inverse Hessian: the Gauss–Newton Hessian of the current contacts, or
    /// `None` for the plain γI. Default on. Never used for spheres.
    #[serde(default)]
    pub preconditioner: Option<GaussNewtonParams>,
    /// Iterations per minimisation round ([`MINIMISATION_ROUNDS`] rounds at most). Default
    /// 20 000.
    pub max_iterations: usize,
    /// Relative energy drop under the confirming minimiser above which the final minimum is not
    /// confirmed. Default 1e-3.
    pub confirm_tol: f64,
}

/// Rounds of minimisation (each up to `max_iterations`) before a state that is neither
/// unjammed nor balanced is reported as unresolved.
pub const MINIMISATION_ROUNDS: usize = 8;

/// L-BFGS pairs kept by the protocol's minimiser: near onset the Hessian's spectrum spans many
/// decades and a longer memory than the generic 10 resolves more of it (docs/protocol.md).
pub const PROTOCOL_LBFGS_MEMORY: usize = 30;

/// L-BFGS pairs for spheres, whose closed-form evaluation is cheap next to the two-loop
/// recursion (docs/protocol.md).
pub const SPHERE_LBFGS_MEMORY: usize = 20;

impl Default for Compression {
    fn default() -> Self {
        Compression {
            phi_init: 0.1,
            delta_phi: 1e-3,
            fast_delta_phi: 1e-2,
            overshoot: Some(BalanceTest::overshoot()),
            walk_predictor: false,
            max_steps: 2000,
        }
    }
}

impl Default for Criterion {
    fn default() -> Self {
        Criterion {
            u_tol: 1e-10,
            force_balance_tol: 1e-4,
            stop_at_balance: true,
            cusp_limited: true,
        }
    }
}

impl Default for Onset {
    fn default() -> Self {
        Onset {
            search: SearchMethod::default(),
            onset_u_tol: 1e-16,
            onset_all_shapes: false,
        }
    }
}

impl Default for Minimisers {
    fn default() -> Self {
        Minimisers {
            minimizer: Algorithm::Lbfgs(protocol_lbfgs(PROTOCOL_LBFGS_MEMORY)),
            confirm: Algorithm::Fire(FireParams::default()),
            preconditioner: Some(GaussNewtonParams::default()),
            max_iterations: 20_000,
            confirm_tol: 1e-3,
        }
    }
}

impl JamParams {
    /// The defaults for `shape`: the L-BFGS memory of [`protocol_lbfgs_memory`] in both
    /// minimiser slots and the walk's predictor where it pays ([`walk_predictor_pays`]).
    pub fn for_shape(shape: &Shape) -> JamParams {
        let memory = protocol_lbfgs_memory(shape);
        let d = JamParams::default();
        let with_memory = |m: Algorithm| match m {
            Algorithm::Lbfgs(l) => Algorithm::Lbfgs(LbfgsParams { memory, ..l }),
            other => other,
        };
        JamParams {
            compression: Compression {
                walk_predictor: walk_predictor_pays(shape),
                ..d.compression
            },
            minimisers: Minimisers {
                minimizer: with_memory(d.minimisers.minimizer),
                confirm: with_memory(d.minimisers.confirm),
                ..d.minimisers
            },
            ..d
        }
    }

    /// The same settings stopping at the paper's packing (no descent towards onset).
    pub fn at_u_tol(self) -> JamParams {
        JamParams {
            onset: Onset {
                onset_u_tol: self.criterion.u_tol,
                ..self.onset
            },
            ..self
        }
    }

    /// Why these settings cannot run, if they cannot.
    pub fn invalid(&self) -> Option<String> {
        let (c, k, o) = (&self.compression, &self.criterion, &self.onset);
        let ok = c.delta_phi > 0.0
            && c.fast_delta_phi >= c.delta_phi
            && k.u_tol > 0.0
            && o.onset_u_tol > 0.0
            && o.onset_u_tol <= k.u_tol
            && k.force_balance_tol > 0.0
            && self.minimisers.max_iterations > 0
            && c.overshoot
                .is_none_or(|t| t.force_balance_tol > 0.0 && t.u_min > k.u_tol);
        (!ok).then(|| format!("{self:?}"))
    }
}

/// The protocol's L-BFGS memory for `shape`: [`SPHERE_LBFGS_MEMORY`] for spheres,
/// [`PROTOCOL_LBFGS_MEMORY`] otherwise.
pub fn protocol_lbfgs_memory(shape: &Shape) -> usize {
    if shape.is_sphere() {
        SPHERE_LBFGS_MEMORY
    } else {
        PROTOCOL_LBFGS_MEMORY
    }
}

/// Whether the walk's predictor is on for `shape` by default: for p < 1, whose sharp tips and
/// edges make the minimisations near onset crawl along soft directions the previous step's
/// relaxation already found; not for ellipsoids and p > 1, where it cost more than it saved
/// (docs/protocol.md).
pub fn walk_predictor_pays(shape: &Shape) -> bool {
    shape.p() < 1.0
}

/// The protocol's L-BFGS settings with `memory` pairs.
pub fn protocol_lbfgs(memory: usize) -> LbfgsParams {
    LbfgsParams {
        memory,
        ..LbfgsParams::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Shape;

    /// The groups serialise as one flat object of the 17 named fields (as packing files hold
    /// them), and read back exactly.
    #[test]
    fn serialises_flat() {
        let p = JamParams::for_shape(&Shape::new(0.75, [1.0, 1.0, 2.0]).unwrap());
        let v = serde_json::to_value(p).unwrap();
        let obj = v.as_object().unwrap();
        for key in [
            "delta_phi",
            "u_tol",
            "onset_u_tol",
            "minimizer",
            "confirm_tol",
        ] {
            assert!(obj.contains_key(key), "{key} missing from {v}");
        }
        assert_eq!(obj.len(), 18, "{v}");
        let back: JamParams = serde_json::from_value(v).unwrap();
        assert_eq!(back, p);
    }

    /// Per-shape defaults: spheres keep a shorter L-BFGS memory, p < 1 gets the predictor.
    #[test]
    fn per_shape_defaults() {
        let memory = |p: &JamParams| match p.minimisers.minimizer {
            Algorithm::Lbfgs(l) => l.memory,
            Algorithm::Fire(_) => 0,
        };
        let sphere = JamParams::for_shape(&Shape::new(1.0, [1.0; 3]).unwrap());
        let tips = JamParams::for_shape(&Shape::new(0.75, [1.0; 3]).unwrap());
        assert_eq!(memory(&sphere), SPHERE_LBFGS_MEMORY);
        assert_eq!(memory(&tips), PROTOCOL_LBFGS_MEMORY);
        assert!(tips.compression.walk_predictor && !sphere.compression.walk_predictor);
        assert!(JamParams::default().invalid().is_none());
        let bad = JamParams {
            onset: Onset {
                onset_u_tol: 1.0,
                ..Onset::default()
            },
            ..JamParams::default()
        };
        assert!(bad.invalid().is_some());
        assert_eq!(sphere.at_u_tol().onset.onset_u_tol, 1e-10);
    }
}
