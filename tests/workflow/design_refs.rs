//! Every citation of the design document ("docs/DESIGN.md §n", "DESIGN
//! §n", and the lists "§5, §6" after one) in the sources, tests, benches
//! and README names a section heading that exists in `docs/DESIGN.md`,
//! and nothing cites the contract outside the repository.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The section numbers of the document's headings ("## 7. Sweeps" → "7",
/// "### 8.7a Joint…" → "8.7a").
fn headings(doc: &str) -> BTreeSet<String> {
    doc.lines()
        .filter_map(|l| {
            let rest = l.strip_prefix('#')?.trim_start_matches('#').trim_start();
            let num: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '.')
                .collect();
            let num = num.trim_end_matches('.');
            (num.starts_with(|c: char| c.is_ascii_digit())).then(|| num.to_string())
        })
        .collect()
}

/// The section numbers a text cites: after each "DESIGN" (optionally
/// ".md") and " §", the number, then any ", §m" or ", m" that follow.
fn citations(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let mut rest = line;
        while let Some(i) = rest.find("DESIGN") {
            rest = &rest[i + "DESIGN".len()..];
            let r = rest.strip_prefix(".md").unwrap_or(rest);
            let Some(mut r) = r.strip_prefix(" §") else {
                continue;
            };
            loop {
                let num: String = r
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '.')
                    .collect();
                let num = num.trim_end_matches('.').to_string();
                // "§n" (a placeholder in prose) is not a citation.
                if !num.starts_with(|c: char| c.is_ascii_digit()) {
                    break;
                }
                r = &r[num.len()..];
                out.push((ln + 1, num));
                match r.strip_prefix(", §").or_else(|| r.strip_prefix(", ")) {
                    Some(n) if n.starts_with(|c: char| c.is_ascii_digit()) => r = n,
                    _ => break,
                }
            }
            rest = r;
        }
    }
    out
}

fn files(dir: &Path, ext: &str, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).expect("read dir").flatten() {
        let p = e.path();
        if p.is_dir() {
            files(&p, ext, out);
        } else if p.extension().is_some_and(|x| x == ext) {
            out.push(p);
        }
    }
}

#[test]
fn every_design_citation_names_an_existing_section() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let doc = std::fs::read_to_string(root.join("docs/DESIGN.md")).expect("docs/DESIGN.md");
    let heads = headings(&doc);
    assert!(heads.contains("7.1") && heads.contains("8.7a") && heads.contains("10"));
    let mut paths = vec![root.join("README.md")];
    for d in ["src", "tests", "benches"] {
        files(&root.join(d), "rs", &mut paths);
    }
    let (mut bad, mut n) = (Vec::new(), 0);
    for p in &paths {
        let text = std::fs::read_to_string(p).expect("source");
        if p.ends_with("design_refs.rs") {
            continue;
        }
        assert!(
            !text.contains("shared/DESIGN"),
            "{} cites the contract outside the repository",
            p.display()
        );
        for (ln, s) in citations(&text) {
            n += 1;
            if !heads.contains(&s) {
                bad.push(format!("{}:{ln}: §{s}", p.display()));
            }
        }
    }
    assert!(n > 50, "only {n} citations found: the scanner is broken");
    assert!(
        bad.is_empty(),
        "citations of missing sections:\n{}",
        bad.join("\n")
    );
}

/// The scanner itself: lists, the ".md" form, a missing section.
#[test]
fn the_citation_scanner_reads_lists_and_both_forms() {
    let c = citations("see docs/DESIGN.md §5, §6 and DESIGN §8.7a; DESIGN §3.3, 4.1. x DESIGN §n");
    let got: Vec<&str> = c.iter().map(|(_, s)| s.as_str()).collect();
    assert_eq!(got, ["5", "6", "8.7a", "3.3", "4.1"]);
    let heads = headings("# t\n## 1. A\n### 1.1 B\n### 8.7a C\n");
    assert_eq!(heads.into_iter().collect::<Vec<_>>(), ["1", "1.1", "8.7a"]);
    // A planted citation of a section that does not exist is caught.
    let planted = citations("docs/DESIGN.md §99");
    assert_eq!(planted[0].1, "99");
}
