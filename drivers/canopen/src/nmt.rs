//! CiA 301 network management: the NMT node-control service (§7.2.8.3.1: COB-ID 0x000, two
//! bytes: command specifier, node id or 0 for all) and NMT error control by heartbeat
//! (§7.2.8.3.2: COB-ID 0x700 + node, one byte: the producer's NMT state; 0x00 is the boot-up
//! message).

use std::time::Duration;

use thiserror::Error;

use crate::frame::{Frame, NodeId, cob};

/// An NMT node-control command (CiA 301 Table 51: command specifiers).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NmtCommand {
    /// Start remote node: to Operational (cs 0x01).
    Start,
    /// Stop remote node: to Stopped (cs 0x02).
    Stop,
    /// Enter pre-operational (cs 0x80).
    EnterPreOperational,
    /// Reset node (cs 0x81).
    ResetNode,
    /// Reset communication (cs 0x82).
    ResetCommunication,
}

impl NmtCommand {
    /// The command specifier byte.
    pub fn specifier(self) -> u8 {
        match self {
            NmtCommand::Start => 0x01,
            NmtCommand::Stop => 0x02,
            NmtCommand::EnterPreOperational => 0x80,
            NmtCommand::ResetNode => 0x81,
            NmtCommand::ResetCommunication => 0x82,
        }
    }

    /// The command of a specifier byte.
    pub fn from_specifier(cs: u8) -> Option<Self> {
        Some(match cs {
            0x01 => NmtCommand::Start,
            0x02 => NmtCommand::Stop,
            0x80 => NmtCommand::EnterPreOperational,
            0x81 => NmtCommand::ResetNode,
            0x82 => NmtCommand::ResetCommunication,
            _ => return None,
        })
    }

    /// The NMT frame addressed to one node, or to all nodes with `None`.
    pub fn frame(self, node: Option<NodeId>) -> Frame {
        let target = node.map_or(0, NodeId::get);
        Frame::new(cob::NMT as u32, &[self.specifier(), target]).expect("two bytes, id 0")
    }
}

/// An NMT state as the heartbeat carries it (CiA 301 Table 55).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NmtState {
    /// 0x00: boot-up (Initialisation finished).
    BootUp,
    /// 0x04: Stopped.
    Stopped,
    /// 0x05: Operational.
    Operational,
    /// 0x7F: Pre-operational.
    PreOperational,
}

impl NmtState {
    /// The heartbeat byte.
    pub fn code(self) -> u8 {
        match self {
            NmtState::BootUp => 0x00,
            NmtState::Stopped => 0x04,
            NmtState::Operational => 0x05,
            NmtState::PreOperational => 0x7F,
        }
    }

    /// The state of a heartbeat byte (the toggle bit 7 is reserved for node guarding and
    /// masked off).
    pub fn from_code(code: u8) -> Option<Self> {
        Some(match code & 0x7F {
            0x00 => NmtState::BootUp,
            0x04 => NmtState::Stopped,
            0x05 => NmtState::Operational,
            0x7F => NmtState::PreOperational,
            _ => return None,
        })
    }
}

/// A frame that claims to be NMT or heartbeat but is not well formed.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum NmtError {
    /// NMT node control must have exactly two bytes.
    #[error("nmt frame: expected 2 data bytes, found {0}")]
    Length(usize),
    /// Unknown command specifier.
    #[error("nmt frame: expected command specifier 0x01, 0x02, 0x80, 0x81 or 0x82, found {0:#04x}")]
    Specifier(u8),
    /// Heartbeat must have exactly one byte.
    #[error("heartbeat from node {node}: expected 1 data byte, found {len}")]
    HeartbeatLength { node: u8, len: usize },
    /// Heartbeat state byte not one of the NMT states.
    #[error(
        "heartbeat from node {node}: expected state 0x00, 0x04, 0x05 or 0x7f, found {code:#04x}"
    )]
    HeartbeatState { node: u8, code: u8 },
}

/// Decodes an NMT node-control frame (id 0x000): the command and the addressed node (0 = all).
pub fn decode_command(frame: &Frame) -> Result<(NmtCommand, u8), NmtError> {
    let d = frame.data();
    if d.len() != 2 {
        return Err(NmtError::Length(d.len()));
    }
    let cmd = NmtCommand::from_specifier(d[0]).ok_or(NmtError::Specifier(d[0]))?;
    Ok((cmd, d[1]))
}

/// The heartbeat frame of a node in a state.
pub fn heartbeat(node: NodeId, state: NmtState) -> Frame {
    Frame::new((cob::HEARTBEAT + node.get() as u16) as u32, &[state.code()]).expect("one byte")
}

