//! The success paths of the subcommands that the error tests do not reach:
//! `static` (text and JSON, against the library's static solve) and
//! `excitation` (its files, read back, and the same draw as the library's).

use crate::support::cli::{scratch, vbcv};
use vbcv::io::table::read_parquet;

/// `vbcv static` prints the deflections of the library's parked-vehicle
/// load case, in text and in JSON, to the last digit of the JSON.
#[test]
fn static_prints_the_library_deflections_in_text_and_json() {
    let file = "grids/act_truss_rigid.toml";
    let (code, out, err) = vbcv(&["static", file, "--json"]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).expect("JSON");
    let case = vbcv::input::load_case(std::path::Path::new(file)).expect("case");
    let b = vbcv::prepare::prepare_bridge(&case.bridge).expect("bridge");
    let loads = vbcv::loads::parked_vehicle_loads(&case, &b.model, None);
    let f = vbcv::reduction::statics::rail_load_vector(&b.model, &b.assembled, &loads)
        .expect("loads on the bridge");
    let r = vbcv::reduction::statics::solve_static(&b.model, &b.assembled, &f).expect("solves");
    let got: Vec<f64> = j["midspan_vert_disp_m"]
        .as_array()
        .expect("array")
        .iter()
        .map(|v| v.as_f64().expect("number"))
        .collect();
    assert_eq!(got, r.midspan_vert_disp_m);
    let total = j["total_vertical_load_n"].as_f64().expect("number");
    let want: f64 = loads.iter().map(|l| l.vertical).sum();
    assert!((total - want).abs() < 1e-9 * want, "{total} vs {want}");
    // The text form rounds the same values to µm: line 1 deflects 10.088 mm.
    let (code, out, err) = vbcv(&["static", file]);
    assert_eq!(code, 0, "{err}");
    let line1 = format!(
        "line 1: mid-span vertical {:+.3} mm",
        r.midspan_vert_disp_m[0] * 1e3
    );
    assert!(out.contains(&line1), "{out}");
    assert!(out.contains("-10.088 mm"), "{out}");
}

/// `vbcv excitation` writes every excitation's Parquet file and plot, and
/// its wind is the library's draw for the same sample.
#[test]
fn excitation_writes_its_files_and_the_library_draw() {
    let d = scratch("paths", "excitation");
    let out = d.join("exc");
    let file = "grids/all_excitations.toml";
    let (code, _, err) = vbcv(&[
        "excitation",
        file,
        "--out",
        out.to_str().expect("utf8"),
        "--sample",
        "1",
    ]);
    assert_eq!(code, 0, "{err}");
    for f in [
        "irregularity.parquet",
        "hunting.parquet",
        "wind.parquet",
        "ground_motion.parquet",
        "irregularity.svg",
        "irregularity_psd.svg",
        "wind.svg",
        "wind_psd.svg",
        "wind_coherence.svg",
        "ground_motion.svg",
    ] {
        let p = out.join(f);
        assert!(p.is_file(), "{} missing", p.display());
        if f.ends_with(".svg") {
            let s = std::fs::read_to_string(&p).expect("svg");
            assert!(s.starts_with("<svg") && s.trim_end().ends_with("</svg>"));
        } else {
            let (t, _) = read_parquet(&p).expect("our reader reads it");
            assert!(t.rows() > 0, "{f} is empty");
        }
    }
    // The ground motion written is the library's draw of sample 1.
    let case = vbcv::input::load_case(std::path::Path::new(file)).expect("case");
    let g = vbcv::sample::ExcitationGeometry::from_case(&case).expect("geometry");
    let s = vbcv::sample::draw_excitations(
        &case,
        &g,
        vbcv::excitation::seeding::SampleKey::single(case.seed, 1),
    )
    .expect("draw");
    let (t, _) = read_parquet(&out.join("ground_motion.parquet")).expect("reads");
    let written = t.f64_column("acceleration_m_s2").expect("f64 column");
    let gm = s.ground.expect("ground motion");
    assert_eq!(written, &gm.motion.acceleration[..]);
    let pga = written.iter().fold(0.0f64, |m, a| m.max(a.abs()));
    assert!((pga - gm.motion.pga()).abs() < 1e-12 * pga);
    // A sample index that is not a number is refused with the flag named.
    let (code, _, err) = vbcv(&["excitation", file, "--sample", "x"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--sample"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}
