//! Excitations (paper §2.3, §3, §4.2–4.3; docs/DESIGN.md §4): seeded random
//! streams, spectral estimation, track irregularity, wheelset hunting,
//! turbulent wind and earthquakes.

pub mod hunting;
pub mod psd;
pub mod seeding;
pub mod seismic;
pub mod track;
pub mod wind;
