//! How the node's DDS participant is discovered: the ROS 2 discovery range and domain id.
//!
//! `ROS_AUTOMATIC_DISCOVERY_RANGE` (Iron and later) and `ROS_DOMAIN_ID` are honoured (the
//! legacy `ROS_LOCALHOST_ONLY=1` agrees with the default). Unlike ROS 2 (default SUBNET), the twin defaults to
//! LOCALHOST: a digital twin on a laptop must not show up on the machine's field network.
//!
//! # Localhost-only with RustDDS
//! RustDDS has no "localhost" switch; [`rustdds::DomainParticipantBuilder::with_only_networks`]
//! with `127.0.0.1` restricts multicast joins, multicast sends and the advertised unicast
//! locators to the loopback interface, and `same_host_loopback` (on by default) also sends
//! SPDP announcements to the well-known unicast ports on 127.0.0.1, so peers on the same host
//! find the node even where loopback has no multicast. What it does not do: the unicast
//! sockets still bind to 0.0.0.0, so a remote host that already knows the ports could send
//! to them; nothing from this node is advertised or multicast beyond the host.

use anyhow::{bail, Context, Result};
use rustdds::{DomainParticipant, DomainParticipantBuilder};
use std::net::Ipv4Addr;

/// Which peers may discover the node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DiscoveryRange {
    /// Only participants on this host (loopback).
    Localhost,
    /// Every network interface (multicast on the local subnets).
    Subnet,
}

impl DiscoveryRange {
    /// Parses the `--discovery` flag or the `ROS_AUTOMATIC_DISCOVERY_RANGE` value (absent or
    /// `SYSTEM_DEFAULT`: localhost).
    pub fn resolve(flag: Option<&str>) -> Result<Self> {
        match flag.map(|s| s.trim().to_ascii_lowercase()).as_deref() {
            None | Some("") | Some("localhost") | Some("system_default") => Ok(Self::Localhost),
            Some("subnet") => Ok(Self::Subnet),
            Some("off") => bail!(
                "discovery range OFF would leave the node unreachable; use `--no-ros` to run without ROS 2"
            ),
            Some(other) => bail!(
                "discovery range '{other}' is not supported: use 'localhost' (default) or 'subnet' \
                 (ROS_STATIC_PEERS is not supported)"
            ),
        }
    }
}

impl std::fmt::Display for DiscoveryRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Localhost => "localhost",
            Self::Subnet => "subnet",
        })
    }
}

/// The DDS domain from `ROS_DOMAIN_ID` (default 0). RTPS port numbers limit it to 0–232.
pub fn domain_id(env: Option<&str>) -> Result<u16> {
    match env.map(str::trim) {
        None | Some("") => Ok(0),
        Some(s) => {
            let id: u16 = s
                .parse()
                .with_context(|| format!("ROS_DOMAIN_ID '{s}' is not a number from 0 to 232"))?;
            if id > 232 {
                bail!("ROS_DOMAIN_ID {id} is out of range: 0 to 232 (RTPS port mapping)");
            }
            Ok(id)
        }
    }
}

/// Builds the node's participant for this range and domain.
pub fn participant(range: DiscoveryRange, domain: u16) -> Result<DomainParticipant> {
    let mut b = DomainParticipantBuilder::new(domain);
    if range == DiscoveryRange::Localhost {
        b = b.with_only_networks([Ipv4Addr::LOCALHOST]);
    }
    b.build()
        .with_context(|| format!("creating the DDS participant (domain {domain}, {range})"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_and_domains_parse_like_ros2() {
        assert_eq!(
            DiscoveryRange::resolve(None).unwrap(),
            DiscoveryRange::Localhost
        );
        assert_eq!(
            DiscoveryRange::resolve(Some("SUBNET")).unwrap(),
            DiscoveryRange::Subnet
        );
        assert_eq!(
            DiscoveryRange::resolve(Some("LOCALHOST")).unwrap(),
            DiscoveryRange::Localhost
        );
        assert!(DiscoveryRange::resolve(Some("OFF")).is_err());
        assert!(DiscoveryRange::resolve(Some("lan")).is_err());
        assert_eq!(domain_id(None).unwrap(), 0);
        assert_eq!(domain_id(Some("42")).unwrap(), 42);
        assert!(domain_id(Some("233")).is_err());
        assert!(domain_id(Some("x")).is_err());
    }
}
