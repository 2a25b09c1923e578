//! Energy, force and torque. `pair`: one contact; later the sum over a packing.

pub mod gauss_newton;
pub mod network;
pub mod pair;
pub mod system;

pub use gauss_newton::{GaussNewton, GaussNewtonParams};
pub use network::{force_balance, network, Network};
pub use pair::{interaction, Interaction};
pub use system::{Counters, PairContact, System};
