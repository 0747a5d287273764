//! The layering rule of `src/lib.rs`: from lower to higher, `sample`/`physics` < `model` <
//! `solve` < `monitor` < `io` < `config` < `alarm` < `report` < `sim` < `replay` < `daemon` <
//! `cli`;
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
    &["alarm"],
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

// ---------------------------------------------------------------------------------
// No import cycles between the files of one module.
//
// Inside a module folder (`src/monitor/`, `src/io/payload/`, and the crate root
// `src/` itself) each file or sub-folder is a node; a path in one of them that names a
// sibling (`super::b`, `crate::monitor::b`, `self::` paths that climb back, and an item
// its `mod.rs` re-exports from `b`) is an edge. A cycle (a uses b, b uses a, or
// longer) means neither can be read or changed without the other: the files are one
// concept split badly, or two concepts tangled.

/// Import cycles between the files of one module that are known and tolerated: none.
/// A new entry needs a reason; the test fails for any cycle not listed here and for
/// any entry that no longer applies.
const KNOWN_CYCLES: &[(&str, &[&str])] = &[];

/// A module's name in paths: `a.rs` and `a/` are both `a`.
fn node_name(entry: &str) -> &str {
    entry.trim_end_matches('/').trim_end_matches(".rs")
}

/// The module path a file defines (`src/io/payload/mod.rs`: `io::payload`,
/// `src/io/trace.rs`: `io::trace`, `src/lib.rs`: the root).
fn module_path(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap();
    let mut parts: Vec<String> = rel
        .iter()
        .map(|c| c.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    if parts
        .last()
        .is_some_and(|l| l == "mod" || (parts.len() == 1 && (l == "lib" || l == "main")))
    {
        parts.pop();
    }
    parts
}

/// The paths of a use tree or path at the start of `s` (`a::b::{c, d::{e as f}}`), each
/// as its segments, the last being the name it is known by (`f` for `e as f`); `prefix`
/// is prepended. Stops at anything that is not part of a path (`::<`, `(`, ...).
fn path_tree(s: &str, prefix: Vec<String>) -> Vec<Vec<String>> {
    fn tree(b: &[u8], i: &mut usize, mut path: Vec<String>, out: &mut Vec<Vec<String>>) {
        let skip = |i: &mut usize| {
            while *i < b.len() && b[*i].is_ascii_whitespace() {
                *i += 1;
            }
        };
        loop {
            skip(i);
            if b.get(*i) == Some(&b'{') {
                *i += 1;
                loop {
                    tree(b, i, path.clone(), out);
                    skip(i);
                    match b.get(*i) {
                        Some(b',') => *i += 1,
                        Some(b'}') => {
                            *i += 1;
                            return;
                        }
                        _ => return,
                    }
                    skip(i);
                    if b.get(*i) == Some(&b'}') {
                        *i += 1;
                        return;
                    }
                }
            }
            let start = *i;
            while *i < b.len() && (b[*i].is_ascii_alphanumeric() || b[*i] == b'_' || b[*i] == b'*')
            {
                *i += 1;
            }
            if start == *i {
                if !path.is_empty() {
                    out.push(path);
                }
                return;
            }
            path.push(String::from_utf8_lossy(&b[start..*i]).into_owned());
            let mut j = *i;
            while j < b.len() && b[j].is_ascii_whitespace() {
                j += 1;
            }
            if b[j..].starts_with(b"::") && !b[j + 2..].starts_with(b"<") {
                *i = j + 2;
                continue;
            }
            if b[j..].starts_with(b"as") && b.get(j + 2).is_some_and(|c| c.is_ascii_whitespace()) {
                let mut k = j + 2;
                while k < b.len() && b[k].is_ascii_whitespace() {
                    k += 1;
                }
                let a = k;
                while k < b.len() && (b[k].is_ascii_alphanumeric() || b[k] == b'_') {
                    k += 1;
                }
                if k > a {
                    *path.last_mut().unwrap() = String::from_utf8_lossy(&b[a..k]).into_owned();
                    *i = k;
                }
            }
            out.push(path);
            return;
        }
    }
    let mut out = Vec::new();
    let mut i = 0;
    tree(s.as_bytes(), &mut i, prefix, &mut out);
    out
}

/// The inline modules of a file's code (`mod tests { ... }`): (start, end, name).
fn inline_modules(code: &str) -> Vec<(usize, usize, String)> {
    let b = code.as_bytes();
    let mut found = Vec::new();
    let mut open: Vec<(usize, usize, String)> = Vec::new(); // (depth, start, name)
    let mut depth = 0;
    let mut k = 0;
    while k < b.len() {
        let boundary = k == 0 || !(b[k - 1].is_ascii_alphanumeric() || b[k - 1] == b'_');
        if boundary && b[k..].starts_with(b"mod ") {
            let name = ident(&code[k + 4..]);
            let after = code[k + 4..].trim_start();
            let rest = after[name.len()..].trim_start();
            if !name.is_empty() && rest.starts_with('{') {
                let brace = code.len() - rest.len();
                open.push((depth, brace, name.to_string()));
                depth += 1;
                k = brace + 1;
                continue;
            }
        }
        match b[k] {
            b'{' => depth += 1,
            b'}' => {
                depth -= 1;
                if open.last().is_some_and(|o| o.0 == depth) {
                    let (_, start, name) = open.pop().unwrap();
                    found.push((start, k, name));
                }
            }
            _ => {}
        }
        k += 1;
    }
    found
}

/// Every path into the crate in a file's code, resolved to absolute segments (without
/// `crate`), with its line and the path as written.
fn crate_paths(code: &str, own: &[String]) -> Vec<(usize, Vec<String>, String)> {
    let inline = inline_modules(code);
    let b = code.as_bytes();
    let mut out = Vec::new();
    let mut k = 0;
    while k < b.len() {
        let boundary = k == 0 || !(b[k - 1].is_ascii_alphanumeric() || b[k - 1] == b'_');
        let rest = &code[k..];
        let head = ["crate::", "super::", "self::"]
            .into_iter()
            .find(|h| rest.starts_with(h));
        let (true, Some(head)) = (boundary, head) else {
            k += 1;
            continue;
        };
        // The module the path is written in: the file's, plus any inline modules.
        let mut base: Vec<String> = own.to_vec();
        base.extend(
            inline
                .iter()
                .filter(|(s, e, _)| *s < k && k < *e)
                .map(|(_, _, n)| n.clone()),
        );
        let mut j = k + head.len();
        let prefix = match head {
            "crate::" => Vec::new(),
            "self::" => base,
            _ => {
                base.pop();
                while code[j..].starts_with("super::") {
                    base.pop();
                    j += "super::".len();
                }
                base
            }
        };
        let line = code[..k].matches('\n').count() + 1;
        let end = code[j..]
            .find(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
            .map_or(code.len(), |e| j + e);
        for p in path_tree(&code[j..], prefix) {
            out.push((line, p, code[k..end].to_string()));
        }
        k = j;
    }
    out
}

/// What a folder's `mod.rs` (or `lib.rs`) imports by a relative path, which its
/// children can name as `super::Item`: item name -> the path's first segment
/// (`pub use fleet::{FleetSettings, Role};` gives `Role` -> `fleet`).
fn reexports(code: &str) -> std::collections::BTreeMap<String, String> {
    let mut map = std::collections::BTreeMap::new();
    for (k, _) in code.match_indices("use ") {
        let b = code.as_bytes();
        if k > 0 && (b[k - 1].is_ascii_alphanumeric() || b[k - 1] == b'_') {
            continue;
        }
        let tree = code[k + 4..].trim_start();
        let tree = tree.strip_prefix("self::").unwrap_or(tree);
        for p in path_tree(tree, Vec::new()) {
            if p.len() >= 2 && p[0] != "crate" && p[0] != "super" {
                map.insert(p.last().unwrap().clone(), p[0].clone());
            }
        }
    }
    map
}

/// One import between siblings: from, to, and where (file:line `path`).
type Edge = (String, String, String);

/// The edges between the children of the module folder `dir`.
fn sibling_edges(src: &Path, dir: &Path) -> (Vec<String>, Vec<Edge>) {
    let own = module_path(src, &dir.join("mod.rs"));
    let mut children = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        if p.is_dir() {
            children.push(format!("{name}/"));
        } else if name.ends_with(".rs") && !["mod.rs", "lib.rs", "main.rs"].contains(&name.as_str())
        {
            children.push(name);
        }
    }
    children.sort();
    let parent = ["mod.rs", "lib.rs"]
        .iter()
        .map(|f| dir.join(f))
        .find(|p| p.exists());
    let reexported = parent
        .map(|p| reexports(&code_only(&std::fs::read_to_string(p).unwrap())))
        .unwrap_or_default();
    let mut edges = Vec::new();
    for child in &children {
        let from = node_name(child);
        let mut files = Vec::new();
        let p = dir.join(child.trim_end_matches('/'));
        if p.is_dir() {
            rust_files(&p, &mut files);
        } else {
            files.push(p);
        }
        files.sort();
        for f in files {
            let code = code_only(&std::fs::read_to_string(&f).unwrap());
            let shown = f.strip_prefix(src.parent().unwrap()).unwrap().display();
            for (line, path, written) in crate_paths(&code, &module_path(src, &f)) {
                if path.len() <= own.len() || path[..own.len()] != own[..] {
                    continue;
                }
                let next = &path[own.len()];
                let is_child = |n: &str| children.iter().any(|c| node_name(c) == n);
                let to = match reexported.get(next) {
                    _ if is_child(next) => next.clone(),
                    Some(c) if is_child(c) => c.clone(),
                    _ => continue,
                };
                if to != from {
                    let to = children.iter().find(|c| node_name(c) == to).unwrap();
                    edges.push((
                        child.clone(),
                        to.clone(),
                        format!("{shown}:{line} `{written}`"),
                    ));
                }
            }
        }
    }
    (children, edges)
}

/// The groups of children that import each other (strongly connected, two or more),
/// each sorted, with the edges inside the group.
fn cycles(children: &[String], edges: &[Edge]) -> Vec<(Vec<String>, Vec<String>)> {
    let reach = |from: &str| {
        let mut seen = std::collections::BTreeSet::new();
        let mut todo = vec![from.to_string()];
        while let Some(n) = todo.pop() {
            for (a, b, _) in edges {
                if *a == n && seen.insert(b.clone()) {
                    todo.push(b.clone());
                }
            }
        }
        seen
    };
    let reached: Vec<_> = children.iter().map(|c| reach(c)).collect();
    let mut groups: Vec<(Vec<String>, Vec<String>)> = Vec::new();
    for (i, c) in children.iter().enumerate() {
        if !reached[i].contains(c) || groups.iter().any(|(g, _)| g.contains(c)) {
            continue;
        }
        let group: Vec<String> = children
            .iter()
            .enumerate()
            .filter(|(j, d)| reached[i].contains(*d) && reached[*j].contains(c))
            .map(|(_, d)| d.clone())
            .collect();
        let mut inside: Vec<String> = Vec::new();
        for (a, b, at) in edges {
            if group.contains(a) && group.contains(b) {
                let e = format!("{a} -> {b}");
                if !inside.iter().any(|x| x.starts_with(&format!("{e} "))) {
                    inside.push(format!("{e} ({at})"));
                }
            }
        }
        groups.push((group, inside));
    }
    groups
}

/// Every module folder under `src/`, and `src/` itself.
fn module_dirs(dir: &Path, out: &mut Vec<PathBuf>) {
    out.push(dir.to_path_buf());
    let mut subs: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .collect();
    subs.sort();
    for s in subs {
        module_dirs(&s, out);
    }
}

#[test]
fn no_import_cycle_between_the_files_of_a_module() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = root.join("src");
    let mut dirs = Vec::new();
    module_dirs(&src, &mut dirs);
    let mut problems = Vec::new();
    let mut found: Vec<(String, Vec<String>)> = Vec::new();
    let mut edge_count = 0;
    for dir in &dirs {
        let shown = dir.strip_prefix(root).unwrap().display().to_string();
        let (children, edges) = sibling_edges(&src, dir);
        edge_count += edges.len();
        for (group, inside) in cycles(&children, &edges) {
            let known = KNOWN_CYCLES.iter().any(|(m, g)| {
                *m == shown && g.iter().copied().eq(group.iter().map(|s| s.as_str()))
            });
            if !known {
                problems.push(format!(
                    "{shown}: {} import each other (a new cycle; make one depend on the other only):\n    {}",
                    group.join(", "),
                    inside.join("\n    ")
                ));
            }
            found.push((shown.clone(), group));
        }
    }
    for (m, g) in KNOWN_CYCLES {
        if !found
            .iter()
            .any(|(fm, fg)| fm == m && fg.iter().map(|s| s.as_str()).eq(g.iter().copied()))
        {
            problems.push(format!(
                "{m}: the known cycle {} is gone or changed: update or remove its entry in KNOWN_CYCLES (tests/layers.rs)",
                g.join(", ")
            ));
        }
    }
    assert!(
        edge_count > 50,
        "only {edge_count} imports between sibling files found: the scan is broken"
    );
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// The cycle scanner itself: groups, `as`, `self`, `super` climbs, inline modules and
/// re-exports.
#[test]
fn cycle_scanner_resolves_paths() {
    let own: Vec<String> = vec!["monitor".into(), "evaluate".into()];
    let paths: Vec<Vec<String>> = crate_paths(
        "use super::{diagnosis::{self, D as E}, quality};\nfn f() { crate::io::trace::g::<u8>(); self::x::y(); }\nmod tests { use super::super::machine::M; }\n",
        &own,
    )
    .into_iter()
    .map(|(_, p, _)| p)
    .collect();
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    assert_eq!(
        paths,
        vec![
            s(&["monitor", "diagnosis", "self"]),
            s(&["monitor", "diagnosis", "E"]),
            s(&["monitor", "quality"]),
            s(&["io", "trace", "g"]),
            s(&["monitor", "evaluate", "x", "y"]),
            s(&["monitor", "machine", "M"]),
        ]
    );
    let re = reexports("pub mod a;\npub use a::{A, B as C};\npub use self::b::D;\nuse c::E;\n");
    assert_eq!(re.get("A").map(String::as_str), Some("a"));
    assert_eq!(re.get("C").map(String::as_str), Some("a"));
    assert_eq!(re.get("D").map(String::as_str), Some("b"));
    assert_eq!(re.get("E").map(String::as_str), Some("c"));
    let n = |v: &[&str]| s(v);
    let e = |a: &str, b: &str| (a.to_string(), b.to_string(), String::new());
    let groups = cycles(
        &n(&["a.rs", "b.rs", "c/", "d.rs"]),
        &[
            e("a.rs", "b.rs"),
            e("b.rs", "c/"),
            e("c/", "a.rs"),
            e("d.rs", "a.rs"),
        ],
    );
    assert_eq!(groups.len(), 1);
    assert_eq!(groups[0].0, n(&["a.rs", "b.rs", "c/"]));
}

// ---------------------------------------------------------------------------------
// No file under src/ over 800 lines: a file longer than that holds more than one
// concept, or one a reader cannot keep in mind.

/// Most lines of a file under `src/`.
const MAX_LINES: usize = 800;

/// Files tolerated over [`MAX_LINES`]: none. An entry must be exact: a file that is
/// split fails until its entry is removed.
const OVERSIZED: &[&str] = &[];

#[test]
fn no_source_file_over_800_lines() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rust_files(&root.join("src"), &mut files);
    files.sort();
    let mut problems = Vec::new();
    let mut long = Vec::new();
    for f in &files {
        let shown = f.strip_prefix(root).unwrap().display().to_string();
        let lines = std::fs::read_to_string(f).unwrap().lines().count();
        if lines > MAX_LINES {
            if !OVERSIZED.contains(&shown.as_str()) {
                problems.push(format!(
                    "{shown} has {lines} lines, more than {MAX_LINES}: split it by concept"
                ));
            }
            long.push(shown);
        }
    }
    for f in OVERSIZED {
        if !long.iter().any(|l| l == f) {
            problems.push(format!(
                "{f} is no longer over {MAX_LINES} lines (or is gone): remove it from OVERSIZED (tests/layers.rs)"
            ));
        }
    }
    assert!(files.len() > 50, "only {} files found", files.len());
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}
