//! The core against the Python `canopen` package (2.4.1, tests/golden/cia402_canopen.json made
//! by tools/reference/make_cia402_golden.py): its statusword masks and their decoding of every
//! low byte, its transition table driven into the simulated drive over the loopback bus, its
//! path to Operation enabled against the master's next command, its NMT bytes, and the SDO
//! frames between its client and its server against this codec and the simulated drive.

mod common;

use std::collections::BTreeMap;

use common::raw_rig;
use serde_json::Value as Json;
use stack_canopen::cia402::{self, STATES, State};
use stack_canopen::frame::{Frame, NodeId};
use stack_canopen::nmt::{NmtCommand, NmtState};
use stack_canopen::sdo::{AbortCode, Request, Response};

fn golden() -> Json {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/golden/cia402_canopen.json"
    );
    let text = std::fs::read_to_string(path).expect("tests/golden/cia402_canopen.json");
    serde_json::from_str(&text).expect("golden json")
}

fn state(name: &str) -> Option<State> {
    STATES.into_iter().find(|s| s.name() == name)
}

#[test]
fn statusword_decoding_agrees_with_canopen_for_every_low_byte() {
    let g = golden();
    assert_eq!(g["canopen_version"], "2.4.1");
    let masks = g["statusword_masks"].as_object().unwrap();
    assert_eq!(masks.len(), 8);
    for (name, mv) in masks {
        let s = state(name).unwrap_or_else(|| panic!("no state named {name}"));
        let (mask, value) = (
            mv[0].as_u64().unwrap() as u16,
            mv[1].as_u64().unwrap() as u16,
        );
        assert_eq!(s.statusword_bits() & mask, value, "{name}");
    }
    let decoded = g["statusword_states"].as_array().unwrap();
    assert_eq!(decoded.len(), 256);
    let mut unknown = 0;
    for (sw, name) in decoded.iter().enumerate() {
        let name = name.as_str().unwrap();
        let ours = State::from_statusword(sw as u16).map(State::name);
        let theirs = (name != "UNKNOWN").then_some(name);
        assert_eq!(ours, theirs, "statusword {sw:#04x}");
        unknown += theirs.is_none() as u32;
    }
    assert!(unknown > 0, "some low bytes are no state in both");
}

#[test]
fn canopens_transition_table_holds_on_the_simulated_drive() {
    let g = golden();
    let mut checked = 0;
    for t in g["transitions"].as_array().unwrap() {
        let (from, to, cw) = (
            t[0].as_str().unwrap(),
            t[1].as_str().unwrap(),
            t[2].as_u64().unwrap() as u16,
        );
        let (Some(f), Some(target)) = (state(from), state(to)) else {
            assert_eq!(from, "START", "only the pseudo-state START is not ours");
            continue;
        };
        if matches!(f, State::NotReadyToSwitchOn | State::FaultReactionActive) {
            // canopen's automatic transitions 1 and 14, covered by the loopback tests.
            continue;
        }
        // Option code 6 keeps Quick stop active, where canopen's transition 16 applies.
        let mut rig = raw_rig(true);
        rig.reach(f);
        if f == State::Fault {
            // canopen's reset_from_fault first clears bit 7 (0x00), then sets it (0x80).
            rig.controlword(0x00);
        }
        rig.controlword(cw);
        assert_eq!(rig.state(), Some(target), "{from} --{cw:#04x}--> {to}");
        checked += 1;
    }
    assert_eq!(checked, 13);
}

#[test]
fn the_masters_next_command_is_canopens_path_to_operation_enabled() {
    let g = golden();
    for (from, steps) in g["path_to_operation_enabled"].as_object().unwrap() {
        let s = state(from).unwrap();
        let first = steps
            .as_array()
            .unwrap()
            .first()
            .map(|st| st[1].as_u64().unwrap() as u16);
        // The master after a controlword with bit 7 set would clear it first; from an
        // ordinary last command (0x00) it sends what canopen sends.
        assert_eq!(
            cia402::towards_operation_enabled(s, 0x00),
            first,
            "from {from}"
        );
    }
}

#[test]
fn nmt_bytes_agree_with_canopen() {
    let g = golden();
    let c = &g["nmt"]["commands"];
    for (name, cmd) in [
        ("OPERATIONAL", NmtCommand::Start),
        ("STOPPED", NmtCommand::Stop),
        ("PRE-OPERATIONAL", NmtCommand::EnterPreOperational),
        ("RESET", NmtCommand::ResetNode),
        ("RESET COMMUNICATION", NmtCommand::ResetCommunication),
    ] {
        assert_eq!(c[name].as_u64(), Some(cmd.specifier() as u64), "{name}");
    }
    let s = &g["nmt"]["states"];
    for (state, name) in [
        (NmtState::BootUp, "INITIALISING"),
        (NmtState::Stopped, "STOPPED"),
        (NmtState::Operational, "OPERATIONAL"),
        (NmtState::PreOperational, "PRE-OPERATIONAL"),
    ] {
        assert_eq!(s[state.code().to_string()].as_str(), Some(name));
    }
}

fn frame(j: &Json) -> Frame {
    let id = j[0].as_u64().unwrap() as u32;
    let data: Vec<u8> = j[1]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b.as_u64().unwrap() as u8)
        .collect();
    Frame::new(id, &data).unwrap()
}

#[test]
fn sdo_frames_agree_with_canopens_client_and_server() {
    let g = golden();
    let node = NodeId::new(5).unwrap();
    let mut seen = BTreeMap::new();
    for x in g["sdo"].as_array().unwrap() {
        let name = x["name"].as_str().unwrap();
        let frames = x["frames"].as_array().unwrap();
        assert_eq!(frames.len(), 2, "{name}");
        let (req, resp) = (frame(&frames[0]), frame(&frames[1]));
        // canopen's client request: our server decodes it and our client encodes the same.
        let r = Request::decode(&req).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(r.frame(node), req, "{name}");
        // canopen's server response: our client decodes it and our server encodes the same.
        let p = Response::decode(&resp).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(p.frame(node), resp, "{name}");
        if let Some(code) = x["result"].get("abort") {
            let code = AbortCode(code.as_u64().unwrap() as u32);
            assert_eq!(p, Response::Abort(r.address(), code), "{name}");
            assert!(code.describe().is_some());
        }
        seen.insert(name.to_string(), (r, p));
    }
    assert_eq!(seen.len(), 6);
    // The simulated drive answers canopen's read-only and missing-object requests as
    // canopen's own server does.
    let mut rig = raw_rig(false);
    rig.tick(&[]);
    for name in ["download_read_only_6041", "upload_missing_6099"] {
        let (r, expected) = seen[name];
        let req = r.frame(NodeId::new(1).unwrap());
        let got = rig.tick(&[req]);
        let resp = got.iter().find(|f| f.id() == 0x581).expect("a response");
        assert_eq!(Response::decode(resp).unwrap(), expected, "{name}");
    }
}

#[test]
fn every_abort_code_canopen_names_is_described() {
    let g = golden();
    for (code, text) in g["abort_codes"].as_object().unwrap() {
        let c = AbortCode(code.parse().unwrap());
        assert!(c.describe().is_some(), "{c} ({text}) is not described");
    }
}
