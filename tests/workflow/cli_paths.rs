//! The success paths of the subcommands that the error tests do not reach,
//! each against the library call the binary makes: `static` (text and
//! JSON), `excitation` (its files, read back), `converge` (a case and a
//! grid), `check`, the `modes` table, `sweep --dry-run` with shards, and
//! `paper-report`.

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

/// `FAST_GRID`'s beam and moving force, with a step fine enough for the
/// doubled cut-off of the discretisation probe (T/20 of its 245 Hz mode).
const PROBE_CASE: &str = r#"
[case.bridge]
model = "beam"
span = 25.0
EI = 8.535e10
mass_per_length = 2303.0
elements = 10

[[case.vehicles]]
model = "moving-force"
force = 1.0e5
speed = 20.0

[case.track]
irregularity = "china-60kg-seamless"

[case.solver]
dt = 0.0002
modes = 4
"#;

/// `vbcv converge` on a case prints the library's probe table and its
/// largest change; on a grid, the probe of the cell the sweep probes with
/// the sweep's verdict.
#[test]
fn converge_prints_the_library_probe_of_a_case_and_of_a_grid() {
    use vbcv::excitation::seeding::SampleKey;
    let d = scratch("paths", "converge");
    let case_file = d.join("case.toml");
    std::fs::write(&case_file, PROBE_CASE).expect("write");
    let (code, out, err) = vbcv(&[
        "converge",
        case_file.to_str().expect("utf8"),
        "--sample",
        "2",
    ]);
    assert_eq!(code, 0, "{err}");
    let case = vbcv::input::load_case(&case_file).expect("case");
    let b = vbcv::prepare::prepare_bridge(&case.bridge).expect("bridge");
    let r = vbcv::convergence::probe_case(&case, &b, None, SampleKey::single(case.seed, 2))
        .expect("probe");
    assert!(out.starts_with("case: sample 2\n"), "{out}");
    assert!(out.contains(&r.table()), "the library's table:\n{out}");
    let largest = format!("largest change {:.2} % (", 100.0 * r.worst());
    assert!(out.contains(&largest), "`{largest}` in:\n{out}");

    let grid_file = d.join("grid.toml");
    let grid = format!("[sweep]\nsamples = 2\nseed = 5\nspeed = [10.0, 20.0]\n{PROBE_CASE}");
    std::fs::write(&grid_file, grid).expect("write");
    let (code, out, err) = vbcv(&["converge", grid_file.to_str().expect("utf8")]);
    let plan = vbcv::sweep::plan_sweep(&grid_file).expect("plan");
    let cases: Vec<_> = plan.cells.iter().map(|c| &c.case).collect();
    let probed = vbcv::convergence::probe_cells(&cases);
    assert_eq!(probed.len(), 1, "one bridge, cut-off, dt and contact");
    let cell = &plan.cells[probed[0]];
    let key = SampleKey {
        base_seed: plan.seed,
        cell: cell.index,
        sample: 0,
    };
    let b = vbcv::prepare::prepare_bridge(&cell.case.bridge).expect("bridge");
    let r = vbcv::convergence::probe_case(&cell.case, &b, None, key).expect("probe");
    assert!(
        out.starts_with(&format!("grid: {}, sample 0\n", cell.describe())),
        "{out}"
    );
    assert!(out.contains(&r.table()), "the library's table:\n{out}");
    // Exit 1 when the probe is not converged.
    match vbcv::sweep::convergence_warning(&plan, &r) {
        Some(w) => {
            assert_eq!(code, 1, "{err}");
            assert!(out.contains(&format!("  NOT CONVERGED: {w}")), "{out}")
        }
        None => {
            assert_eq!(code, 0, "{err}");
            assert!(
                out.contains("  converged: every change within 2 %"),
                "{out}"
            )
        }
    }
    assert!(out.contains("1 probe(s), "), "{out}");
    let _ = std::fs::remove_dir_all(&d);
}

/// `vbcv check` prints the library's model counts and each vehicle.
#[test]
fn check_prints_the_prepared_model() {
    let file = "grids/act_truss_rigid.toml";
    let (code, out, err) = vbcv(&["check", file]);
    assert_eq!(code, 0, "{err}");
    let case = vbcv::input::load_case(std::path::Path::new(file)).expect("case");
    let b = vbcv::prepare::prepare_bridge(&case.bridge).expect("bridge");
    assert!(out.starts_with(&format!("{file}: valid\n")), "{out}");
    let counts = format!(
        "  {} nodes, {} elements, {} DOFs, {} line(s), span {} m\n",
        b.model.nodes.len(),
        b.model.elements.len(),
        b.assembled.dof_map.len(),
        b.model.line_count(),
        b.model.span
    );
    assert!(out.contains(&counts), "`{counts}` in:\n{out}");
    assert_eq!(
        out.lines().filter(|l| l.starts_with("  vehicle ")).count(),
        case.vehicles.len(),
        "{out}"
    );
    assert!(
        out.contains(&format!("  solver: dt = {} s", case.solver.dt)),
        "{out}"
    );
}

