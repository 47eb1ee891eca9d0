//! §6: the paper's qualitative findings, each decided by computed checks.

use super::zones::PgaThresholds;
use super::{
    Finding, Inputs, PAPER_FIG10_PGA, PAPER_FIG10_RATIOS, PAPER_PGA_THRESHOLDS, StaticDeflection,
    SweepResults, TABLE3_INDICATORS, Table3Row, Verdict, heading, interp, label, mm, opt_speed, s3,
    speed_limit, support_name,
};
use crate::error::Result;

/// What the findings read: the sweeps, Table 3, the static solves and the
/// PGA thresholds of Figs. 13–14, with the wind grid's axes.
#[derive(Clone, Copy)]
struct Ctx<'a> {
    /// `results/paper_wind`.
    wind: &'a SweepResults,
    /// `results/paper_seismic`.
    seis: &'a SweepResults,
    /// Table 3.
    t3: &'a [Table3Row],
    /// The static solves (empty when they failed).
    statics: &'a [StaticDeflection],
    /// The PGA thresholds per support.
    pga_thr: &'a PgaThresholds,
    /// The wind grid's speeds (m/s), ascending.
    speeds_w: &'a [f64],
    /// The wind grid's mean winds (m/s), ascending.
    winds: &'a [f64],
    /// The lowest mean wind (m/s).
    u_lo: f64,
    /// The highest mean wind (m/s).
    u_hi: f64,
}

impl Ctx<'_> {
    /// The vbcv mean of a Table 3 entry (NaN when absent).
    fn get(&self, s: f64, sup: &str, ind: &str) -> f64 {
        self.t3
            .iter()
            .find(|r| r.speed_mps == s && r.support == sup && r.indicator == ind)
            .map(|r| r.vbcv_mean)
            .unwrap_or(f64::NAN)
    }

    /// The wind-grid cell mean of `ind` at speed `v`, wind `u`, support `s`.
    fn wmean(&self, v: f64, u: f64, s: &str, ind: &str) -> Result<f64> {
        self.wind.stat(self.wind.wind_cell(v, u, s)?, ind, "mean")
    }

    /// Safe fraction by one indicator (p95 < limit) over a grid's cells of
    /// support `s`, and their number.
    fn safe_frac(&self, r: &SweepResults, s: &str, ind: &str) -> Result<(f64, usize)> {
        let rows = r.rows(&r.cells, &[], &[("support", s)])?;
        let c = r.f64s(&r.cells, &format!("{ind}_p95"))?;
        let lim = r.limit(ind)?;
        let ok = rows.iter().filter(|&&i| c[i] < lim).count();
        Ok((ok as f64 / rows.len().max(1) as f64, rows.len()))
    }
}

