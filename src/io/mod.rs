//! Outputs: Parquet/CSV tables with atomic writes, SVG plots, model export.

pub mod excitation_report;
pub mod export;
pub mod folder;
pub mod run_output;
pub mod svg;
pub mod table;
pub mod zones;
