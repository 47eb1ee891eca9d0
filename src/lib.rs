//! # vbcv — vehicle–bridge coupled vibration, parametric safety envelopes
//!
//! vbcv reproduces and extends the method of Lu et al., "Container
//! vehicle–truss bridge coupled vibration analysis and structural safety
//! assessment under stochastic excitation": container vehicles on an
//! elevated truss bridge, excited by track irregularity, hunting, wind and
//! earthquakes, with the bridge on rigid supports or lead rubber bearings.
//!
//! The modules follow the data flow: [`input`] → [`model`] → [`reduction`]
//! → [`excitation`] → … Each depends only on the ones before it.
//!
//! ```
//! use vbcv::input::case_from_str;
//! use vbcv::reduction::modal::{modal_analysis, ModeRequest};
//! use vbcv::prepare::prepare_bridge;
//!
//! let case = case_from_str(r#"
//!     [case.bridge]
//!     model = "beam"
//!     span = 25.0
//!     EI = 8.535e10
//!     mass_per_length = 2303.0
//!     elements = 20
//! "#, "example.toml").unwrap();
//! let bridge = prepare_bridge(&case.bridge).unwrap();
//! let modes = modal_analysis(&bridge.model, &bridge.assembled, ModeRequest::Count(4)).unwrap();
//! // f₁ = (π / 2L²) √(EI/m) = 15.30 Hz
//! assert!((modes.modes[0].frequency_hz - 15.300).abs() < 0.01);
//! ```

// Index loops over several parallel arrays read like the equations they
// implement; iterator chains would obscure them.
#![allow(clippy::needless_range_loop)]
// `!(x > 0.0)` is deliberate: unlike `x <= 0.0` it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod aggregate;
pub mod convergence;
pub mod error;
pub mod excitation;
pub mod hash;
pub mod input;
pub mod io;
pub mod loads;
pub mod model;
pub mod paper_report;
pub mod prepare;
pub mod reduction;
pub mod reliability;
pub mod response;
pub mod run;
pub mod safety;
pub mod sample;
/// Scale-model cases by dynamic similitude (paper §4.1, Table 2).
pub mod similitude;
pub mod solver;
pub mod sweep;

pub use error::{Result, VbcvError};
