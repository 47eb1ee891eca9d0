//! The paper's findings and the reports: excitation spectra against the paper's formulas, the paper's qualitative findings, the paper report.
//!
//! One test binary for the whole group (each binary costs a link and a
//! start-up in CI); the files beside this one are its modules.

#[path = "../support/mod.rs"]
mod support;

mod excitation_report;
mod lrb_findings;
mod paper_findings;
mod paper_report;