/// Decodes a heartbeat frame (0x701..=0x77F): the node and its state; `Ok(None)` if the frame is
/// not a heartbeat.
pub fn decode_heartbeat(frame: &Frame) -> Result<Option<(NodeId, NmtState)>, NmtError> {
    let Some(node) = frame
        .id()
        .checked_sub(cob::HEARTBEAT)
        .and_then(|n| u8::try_from(n).ok())
        .and_then(NodeId::new)
    else {
        return Ok(None);
    };
    let d = frame.data();
    if d.len() != 1 {
        return Err(NmtError::HeartbeatLength {
            node: node.get(),
            len: d.len(),
        });
    }
    let state = NmtState::from_code(d[0]).ok_or(NmtError::HeartbeatState {
        node: node.get(),
        code: d[0],
    })?;
    Ok(Some((node, state)))
}

/// The heartbeat consumer of one node (CiA 301 §7.2.8.3.2.2, object 0x1016): the node is lost
/// when no heartbeat arrives within the consumer time after the last one (or after `start`).
#[derive(Debug, Clone)]
pub struct HeartbeatMonitor {
    node: NodeId,
    consumer_time: Duration,
    last: Duration,
    state: Option<NmtState>,
}

/// What the monitor knows about its node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Liveness {
    /// Heard within the consumer time (its last state; `None` before the first heartbeat).
    Alive(Option<NmtState>),
    /// Silent for longer than the consumer time.
    Lost { silent_for: Duration },
}

impl HeartbeatMonitor {
    /// Watches `node`, starting the clock at `start`.
    pub fn new(node: NodeId, consumer_time: Duration, start: Duration) -> Self {
        Self {
            node,
            consumer_time,
            last: start,
            state: None,
        }
    }

    /// Feeds a frame; returns true if it was this node's heartbeat.
    pub fn observe(&mut self, frame: &Frame, now: Duration) -> Result<bool, NmtError> {
        match decode_heartbeat(frame)? {
            Some((node, state)) if node == self.node => {
                self.last = now;
                self.state = Some(state);
                Ok(true)
            }
            _ => Ok(false),
        }
    }

    /// The node's liveness at `now`.
    pub fn liveness(&self, now: Duration) -> Liveness {
        let silent_for = now.saturating_sub(self.last);
        if silent_for > self.consumer_time {
            Liveness::Lost { silent_for }
        } else {
            Liveness::Alive(self.state)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn n(id: u8) -> NodeId {
        NodeId::new(id).unwrap()
    }

    #[test]
    fn commands_round_trip_and_bad_frames_are_errors() {
        for c in [
            NmtCommand::Start,
            NmtCommand::Stop,
            NmtCommand::EnterPreOperational,
            NmtCommand::ResetNode,
            NmtCommand::ResetCommunication,
        ] {
            assert_eq!(decode_command(&c.frame(Some(n(5)))), Ok((c, 5)));
        }
        assert_eq!(NmtCommand::Start.frame(None).data(), &[0x01, 0x00]);
        let bad = Frame::new(0, &[0x03, 1]).unwrap();
        assert_eq!(decode_command(&bad), Err(NmtError::Specifier(3)));
        let short = Frame::new(0, &[0x01]).unwrap();
        assert_eq!(decode_command(&short), Err(NmtError::Length(1)));
    }

    #[test]
    fn heartbeats_decode_and_bad_ones_are_errors() {
        let f = heartbeat(n(3), NmtState::Operational);
        assert_eq!((f.id(), f.data()), (0x703, &[0x05u8][..]));
        assert_eq!(
            decode_heartbeat(&f),
            Ok(Some((n(3), NmtState::Operational)))
        );
        assert_eq!(
            decode_heartbeat(&Frame::new(0x183, &[0]).unwrap()),
            Ok(None)
        );
        assert_eq!(
            decode_heartbeat(&Frame::new(0x700, &[0]).unwrap()),
            Ok(None)
        );
        assert!(decode_heartbeat(&Frame::new(0x703, &[]).unwrap()).is_err());
        assert!(decode_heartbeat(&Frame::new(0x703, &[0x06]).unwrap()).is_err());
    }

    #[test]
    fn a_silent_node_is_lost_after_the_consumer_time_and_a_talking_one_is_not() {
        let ms = Duration::from_millis;
        let mut m = HeartbeatMonitor::new(n(2), ms(100), ms(0));
        let hb = heartbeat(n(2), NmtState::Operational);
        let other = heartbeat(n(3), NmtState::Operational);
        for t in (0..1000).step_by(50) {
            assert!(m.observe(&hb, ms(t)).unwrap());
            assert_eq!(
                m.liveness(ms(t + 50)),
                Liveness::Alive(Some(NmtState::Operational))
            );
        }
        // Another node's heartbeat does not keep node 2 alive.
        for t in (1000..1200).step_by(10) {
            assert!(!m.observe(&other, ms(t)).unwrap());
        }
        assert_eq!(
            m.liveness(ms(1050)),
            Liveness::Alive(Some(NmtState::Operational))
        );
        assert!(matches!(m.liveness(ms(1051)), Liveness::Lost { .. }));
    }
}
