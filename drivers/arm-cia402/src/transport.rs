//! Which bus a process opens: `--bus socketcan:can0` (a real or vcan interface) or
//! `--bus dgram:/some/dir` (the datagram bus between processes of one machine; the default is
//! `dgram:<ipc root>/<instance>-can0`, so a graph's processes meet without configuration).

use std::path::PathBuf;

use stack_canopen::bus::{Bus, BusError};
use stack_canopen::datagram::DatagramBus;
use stack_canopen::socketcan::SocketCanBus;
use stack_config::{AnyConfig, ArmConfig};
use stack_shell::Joined;

/// A bus option that cannot be used; the message names the option and what it expects.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BusArgError {
    /// `--bus` is neither `socketcan:IF` nor `dgram:DIR`.
    #[error("--bus: expected socketcan:<interface> or dgram:<directory>, found {found:?}")]
    Bus {
        /// The value given.
        found: String,
    },
    /// `--nodes` is not two distinct node ids in 1..=127.
    #[error("--nodes: expected two distinct node ids in 1..=127 like 1,2, found {found:?}")]
    Nodes {
        /// The value given.
        found: String,
    },
    /// `--counts-per-rev 0`.
    #[error("--counts-per-rev: expected a positive count, found 0")]
    CountsPerRev,
}

/// A parsed `--bus` value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BusSpec {
    /// A SocketCAN interface.
    SocketCan(String),
    /// A datagram bus directory.
    Datagram(PathBuf),
}

impl BusSpec {
    /// Parses `socketcan:IF` or `dgram:DIR`; the error names the option and what it expects.
    pub fn parse(s: &str) -> Result<Self, BusArgError> {
        let bad = || BusArgError::Bus { found: s.into() };
        match s.split_once(':') {
            Some(("socketcan", i)) if !i.is_empty() => Ok(BusSpec::SocketCan(i.to_string())),
            Some(("dgram", d)) if !d.is_empty() => Ok(BusSpec::Datagram(PathBuf::from(d))),
            _ => Err(bad()),
        }
    }

    /// The default bus of a graph: a datagram directory beside its iceoryx2 files.
    pub fn default_for(root: &str, instance: &str) -> Self {
        BusSpec::Datagram(PathBuf::from(root).join(format!("{instance}-can0")))
    }

    /// Opens it.
    pub fn open(&self) -> Result<Box<dyn Bus>, BusError> {
        Ok(match self {
            BusSpec::SocketCan(i) => Box::new(SocketCanBus::open(i)?),
            BusSpec::Datagram(d) => Box::new(DatagramBus::open(d)?),
        })
    }
}

impl std::fmt::Display for BusSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BusSpec::SocketCan(i) => write!(f, "socketcan:{i}"),
            BusSpec::Datagram(d) => write!(f, "dgram:{}", d.display()),
        }
    }
}

/// The bus options both arm processes take (the driver and the simulated drives must agree).
#[derive(Debug, Clone, clap::Args)]
pub struct BusArgs {
    /// The bus: socketcan:<interface> or dgram:<directory> (default: dgram:<ipc root>/<instance>-can0).
    #[arg(long)]
    pub bus: Option<String>,
    /// Node ids of the pivot's and the C-arc's drive.
    #[arg(long, default_value = "1,2")]
    pub nodes: String,
    /// Encoder increments per motor revolution (the drives' 0x6064 unit).
    #[arg(long, default_value_t = 1 << 20)]
    pub counts_per_rev: u32,
}

/// The command line both arm processes share: the process's and the bus's.
#[derive(Debug, Clone, clap::Args)]
pub struct DriveArgs {
    /// The process's arguments (the launcher's contract).
    #[command(flatten)]
    pub process: stack_shell::ProcessArgs,
    /// The bus's.
    #[command(flatten)]
    pub link: BusArgs,
}

/// What [`BusArgs`] resolve to for one graph.
#[derive(Debug, Clone, PartialEq)]
pub struct BusLink {
    /// The bus to open.
    pub spec: BusSpec,
    /// Node ids of the pivot's and the C-arc's drive.
    pub nodes: [u8; 2],
    /// Encoder increments per radian of the motor.
    pub counts_per_rad: f64,
}

impl BusArgs {
    /// The bus (the graph's datagram bus by default), the nodes and the encoder scale, or an
    /// error naming the option.
    pub fn resolve(&self, root: &str, instance: &str) -> Result<BusLink, BusArgError> {
        let spec = match &self.bus {
            Some(s) => BusSpec::parse(s)?,
            None => BusSpec::default_for(root, instance),
        };
        let nodes = parse_nodes(&self.nodes)?;
        if self.counts_per_rev == 0 {
            return Err(BusArgError::CountsPerRev);
        }
        Ok(BusLink {
            spec,
            nodes,
            counts_per_rad: self.counts_per_rev as f64 / std::f64::consts::TAU,
        })
    }
}

/// The arm config of the graph `j` joined and what `link` resolves to in it; ends the process in
/// a wheelchair graph or on a bus option that cannot be used.
pub fn arm_link<'j>(j: &'j Joined, link: &BusArgs) -> (&'j ArmConfig, BusLink) {
    let AnyConfig::FlexibleArm(cfg) = &j.scenario else {
        j.not_in("wheelchair")
    };
    let resolved = link
        .resolve(&j.graph.root, &j.graph.instance)
        .unwrap_or_else(|e| j.fail(&e.to_string()));
    (cfg, resolved)
}

/// Parses `--nodes 1,2`: two distinct node ids in 1..=127.
pub fn parse_nodes(s: &str) -> Result<[u8; 2], BusArgError> {
    let bad = || BusArgError::Nodes { found: s.into() };
    let v: Vec<u8> = s
        .split(',')
        .map(|p| p.trim().parse::<u8>())
        .collect::<Result<_, _>>()
        .map_err(|_| bad())?;
    match v[..] {
        [a, b] if a != b && (1..=127).contains(&a) && (1..=127).contains(&b) => Ok([a, b]),
        _ => Err(bad()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bus_and_node_options_parse_or_name_what_they_expect() {
        assert_eq!(
            BusSpec::parse("socketcan:can0"),
            Ok(BusSpec::SocketCan("can0".into()))
        );
        assert_eq!(
            BusSpec::parse("dgram:/tmp/x"),
            Ok(BusSpec::Datagram("/tmp/x".into()))
        );
        for bad in ["can0", "socketcan:", "udp:x", ""] {
            assert!(
                BusSpec::parse(bad)
                    .unwrap_err()
                    .to_string()
                    .starts_with("--bus: expected"),
                "{bad}"
            );
        }
        assert_eq!(parse_nodes("1,2"), Ok([1, 2]));
        assert_eq!(parse_nodes(" 5, 6"), Ok([5, 6]));
        for bad in ["1", "1,1", "0,2", "1,128", "a,b", "1,2,3"] {
            assert!(parse_nodes(bad).is_err(), "{bad}");
        }
        assert_eq!(
            parse_nodes("1,1").unwrap_err().to_string(),
            "--nodes: expected two distinct node ids in 1..=127 like 1,2, found \"1,1\""
        );
    }
}
