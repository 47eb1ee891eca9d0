//! The import graph follows the declared layers (docs/DESIGN.md §9): the
//! numbered list under `# Layers` in `src/lib.rs`'s crate doc is the order,
//! and no `crate::` path in `src/` outside `#[cfg(test)]` items may point to
//! a module listed after the one it is written in. Doc comments count too, so
//! a doc link does not point back either.

use std::path::{Path, PathBuf};

fn src_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// The declared order: the module names (in `` [`name`] `` links) of the
/// numbered list under `//! # Layers` in the crate doc, in reading order.
fn declared_order(lib: &str) -> Vec<String> {
    let mut order = Vec::new();
    let mut in_list = false;
    for line in lib.lines() {
        let Some(doc) = line.strip_prefix("//!") else {
            if in_list {
                break;
            }
            continue;
        };
        let doc = doc.trim();
        if doc == "# Layers" {
            in_list = true;
            continue;
        }
        if !in_list {
            continue;
        }
        if !order.is_empty() && doc.is_empty() {
            break;
        }
        let mut rest = doc;
        while let Some(i) = rest.find("[`") {
            let after = &rest[i + 2..];
            let Some(j) = after.find("`]") else { break };
            order.push(after[..j].to_string());
            rest = &after[j + 2..];
        }
    }
    order
}

/// The items lib.rs re-exports at the crate root (`pub use m::{A, B};`),
/// as `(item, module)`: a `crate::A` path is an import of `m`.
fn root_reexports(lib: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for line in lib.lines() {
        let Some(rest) = line.trim().strip_prefix("pub use ") else {
            continue;
        };
        let Some((module, items)) = rest.split_once("::") else {
            continue;
        };
        for item in items.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_')) {
            if !item.is_empty() {
                out.push((item.to_string(), module.to_string()));
            }
        }
    }
    out
}

/// Byte index just past the string, char literal or comment starting at `i`
/// (or `i + 1` when none starts there), so that braces inside them are not
/// counted.
fn skip_token(b: &[u8], i: usize) -> usize {
    let at = |k: usize| b.get(k).copied().unwrap_or(0);
    match (at(i), at(i + 1)) {
        (b'/', b'/') => b[i..]
            .iter()
            .position(|&c| c == b'\n')
            .map_or(b.len(), |p| i + p),
        (b'/', b'*') => {
            let (mut k, mut depth) = (i + 2, 1);
            while k < b.len() && depth > 0 {
                match (at(k), at(k + 1)) {
                    (b'/', b'*') => (depth, k) = (depth + 1, k + 2),
                    (b'*', b'/') => (depth, k) = (depth - 1, k + 2),
                    _ => k += 1,
                }
            }
            k
        }
        (b'r', b'#') | (b'r', b'"') if !at(i.wrapping_sub(1)).is_ascii_alphanumeric() => {
            let hashes = b[i + 1..].iter().take_while(|&&c| c == b'#').count();
            if at(i + 1 + hashes) != b'"' {
                return i + 1;
            }
            let close: Vec<u8> = std::iter::once(b'"')
                .chain(std::iter::repeat_n(b'#', hashes))
                .collect();
            let start = i + 2 + hashes;
            b[start..]
                .windows(close.len())
                .position(|w| w == close.as_slice())
                .map_or(b.len(), |p| start + p + close.len())
        }
        (b'"', _) => {
            let mut k = i + 1;
            while k < b.len() && b[k] != b'"' {
                k += if b[k] == b'\\' { 2 } else { 1 };
            }
            k + 1
        }
        // A char literal ('x', '\n', '{'); a lifetime ('a) is left alone.
        (b'\'', b'\\') => b[i + 2..]
            .iter()
            .position(|&c| c == b'\'')
            .map_or(b.len(), |p| i + 3 + p),
        (b'\'', _) if at(i + 2) == b'\'' => i + 3,
        _ => i + 1,
    }
}

/// `text` with every item under a `#[cfg(test)]` attribute blanked (its
/// line breaks kept): up to the `;` of an item without a body, or to the
/// brace closing its body.
fn strip_test_items(text: &str) -> String {
    const ATTR: &str = "#[cfg(test)]";
    let b = text.as_bytes();
    let mut out = String::new();
    let mut from = 0;
    while let Some(p) = text[from..].find(ATTR) {
        let start = from + p;
        out.push_str(&text[from..start]);
        let mut k = start + ATTR.len();
        let mut depth = 0usize;
        while k < b.len() {
            match b[k] {
                b';' if depth == 0 => {
                    k += 1;
                    break;
                }
                b'{' => depth += 1,
                b'}' => {
                    depth -= 1;
                    if depth == 0 {
                        k += 1;
                        break;
                    }
                }
                _ => {
                    k = skip_token(b, k);
                    continue;
                }
            }
            k += 1;
        }
        from = k.min(b.len());
        // Keep the line count, so that later lines keep their numbers.
        out.extend(text[start..from].matches('\n').map(|_| '\n'));
    }
    out.push_str(&text[from..]);
    out
}

/// `(line, module)` of every `crate::module` path in `text`.
fn crate_paths(text: &str) -> Vec<(usize, String)> {
    let mut found = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let mut rest = line;
        while let Some(i) = rest.find("crate::") {
            let before = rest[..i].chars().next_back();
            let after = &rest[i + "crate::".len()..];
            let name: String = after
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            // `vbcv_crate::x` or `some_crate::x` is not this crate.
            if !before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_') && !name.is_empty() {
                found.push((n + 1, name));
            }
            rest = after;
        }
    }
    found
}

