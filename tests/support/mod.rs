//! Shared by the integration tests: independent reference solutions, and
//! the paper-findings cases.
pub mod findings;
pub mod references;
