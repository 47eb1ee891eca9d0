//! Table 2: the 1:30 scale model, prototype against model by `vbcv
//! similitude`, computed at report time.

use super::{heading, s3};
use crate::error::Result;
use crate::input::Case;
use crate::prepare::prepare_bridge;

/// One row of the report's scale-model table: a prototype run and its
/// 1:30 model (`vbcv similitude`), same vehicles, smooth track.
#[derive(Clone, Debug, PartialEq)]
pub struct ScaleModelRow {
    /// Support type.
    pub support: &'static str,
    /// Prototype speed (m/s).
    pub speed: f64,
    /// Maximum bridge vertical, bridge lateral, vehicle vertical and
    /// vehicle lateral accelerations (m/s²) of the prototype.
    pub prototype: [f64; 4],
    /// The same of the model.
    pub model: [f64; 4],
    /// Durations (s) of the prototype's and the model's runs.
    pub duration: (f64, f64),
    /// Peak mid-span vertical deflections (m), prototype and model.
    pub deflection: (f64, f64),
}

/// Run the Table 2 check behind the report's scale-model section: two
/// container vehicles (double running, hunting off, smooth track: the
/// stochastic inputs are not exactly scalable and `similitude` refuses
/// them) at 4, 6 and 8 m/s on rigid and LRB supports, the prototype and
/// its 1:`scale` model.
pub fn scale_model_rows(scale: f64) -> Result<Vec<ScaleModelRow>> {
    use crate::excitation::seeding::SampleKey;
    use crate::run::{RunInputs, RunOptions, execute, setup_run};
    // (duration, result) of a run.
    let run = |case: &Case| -> Result<(f64, crate::run::RunResult)> {
        let b = prepare_bridge(&case.bridge)?;
        let s = setup_run(case, &b, RunOptions::default())?;
        let inputs = RunInputs::draw(case, &b, &s, SampleKey::single(case.seed, 0))?;
        Ok((s.duration, execute(case, &b, &s, &inputs, false)?))
    };
    let mut rows = Vec::new();
    for support in ["rigid", "lrb"] {
        for speed in [4.0, 6.0, 8.0] {
            let toml = format!(
                "[case]\nseed = 1\n[case.bridge]\nmodel = \"act-truss\"\nsupport = \"{support}\"\n\
                 [[case.vehicles]]\nmodel = \"container-vehicle\"\nspeed = {speed}\nentry_position = -6.0\nline = 1\n\
                 [[case.vehicles]]\nmodel = \"container-vehicle\"\nspeed = {speed}\nentry_position = -6.0\nline = 2\n\
                 [case.hunting]\nenabled = false\n[case.solver]\ndt = 0.002\nmax_frequency_hz = 20.0\n"
            );
            let proto = crate::input::case_from_str(&toml, "paper-report-prototype.toml")?;
            let scaled = crate::similitude::scale_case(&proto, scale, "paper-report-model")?;
            let model = crate::input::case_from_str(&scaled.toml, "paper-report-model.toml")?;
            let ((tp, rp), (tm, rm)) = (run(&proto)?, run(&model)?);
            let acc = |e: &crate::response::Envelope| {
                [
                    e.bridge_vert_acc_mps2,
                    e.bridge_lat_acc_mps2,
                    e.vehicle_vert_acc_mps2,
                    e.vehicle_lat_acc_mps2,
                ]
            };
            rows.push(ScaleModelRow {
                support: if support == "rigid" { "rigid" } else { "LRB" },
                speed,
                prototype: acc(&rp.envelope),
                model: acc(&rm.envelope),
                duration: (tp, tm),
                deflection: (
                    rp.envelope.bridge_vert_deflection_m,
                    rm.envelope.bridge_vert_deflection_m,
                ),
            });
        }
    }
    Ok(rows)
}

/// Section "Table 2 — the 1:30 scale model": runs [`scale_model_rows`]
/// and tabulates prototype against model.
pub(super) fn scale_model_section(w: &mut String) -> Result<()> {
    heading(w, 7);
    let scale = 30.0;
    let rows = scale_model_rows(scale)?;
    md!(
        w,
        "Paper §4.1, Table 2: the 1:30 scale model built to c_E = 1 (lengths 1/30, masses 1/900, \
     times and speeds 1/√30, accelerations equal). vbcv writes the model case with `vbcv \
     similitude FILE --scale 30 --out FILE2` and runs it like any case; computed now: two \
     container vehicles, double running, smooth track and no hunting (the stochastic inputs \
     are not exactly scalable, so `similitude` refuses them rather than approximate), 20 Hz \
     cut-off. Maximum accelerations in m/s², prototype / model; the model's speed is the \
     prototype's ×1/√30.\n"
    );
    md!(
        w,
        "| v | support | bridge vertical | bridge lateral | vehicle vertical | vehicle lateral | \
     duration ratio | deflection ratio |\n|---|---|---|---|---|---|---|---|"
    );
    let mut worst_acc: f64 = 0.0;
    let mut worst_t: f64 = 0.0;
    let mut worst_d: f64 = 0.0;
    for r in &rows {
        let cell = |i: usize| format!("{} / {}", s3(r.prototype[i]), s3(r.model[i]));
        for i in 0..4 {
            worst_acc = worst_acc.max((r.model[i] / r.prototype[i] - 1.0).abs());
        }
        let tr = r.duration.1 / r.duration.0;
        let dr = r.deflection.1 / r.deflection.0;
        worst_t = worst_t.max((tr * scale.sqrt() - 1.0).abs());
        worst_d = worst_d.max((dr * scale - 1.0).abs());
        md!(
            w,
            "| {} | {} | {} | {} | {} | {} | {:.6} | {:.6} |",
            r.speed,
            r.support,
            cell(0),
            cell(1),
            cell(2),
            cell(3),
            tr,
            dr
        );
    }
    md!(
        w,
        "\nLargest relative difference of the model's accelerations from the prototype's: \
     {worst_acc:.1e} (Table 2: c_a = 1); durations scale by 1/√30 = {:.6} within {worst_t:.1e}, \
     deflections by 1/30 within {worst_d:.1e}. The paper's model *test* (Table 3, \"Test\") \
     measured more than its simulation, which a similitude-exact model cannot show: the \
     difference lies in the physical model (its track, its bearings), not in the scaling.\n",
        1.0 / scale.sqrt()
    );
    Ok(())
}
