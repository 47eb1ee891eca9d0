//! `vbcv paper-report` on the committed paper sweeps: every section is
//! written, and the vbcv numbers of Table 3 equal the statistics computed
//! here directly from `samples.parquet` and `cells.parquet`.

use std::path::PathBuf;

use vbcv::io::table::{ColumnData, Table, read_parquet};
use vbcv::paper_report::{PaperReportOptions, SECTIONS, TABLE3_INDICATORS, write_paper_report};

fn f64s<'a>(t: &'a Table, name: &str) -> &'a [f64] {
    t.f64_column(name)
        .unwrap_or_else(|| panic!("{name} missing"))
}

fn strs<'a>(t: &'a Table, name: &str) -> &'a [String] {
    match t.column(name) {
        Some(ColumnData::Str(v)) => v,
        _ => panic!("{name} missing"),
    }
}

/// Hyndman–Fan type 7, written out independently of the library.
fn p95(mut x: Vec<f64>) -> f64 {
    x.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let h = (x.len() - 1) as f64 * 0.95;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(x.len() - 1);
    x[lo] + (h - lo as f64) * (x[hi] - x[lo])
}

/// The report's number format: three significant digits.
fn s3(x: f64) -> String {
    let d = (2 - x.abs().log10().floor() as i32).clamp(0, 6) as usize;
    format!("{x:.d$}")
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * b.abs().max(1e-12)
}

#[test]
fn paper_report_has_every_section_and_table3_matches_the_parquet() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let out = std::env::temp_dir().join(format!("vbcv_paper_report_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let rep = write_paper_report(&PaperReportOptions {
        root: root.clone(),
        out: out.clone(),
    })
    .expect("report");
    let md = std::fs::read_to_string(out.join("REPORT.md")).expect("REPORT.md");

    // Every section heading, in order.
    let mut at = 0;
    for h in SECTIONS {
        let i = md[at..]
            .find(&format!("\n{h}\n"))
            .unwrap_or_else(|| panic!("section {h:?} missing or out of order"));
        at += i + 1;
    }
    // Every embedded figure exists.
    let mut figures = 0;
    for line in md.lines().filter(|l| l.starts_with("![")) {
        let file = &line[line.find("](").expect("link") + 2..line.len() - 1];
        assert!(out.join(file).is_file(), "{file} not written");
        figures += 1;
    }
    assert_eq!(figures, 8, "Figs. 11–14: eight zone plots");
    // Every finding carries a verdict.
    assert_eq!(rep.findings.len(), 14);
    for f in &rep.findings {
        assert!(!f.evidence.is_empty());
    }

    // Table 3, directly from the Parquet files.
    let dir = root.join("results/paper_validation");
    let (samples, _) = read_parquet(&dir.join("samples.parquet")).expect("samples");
    let (cells, _) = read_parquet(&dir.join("cells.parquet")).expect("cells");
    let (csv_rows, csv) = {
        let text = std::fs::read_to_string(out.join("table3.csv")).expect("table3.csv");
        let mut lines = text.lines();
        let head: Vec<String> = lines
            .next()
            .expect("header")
            .split(',')
            .map(String::from)
            .collect();
        let rows: Vec<Vec<String>> = lines
            .map(|l| l.split(',').map(String::from).collect())
            .collect();
        (rows, head)
    };
    let col = |n: &str| csv.iter().position(|h| h == n).expect("csv column");
    assert_eq!(rep.table3.len(), 24);
    assert_eq!(csv_rows.len(), 24);
    let (speed, support, status) = (
        f64s(&samples, "speed_mps"),
        strs(&samples, "support"),
        strs(&samples, "status"),
    );
    for (speed_v, sup) in [
        (4.0, "rigid"),
        (4.0, "lrb"),
        (6.0, "rigid"),
        (6.0, "lrb"),
        (8.0, "rigid"),
        (8.0, "lrb"),
    ] {
        let crow = (0..cells.rows())
            .find(|&i| f64s(&cells, "speed_mps")[i] == speed_v && strs(&cells, "support")[i] == sup)
            .expect("cell");
        for ind in TABLE3_INDICATORS {
            let v: Vec<f64> = (0..samples.rows())
                .filter(|&i| speed[i] == speed_v && support[i] == sup && status[i] == "ok")
                .map(|i| f64s(&samples, ind)[i])
                .collect();
            assert_eq!(v.len(), 20);
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            let q = p95(v);
            // cells.parquet agrees with the samples.
            assert!(close(f64s(&cells, &format!("{ind}_mean"))[crow], mean));
            assert!(close(f64s(&cells, &format!("{ind}_p95"))[crow], q));
            // The report's numbers.
            let r = rep
                .table3
                .iter()
                .find(|r| r.speed_mps == speed_v && r.support == sup && r.indicator == ind)
                .expect("row");
            assert!(close(r.vbcv_mean, mean), "{ind} {speed_v} {sup} mean");
            assert!(close(r.vbcv_p95, q), "{ind} {speed_v} {sup} p95");
            let c = csv_rows
                .iter()
                .find(|row| {
                    row[col("speed_mps")].parse::<f64>().unwrap() == speed_v
                        && row[col("support")] == sup
                        && row[col("indicator")] == ind
                })
                .expect("csv row");
            assert!(close(c[col("vbcv_mean")].parse().unwrap(), mean));
            assert!(close(c[col("vbcv_p95")].parse().unwrap(), q));
            // …and in REPORT.md, on the row of this speed and support.
            let name = if sup == "lrb" { "LRB" } else { "rigid" };
            let prefix = format!("| {speed_v} | {name} |");
            assert!(
                md.lines()
                    .filter(|l| l.starts_with(&prefix))
                    .any(|l| l.contains(&format!(" {} | {} |", s3(mean), s3(q)))),
                "{ind} {speed_v} {sup}: {} / {} not in REPORT.md",
                s3(mean),
                s3(q)
            );
        }
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// The committed `results/paper` is what `paper-report` writes now: REPORT.md
/// (its `--out` path aside) and every SVG and CSV byte for byte. Catches a
/// refactor of the report or plot code that changes the output, and a
/// committed report left stale after the sweeps or the model changed (then
/// regenerate it with `vbcv paper-report --out results/paper`).
#[test]
fn paper_report_regenerates_the_committed_results_paper() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let out = std::env::temp_dir().join(format!("vbcv_paper_regen_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let rep = write_paper_report(&PaperReportOptions {
        root: root.clone(),
        out: out.clone(),
    })
    .expect("report");
    let committed = root.join("results/paper");
    let mut names: Vec<String> = std::fs::read_dir(&committed)
        .expect("results/paper")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let mut written: Vec<String> = rep
        .files
        .iter()
        .map(|p| p.file_name().expect("name").to_string_lossy().into_owned())
        .collect();
    written.sort();
    assert_eq!(
        written, names,
        "files written vs committed in results/paper"
    );
    for n in &names {
        let mut new = std::fs::read(out.join(n)).expect("written");
        let old = std::fs::read(committed.join(n)).expect("committed");
        if n == "REPORT.md" {
            let text = String::from_utf8(new).expect("utf-8");
            let from = format!("--out {}`", out.display());
            assert!(text.contains(&from), "REPORT.md names its --out");
            new = text.replace(&from, "--out results/paper`").into_bytes();
        }
        assert!(
            new == old,
            "results/paper/{n} differs from what paper-report writes now"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}