/// `vbcv modes` prints one table row per mode of the library's modal
/// analysis, at the printed precision.
#[test]
fn modes_table_lists_the_library_modes() {
    let file = "grids/act_truss_rigid.toml";
    let (code, out, err) = vbcv(&["modes", file, "--count", "6"]);
    assert_eq!(code, 0, "{err}");
    let case = vbcv::input::load_case(std::path::Path::new(file)).expect("case");
    let b = vbcv::prepare::prepare_bridge(&case.bridge).expect("bridge");
    let basis = vbcv::reduction::modal::modal_analysis(
        &b.model,
        &b.assembled,
        vbcv::reduction::modal::ModeRequest::Count(6),
    )
    .expect("modes");
    let rows: Vec<&str> = out
        .lines()
        .filter(|l| l.trim_start().starts_with(|c: char| c.is_ascii_digit()))
        .collect();
    assert_eq!(rows.len(), 6, "{out}");
    for (row, m) in rows.iter().zip(&basis.modes) {
        let cols: Vec<&str> = row.split_whitespace().collect();
        assert_eq!(cols[0], m.index.to_string(), "{row}");
        assert_eq!(cols[1], format!("{:.4}", m.frequency_hz), "{row}");
        assert_eq!(cols[3], m.direction.name(), "{row}");
    }
    assert!(out.contains("cumulative effective mass: x "), "{out}");
}

/// `vbcv sweep --dry-run` prints the plan with this shard's share and the
/// estimate, and writes nothing.
#[test]
fn dry_run_prints_the_plan_and_writes_nothing() {
    use crate::support::folders::{FAST_GRID, arg, write};
    let d = scratch("paths", "dry-run");
    let grid = write(&d, "grid.toml", FAST_GRID);
    let out = d.join("out");
    for (shard, mine) in [("0/3", 2), ("1/3", 1), ("0/1", 4)] {
        let (code, stdout, err) = vbcv(&[
            "sweep",
            arg(&grid),
            "--out",
            arg(&out),
            "--shard",
            shard,
            "--dry-run",
        ]);
        assert_eq!(code, 0, "{err}");
        let plan =
            format!("grid: 2 cells × 2 samples = 4 samples ({mine} in shard {shard}), seed 5");
        assert!(err.contains(&plan), "`{plan}` in: {err}");
        assert!(err.contains("estimate: "), "{err}");
        assert!(stdout.is_empty(), "{stdout}");
        assert!(!out.exists(), "a dry run writes nothing");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// `vbcv paper-report` writes the library's report, file for file, and
/// lists each file it wrote.
#[test]
fn paper_report_writes_the_library_report() {
    let d = scratch("paths", "paper-report");
    let (cli_out, lib_out) = (d.join("cli"), d.join("lib"));
    let (code, stdout, err) = vbcv(&["paper-report", "--out", cli_out.to_str().expect("utf8")]);
    assert_eq!(code, 0, "{err}");
    let rep = vbcv::paper_report::write_paper_report(&vbcv::paper_report::PaperReportOptions {
        root: std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")),
        out: lib_out.clone(),
    })
    .expect("report");
    assert_eq!(
        stdout.lines().count(),
        rep.files.len(),
        "one `wrote` line per file: {stdout}"
    );
    for f in &rep.files {
        let name = f.file_name().expect("name");
        let cli_file = cli_out.join(name);
        assert!(
            stdout.contains(&format!("wrote {}\n", cli_file.display())),
            "{stdout}"
        );
        // REPORT.md names the command that wrote it, --out included.
        let cli_text = std::fs::read_to_string(&cli_file)
            .expect("written")
            .replace(&cli_out.display().to_string(), "OUT");
        let lib_text = std::fs::read_to_string(f)
            .expect("written")
            .replace(&lib_out.display().to_string(), "OUT");
        assert!(
            cli_text == lib_text,
            "{} differs from the library's",
            name.to_string_lossy()
        );
    }
    assert!(cli_out.join("REPORT.md").is_file());
    let _ = std::fs::remove_dir_all(&d);
}
