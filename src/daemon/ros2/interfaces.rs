//! `[ros2] interfaces`: the addresses DDS discovery and data are restricted to (RustDDS
//! `with_only_networks`), from interface names or addresses.

use std::net::IpAddr;

/// An entry of `[ros2] interfaces` that does not name a usable interface.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum InterfaceError {
    /// No interface of that name on this host.
    #[error(
        "ros2.interfaces: there is no network interface {name:?} on this host (it has {have:?})."
    )]
    NoSuchInterface {
        /// The entry.
        name: String,
        /// The interfaces this host has.
        have: Vec<String>,
    },
    /// The interface exists but has no IP address.
    #[error("ros2.interfaces: the network interface {0:?} has no IP address.")]
    NoAddress(String),
}

/// The addresses of `[ros2] interfaces` entries: an IP address as it is, an interface
/// name as its addresses.
pub fn interface_addresses(entries: &[String]) -> Result<Vec<IpAddr>, InterfaceError> {
    let mut out = Vec::new();
    let mut ifaces = None;
    for e in entries {
        if let Ok(ip) = e.parse::<IpAddr>() {
            out.push(ip);
            continue;
        }
        let all = ifaces.get_or_insert_with(netdev::get_interfaces);
        let Some(i) = all.iter().find(|i| &i.name == e) else {
            return Err(InterfaceError::NoSuchInterface {
                name: e.clone(),
                have: all.iter().map(|i| i.name.clone()).collect(),
            });
        };
        let before = out.len();
        out.extend(i.ipv4.iter().map(|n| IpAddr::V4(n.addr())));
        out.extend(i.ipv6.iter().map(|n| IpAddr::V6(n.addr())));
        if out.len() == before {
            return Err(InterfaceError::NoAddress(e.clone()));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interfaces_resolve_or_are_named() {
        assert_eq!(
            interface_addresses(&["127.0.0.1".into()]).unwrap(),
            vec!["127.0.0.1".parse::<IpAddr>().unwrap()]
        );
        let e = interface_addresses(&["no-such-if0".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("no-such-if0"), "{e}");
    }
}
