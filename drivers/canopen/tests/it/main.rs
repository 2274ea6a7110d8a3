//! The crate's integration tests, one binary: the simulated drive and the master over the
//! loopback bus, the core against the Python `canopen` package, and the SocketCAN transport.

mod common;
mod loopback;
mod reference;
mod socketcan;
