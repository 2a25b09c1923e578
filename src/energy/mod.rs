//! Energy, force and torque: `pair`, one contact (U = (1 − η²)²/2, exact force and torque);
//! `system`, the periodic packing's total energy and gradient; `network`, contacts, rattlers and
//! force balance; `gauss_newton`, the preconditioner built from the pair curvatures.

pub mod gauss_newton;
pub mod network;
pub mod pair;
pub mod system;

pub use gauss_newton::{GaussNewton, GaussNewtonParams};
pub use network::{aligned_faces, force_balance, network, translational_balance, Network};
pub use pair::{interaction, Interaction};
pub use system::{Counters, PairContact, System};
