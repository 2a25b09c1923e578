//! Geometry of one superellipsoid: shape descriptors, implicit and support functions, pose,
//! curvature. Knows nothing about pairs or packings.

mod area;
pub mod curvature;
pub mod order;
pub mod periodic;
pub mod pose;
pub mod power;
pub mod shape;

pub use curvature::{gaussian_curvature_at_normal, gaussian_curvature_at_point, scaled_curvature};
pub use periodic::{BoxError, PeriodicBox};
pub use pose::{random_orientation, random_unit_vector, Pose, PoseError};
pub use power::{Anchor, AnchoredRoot, Power, Root, SeriesPower};
pub use shape::{Shape, ShapeError, ShapeSpec, SupportJet, ASPECT_MAX, P_MAX, P_MIN};
