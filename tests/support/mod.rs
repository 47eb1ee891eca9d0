//! Shared by the integration tests: independent reference solutions,
//! single-case runs, and the paper-findings cases.
#![allow(dead_code)]
pub mod bilinear_reference;
pub mod cases;
pub mod cli;
pub mod findings;
pub mod flange_reference;
pub mod folders;
pub mod full_coupled_reference;
pub mod references;