/// The top-level module a file of `src/` belongs to (`None`: lib.rs, main.rs).
fn module_of(rel: &Path) -> Option<String> {
    let first = rel.components().next()?.as_os_str().to_str()?;
    let name = first.strip_suffix(".rs").unwrap_or(first);
    (name != "lib" && name != "main").then(|| name.to_string())
}

/// Every import of `file` (in module `module`) that points to a module at
/// or after its own in `order`, or to a module missing from it.
fn backward_imports(
    order: &[String],
    reexports: &[(String, String)],
    module: &str,
    file: &str,
    text: &str,
) -> Vec<String> {
    let rank = |m: &str| order.iter().position(|o| o == m);
    let Some(own) = rank(module) else {
        return vec![format!(
            "{file}: module `{module}` has no place in the declared layers"
        )];
    };
    crate_paths(&strip_test_items(text))
        .into_iter()
        .map(|(line, target)| {
            let via = reexports.iter().find(|(item, _)| *item == target);
            (line, via.map_or(target, |(_, m)| m.clone()))
        })
        .filter(|(_, target)| target != module)
        .filter_map(|(line, target)| match rank(&target) {
            Some(r) if r < own => None,
            Some(_) => Some(format!(
                "{file}:{line}: `{module}` imports `crate::{target}`, declared after it"
            )),
            None => Some(format!(
                "{file}:{line}: `crate::{target}` has no place in the declared layers"
            )),
        })
        .collect()
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("read src/") {
        let path = entry.expect("dir entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn imports_follow_the_declared_layers() {
    let src = src_dir();
    let lib = std::fs::read_to_string(src.join("lib.rs")).expect("lib.rs");
    let order = declared_order(&lib);
    let reexports = root_reexports(&lib);
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut modules: Vec<String> = files
        .iter()
        .filter_map(|p| module_of(p.strip_prefix(&src).expect("under src")))
        .collect();
    modules.sort();
    modules.dedup();
    // Every module has exactly one place, and every place is a module.
    let mut declared = order.clone();
    declared.sort();
    assert_eq!(
        declared, modules,
        "the declared layers of lib.rs list every module once"
    );

    let mut problems = Vec::new();
    for path in &files {
        let rel = path.strip_prefix(&src).expect("under src");
        let Some(module) = module_of(rel) else {
            continue;
        };
        let text = std::fs::read_to_string(path).expect("read source");
        problems.extend(backward_imports(
            &order,
            &reexports,
            &module,
            &rel.display().to_string(),
            &text,
        ));
    }
    assert!(
        problems.is_empty(),
        "backward imports:\n{}",
        problems.join("\n")
    );
}

#[test]
fn the_layer_check_sees_what_it_must() {
    let lib = "//! text\n//! # Layers\n//!\n//! 1. [`error`], [`table`]: data\n//! 2. [`model`]:\n//!    more [`solver`]\n//!\n//! [`not_a_layer`]\npub mod x;\n";
    let order = declared_order(lib);
    assert_eq!(order, ["error", "table", "model", "solver"]);
    let reexports = root_reexports("pub use table::{Table, TableError};\n");
    let check =
        |module: &str, text: &str| backward_imports(&order, &reexports, module, "f.rs", text);
    // Forward and own-module paths pass; a backward one, in code or in a
    // doc link, fails and names the line.
    assert!(check("model", "use crate::error::E;\nuse crate::model::x;\n").is_empty());
    let back = check(
        "model",
        "use crate::error::E;\nfn f() { crate::solver::step() }\n",
    );
    assert_eq!(back.len(), 1, "{back:?}");
    assert!(back[0].starts_with("f.rs:2:") && back[0].contains("crate::solver"));
    assert_eq!(check("table", "/// See [`crate::model::Fe`].\n").len(), 1);
    // Same line, later entry: back.
    assert_eq!(check("error", "use crate::table::Table;").len(), 1);
    // An undeclared target or module is reported.
    assert_eq!(check("model", "use crate::nowhere::X;").len(), 1);
    assert_eq!(check("nowhere", "").len(), 1);
    // Test items are skipped, including braces in strings, chars, comments
    // and raw strings inside them; code after them is still checked.
    let text = "#[cfg(test)]\nmod tests {\n    use crate::solver::x;\n    const A: &str = \"}\";\n    const B: char = '}';\n    // }\n    const C: &str = r#\"}\"#;\n    fn f<'a>(x: &'a str) {}\n}\nuse crate::solver::y;\n";
    let back = check("model", text);
    assert_eq!(back.len(), 1, "{back:?}");
    assert!(back[0].starts_with("f.rs:10:"), "{back:?}");
    assert!(
        check(
            "model",
            "#[cfg(test)]\nuse crate::solver::x;\nuse crate::error::E;"
        )
        .is_empty()
    );
    // A root re-export counts as its module.
    assert_eq!(check("error", "fn f() -> crate::TableError {}").len(), 1);
    assert!(check("model", "fn f() -> crate::Table {}").is_empty());
    // Another crate's `..._crate::` path is not ours.
    assert!(check("model", "use my_crate::solver::x;").is_empty());
}
