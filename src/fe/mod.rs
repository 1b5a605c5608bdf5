//! Reference Lagrange elements, quadrature, and curved-element geometry (method §2–§4).

pub mod basis;
pub mod geometry;
pub mod quadrature;

pub use basis::LagrangeBasis;
pub use geometry::{ElementGeometry, QuadPointGeometry, ReferenceElement};
pub use quadrature::QuadratureRule;
