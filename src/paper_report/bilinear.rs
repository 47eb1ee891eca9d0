//! The report's comparison of the two bearing models: the paper grids run
//! on equivalent-linear bearings (as the paper did), `grids/bilinear_*.toml`
//! on bilinear hysteretic ones (docs/DESIGN.md §3.1). Every figure is read
//! from the four committed sweeps at generation time.

use std::path::Path;

use super::{SweepResults, load_results, num, opt_speed, s3, speed_limit};
use crate::error::Result;
use crate::io::table::ColumnData;

/// One grid pair: the paper's sweep and its bilinear twin.
struct Pair {
    /// "wind" or "seismic".
    what: &'static str,
    /// The coordinate the grid varies besides speed: `wind_mps` or `pga_g`.
    axis: &'static str,
    /// Its unit in the tables.
    unit: &'static str,
    linear: SweepResults,
    bilinear: SweepResults,
}

/// Safe-cell share (point verdicts) of one support.
fn safe_share(r: &SweepResults, support: &str) -> Result<f64> {
    let sup = r.strs(&r.cells, "support")?;
    let Some(ColumnData::Bool(safe)) = r.cells.column("safe") else {
        return Err(super::out_err(format!(
            "{}: column safe missing",
            r.dir.display()
        )));
    };
    let rows: Vec<usize> = (0..sup.len()).filter(|&i| sup[i] == support).collect();
    let n_safe = rows.iter().filter(|&&i| safe[i]).count();
    Ok(n_safe as f64 / rows.len().max(1) as f64)
}

/// Largest cell mean of an indicator over the speeds at one axis value.
fn peak_mean(r: &SweepResults, axis: &str, a: f64, support: &str, ind: &str) -> Result<f64> {
    let rows = r.rows(&r.cells, &[(axis, a)], &[("support", support)])?;
    let mut m = f64::NAN;
    for row in rows {
        m = m.max(r.stat(row, ind, "mean")?);
    }
    Ok(m)
}

/// The highest speed below which every cell is safe, at one axis value.
fn limit_speed(r: &SweepResults, axis: &str, a: f64, support: &str) -> Result<Option<f64>> {
    let rows = r.rows(&r.cells, &[(axis, a)], &[("support", support)])?;
    let speed = r.f64s(&r.cells, "speed_mps")?;
    let Some(ColumnData::Bool(safe)) = r.cells.column("safe") else {
        return Ok(None);
    };
    Ok(speed_limit(
        rows.into_iter().map(|i| (speed[i], safe[i])).collect(),
    ))
}

/// Largest ok-sample bearing deformation of LRB cells (m).
fn max_bearing(r: &SweepResults) -> Result<f64> {
    let v = r.f64s(&r.samples, "bearing_disp_m")?;
    let sup = r.strs(&r.samples, "support")?;
    let st = r.strs(&r.samples, "status")?;
    Ok((0..v.len())
        .filter(|&i| sup[i] == "lrb" && st[i] == "ok")
        .map(|i| v[i])
        .fold(f64::NAN, f64::max))
}

/// The section "Bilinear against equivalent-linear bearings" into `w`;
/// a note when a bilinear sweep is not committed.
pub(super) fn bilinear_section(w: &mut String, root: &Path) -> Result<()> {
    let pairs = load_pairs(w, root)?;
    md!(
        w,
        "The paper grids run the lead-rubber bearings equivalent-linear at D = 20 mm (as the \
         paper did); `grids/bilinear_wind.toml` and `grids/bilinear_seismic.toml` are the same \
         grids on bilinear hysteretic bearings (K_u, K_d, Q_d; circular yield surface; \
         docs/DESIGN.md §3.1). Both use deflections relative to the supports' chord and deck \
         accelerations in the EN 1990 band. The bilinear grids also judge the bearing \
         deformation against its capacity (`bearing_disp_m`, rubber height × allowable shear \
         strain); the paper grids, like the paper, only report it. Safe shares are point \
         verdicts (p95 below every limit).\n"
    );
    md!(
        w,
        "| grid | safe cells rigid | safe cells LRB, equivalent-linear | safe cells LRB, \
         bilinear | largest bearing deformation, equivalent-linear / bilinear (mm) |\n\
         |---|---|---|---|---|"
    );
    for p in &pairs {
        md!(
            w,
            "| {} | {:.0} % | {:.0} % | {:.0} % | {} / {} |",
            p.what,
            100.0 * safe_share(&p.linear, "rigid")?,
            100.0 * safe_share(&p.linear, "lrb")?,
            100.0 * safe_share(&p.bilinear, "lrb")?,
            s3(1e3 * max_bearing(&p.linear)?),
            s3(1e3 * max_bearing(&p.bilinear)?),
        );
    }
    md!(w);
    let mut lower_acc = Vec::new();
    for p in &pairs {
        md!(
            w,
            "**{}.** Per {}: LRB/rigid of the largest cell-mean bridge lateral acceleration over \
             the speeds, and the speed limits (highest speed up to which every cell is safe, m/s).\n",
            p.what,
            p.unit
        );
        md!(
            w,
            "| {} | LRB/rigid equivalent-linear | LRB/rigid bilinear | limit rigid | limit LRB \
             equivalent-linear | limit LRB bilinear |\n|---|---|---|---|---|---|",
            p.unit
        );
        for a in p.linear.axis(p.axis)? {
            let ind = "bridge_lat_acc_mps2";
            let rigid = peak_mean(&p.linear, p.axis, a, "rigid", ind)?;
            let rl = peak_mean(&p.linear, p.axis, a, "lrb", ind)? / rigid;
            let rb = peak_mean(&p.bilinear, p.axis, a, "lrb", ind)? / rigid;
            lower_acc.push((p.what, rl < 1.0, rb < 1.0));
            md!(
                w,
                "| {} | {} | {} | {} | {} | {} |",
                num(a),
                s3(rl),
                s3(rb),
                opt_speed(limit_speed(&p.linear, p.axis, a, "rigid")?),
                opt_speed(limit_speed(&p.linear, p.axis, a, "lrb")?),
                opt_speed(limit_speed(&p.bilinear, p.axis, a, "lrb")?),
            );
        }
        md!(w);
    }
    lrb_findings(w, &pairs, &lower_acc)
}

