//! What a panic (a bug) prints: one line with the message and where, the file named
//! relative to its crate (`zenoh-transport-1.10.2/src/x.rs`, `src/daemon/shell.rs`),
//! never the build machine's absolute paths (home directory, registry location).

/// Installs the panic hook of the binary.
pub fn install_hook() {
    std::panic::set_hook(Box::new(|info| {
        let p = info.payload();
        let msg = p
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| p.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic without a message".into());
        let at = info
            .location()
            .map(|l| format!(" at {}:{}", crate_relative(l.file()), l.line()))
            .unwrap_or_default();
        eprintln!("spiralwatch: internal error (a bug, please report it){at}: {msg}");
    }));
}

/// A source path relative to its crate: from the directory that holds the last `src/`
/// on (`/home/u/.cargo/registry/src/index/zenoh-1.10.2/src/net.rs` gives
/// `zenoh-1.10.2/src/net.rs`); relative paths are kept.
pub fn crate_relative(path: &str) -> &str {
    if !path.starts_with('/') {
        return path;
    }
    let Some(i) = path.rfind("/src/") else {
        return path.rsplit('/').next().unwrap_or(path);
    };
    match path[..i].rfind('/') {
        Some(j) => &path[j + 1..],
        None => &path[i + 1..],
    }
}

#[cfg(test)]
mod tests {
    use super::crate_relative;

    #[test]
    fn build_machine_paths_are_cut_to_the_crate() {
        assert_eq!(
            crate_relative(
                "/root/.cargo/registry/src/index.crates.io-1949cf8c6b5b557f/zenoh-1.10.2/src/net/mod.rs"
            ),
            "zenoh-1.10.2/src/net/mod.rs"
        );
        assert_eq!(crate_relative("src/daemon/shell.rs"), "src/daemon/shell.rs");
        assert_eq!(
            crate_relative("/rustc/59807616e/library/core/src/option.rs"),
            "core/src/option.rs"
        );
        assert_eq!(crate_relative("/build/x.rs"), "x.rs");
    }
}
