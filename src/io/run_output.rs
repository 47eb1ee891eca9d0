//! What `vbcv run` writes: the time histories (Parquet), a summary (JSON)
//! and SVG plots. Every file is written to a temporary name and renamed.

use std::path::{Path, PathBuf};

use super::svg::{Figure, LinePlot, ReferenceLine, Series};
use super::table::{ColumnData, Table, write_atomic, write_parquet};
use crate::error::{Result, VbcvError};
use crate::safety::Limits;
use crate::solver::coupled::StepOutput;

fn out_err(path: &Path, e: impl std::fmt::Display) -> VbcvError {
    VbcvError::Write {
        path: path.to_path_buf(),
        detail: e.to_string(),
    }
}

/// Check that `dir` can be created and written before a run starts, so a
/// failure costs nothing and leaves nothing behind.
pub fn ensure_writable(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| out_err(dir, e))?;
    let probe = dir.join(format!(".vbcv-probe-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(|e| out_err(dir, e))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// The time-history table: `t_s`, the loaded line's mid-span response,
/// every line's, and for each vehicle i (1-based) its body response and
/// the contact forces of its wheelsets.
pub fn history_table(steps: &[StepOutput], loaded_line: usize, vehicles: usize) -> Result<Table> {
    let mut t = Table::new();
    let col = |f: &dyn Fn(&StepOutput) -> f64| ColumnData::F64(steps.iter().map(f).collect());
    let push = |t: &mut Table, name: String, data: ColumnData| {
        t.push(name, data)
            .map_err(|e| VbcvError::Internal(format!("time-history table: {e}")))
    };
    push(&mut t, "t_s".into(), col(&|s| s.t))?;
    let l = loaded_line;
    push(
        &mut t,
        "midspan_vert_disp_m".into(),
        col(&|s| s.midspan_vert_disp[l]),
    )?;
    push(
        &mut t,
        "midspan_lat_disp_m".into(),
        col(&|s| s.midspan_lat_disp[l]),
    )?;
    push(
        &mut t,
        "midspan_vert_acc_mps2".into(),
        col(&|s| s.midspan_vert_acc[l]),
    )?;
    push(
        &mut t,
        "midspan_lat_acc_mps2".into(),
        col(&|s| s.midspan_lat_acc[l]),
    )?;
    let lines = steps
        .first()
        .map(|s| s.midspan_vert_disp.len())
        .unwrap_or(0);
    for li in 0..lines {
        push(
            &mut t,
            format!("line{}_midspan_vert_disp_m", li + 1),
            col(&|s| s.midspan_vert_disp[li]),
        )?;
        push(
            &mut t,
            format!("line{}_midspan_lat_disp_m", li + 1),
            col(&|s| s.midspan_lat_disp[li]),
        )?;
        push(
            &mut t,
            format!("line{}_midspan_vert_defl_m", li + 1),
            col(&|s| s.midspan_vert_defl[li]),
        )?;
        push(
            &mut t,
            format!("line{}_midspan_lat_defl_m", li + 1),
            col(&|s| s.midspan_lat_defl[li]),
        )?;
        push(
            &mut t,
            format!("line{}_midspan_vert_acc_mps2", li + 1),
            col(&|s| s.midspan_vert_acc[li]),
        )?;
        push(
            &mut t,
            format!("line{}_midspan_lat_acc_mps2", li + 1),
            col(&|s| s.midspan_lat_acc[li]),
        )?;
    }
    let bearings = steps
        .first()
        .map(|s| s.bearing_deformation.len())
        .unwrap_or(0);
    for b in 0..bearings {
        for (c, axis) in ["x", "z"].iter().enumerate() {
            push(
                &mut t,
                format!("bearing{}_disp_{axis}_m", b + 1),
                col(&|s| s.bearing_deformation[b][c]),
            )?;
            push(
                &mut t,
                format!("bearing{}_force_{axis}_n", b + 1),
                col(&|s| s.bearing_force[b][c]),
            )?;
        }
    }
    for v in 0..vehicles {
        push(
            &mut t,
            format!("veh{}_body_vert_disp_m", v + 1),
            col(&|s| s.body_vert_disp[v]),
        )?;
        push(
            &mut t,
            format!("veh{}_body_vert_acc_mps2", v + 1),
            col(&|s| s.body_vert_acc[v]),
        )?;
        push(
            &mut t,
            format!("veh{}_body_lat_acc_mps2", v + 1),
            col(&|s| s.body_lat_acc[v]),
        )?;
    }
    let contacts = steps.first().map(|s| s.contact.clone()).unwrap_or_default();
    let mut per_vehicle = vec![0usize; vehicles];
    for (c, &(vi, _, _, _)) in contacts.iter().enumerate() {
        per_vehicle[vi] += 1;
        let w = per_vehicle[vi];
        push(
            &mut t,
            format!("veh{}_ws{}_p_left_n", vi + 1, w),
            col(&|s| s.contact[c].1),
        )?;
        push(
            &mut t,
            format!("veh{}_ws{}_p_right_n", vi + 1, w),
            col(&|s| s.contact[c].2),
        )?;
        push(
            &mut t,
            format!("veh{}_ws{}_q_n", vi + 1, w),
            col(&|s| s.contact[c].3),
        )?;
    }
    push(
        &mut t,
        "wheel_rail_vert_rel_disp_m".into(),
        col(&|s| s.wheel_rail_vert),
    )?;
    push(
        &mut t,
        "wheel_rail_lat_rel_disp_m".into(),
        col(&|s| s.wheel_rail_lat),
    )?;
    Ok(t)
}

fn svg(path: &Path, fig: &Figure) -> Result<()> {
    let text = fig.to_svg(560.0, 240.0).map_err(|e| out_err(path, e))?;
    write_atomic(path, text.as_bytes()).map_err(|e| out_err(path, e))
}

/// Write `timeseries.parquet`, `summary.json` and the plots into `dir`.
pub fn write_run_outputs(
    dir: &Path,
    steps: &[StepOutput],
    loaded_line: usize,
    vehicles: usize,
    limits: &Limits,
    summary: &serde_json::Value,
    metadata: &[(String, String)],
) -> Result<Vec<PathBuf>> {
    ensure_writable(dir)?;
    let mut written = Vec::new();
    let table = history_table(steps, loaded_line, vehicles)?;
    // Compose everything first, write at the end.
    let t: Vec<f64> = steps.iter().map(|s| s.t).collect();
    let mm = |f: &dyn Fn(&StepOutput) -> f64| steps.iter().map(f).collect::<Vec<f64>>();
    let l = loaded_line;
    let defl = Figure::new(
        format!("Mid-span deflection, line {}", l + 1),
        vec![
            LinePlot::new("Vertical (y up)", "t (s)", "deflection (mm)")
                .with_series(Series::new(
                    "vertical",
                    t.clone(),
                    mm(&|s| s.midspan_vert_disp[l] * 1e3),
                ))
                .with_reference_line(ReferenceLine::horizontal(
                    -limits.bridge_vert_deflection_m * 1e3,
                    "−limit",
                )),
            LinePlot::new("Lateral", "t (s)", "deflection (mm)")
                .with_series(Series::new(
                    "lateral",
                    t.clone(),
                    mm(&|s| s.midspan_lat_disp[l] * 1e3),
                ))
                .with_reference_line(ReferenceLine::horizontal(
                    limits.bridge_lat_deflection_m * 1e3,
                    "limit",
                )),
        ],
        1,
    );
    let acc = Figure::new(
        format!("Mid-span acceleration, line {}", l + 1),
        vec![
            LinePlot::new("Vertical", "t (s)", "acceleration (m/s²)").with_series(Series::new(
                "vertical",
                t.clone(),
                mm(&|s| s.midspan_vert_acc[l]),
            )),
            LinePlot::new("Lateral", "t (s)", "acceleration (m/s²)")
                .with_series(Series::new(
                    "lateral",
                    t.clone(),
                    mm(&|s| s.midspan_lat_acc[l]),
                ))
                .with_reference_line(ReferenceLine::horizontal(
                    limits.bridge_lat_acc_mps2,
                    "1.4 m/s²",
                )),
        ],
        1,
    );
    let mut veh_v = LinePlot::new("Car body, vertical", "t (s)", "acceleration (m/s²)");
    let mut veh_l = LinePlot::new("Car body, lateral", "t (s)", "acceleration (m/s²)");
    for v in 0..vehicles {
        let vert = mm(&|s| s.body_vert_acc[v]);
        if vert.iter().any(|x| x.is_finite()) {
            veh_v = veh_v.with_series(Series::new(format!("vehicle {}", v + 1), t.clone(), vert));
        }
        let lat = mm(&|s| s.body_lat_acc[v]);
        if lat.iter().any(|x| x.is_finite()) {
            veh_l = veh_l.with_series(Series::new(format!("vehicle {}", v + 1), t.clone(), lat));
        }
    }
    let mut panels = Vec::new();
    if !veh_v.series.is_empty() {
        panels.push(veh_v);
    }
    if !veh_l.series.is_empty() {
        panels.push(veh_l);
    }
    let mut forces_p = LinePlot::new(
        "Wheel loads P of each vehicle's leading wheelset",
        "t (s)",
        "P (kN)",
    );
    let mut forces_q = LinePlot::new(
        "Lateral force Q of each vehicle's leading wheelset",
        "t (s)",
        "Q (kN)",
    );
    let contacts = steps.first().map(|s| s.contact.clone()).unwrap_or_default();
    let mut seen = vec![false; vehicles];
    for (c, &(vi, _, _, _)) in contacts.iter().enumerate() {
        if seen[vi] {
            continue;
        }
        seen[vi] = true;
        forces_p = forces_p
            .with_series(Series::new(
                format!("veh {} left", vi + 1),
                t.clone(),
                mm(&|s| s.contact[c].1 / 1e3),
            ))
            .with_series(Series::new(
                format!("veh {} right", vi + 1),
                t.clone(),
                mm(&|s| s.contact[c].2 / 1e3),
            ));
        forces_q = forces_q.with_series(Series::new(
            format!("veh {}", vi + 1),
            t.clone(),
            mm(&|s| s.contact[c].3 / 1e3),
        ));
    }
    let meta: Vec<(String, String)> = metadata.to_vec();
    let p = dir.join("timeseries.parquet");
    write_parquet(&p, &table, &meta).map_err(|e| out_err(&p, e))?;
    written.push(p);
    for (name, fig) in [("deflection.svg", &defl), ("acceleration.svg", &acc)] {
        let p = dir.join(name);
        svg(&p, fig)?;
        written.push(p);
    }
    if !panels.is_empty() {
        let p = dir.join("vehicle_acceleration.svg");
        svg(
            &p,
            &Figure::new("Vehicle body accelerations (absolute)", panels, 1),
        )?;
        written.push(p);
    }
    if !contacts.is_empty() {
        let p = dir.join("contact_forces.svg");
        svg(
            &p,
            &Figure::new("Wheel–rail contact forces", vec![forces_p, forces_q], 1),
        )?;
        written.push(p);
    }
    let p = dir.join("summary.json");
    let text = serde_json::to_string_pretty(summary).map_err(|e| out_err(&p, e))?;
    write_atomic(&p, text.as_bytes()).map_err(|e| out_err(&p, e))?;
    written.push(p);
    Ok(written)
}
