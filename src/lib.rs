//! # vbcv — vehicle–bridge coupled vibration, parametric safety envelopes
//!
//! vbcv reproduces and extends the method of Lu et al., "Container
//! vehicle–truss bridge coupled vibration analysis and structural safety
//! assessment under stochastic excitation": container vehicles on an
//! elevated truss bridge, excited by track irregularity, hunting, wind and
//! earthquakes, with the bridge on rigid supports or lead rubber bearings.
//!
//! # Layers
//!
//! The modules form one declared order, lowest first. A module imports only
//! modules listed before it (on an earlier line, or earlier on its own
//! line), never one after it; `tests/workflow/layers.rs` reads this list and
//! fails on any `crate::` path that points back (docs/DESIGN.md §9).
//!
//! 1. [`error`], [`hash`], [`table`]: the error type, the content hash and
//!    the in-memory column tables (plain data, no file formats)
//! 2. [`model`]: structures and vehicles as matrices
//! 3. [`reduction`]: eigen solvers, modal reduction, statics
//! 4. [`excitation`]: seeded streams, track, hunting, wind, earthquakes
//! 5. [`solver`]: Newmark and the coupled stepper
//! 6. [`response`], [`safety`]: recorders and envelopes, indicators and limits
//! 7. [`input`]: parsing and validation into a case; it builds the parameter
//!    types of the layers above, so it comes after them
//! 8. [`prepare`], [`sample`], [`loads`]: the layers that need a validated
//!    case: the assembled bridge, one sample of every excitation, the
//!    external loads
//! 9. [`run`]: one run of a case
//! 10. [`convergence`], [`reliability`], [`aggregate`]: the discretisation
//!     probe, the statistics, and per-cell aggregation returning data
//! 11. [`io`]: writes and draws (Parquet, CSV, SVG, zone maps, run outputs)
//! 12. [`sweep`]: plans and runs a grid, writing its parts through `io`
//!     as it goes, then aggregates and writes the report
//! 13. [`similitude`], [`paper_report`]: the scale-model cases and the
//!     paper-versus-vbcv report, which run sweeps
//!
//! The physics flows model → reduction → excitation → solver → safety →
//! sweep → aggregate → io, but the sweep is the driver that calls the
//! aggregation and the writers, so in the import order it sits above both.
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
pub mod table;

pub use error::{Result, VbcvError};
