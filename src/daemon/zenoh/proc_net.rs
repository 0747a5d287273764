//! The TCP endpoints the daemon listens on, read from the kernel (`/proc/self/fd` and
//! `/proc/self/net/tcp{,6}`): with `tcp/ADDR:0` the system chooses the port, and
//! whoever connects (an operator, a test) reads it in the log.

/// The TCP endpoints this process listens on (`tcp/ADDR:PORT`), read from the kernel:
/// the sockets in `/proc/self/fd` that `/proc/self/net/tcp{,6}` lists as listening.
/// Zenoh is the daemon's only listener, so these are its endpoints, with the port the
/// system chose for `:0`. Empty where `/proc` is not available.
pub fn bound_tcp_endpoints() -> Vec<String> {
    let mut inodes = std::collections::BTreeSet::new();
    if let Ok(dir) = std::fs::read_dir("/proc/self/fd") {
        for e in dir.flatten() {
            if let Ok(target) = std::fs::read_link(e.path()) {
                let t = target.to_string_lossy();
                if let Some(n) = t
                    .strip_prefix("socket:[")
                    .and_then(|r| r.strip_suffix(']'))
                    .and_then(|n| n.parse::<u64>().ok())
                {
                    inodes.insert(n);
                }
            }
        }
    }
    let mut out = Vec::new();
    for table in ["/proc/self/net/tcp", "/proc/self/net/tcp6"] {
        let Ok(text) = std::fs::read_to_string(table) else {
            continue;
        };
        for line in text.lines().skip(1) {
            let f: Vec<&str> = line.split_whitespace().collect();
            // sl local_address rem_address st tx:rx tr:when retrnsmt uid timeout inode
            if f.len() < 10 || f[3] != "0A" {
                continue;
            }
            let Ok(inode) = f[9].parse::<u64>() else {
                continue;
            };
            if !inodes.contains(&inode) {
                continue;
            }
            if let Some(addr) = proc_net_addr(f[1]) {
                out.push(format!("tcp/{addr}"));
            }
        }
    }
    out.sort();
    out.dedup();
    out
}

/// `0100007F:1F90` (IPv4) or 32 hex digits + port (IPv6), as `/proc/net/tcp` writes a
/// local address (each 32-bit word in host byte order).
fn proc_net_addr(field: &str) -> Option<std::net::SocketAddr> {
    let (ip, port) = field.split_once(':')?;
    let port = u16::from_str_radix(port, 16).ok()?;
    let words: Vec<u32> = (0..ip.len() / 8)
        .map(|k| u32::from_str_radix(&ip[8 * k..8 * k + 8], 16).ok())
        .collect::<Option<_>>()?;
    let ip: std::net::IpAddr = match words.as_slice() {
        [w] => std::net::Ipv4Addr::from(w.to_ne_bytes()).into(),
        [a, b, c, d] => {
            let mut bytes = [0u8; 16];
            for (k, w) in [a, b, c, d].iter().enumerate() {
                bytes[4 * k..4 * k + 4].copy_from_slice(&w.to_ne_bytes());
            }
            std::net::Ipv6Addr::from(bytes).into()
        }
        _ => return None,
    };
    Some(std::net::SocketAddr::new(ip, port))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The kernel's view of our own listening socket is read back exactly.
    #[test]
    fn bound_endpoints_include_a_listener_of_ours() {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let port = l.local_addr().unwrap().port();
        let eps = bound_tcp_endpoints();
        if std::path::Path::new("/proc/self/net/tcp").exists() {
            assert!(eps.contains(&format!("tcp/127.0.0.1:{port}")), "{eps:?}");
        }
        assert_eq!(
            proc_net_addr("0100007F:1F90"),
            Some("127.0.0.1:8080".parse().unwrap())
        );
    }
}
