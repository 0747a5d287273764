//! The layering rule of `src/lib.rs`: from lower to higher, `sample`/`physics` < `model` <
//! `solve` < `monitor` < `io` < `config` < `report` < `sim` < `replay` < `daemon` < `cli`;
//! a module may use only the modules below it. This test reads every `crate::` path (and
//! `super::` paths that climb to the crate root) in the code of every file under `src/`
//! (comments and string literals are skipped) and fails naming the file, the line and
//! the offending import.

use std::path::{Path, PathBuf};

/// The layers, lowest first; modules on one line share a layer.
const LAYERS: &[&[&str]] = &[
    &["sample", "physics"],
    &["model"],
    &["solve"],
    &["monitor"],
    &["io"],
    &["config"],
    &["report"],
    &["sim"],
    &["replay"],
    &["daemon"],
    &["cli"],
];

fn rank(module: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&module))
}

/// The code of a Rust file with comments and the contents of string and char literals
/// blanked (newlines kept, so line numbers stay right).
fn code_only(src: &str) -> String {
    let b: Vec<char> = src.chars().collect();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    let blank = |c: char| if c == '\n' { '\n' } else { ' ' };
    while i < b.len() {
        let c = b[i];
        let next = b.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < b.len() && b[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0;
            while i < b.len() {
                if b[i] == '/' && b.get(i + 1) == Some(&'*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if b[i] == '*' && b.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(blank(b[i]));
                    i += 1;
                }
            }
        } else if c == 'r'
            && (next == Some('"') || next == Some('#'))
            && !b
                .get(i.wrapping_sub(1))
                .is_some_and(|p| p.is_alphanumeric() || *p == '_')
        {
            // Raw string r"..." or r#"..."#.
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&'"') {
                out.push(c);
                i += 1;
                continue;
            }
            out.push_str(&" ".repeat(j + 1 - i));
            i = j + 1;
            while i < b.len() {
                if b[i] == '"' && (0..hashes).all(|k| b.get(i + 1 + k) == Some(&'#')) {
                    out.push_str(&" ".repeat(1 + hashes));
                    i += 1 + hashes;
                    break;
                }
                out.push(blank(b[i]));
                i += 1;
            }
        } else if c == '"' {
            out.push(' ');
            i += 1;
            while i < b.len() {
                if b[i] == '\\' {
                    out.push(' ');
                    if let Some(&e) = b.get(i + 1) {
                        out.push(blank(e));
                    }
                    i += 2;
                } else if b[i] == '"' {
                    out.push(' ');
                    i += 1;
                    break;
                } else {
                    out.push(blank(b[i]));
                    i += 1;
                }
            }
        } else if c == '\'' {
            // A char literal ('x', '\n', '\u{..}') or a lifetime ('a).
            let lit_end = if next == Some('\\') {
                (i + 2..b.len().min(i + 12)).find(|&k| b[k] == '\'')
            } else if b.get(i + 2) == Some(&'\'') {
                Some(i + 2)
            } else {
                None
            };
            match lit_end {
                Some(end) => {
                    out.push_str(&" ".repeat(end + 1 - i));
                    i = end + 1;
                }
                None => {
                    out.push(c);
                    i += 1;
                }
            }
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

/// The identifier at the start of `s` (after spaces).
fn ident(s: &str) -> &str {
    let s = s.trim_start();
    let end = s
        .find(|c: char| !(c.is_alphanumeric() || c == '_'))
        .unwrap_or(s.len());
    &s[..end]
}

/// The first path segments of a `{a, b::c, d::{e, f}}` group (the text after `{`).
fn group_heads(s: &str) -> Vec<String> {
    let mut heads = Vec::new();
    let mut depth = 0;
    let mut start = true;
    for (k, c) in s.char_indices() {
        if start && depth == 0 {
            let id = ident(&s[k..]);
            if !id.is_empty() {
                heads.push(id.to_string());
                start = false;
            }
        }
        match c {
            '{' => depth += 1,
            '}' if depth == 0 => break,
            '}' => depth -= 1,
            ',' if depth == 0 => start = true,
            _ => {}
        }
    }
    heads
}

/// (line, top-level module, the path as written) for every path into the crate root.
fn imports(code: &str, module_depth: usize) -> Vec<(usize, String, String)> {
    let mut found = Vec::new();
    let bytes = code.as_bytes();
    let is_ident = |c: u8| c.is_ascii_alphanumeric() || c == b'_' || c == b'$';
    for (lineno, line) in code.lines().enumerate() {
        let lb = line.as_bytes();
        let mut k = 0;
        while k < line.len() {
            let rest = &line[k..];
            let boundary = k == 0 || !is_ident(lb[k - 1]);
            let (hit, after) = if boundary && rest.starts_with("crate::") {
                (true, k + "crate::".len())
            } else if boundary && rest.starts_with("super::") {
                // `super::` climbs one module per segment; it reaches the crate root
                // when it climbs past the file's own module path.
                let mut j = k;
                let mut climbs = 0;
                while line[j..].starts_with("super::") {
                    climbs += 1;
                    j += "super::".len();
                }
                (climbs >= module_depth, j)
            } else {
                (false, k + 1)
            };
            if hit {
                let tail = &line[after..];
                let written_end = tail
                    .find(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
                    .unwrap_or(tail.len());
                let written = format!("{}{}", &line[k..after], &tail[..written_end]);
                if let Some(group) = tail.strip_prefix('{') {
                    // The group may span lines: take the text to its closing brace.
                    let offset = line.as_ptr() as usize - bytes.as_ptr() as usize;
                    let from = offset + after + 1;
                    for h in group_heads(&code[from..]) {
                        found.push((lineno + 1, h.clone(), format!("{written}{{{h}..}}")));
                    }
                    let _ = group;
                } else {
                    let id = ident(tail);
                    if !id.is_empty() {
                        found.push((lineno + 1, id.to_string(), written));
                    }
                }
                k = after;
            } else {
                k = after.max(k + 1);
            }
        }
    }
    found
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The file's top-level module and how deep its own module sits below the crate root
/// (`src/io.rs` and `src/io/mod.rs`: 1; `src/io/trace.rs`: 2).
fn module_of(src: &Path, file: &Path) -> Option<(String, usize)> {
    let rel = file.strip_prefix(src).ok()?;
    let parts: Vec<String> = rel
        .iter()
        .map(|c| c.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    if parts.len() == 1 && (parts[0] == "lib" || parts[0] == "main") {
        return None;
    }
    let depth = parts.len() - usize::from(parts.last().is_some_and(|l| l == "mod"));
    Some((parts[0].clone(), depth.max(1)))
}

fn violations(src: &Path) -> (Vec<String>, usize) {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    files.sort();
    let mut bad = Vec::new();
    let mut checked = 0;
    for f in &files {
        let Some((module, depth)) = module_of(src, f) else {
            continue;
        };
        let shown = f.strip_prefix(src.parent().unwrap()).unwrap().display();
        let Some(own) = rank(&module) else {
            bad.push(format!(
                "{shown}: module `{module}` is not in the layering rule (src/lib.rs, tests/layers.rs)"
            ));
            continue;
        };
        let code = code_only(&std::fs::read_to_string(f).unwrap());
        for (line, target, written) in imports(&code, depth) {
            checked += 1;
            match rank(&target) {
                Some(r) if r <= own => {}
                Some(_) => bad.push(format!(
                    "{shown}:{line}: `{module}` imports `{written}`, a layer above it"
                )),
                // `super::` inside an inline module (`mod tests`) climbs less far than
                // the file's depth says; only a `crate::` path is surely at the root.
                None if !written.starts_with("crate::") => {}
                None => {
                    // A crate-root item that is not a module (none today) or a typo.
                    bad.push(format!(
                        "{shown}:{line}: `{written}` names `{target}`, which is not a layered module"
                    ))
                }
            }
        }
    }
    (bad, checked)
}

#[test]
fn no_module_imports_one_above_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let (bad, checked) = violations(&src);
    assert!(
        checked > 100,
        "only {checked} crate paths found: the scan is broken"
    );
    assert!(
        bad.is_empty(),
        "{} import(s) break the layering rule of src/lib.rs:\n{}",
        bad.len(),
        bad.join("\n")
    );
}

/// The scanner itself: paths in comments and strings do not count, groups and `super`
/// climbs do.
#[test]
fn scanner_finds_real_paths_only() {
    let code = code_only(
        "// use crate::cli::x;\n/* crate::daemon */ let s = \"crate::cli\";\nuse crate::{io::trace, \n  monitor::{a, b}};\nfn f<'a>(c: char) { let _ = 'x'; super::super::report::f(); }\nlet r = r#\"crate::sim\"#;\n",
    );
    let found: Vec<(usize, String)> = imports(&code, 2)
        .into_iter()
        .map(|(l, m, _)| (l, m))
        .collect();
    assert_eq!(
        found,
        vec![
            (3, "io".to_string()),
            (3, "monitor".to_string()),
            (5, "report".to_string())
        ]
    );
    // One `super::` from src/io/trace.rs stays inside `io`.
    assert!(imports("use super::payload;", 2).is_empty());
    assert_eq!(imports("use super::payload;", 1).len(), 1);
}