/// The committed (equivalent-linear, bilinear) sweep pairs; a note into `w`
/// for each pair that is not committed.
fn load_pairs(w: &mut String, root: &Path) -> Result<Vec<Pair>> {
    let res = root.join("results");
    let mut pairs = Vec::new();
    for (what, axis, unit, lin, bil) in [
        (
            "wind",
            "wind_mps",
            "Ū(10) m/s",
            "paper_wind",
            "bilinear_wind",
        ),
        (
            "seismic",
            "pga_g",
            "PGA g",
            "paper_seismic",
            "bilinear_seismic",
        ),
    ] {
        let (l, b) = (res.join(lin), res.join(bil));
        if !l.join("cells.parquet").exists() || !b.join("cells.parquet").exists() {
            md!(
                w,
                "- The {what} comparison needs `results/{lin}` and `results/{bil}`; one is not \
                 committed.\n"
            );
            continue;
        }
        pairs.push(Pair {
            what,
            axis,
            unit,
            linear: load_results(&l)?,
            bilinear: load_results(&b)?,
        });
    }
    Ok(pairs)
}

/// The paper's LRB findings (§6), judged under each bearing model.
fn lrb_findings(w: &mut String, pairs: &[Pair], lower_acc: &[(&str, bool, bool)]) -> Result<()> {
    md!(
        w,
        "Which of the paper's LRB findings vbcv reproduces (§6: LRB lowers the accelerations, \
         enlarges the safe zones and raises the speed limits by PGA):\n"
    );
    for p in pairs {
        let share = |r: &SweepResults| -> Result<bool> {
            Ok(safe_share(r, "lrb")? > safe_share(r, "rigid")?)
        };
        let shares = share(&p.linear)?;
        let rigid_share = safe_share(&p.linear, "rigid")?;
        let bil_share = safe_share(&p.bilinear, "lrb")? > rigid_share;
        let count = |f: &dyn Fn(&(&str, bool, bool)) -> bool| {
            lower_acc.iter().filter(|x| x.0 == p.what && f(x)).count()
        };
        let n = count(&|_| true);
        md!(
            w,
            "- {}: lower LRB bridge lateral acceleration at {}/{n} {} values equivalent-linear, \
             {}/{n} bilinear; larger LRB safe zone: equivalent-linear {}, bilinear {}.",
            p.what,
            count(&|x| x.1),
            p.unit,
            count(&|x| x.2),
            if shares { "yes" } else { "no" },
            if bil_share { "yes" } else { "no" },
        );
    }
    if let Some(p) = pairs.iter().find(|p| p.what == "seismic") {
        let mut raised = (0, 0, 0);
        for a in p.linear.axis(p.axis)? {
            let r = limit_speed(&p.linear, p.axis, a, "rigid")?.unwrap_or(0.0);
            let l = limit_speed(&p.linear, p.axis, a, "lrb")?.unwrap_or(0.0);
            let b = limit_speed(&p.bilinear, p.axis, a, "lrb")?.unwrap_or(0.0);
            raised.0 += 1;
            raised.1 += usize::from(l > r);
            raised.2 += usize::from(b > r);
        }
        md!(
            w,
            "- seismic speed limits: LRB above rigid at {}/{} PGA values equivalent-linear, \
             {}/{} bilinear.",
            raised.1,
            raised.0,
            raised.2,
            raised.0
        );
    }
    md!(w);
    Ok(())
}
