//! Physics verification: FE statics and modes, the coupled stepper against closed forms, series solutions, separately written integrators and the directly assembled full model.
//!
//! One test binary for the whole group (each binary costs a link and a
//! start-up in CI); the files beside this one are its modules.

#[path = "../support/mod.rs"]
mod support;

mod approach_joint;
mod bearings;
mod cms_vs_full;
mod convergence;
mod coupled_verification;
mod damped_suspension;
mod eigen_scaling;
mod eigen_windows;
mod elastic_contact;
mod fe_verification;
mod flange;
mod full_coupled;
mod ground_motion;
mod indicators;
mod lift_off;
mod lockstep;
mod participating_modes;
mod reliability_stats;
mod similitude;
mod start_fade;
mod step_travel;
mod track_shapes;
mod vehicle_wind;
