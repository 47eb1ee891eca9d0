//! Time integration: Newmark-β coefficients and the coupled
//! vehicle–bridge stepper.

pub mod bearings;
pub mod coupled;
pub mod filter;
pub mod flange;
pub(crate) mod kernels;
pub mod newmark;
