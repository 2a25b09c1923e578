//! Mechanical and structural analysis of a jammed packing (sections 2.3, 2.4, 3.2; Appendices B
//! and C): the dynamical matrix and its modes, the two counts of quartic modes, orientational
//! order, and the curvature at the contacts.
//!
//! - [`state`]: a packing as a system, its contact network, the non-rattler subsystem and the
//!   tangent basis of its d_f N′ coordinates (spheroids' spin projected out).
//! - [`dynamical`]: M = ∂²U/∂ξ∂ξ (eq. 5) by central differences of the analytic gradient, and the
//!   contact Jacobian J = ∂η/∂ξ.
//! - [`modes`]: eigenmodes, T_i (eq. 8), quartic modes by ΔU(δ) (a) and by rank J (b).
//! - [`order`]: S2 (eq. 6), C4 (eq. 7, standard and literal), local versions (eqs. 11, 12).
//! - [`curvature`]: K_G = K̄_G (abc)^{2/3} at both sides of each contact (Appendix C).
//! - [`report`]: all of it for one packing, as one serialisable report and its tables.

pub mod curvature;
pub mod dynamical;
pub mod modes;
pub mod order;
pub mod report;
pub mod state;

pub use report::{analyze, Analysis, AnalyzeOptions, Report};
pub use state::{system_from_packing, State, TangentBasis};

/// Why an analysis could not be done.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    #[error(transparent)]
    Packing(#[from] crate::io::PackingError),
    #[error(transparent)]
    Shape(#[from] crate::geometry::ShapeError),
    #[error("contact solver: {0}")]
    Contact(#[from] crate::contact::ContactError),
    #[error("invalid input: {0}")]
    Input(String),
    #[error("inconsistent state: {0}")]
    Inconsistent(String),
    #[error("numerical failure: {0}")]
    Numerical(String),
    #[error(
        "the dense {dim} × {dim} dynamical matrix needs about {} with its eigenvectors and \
         workspace, more than the {} available; analyse a smaller packing, or run without \
         --modes",
        fmt_bytes(*need),
        fmt_bytes(*limit)
    )]
    TooLarge { dim: usize, need: u64, limit: u64 },
}

/// Bytes as GiB (two decimals), or MiB below 0.1 GiB.
pub fn fmt_bytes(b: u64) -> String {
    let gib = b as f64 / (1u64 << 30) as f64;
    if gib >= 0.1 {
        format!("{gib:.2} GiB")
    } else {
        format!("{:.1} MiB", b as f64 / (1u64 << 20) as f64)
    }
}
