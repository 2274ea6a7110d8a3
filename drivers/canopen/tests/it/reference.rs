//! The core against the Python `canopen` package (2.4.1, tests/golden/cia402_canopen.json made
//! by tools/reference/make_cia402_golden.py): its statusword masks and their decoding of every
//! low byte, its transition table driven into the simulated drive over the loopback bus, its
//! path to Operation enabled against the master's next command, its NMT bytes, and the SDO
//! frames between its client and its server (expedited and segmented transfers) against this
//! codec, the client and the simulated drive.

use std::collections::BTreeMap;

use crate::common::raw_rig;
use serde_json::Value as Json;
use stack_canopen::cia402::{self, STATES, State};
use stack_canopen::frame::{Frame, NodeId};
use stack_canopen::nmt::{NmtCommand, NmtState};
use stack_canopen::sdo::{AbortCode, Done, Request, Response, SdoClient};
use std::time::Duration;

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

/// The request (to 0x600 + node) and response (from 0x580 + node) frames of one exchange,
/// in order.
fn exchange_frames(x: &Json) -> (Vec<Frame>, Vec<Frame>) {
    let frames: Vec<Frame> = x["frames"].as_array().unwrap().iter().map(frame).collect();
    let (req, resp): (Vec<Frame>, Vec<Frame>) = frames.iter().partition(|f| f.id() == 0x605);
    assert_eq!(req.len(), resp.len(), "{}", x["name"]);
    assert!(frames.iter().step_by(2).all(|f| f.id() == 0x605));
    (req, resp)
}

/// `f` with its COB-ID moved from node 5 to node 1 (the simulated drive of the rig).
fn to_node1(f: &Frame) -> Frame {
    Frame::new(f.id() as u32 - 4, f.data()).unwrap()
}

#[test]
fn sdo_frames_agree_with_canopens_client_and_server() {
    let g = golden();
    let node = NodeId::new(5).unwrap();
    let mut seen = BTreeMap::new();
    for x in g["sdo"].as_array().unwrap() {
        let name = x["name"].as_str().unwrap();
        let (reqs, resps) = exchange_frames(x);
        // canopen's client requests: our server decodes them and our client encodes the same;
        // canopen's server responses: our client decodes them and our server encodes the same.
        for req in &reqs {
            let r = Request::decode(req).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(r.frame(node), *req, "{name}");
        }
        for resp in &resps {
            let p = Response::decode(resp).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(p.frame(node), *resp, "{name}");
        }
        let (r, p) = (
            Request::decode(&reqs[0]).unwrap(),
            Response::decode(&resps[resps.len() - 1]).unwrap(),
        );
        if let Some(code) = x["result"].get("abort") {
            let code = AbortCode(code.as_u64().unwrap() as u32);
            assert_eq!(p, Response::Abort(r.address().unwrap(), code), "{name}");
            assert!(code.describe().is_some());
        }
        seen.insert(name.to_string(), (reqs, resps));
    }
    assert_eq!(seen.len(), 9);
    // The simulated drive answers every request of canopen's client as canopen's own server
    // does: the aborts, and the segmented upload of its device name, the segmented download
    // of an axis label and its read-back (the golden's server holds the same objects).
    let mut rig = raw_rig(false);
    rig.tick(&[]);
    for name in [
        "download_read_only_6041",
        "upload_missing_6099",
        "upload_segmented_1008",
        "download_segmented_2001",
        "upload_segmented_2001",
    ] {
        let (reqs, resps) = &seen[name];
        for (req, expected) in reqs.iter().zip(resps) {
            let got = rig.tick(&[to_node1(req)]);
            let resp = got.iter().find(|f| f.id() == 0x581).expect("a response");
            assert_eq!(resp.data(), expected.data(), "{name}");
        }
    }
}

#[test]
fn the_sdo_client_runs_segmented_transfers_as_canopens_client_does() {
    let g = golden();
    let node = NodeId::new(5).unwrap();
    let sdo = g["sdo"].as_array().unwrap();
    let find = |n: &str| sdo.iter().find(|x| x["name"] == n).unwrap();
    for (name, download) in [
        ("upload_segmented_1008", None),
        ("download_segmented_2001", Some(&b"left wheel 1"[..])),
        ("upload_segmented_2001", None),
    ] {
        let x = find(name);
        let (reqs, resps) = exchange_frames(x);
        let a = Request::decode(&reqs[0]).unwrap().address().unwrap();
        let mut c = SdoClient::new(node, Duration::from_millis(50));
        let first = match download {
            Some(data) => c.start_download(a, data, Duration::ZERO).unwrap(),
            None => c.start(Request::Upload(a), Duration::ZERO).unwrap(),
        };
        // Fed canopen's server's responses, our client sends what canopen's client sent.
        let mut sent = vec![first];
        let mut result = None;
        for resp in &resps {
            if let Some(r) = c.on_frame(resp, Duration::ZERO) {
                result = Some(r);
            }
            sent.extend(c.take_outgoing());
        }
        assert_eq!(sent, reqs, "{name}");
        let expected = match &x["result"] {
            Json::Null => Done::Downloaded(a),
            r => Done::UploadedBytes(
                a,
                r.as_array()
                    .unwrap()
                    .iter()
                    .map(|b| b.as_u64().unwrap() as u8)
                    .collect(),
            ),
        };
        assert_eq!(result, Some(Ok(expected)), "{name}");
        assert!(!c.busy());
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
