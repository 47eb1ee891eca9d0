//! The command line and the output folder: bad inputs, error messages, faults, sweeps, sharding, resuming and merging.
//!
//! One test binary for the whole group (each binary costs a link and a
//! start-up in CI); the files beside this one are its modules.

#[path = "../support/mod.rs"]
mod support;

mod adaptive_sampling;
mod bad_inputs;
mod cli_errors;
mod cli_paths;
mod design_refs;
mod folder_faults;
mod layers;
mod sweep_folders;
mod sweep_reliability;