/// The checks of one finding.
type Check = fn(&Ctx<'_>) -> Result<Finding>;

/// The findings in the report's order.
const FINDINGS: [Check; 14] = [
    speed_growth,
    lrb_reduces_acceleration,
    vertical_by_moving_load,
    wind_enhances_lateral,
    earthquake_enhances_lateral,
    growth_with_speed_wind_pga,
    earthquake_over_wind,
    bridge_or_vehicle_suffers,
    lrb_enlarges_zone,
    wind_speed_limits,
    lrb_increases_lateral,
    vehicle_vertical_below_lateral,
    rigid_deflections_comply,
    pga_thresholds_fall,
];

/// The §6 findings, each decided by computed checks.
fn findings(inp: &Inputs<'_>, pga_thr: &PgaThresholds) -> Result<Vec<Finding>> {
    let statics = inp.statics.as_ref().ok().cloned().unwrap_or_default();
    let speeds_w = inp.wind.axis("speed_mps")?;
    let winds = inp.wind.axis("wind_mps")?;
    let c = Ctx {
        wind: &inp.wind,
        seis: &inp.seis,
        t3: &inp.t3,
        statics: &statics,
        pga_thr,
        speeds_w: &speeds_w,
        winds: &winds,
        u_lo: winds[0],
        u_hi: *winds.last().expect("winds"),
    };
    FINDINGS.iter().map(|f| f(&c)).collect()
}

/// Section "§6 — qualitative findings"; returns the findings.
pub(super) fn findings_section(
    w: &mut String,
    inp: &Inputs<'_>,
    pga_thr: &PgaThresholds,
) -> Result<Vec<Finding>> {
    let findings = findings(inp, pga_thr)?;
    heading(w, 6);
    md!(
        w,
        "Each verdict is computed from the data: **reproduced** when every check listed passes, \
         **partly** when some do, **not reproduced** when none does.\n"
    );
    for (i, f) in findings.iter().enumerate() {
        md!(
            w,
            "{}. {} — {}\n   {}\n",
            i + 1,
            f.claim,
            f.verdict.label(),
            f.evidence
        );
    }
    Ok(findings)
}

/// Finding 1: Response grows with vehicle speed (Table 3, Conclusion 1).
fn speed_growth(g: &Ctx<'_>) -> Result<Finding> {
    let mut checks = Vec::new();
    let mut ev = Vec::new();
    for sup in ["rigid", "lrb"] {
        for ind in TABLE3_INDICATORS {
            let (a, b, c) = (
                g.get(4.0, sup, ind),
                g.get(6.0, sup, ind),
                g.get(8.0, sup, ind),
            );
            checks.push(a < b && b < c);
            ev.push(format!(
                "{} {ind} {} → {} → {}",
                support_name(sup),
                s3(a),
                s3(b),
                s3(c)
            ));
        }
    }
    Ok(Finding {
        claim:
            "The vehicle–bridge response increases with vehicle speed (§4.1, Table 3; Conclusion 1)"
                .into(),
        verdict: Verdict::from_checks(&checks),
        evidence: format!(
            "Table 3 cell means at 4 → 6 → 8 m/s, increasing in {} of {}: {}.",
            checks.iter().filter(|c| **c).count(),
            checks.len(),
            ev.join("; ")
        ),
    })
}

/// Finding 2: LRB reduces the acceleration response (Table 3, Table 5).
fn lrb_reduces_acceleration(g: &Ctx<'_>) -> Result<Finding> {
    let Ctx { wind, .. } = *g;
    let mut checks = Vec::new();
    let mut ev = Vec::new();
    for s in [4.0, 6.0, 8.0] {
        for ind in TABLE3_INDICATORS {
            let (r, l) = (g.get(s, "rigid", ind), g.get(s, "lrb", ind));
            checks.push(l < r);
            ev.push(format!("{s} m/s {} {}", label(ind), s3(l / r)));
        }
    }
    let mut ev5 = Vec::new();
    for ind in [
        "bridge_vert_acc_mps2",
        "bridge_lat_acc_mps2",
        "vehicle_lat_acc_mps2",
    ] {
        let m = |s: &str| -> Result<f64> {
            let rows = wind.rows(&wind.cells, &[], &[("support", s)])?;
            let c = wind.f64s(&wind.cells, &format!("{ind}_mean"))?;
            Ok(rows.iter().map(|&i| c[i]).fold(f64::NEG_INFINITY, f64::max))
        };
        let (r, l) = (m("rigid")?, m("lrb")?);
        checks.push(l < r);
        ev5.push(format!("{ind} {}", s3(l / r)));
    }
    Ok(Finding {
        claim: "LRB supports reduce the acceleration response of bridge and vehicle (§4.1, §5.3, Table 5; Conclusion 1)".into(),
        verdict: Verdict::from_checks(&checks),
        evidence: format!(
            "LRB / rigid cell means, lower in {} of {}. Table 3 (validation grid): {}. Table 5 peaks (wind grid): {}.",
            checks.iter().filter(|c| **c).count(),
            checks.len(),
            ev.join(", "),
            ev5.join(", ")
        ),
    })
}

/// Finding 3: Vertical response governed by the moving load; wind affects the vertical deflection little.
fn vertical_by_moving_load(g: &Ctx<'_>) -> Result<Finding> {
    let Ctx {
        statics,
        speeds_w,
        u_lo,
        u_hi,
        ..
    } = *g;
    let mut checks = Vec::new();
    let mut ev = Vec::new();
    for s in ["rigid", "lrb"] {
        let mut rv = Vec::new();
        let mut rl = Vec::new();
        for &v in speeds_w {
            rv.push(
                g.wmean(v, u_hi, s, "bridge_vert_deflection_m")?
                    / g.wmean(v, u_lo, s, "bridge_vert_deflection_m")?,
            );
            rl.push(
                g.wmean(v, u_hi, s, "bridge_lat_deflection_m")?
                    / g.wmean(v, u_lo, s, "bridge_lat_deflection_m")?,
            );
        }
        let mv = rv.iter().sum::<f64>() / rv.len() as f64;
        let ml = rl.iter().sum::<f64>() / rl.len() as f64;
        checks.push(mv < 1.25);
        checks.push(ml > mv);
        ev.push(format!(
            "{}: vertical ×{}, lateral ×{}",
            support_name(s),
            s3(mv),
            s3(ml)
        ));
    }
    if let (Some(a), Some(b)) = (
        statics
            .iter()
            .find(|d| d.support == "rigid" && d.wind_mps == u_lo),
        statics
            .iter()
            .find(|d| d.support == "rigid" && d.wind_mps == u_hi),
    ) {
        checks.push(b.vert_m / a.vert_m < 1.25);
        ev.push(format!(
            "static y_s (rigid) ×{} (paper ×{})",
            s3(b.vert_m / a.vert_m),
            s3(11.1 / 10.1)
        ));
    }
    Ok(Finding {
        claim: "Vertical vibration is caused mainly by the moving vehicle load and self-excitation; the wind affects the bridge vertical deflection little (§4.2; Conclusion 2)".into(),
        verdict: Verdict::from_checks(&checks),
        evidence: format!(
            "Mean dynamic mid-span deflection at Ū = {u_hi} over Ū = {u_lo} m/s, averaged over the speeds (check: vertical < ×1.25 and below the lateral growth): {}.",
            ev.join("; ")
        ),
    })
}

/// Finding 4: Wind greatly enhances the lateral vibration.
fn wind_enhances_lateral(g: &Ctx<'_>) -> Result<Finding> {
    let Ctx {
        speeds_w,
        u_lo,
        u_hi,
        ..
    } = *g;
    let mut checks = Vec::new();
    let mut ev = Vec::new();
    for s in ["rigid", "lrb"] {
        for (lat, vert) in [
            ("bridge_lat_acc_mps2", "bridge_vert_acc_mps2"),
            ("vehicle_lat_acc_mps2", "vehicle_vert_acc_mps2"),
        ] {
            let mut rl = 0.0;
            let mut rv = 0.0;
            for &v in speeds_w {
                rl += g.wmean(v, u_hi, s, lat)? / g.wmean(v, u_lo, s, lat)?;
                rv += g.wmean(v, u_hi, s, vert)? / g.wmean(v, u_lo, s, vert)?;
            }
            rl /= speeds_w.len() as f64;
            rv /= speeds_w.len() as f64;
            checks.push(rl > 1.5 && rl > rv);
            ev.push(format!(
                "{} {lat} ×{} ({vert} ×{})",
                support_name(s),
                s3(rl),
                s3(rv)
            ));
        }
    }
    Ok(Finding {
        claim: "Wind greatly enhances the lateral vibration, more than the vertical (§4.2; Conclusion 2)".into(),
        verdict: Verdict::from_checks(&checks),
        evidence: format!(
            "Cell means at Ū = {u_hi} over Ū = {u_lo} m/s, averaged over the speeds (check: lateral > ×1.5 and above vertical): {}.",
            ev.join("; ")
        ),
    })
}

/// Finding 5: Seismic load greatly enhances the lateral vibration (Fig. 10).
fn earthquake_enhances_lateral(g: &Ctx<'_>) -> Result<Finding> {
    let Ctx { seis, .. } = *g;
    let pgas = seis.axis("pga_g")?;
    let mut ev = Vec::new();
    let mut checks = Vec::new();
    let base = |ind: &str| g.wmean(4.0, 20.0, "rigid", ind);
    let quake = |ind: &str| -> Result<f64> {
        // Linear interpolation in PGA to the paper's 0.34 g.
        let mut pts = Vec::new();
        for &a in &pgas {
            let r = seis.cell(&[("speed_mps", 4.0), ("pga_g", a)], &[("support", "rigid")])?;
            pts.push((a, seis.stat(r, ind, "mean")?));
        }
        Ok(interp(&pts, PAPER_FIG10_PGA))
    };
    let inds = [
        "bridge_vert_deflection_m",
        "bridge_lat_deflection_m",
        "bridge_lat_acc_mps2",
    ];
    let mut ratios = Vec::new();
    for (k, ind) in inds.iter().enumerate() {
        let r = quake(ind)? / base(ind)?;
        ratios.push(r);
        ev.push(format!(
            "{ind} ×{} (paper ×{})",
            s3(r),
            s3(PAPER_FIG10_RATIOS[k])
        ));
    }
    checks.push(ratios[1] > 2.0 && ratios[2] > 2.0);
    checks.push(ratios[1] > ratios[0] && ratios[2] > ratios[0]);
    Ok(Finding {
        claim: "The earthquake greatly enhances the lateral vibration; vertically the moving load stays significant (§4.3, Fig. 10: ×1.9, ×4.6, ×12.4)".into(),
        verdict: Verdict::from_checks(&checks),
        evidence: format!(
            "Rigid, 4 m/s, double running, 20 m/s wind: cell mean with El Centro at {PAPER_FIG10_PGA} g (interpolated between the grid PGAs) over without (wind grid): {} (checks: both lateral ratios > 2; both above the vertical).",
            ev.join(", ")
        ),
    })
}

/// Finding 6: Responses increase with speed, mean wind and PGA.
fn growth_with_speed_wind_pga(g: &Ctx<'_>) -> Result<Finding> {
    let Ctx {
        seis,
        speeds_w,
        winds,
        ..
    } = *g;
    let mut ev = Vec::new();
    let mut checks = Vec::new();
    let inds = ["bridge_lat_acc_mps2", "vehicle_lat_acc_mps2"];
    // Along wind, at every speed; along speed, at every wind.
    let (mut up, mut n) = (0, 0);
    let (mut ups, mut ns) = (0, 0);
    for s in ["rigid", "lrb"] {
        for ind in inds {
            for &v in speeds_w {
                for w2 in winds.windows(2) {
                    n += 1;
                    up += usize::from(g.wmean(v, w2[1], s, ind)? > g.wmean(v, w2[0], s, ind)?);
                }
            }
            for &u in winds {
                for v2 in speeds_w.windows(2) {
                    ns += 1;
                    ups += usize::from(g.wmean(v2[1], u, s, ind)? > g.wmean(v2[0], u, s, ind)?);
                }
            }
        }
    }
    let pgas = seis.axis("pga_g")?;
    let speeds_s = seis.axis("speed_mps")?;
    let (mut upp, mut np) = (0, 0);
    for s in ["rigid", "lrb"] {
        for ind in inds {
            for &v in &speeds_s {
                for a2 in pgas.windows(2) {
                    let m = |a: f64| -> Result<f64> {
                        let r = seis.cell(&[("speed_mps", v), ("pga_g", a)], &[("support", s)])?;
                        seis.stat(r, ind, "mean")
                    };
                    np += 1;
                    upp += usize::from(m(a2[1])? > m(a2[0])?);
                }
            }
        }
    }
    for (name, u, n) in [
        ("mean wind", up, n),
        ("vehicle speed (wind grid)", ups, ns),
        ("PGA", upp, np),
    ] {
        checks.push(u as f64 >= 0.9 * n as f64);
        ev.push(format!("{name}: {u} of {n} steps increase"));
    }
    Ok(Finding {
        claim: "As vehicle speed, mean wind speed or ground-motion intensity increases, the (lateral) response increases (§5.2, §5.4; Conclusion 2)".into(),
        verdict: Verdict::from_checks(&checks),
        evidence: format!(
            "Cell means of the bridge and vehicle lateral accelerations, both supports, between neighbouring grid values (check: at least 90 % increase): {}.",
            ev.join("; ")
        ),
    })
}

/// Finding 7: Sensitivity to the earthquake greater than to the wind.
fn earthquake_over_wind(g: &Ctx<'_>) -> Result<Finding> {
    let Ctx {
        wind, seis, u_hi, ..
    } = *g;
    let mut ev = Vec::new();
    let mut checks = Vec::new();
    for s in ["rigid", "lrb"] {
        let (fw, nw) = g.safe_frac(wind, s, "bridge_lat_acc_mps2")?;
        let (fs, ns) = g.safe_frac(seis, s, "bridge_lat_acc_mps2")?;
        checks.push(fs < fw);
        ev.push(format!(
            "{}: bridge lateral acceleration safe in {} % of the wind cells ({nw}, Ū 20–60 m/s) and {} % of the seismic cells ({ns}, PGA 0.05–0.35 g)",
            support_name(s),
            s3(100.0 * fw),
            s3(100.0 * fs)
        ));
        let r60 = g.wmean(20.0, u_hi, s, "bridge_lat_acc_mps2")?;
        let rq = {
            let a = seis.axis("pga_g")?[0];
            let r = seis.cell(&[("speed_mps", 20.0), ("pga_g", a)], &[("support", s)])?;
            seis.stat(r, "bridge_lat_acc_mps2", "mean")?
        };
        ev.push(format!(
            "{}: at 20 m/s the weakest earthquake ({} g + 20 m/s wind) gives {} m/s² against {} m/s² for the strongest wind ({u_hi} m/s)",
            support_name(s),
            seis.axis("pga_g")?[0],
            s3(rq),
            s3(r60)
        ));
    }
    Ok(Finding {
        claim: "The response is more sensitive to the seismic load than to the wind load: the seismic safety zones are smaller (§5.4; Conclusion 2)".into(),
        verdict: Verdict::from_checks(&checks),
        evidence: format!("Check: a smaller safe fraction under the earthquake. {}.", ev.join("; ")),
    })
}

/// Finding 8: Under the earthquake the bridge suffers more, under wind the vehicle.
fn bridge_or_vehicle_suffers(g: &Ctx<'_>) -> Result<Finding> {
    let Ctx { wind, seis, .. } = *g;
    let mut ev = Vec::new();
    let mut checks = Vec::new();
    for s in ["rigid", "lrb"] {
        let (sb, _) = g.safe_frac(seis, s, "bridge_lat_acc_mps2")?;
        let (sv, _) = g.safe_frac(seis, s, "vehicle_lat_acc_mps2")?;
        let (wb, _) = g.safe_frac(wind, s, "bridge_lat_acc_mps2")?;
        let (wv, _) = g.safe_frac(wind, s, "vehicle_lat_acc_mps2")?;
        checks.push(sb < sv);
        checks.push(wv < wb);
        ev.push(format!(
            "{}: seismic safe fraction bridge {} % vs vehicle {} %; wind bridge {} % vs vehicle {} %",
            support_name(s),
            s3(100.0 * sb),
            s3(100.0 * sv),
            s3(100.0 * wb),
            s3(100.0 * wv)
        ));
    }
    Ok(Finding {
        claim: "Under the earthquake the bridge's lateral-acceleration safety zone is smaller than the vehicle's (the bridge suffers more); under wind the opposite (the vehicle suffers more) (§5.4)".into(),
        verdict: Verdict::from_checks(&checks),
        evidence: format!(
            "Checks: seismic bridge < vehicle and wind vehicle < bridge, per support. {}.",
            ev.join("; ")
        ),
    })
}

/// Finding 9: LRB enlarges the safety zone.
fn lrb_enlarges_zone(g: &Ctx<'_>) -> Result<Finding> {
    let Ctx { wind, seis, .. } = *g;
    let mut ev = Vec::new();
    let mut checks = Vec::new();
    for (name, r) in [("wind", wind), ("seismic", seis)] {
        for ind in ["bridge_lat_acc_mps2", "vehicle_lat_acc_mps2"] {
            let (fr, _) = g.safe_frac(r, "rigid", ind)?;
            let (fl, _) = g.safe_frac(r, "lrb", ind)?;
            checks.push(fl >= fr && (fl > fr || fl == 1.0));
            ev.push(format!(
                "{name} by {ind}: rigid {} %, LRB {} %",
                s3(100.0 * fr),
                s3(100.0 * fl)
            ));
        }
        let safe = r.safe("cells")?;
        let frac = |s: &str| -> Result<f64> {
            let rows = r.rows(&r.cells, &[], &[("support", s)])?;
            Ok(rows.iter().filter(|&&i| safe[i]).count() as f64 / rows.len().max(1) as f64)
        };
        let (fr, fl) = (frac("rigid")?, frac("lrb")?);
        checks.push(fl > fr);
        ev.push(format!(
            "{name} by all indicators: rigid {} %, LRB {} %",
            s3(100.0 * fr),
            s3(100.0 * fl)
        ));
    }
    Ok(Finding {
        claim: "LRB supports obviously enlarge the safety zone (§5.4; Conclusion 4)".into(),
        verdict: Verdict::from_checks(&checks),
        evidence: format!(
            "Safe fraction of the cells, LRB against rigid (check: LRB larger): {}.",
            ev.join("; ")
        ),
    })
}

/// Finding 10: Under wind (< 60 m/s) the LRB bridge allows 20 m/s; rigid 8 m/s.
fn wind_speed_limits(g: &Ctx<'_>) -> Result<Finding> {
    let Ctx {
        wind,
        speeds_w,
        winds,
        ..
    } = *g;
    let safe = wind.safe("paper_wind cells")?;
    let mut ev = Vec::new();
    let mut lims = Vec::new();
    for s in ["rigid", "lrb"] {
        let mut worst: Option<f64> = Some(f64::INFINITY);
        let mut per = Vec::new();
        for &u in winds {
            let mut pts = Vec::new();
            for &v in speeds_w {
                let r = wind.cell(
                    &[("speed_mps", v), ("wind_mps", u)],
                    &[("support", s), ("running", "double")],
                )?;
                pts.push((v, safe[r]));
            }
            let l = speed_limit(pts);
            per.push(format!("{u}: {}", opt_speed(l)));
            worst = match (worst, l) {
                (Some(a), Some(b)) => Some(a.min(b)),
                _ => None,
            };
        }
        lims.push(worst);
        ev.push(format!(
            "{} speed limit by Ū: {}",
            support_name(s),
            per.join(", ")
        ));
    }
    let checks = [
        lims[1] == Some(20.0),
        lims[0].is_some_and(|v| v >= 8.0),
        lims[1].unwrap_or(0.0) > lims[0].unwrap_or(0.0),
    ];
    Ok(Finding {
        claim: "Under wind up to 60 m/s without earthquake the vehicle may run at 8 m/s on rigid supports and at 20 m/s on LRB (§5.2, §5.3; Conclusion 4)".into(),
        verdict: Verdict::from_checks(&checks),
        evidence: format!(
            "vbcv wind-grid speed limits (all indicators; worst over Ū: rigid {}, LRB {}; checks: LRB 20, rigid ≥ 8, LRB above rigid): {}.",
            opt_speed(lims[0]),
            opt_speed(lims[1]),
            ev.join("; ")
        ),
    })
}

/// Finding 11: LRB increases the lateral deflection and wheel–rail displacement.
fn lrb_increases_lateral(g: &Ctx<'_>) -> Result<Finding> {
    let Ctx {
        wind,
        statics,
        u_hi,
        ..
    } = *g;
    let mut ev = Vec::new();
    let mut checks = Vec::new();
    for ind in [
        "bridge_lat_deflection_m",
        "wheel_rail_vert_rel_disp_m",
        "wheel_rail_lat_rel_disp_m",
    ] {
        let m = |s: &str| -> Result<f64> {
            let rows = wind.rows(&wind.cells, &[], &[("support", s)])?;
            let c = wind.f64s(&wind.cells, &format!("{ind}_mean"))?;
            Ok(rows.iter().map(|&i| c[i]).fold(f64::NEG_INFINITY, f64::max))
        };
        let (r, l) = (m("rigid")?, m("lrb")?);
        checks.push(l > r);
        ev.push(format!("{ind} LRB/rigid {}", s3(l / r)));
    }
    if let (Some(a), Some(b)) = (
        statics
            .iter()
            .find(|d| d.support == "rigid" && d.wind_mps == u_hi),
        statics
            .iter()
            .find(|d| d.support == "lrb" && d.wind_mps == u_hi),
    ) {
        checks.push(b.lat_m > a.lat_m);
        ev.push(format!(
            "static z_s at {u_hi} m/s LRB/rigid {} (paper {})",
            s3(b.lat_m / a.lat_m),
            s3(14.2 / 9.78)
        ));
    }
    Ok(Finding {
        claim: "LRB increases the lateral deflection and the wheel–rail relative displacement (§5.3, Table 5)".into(),
        verdict: Verdict::from_checks(&checks),
        evidence: format!(
            "Peak cell means over the wind grid (check: LRB larger; paper Table 5: lateral deflection {}, vertical wheel–rail {}, lateral wheel–rail {}): {}.",
            s3(15.0 / 11.5),
            s3(22.8 / 15.5),
            s3(21.2 / 19.2),
            ev.join("; ")
        ),
    })
}

/// Finding 12: Vehicle vertical acceleration below lateral.
fn vehicle_vertical_below_lateral(g: &Ctx<'_>) -> Result<Finding> {
    let Ctx {
        speeds_w, winds, ..
    } = *g;
    let mut checks = Vec::new();
    let mut ev = Vec::new();
    for s in ["rigid", "lrb"] {
        for sp in [4.0, 6.0, 8.0] {
            let (v, l) = (
                g.get(sp, s, "vehicle_vert_acc_mps2"),
                g.get(sp, s, "vehicle_lat_acc_mps2"),
            );
            checks.push(v < l);
            ev.push(format!(
                "{} {sp} m/s {} < {}",
                support_name(s),
                s3(v),
                s3(l)
            ));
        }
        let (mut below, mut n) = (0, 0);
        for &v in speeds_w {
            for &u in winds {
                n += 1;
                below += usize::from(
                    g.wmean(v, u, s, "vehicle_vert_acc_mps2")?
                        < g.wmean(v, u, s, "vehicle_lat_acc_mps2")?,
                );
            }
        }
        checks.push(below == n);
        ev.push(format!(
            "{} wind grid: vertical below lateral in {below} of {n} cells",
            support_name(s)
        ));
    }
    Ok(Finding {
        claim: "The vehicle's vertical acceleration is less than its lateral acceleration (§4.2, Table 3)".into(),
        verdict: Verdict::from_checks(&checks),
        evidence: format!("Cell means, vertical against lateral: {}.", ev.join("; ")),
    })
}

/// Finding 13: Rigid bridge deflections comply with TB10002.1-99 under wind.
fn rigid_deflections_comply(g: &Ctx<'_>) -> Result<Finding> {
    let Ctx { wind, .. } = *g;
    let mut checks = Vec::new();
    let mut ev = Vec::new();
    for ind in ["bridge_vert_deflection_m", "bridge_lat_deflection_m"] {
        let rows = wind.rows(&wind.cells, &[], &[("support", "rigid")])?;
        let c = wind.f64s(&wind.cells, &format!("{ind}_p95"))?;
        let m = rows.iter().map(|&i| c[i]).fold(f64::NEG_INFINITY, f64::max);
        let lim = wind.limit(ind)?;
        checks.push(m < lim);
        ev.push(format!(
            "{ind} peak p95 {} mm against {} mm",
            mm(m),
            mm(lim)
        ));
    }
    Ok(Finding {
        claim: "Under wind (≤ 60 m/s) the static and dynamic deflections of the rigid bridge comply with TB10002.1-99 (L/900, L/1800) (§5.2)".into(),
        verdict: Verdict::from_checks(&checks),
        evidence: format!("{}.", ev.join("; ")),
    })
}

/// Finding 14: §5.4 PGA thresholds: LRB thresholds above rigid, falling with speed.
fn pga_thresholds_fall(g: &Ctx<'_>) -> Result<Finding> {
    let Ctx { pga_thr, .. } = *g;
    let mut checks = Vec::new();
    let mut ev = Vec::new();
    let get_thr = |s: &str| {
        pga_thr
            .iter()
            .find(|t| t.0 == s)
            .map(|t| t.1.clone())
            .unwrap_or_default()
    };
    let (tr, tl) = (get_thr("rigid"), get_thr("lrb"));
    let val = |x: Option<f64>| x.unwrap_or(f64::INFINITY);
    let mut higher = 0;
    for (a, b) in tr.iter().zip(&tl) {
        higher += usize::from(val(b.1) > val(a.1));
    }
    checks.push(higher == tr.len());
    let falls = |t: &[(f64, Option<f64>)]| t.windows(2).all(|w| val(w[1].1) <= val(w[0].1));
    checks.push(falls(&tr) && falls(&tl));
    for (a, b) in tr.iter().zip(&tl) {
        let p = PAPER_PGA_THRESHOLDS
            .iter()
            .find(|p| p.0 == a.0)
            .map(|p| format!("{}/{}", p.1, p.2))
            .unwrap_or_else(|| "?".into());
        ev.push(format!(
            "{} m/s {}/{} (paper {p})",
            a.0,
            a.1.map(s3).unwrap_or_else(|| ">0.35".into()),
            b.1.map(s3).unwrap_or_else(|| ">0.35".into())
        ));
    }
    Ok(Finding {
        claim: "The PGA threshold of the bridge lateral acceleration falls with speed and is higher on LRB than on rigid supports (§5.4: 0.16/0.33 g at 4 m/s down to 0.05/0.05 g at 10–20 m/s)".into(),
        verdict: Verdict::from_checks(&checks),
        evidence: format!(
            "vbcv thresholds rigid/LRB, interpolated (checks: LRB higher at every speed; non-increasing with speed): {}; LRB higher at {higher} of {} speeds.",
            ev.join(", "),
            tr.len()
        ),
    })
}
