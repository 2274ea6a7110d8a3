//! The simulated CiA 402 drive and the master over the in-process loopback bus: the profile's
//! state table transition by transition, faults and their reset, quick stop, a lost heartbeat,
//! SDO aborts, and the master's bring-up to Operation enabled with its timeouts.

use std::time::Duration;

use crate::common::{Rig, node, raw_rig};
use stack_canopen::bus::Bus;
use stack_canopen::cia402::State::{self, *};
use stack_canopen::drive::{
    AxisConfig, ERROR_INJECTED, ERROR_OVERSPEED, ERROR_RPDO_TIMEOUT, SimDrive,
};
use stack_canopen::master::{AxisSetup, Master, MasterError, Phase, Timing};
use stack_canopen::pdo;
use stack_canopen::plant::Plant;
use stack_canopen::sdo::{AbortCode, SdoError, Value, addr};

/// CiA 402's state diagram, written out from the profile (transitions 2-12 and 16 by
/// controlword; 0, 1, 13, 14, 15 in their own tests): from, controlword, to, transition.
const TABLE: &[(State, u16, State, u8)] = &[
    (SwitchOnDisabled, 0x06, ReadyToSwitchOn, 2),
    (ReadyToSwitchOn, 0x07, SwitchedOn, 3),
    (SwitchedOn, 0x0F, OperationEnabled, 4),
    (OperationEnabled, 0x07, SwitchedOn, 5),
    (SwitchedOn, 0x06, ReadyToSwitchOn, 6),
    (ReadyToSwitchOn, 0x00, SwitchOnDisabled, 7),
    (ReadyToSwitchOn, 0x02, SwitchOnDisabled, 7),
    (OperationEnabled, 0x06, ReadyToSwitchOn, 8),
    (OperationEnabled, 0x00, SwitchOnDisabled, 9),
    (SwitchedOn, 0x00, SwitchOnDisabled, 10),
    (SwitchedOn, 0x02, SwitchOnDisabled, 10),
    (OperationEnabled, 0x02, QuickStopActive, 11),
    (QuickStopActive, 0x00, SwitchOnDisabled, 12),
    (QuickStopActive, 0x0F, OperationEnabled, 16),
];

#[test]
fn every_transition_of_the_state_table_over_the_bus() {
    for &(from, cw, to, t) in TABLE {
        let mut rig = raw_rig(true);
        rig.reach(from);
        rig.controlword(cw);
        assert_eq!(
            rig.state(),
            Some(to),
            "transition {t}: {from:?} --{cw:#04x}--> {to:?}"
        );
    }
}

#[test]
fn commands_outside_the_table_change_nothing() {
    // Negative control of the table: e.g. enable operation from Switch on disabled, switch
    // on from Switch on disabled, fault reset outside Fault.
    for (from, cw) in [
        (SwitchOnDisabled, 0x0F),
        (SwitchOnDisabled, 0x07),
        (SwitchOnDisabled, 0x80),
        (ReadyToSwitchOn, 0x80),
        (OperationEnabled, 0x80),
        (QuickStopActive, 0x06),
        (QuickStopActive, 0x07),
    ] {
        let mut rig = raw_rig(true);
        rig.reach(from);
        rig.controlword(cw);
        assert_eq!(rig.state(), Some(from), "{from:?} --{cw:#04x}-->");
    }
}

#[test]
fn power_on_boots_and_leaves_not_ready_by_itself() {
    let mut rig = raw_rig(false);
    // Transition 0 at power-on, 1 at the first tick; the boot-up message comes first.
    assert_eq!(rig.drive.state(0), Some(NotReadyToSwitchOn));
    let got = rig.tick(&[]);
    assert_eq!(got[0].id(), 0x701);
    assert_eq!(got[0].data(), &[0x00]);
    assert_eq!(rig.state(), Some(SwitchOnDisabled));
}

#[test]
fn a_fault_reacts_then_faults_and_only_a_rising_reset_edge_clears_it() {
    let mut rig = raw_rig(false);
    rig.reach(OperationEnabled);
    rig.write(pdo::MODES_OF_OPERATION, Value::u8(10)).unwrap();
    rig.write(pdo::TARGET_TORQUE, Value::u16(30)).unwrap();
    for _ in 0..200 {
        rig.tick(&[]);
    }
    assert!(
        rig.drive.plant().velocity(0) > 1.0,
        "the torque spins the motor"
    );
    rig.drive.inject(0).unwrap().fault = true;
    rig.tick(&[]);
    // Transition 13: fault reaction (braking) while the motor still turns.
    assert_eq!(rig.state(), Some(FaultReactionActive));
    assert!(rig.drive.torque(0) < 0.0, "the fault reaction brakes");
    for _ in 0..2000 {
        rig.tick(&[]);
        if rig.drive.state(0) == Some(Fault) {
            break;
        }
    }
    // Transition 14 once stopped; the error code says why.
    assert_eq!(rig.state(), Some(Fault));
    assert!(rig.drive.plant().velocity(0).abs() < 0.05);
    assert_eq!(rig.drive.error_code(0), Some(ERROR_INJECTED));
    // Bit 7 held high from before: the fault reset needs its rising edge (transition 15).
    rig.controlword(0x80);
    assert_eq!(rig.state(), Some(SwitchOnDisabled));
    assert_eq!(rig.drive.error_code(0), Some(0));
    let mut again = raw_rig(false);
    again.reach(Fault);
    again.controlword(0x8F); // bit 7 rises with other bits: still a reset
    assert_eq!(again.state(), Some(SwitchOnDisabled));
    again.controlword(0x86); // bit 7 stays high: no command is taken
    assert_eq!(again.state(), Some(SwitchOnDisabled));
}

#[test]
fn overspeed_faults_the_drive() {
    let mut rig = Rig::new(|c| {
        c.rpdo_timeout = None;
        c.max_velocity = 5.0;
    });
    rig.reach(OperationEnabled);
    rig.write(pdo::MODES_OF_OPERATION, Value::u8(10)).unwrap();
    rig.write(pdo::TARGET_TORQUE, Value::u16(500)).unwrap();
    for _ in 0..3000 {
        rig.tick(&[]);
    }
    assert_eq!(rig.state(), Some(Fault));
    assert_eq!(rig.drive.error_code(0), Some(ERROR_OVERSPEED));
}

#[test]
fn quick_stop_brakes_then_disables_or_stays_by_option_code() {
    for stay in [false, true] {
        let mut rig = raw_rig(stay);
        rig.reach(OperationEnabled);
        rig.write(pdo::MODES_OF_OPERATION, Value::u8(10)).unwrap();
        rig.write(pdo::TARGET_TORQUE, Value::u16(30)).unwrap();
        for _ in 0..200 {
            rig.tick(&[]);
        }
        let v0 = rig.drive.plant().velocity(0);
        rig.controlword(0x02);
        assert_eq!(rig.drive.state(0), Some(QuickStopActive), "stay {stay}");
        assert!(rig.drive.torque(0) < 0.0, "quick stop brakes");
        for _ in 0..2000 {
            rig.tick(&[]);
        }
        assert!(rig.drive.plant().velocity(0).abs() < 0.05 && v0 > 1.0);
        // Option 2: transition 12 by itself once stopped; option 6: stays, 16 re-enables.
        let expected = if stay {
            QuickStopActive
        } else {
            SwitchOnDisabled
        };
        assert_eq!(rig.state(), Some(expected), "stay {stay}");
        rig.controlword(0x0F);
        let expected = if stay {
            OperationEnabled
        } else {
            SwitchOnDisabled
        };
        assert_eq!(rig.state(), Some(expected), "stay {stay}");
    }
}

#[test]
fn sdo_aborts_come_back_as_errors_with_their_codes() {
    let mut rig = raw_rig(false);
    rig.tick(&[]);
    let abort = |r: Result<(), SdoError>| match r {
        Err(SdoError::Aborted { code, .. }) => code,
        other => panic!("expected an abort, found {other:?}"),
    };
    assert_eq!(
        abort(rig.write(pdo::STATUSWORD, Value::u16(1))),
        AbortCode::READ_ONLY
    );
    assert_eq!(
        abort(rig.write(addr(0x6099, 0), Value::u16(1))),
        AbortCode::NO_OBJECT
    );
    assert_eq!(
        abort(rig.write(addr(0x6040, 1), Value::u16(1))),
        AbortCode::NO_SUBINDEX
    );
    assert_eq!(
        abort(rig.write(pdo::CONTROLWORD, Value::u32(6))),
        AbortCode::LENGTH_MISMATCH
    );
    // Profile torque mode (4) is not what this drive runs; only cyclic synchronous torque.
    assert_eq!(
        abort(rig.write(pdo::MODES_OF_OPERATION, Value::u8(4))),
        AbortCode::INVALID_VALUE
    );
    // Mapping while the PDO is valid, an unmappable object, and too many bits.
    assert_eq!(
        abort(rig.write(addr(0x1A00, 0), Value::u8(0))),
        AbortCode::DEVICE_STATE
    );
    rig.write(addr(0x1800, 1), Value::u32(0x8000_0181)).unwrap();
    rig.write(addr(0x1A00, 0), Value::u8(0)).unwrap();
    rig.write(addr(0x1A00, 1), Value::u32(0x6071_0010)).unwrap();
    assert_eq!(
        abort(rig.write(addr(0x1A00, 0), Value::u8(1))),
        AbortCode::NOT_MAPPABLE
    );
    for (i, e) in [0x6041_0010u32, 0x6064_0020, 0x606C_0020]
        .iter()
        .enumerate()
    {
        rig.write(addr(0x1A00, i as u8 + 1), Value::u32(*e))
            .unwrap();
    }
    assert_eq!(
        abort(rig.write(addr(0x1A00, 0), Value::u8(3))),
        AbortCode::PDO_LENGTH
    );
    rig.write(addr(0x1A00, 0), Value::u8(2)).unwrap();
    // A silent server: the client times out and sends abort 0x05040000.
    rig.drive.inject(0).unwrap().silent_sdo = true;
    assert!(matches!(
        rig.write(pdo::CONTROLWORD, Value::u16(6)),
        Err(SdoError::Timeout { .. })
    ));
}

fn setup() -> AxisSetup {
    AxisSetup {
        node: node(1),
        counts_per_rad: AxisConfig::new(node(1)).counts_per_rad,
        torque_limit: 5.0,
        link_acceleration: false,
    }
}

#[test]
fn the_master_brings_the_drive_to_operation_enabled_and_streams_torque() {
    let mut rig = Rig::new(|_| {});
    let mut m = Master::new(vec![setup()], Timing::default(), rig.now);
    let used = rig.run(&mut m, 2000, |m, _| m.all_running());
    assert!(used.is_some(), "phase {:?}", m.phase(0));
    assert_eq!(rig.drive.state(0), Some(OperationEnabled));
    // Commands beyond the limit are clamped: 20 N m asked, 5 N m applied.
    m.set_torque(0, 20.0);
    rig.run(&mut m, 5, |_, _| false);
    assert!(
        (rig.drive.torque(0) - 5.0).abs() < 0.01,
        "{}",
        rig.drive.torque(0)
    );
    m.set_torque(0, 1.0);
    rig.run(&mut m, 300, |_, _| false);
    let fb = m.feedback(0).unwrap();
    let (p, v) = (rig.drive.plant().position(0), rig.drive.plant().velocity(0));
    assert!(v > 1.0, "the torque turns the motor: {v}");
    // Feedback is the TPDO of the previous SYNC, received a tick later: within 3 ms of motion.
    assert!((fb.velocity - v).abs() < 0.05 * v, "{} vs {v}", fb.velocity);
    assert!(
        (fb.position - p).abs() < 0.003 * v,
        "{} vs {p}",
        fb.position
    );
    assert!(
        (fb.position - p).abs() > 0.0,
        "feedback from the bus, not the plant"
    );
    assert_eq!(fb.state, Some(OperationEnabled));
}

#[test]
fn the_bring_up_reads_the_device_name_by_segmented_upload_and_a_drive_without_one_runs() {
    // 29 bytes: an initiate and five segments.
    let mut rig = Rig::new(|_| {});
    let mut m = Master::new(vec![setup()], Timing::default(), rig.now);
    assert!(
        rig.run(&mut m, 2000, |m, _| m.all_running()).is_some(),
        "{:?}",
        m.phase(0)
    );
    assert_eq!(m.device_name(0), Some(stack_canopen::drive::DEVICE_NAME));
    // 0x1008 is optional: a drive without it answers with abort 0x06020000, and the
    // bring-up goes on (any other object's abort fails it, as before).
    let mut rig = Rig::new(|c| c.device_name.clear());
    let mut m = Master::new(vec![setup()], Timing::default(), rig.now);
    assert!(
        rig.run(&mut m, 2000, |m, _| m.all_running()).is_some(),
        "{:?}",
        m.phase(0)
    );
    assert_eq!(m.device_name(0), None);
    // A name of up to 4 bytes comes expedited.
    let mut rig = Rig::new(|c| c.device_name = "ax1".into());
    let mut m = Master::new(vec![setup()], Timing::default(), rig.now);
    assert!(
        rig.run(&mut m, 2000, |m, _| m.all_running()).is_some(),
        "{:?}",
        m.phase(0)
    );
    assert_eq!(m.device_name(0), Some("ax1"));
}

#[test]
fn segmented_downloads_write_the_axis_label_and_are_refused_where_cia_301_says() {
    use stack_canopen::sdo::{AbortCode, Done, Request, addr};
    let mut rig = raw_rig(false);
    rig.tick(&[]);
    let label = addr(0x2001, 0);
    assert_eq!(
        rig.download(label, b"left wheel 1"),
        Ok(Done::Downloaded(label))
    );
    assert_eq!(
        rig.sdo(Request::Upload(label)),
        Ok(Done::UploadedBytes(label, b"left wheel 1".to_vec()))
    );
    assert_eq!(rig.download(label, b"L"), Ok(Done::Downloaded(label)));
    assert!(
        matches!(rig.sdo(Request::Upload(label)), Ok(Done::Uploaded(_, v)) if v.bytes() == b"L")
    );
    let aborted = |r: Result<Done, stack_canopen::sdo::SdoError>| match r {
        Err(stack_canopen::sdo::SdoError::Aborted { code, .. }) => code,
        other => panic!("expected an abort, found {other:?}"),
    };
    // The device name is read-only; a label over 64 bytes is too long; a segmented
    // download to a 2-byte object has the wrong length; a missing object is missing.
    assert_eq!(
        aborted(rig.download(addr(0x1008, 0), b"renamed drive")),
        AbortCode::READ_ONLY
    );
    assert_eq!(
        aborted(rig.download(label, &[b'x'; 65])),
        AbortCode(0x0607_0012)
    );
    assert_eq!(
        aborted(rig.download(addr(0x6040, 0), b"123456")),
        AbortCode::LENGTH_MISMATCH
    );
    assert_eq!(
        aborted(rig.download(addr(0x6099, 0), b"123456")),
        AbortCode::NO_OBJECT
    );
    assert_eq!(
        aborted(rig.sdo(Request::Upload(addr(0x1008, 1)))),
        AbortCode::NO_SUBINDEX
    );
    // A segment with no transfer open, and one with the wrong toggle, are aborted.
    use stack_canopen::sdo::Segment;
    let node1 = stack_canopen::frame::NodeId::new(1).unwrap();
    let stray = Request::UploadSegment(false).frame(node1);
    let got = rig.tick(&[stray]);
    let resp = got.iter().find(|f| f.id() == 0x581).expect("a response");
    assert_eq!(&resp.data()[..1], &[0x80]);
    assert_eq!(
        &resp.data()[4..],
        &AbortCode::INVALID_COMMAND.0.to_le_bytes()
    );
    rig.tick(&[Request::DownloadInitiate(label, 10).frame(node1)]);
    let wrong = Segment::new(true, false, b"1234567").unwrap();
    let got = rig.tick(&[Request::DownloadSegment(wrong).frame(node1)]);
    let resp = got.iter().find(|f| f.id() == 0x581).expect("a response");
    assert_eq!(
        &resp.data()[4..],
        &0x0503_0000u32.to_le_bytes(),
        "toggle not alternated"
    );
}

#[test]
fn the_master_fault_resets_once_during_bring_up_and_reports_a_fault_that_stays() {
    // A drive faulted before the master starts: one reset brings it up.
    let mut rig = Rig::new(|_| {});
    rig.reach(Fault);
    let mut m = Master::new(vec![setup()], Timing::default(), rig.now);
    assert!(
        rig.run(&mut m, 2000, |m, _| m.all_running()).is_some(),
        "{:?}",
        m.phase(0)
    );
    // A drive that faults again on every enable: the master gives up with the error code.
    let mut rig = Rig::new(|c| c.max_velocity = -1.0);
    let mut m = Master::new(vec![setup()], Timing::default(), rig.now);
    rig.run(&mut m, 3000, |m, _| {
        matches!(m.phase(0), Some(Phase::Failed(_)))
    });
    match m.phase(0) {
        Some(Phase::Failed(MasterError::Fault { code, .. })) => assert_eq!(*code, ERROR_OVERSPEED),
        p => panic!("expected a fault, found {p:?}"),
    }
}

#[test]
fn the_master_times_out_without_a_drive_and_names_a_refused_configuration() {
    // No drive on the bus at all.
    let bus = stack_canopen::bus::LoopbackBus::new();
    let mut end = bus.endpoint();
    let mut m = Master::new(vec![setup()], Timing::default(), Duration::ZERO);
    for t in 0..1000 {
        m.step_on(&mut end, Duration::from_millis(t)).unwrap();
    }
    let err = match m.phase(0) {
        Some(Phase::Failed(e)) => e.to_string(),
        p => panic!("{p:?}"),
    };
    assert!(err.contains("node 1: expected a boot-up message"), "{err}");
    // A drive whose SDO server is silent: the configuration's first transfer times out.
    let mut rig = Rig::new(|_| {});
    rig.drive.inject(0).unwrap().silent_sdo = true;
    let mut m = Master::new(vec![setup()], Timing::default(), rig.now);
    rig.run(&mut m, 1000, |m, _| {
        matches!(m.phase(0), Some(Phase::Failed(_)))
    });
    assert!(
        matches!(
            m.phase(0),
            Some(Phase::Failed(MasterError::Sdo {
                error: SdoError::Timeout { .. },
                ..
            }))
        ),
        "{:?}",
        m.phase(0)
    );
}

#[test]
fn a_lost_heartbeat_is_detected_and_a_live_one_is_not() {
    let mut rig = Rig::new(|_| {});
    let mut m = Master::new(vec![setup()], Timing::default(), rig.now);
    assert!(rig.run(&mut m, 2000, |m, _| m.all_running()).is_some());
    // Negative control: a second of running with the heartbeat on stays running.
    assert!(rig.run(&mut m, 1000, |m, _| !m.all_running()).is_none());
    rig.drive.inject(0).unwrap().silent_heartbeat = true;
    let used = rig
        .run(&mut m, 1000, |m, _| !m.all_running())
        .expect("lost");
    // Consumer time 100 ms after the last heartbeat, which came 0-20 ms (its period) before
    // the silence began.
    assert!((80..=102).contains(&used), "{used} ms");
    assert!(matches!(
        m.phase(0),
        Some(Phase::Failed(MasterError::HeartbeatLost { .. }))
    ));
}

#[test]
fn a_master_that_stops_commanding_leaves_the_drive_faulted_without_torque() {
    let mut rig = Rig::new(|_| {});
    let mut m = Master::new(vec![setup()], Timing::default(), rig.now);
    assert!(rig.run(&mut m, 2000, |m, _| m.all_running()).is_some());
    m.set_torque(0, 2.0);
    rig.run(&mut m, 100, |_, _| false);
    assert!(rig.drive.torque(0) > 1.9);
    // The master is gone: no RPDO, no SYNC. The drive's RPDO timeout (100 ms) faults it.
    for _ in 0..99 {
        rig.tick(&[]);
    }
    assert_eq!(
        rig.drive.state(0),
        Some(OperationEnabled),
        "not before the timeout"
    );
    for _ in 0..3000 {
        rig.tick(&[]);
    }
    assert_eq!(rig.drive.state(0), Some(Fault));
    assert_eq!(rig.drive.error_code(0), Some(ERROR_RPDO_TIMEOUT));
    assert_eq!(rig.drive.torque(0), 0.0);
}

#[test]
fn a_drive_fault_while_running_drops_the_axis_and_recover_brings_it_back() {
    let mut rig = Rig::new(|_| {});
    let mut m = Master::new(vec![setup()], Timing::default(), rig.now);
    assert!(rig.run(&mut m, 2000, |m, _| m.all_running()).is_some());
    rig.drive.inject(0).unwrap().fault = true;
    rig.run(&mut m, 50, |m, _| {
        matches!(m.phase(0), Some(Phase::Dropped(Fault)))
    });
    assert_eq!(m.phase(0), Some(&Phase::Dropped(Fault)));
    assert_eq!(m.emcy(0), Some(ERROR_INJECTED));
    m.recover(0, rig.now);
    assert!(
        rig.run(&mut m, 500, |m, _| m.all_running()).is_some(),
        "{:?}",
        m.phase(0)
    );
    m.quick_stop(0);
    rig.run(&mut m, 500, |m, _| !m.all_running());
    assert!(matches!(m.phase(0), Some(Phase::Dropped(_))));
}

/// Brings up both axes of the flexible arm (gravity on the C-arc), with or without the
/// holding brake, and then holds zero torque for `hold_ms`; returns the rig's parts.
fn arm_bring_up(brake: bool) -> (Master, SimDrive<stack_canopen::plant::Arm>, f64) {
    use stack_canopen::plant::Arm;
    use stack_model::arm::ArmParams;
    let bus = stack_canopen::bus::LoopbackBus::new();
    let (mut me, mut de) = (bus.endpoint(), bus.endpoint());
    let cfg = |id| AxisConfig {
        holding_brake: brake,
        rated_torque_mnm: 400_000,
        max_velocity: 1e3,
        ..AxisConfig::new(node(id))
    };
    let mut drive = SimDrive::new(
        Arm::at_rest(ArmParams::ASSUMED, [0.0, 0.0]),
        vec![cfg(1), cfg(2)],
    );
    let q0 = drive.plant().position(1);
    let arm = |id| AxisSetup {
        node: node(id),
        link_acceleration: true,
        torque_limit: 4000.0,
        ..setup()
    };
    let mut m = Master::new(vec![arm(1), arm(2)], Timing::default(), Duration::ZERO);
    let mut moved = 0.0f64;
    let mut t = 0u64;
    while t < 2000 {
        t += 1;
        let now = Duration::from_millis(t);
        m.step_on(&mut me, now).unwrap();
        drive.step_on(&mut de, now, 0.001).unwrap();
        moved = moved.max((drive.plant().position(1) - q0).abs());
        if m.all_running() {
            break;
        }
    }
    assert!(m.all_running(), "{:?} {:?}", m.phase(0), m.phase(1));
    // Hold the gravity torque a few ticks so the feedback is of a steady state.
    let g = ArmParams::ASSUMED.equilibrium([0.0, 0.0]).1;
    m.set_torque(0, g[0]);
    m.set_torque(1, g[1]);
    for k in 1..=5u64 {
        let now = Duration::from_millis(t + k);
        m.step_on(&mut me, now).unwrap();
        drive.step_on(&mut de, now, 0.001).unwrap();
    }
    (m, drive, moved)
}

#[test]
fn two_axes_of_the_flexible_arm_come_up_together_held_by_their_brakes() {
    let (m, drive, moved) = arm_bring_up(true);
    assert_eq!(
        (drive.state(0), drive.state(1)),
        (Some(OperationEnabled), Some(OperationEnabled))
    );
    assert!(
        moved < 1e-4,
        "the holding brake holds the C-arc's motor: moved {moved}"
    );
    // The link acceleration travels in TPDO2 (µrad/s² resolution, one tick old).
    let fb = m.feedback(1).unwrap();
    let acc = drive.plant().link_acceleration(1);
    assert!(
        (fb.link_acceleration - acc).abs() < 0.05 + 0.2 * acc.abs(),
        "{} vs {acc}",
        fb.link_acceleration
    );
    // Negative control: without the brake, gravity moves the C-arc during the bring-up.
    let (_, _, moved) = arm_bring_up(false);
    assert!(moved > 1e-3, "moved {moved}");
}

#[test]
fn a_drive_that_powers_up_after_the_master_is_found_by_the_repeated_reset() {
    // The drive joins the bus 350 ms after the master sent its first reset communication.
    let mut rig = Rig::new(|_| {});
    let mut m = Master::new(vec![setup()], Timing::default(), rig.now);
    for t in 0..350u64 {
        m.step_on(&mut rig.master_end, Duration::from_millis(t))
            .unwrap();
    }
    while rig.drive_end.recv(Duration::ZERO).unwrap().is_some() {}
    rig.now = Duration::from_millis(350);
    // Its own boot-up at power-on is lost too (sent before the master listens again).
    rig.drive.step(rig.now, 0.001, &[]);
    let used = rig.run(&mut m, 1000, |m, _| m.all_running());
    assert!(used.is_some(), "{:?}", m.phase(0));
}

#[test]
fn malformed_frames_on_the_bus_are_counted_or_refused_never_fatal_to_a_running_axis() {
    use stack_canopen::frame::Frame;
    let mut rig = Rig::new(|_| {});
    let mut m = Master::new(vec![setup()], Timing::default(), rig.now);
    assert!(rig.run(&mut m, 2000, |m, _| m.all_running()).is_some());
    // A stranger's broken heartbeat, one of our node with a bad state byte, a short SDO
    // response nobody asked for, an EMCY of another node, a SYNC with its counter byte (CiA
    // 301 allows one; it is a SYNC like any other).
    let junk = [
        Frame::new(0x705, &[1, 2]).unwrap(),
        Frame::new(0x701, &[0x42]).unwrap(),
        Frame::new(0x581, &[0x60]).unwrap(),
        Frame::new(0x085, &[0x10, 0x00]).unwrap(),
        Frame::new(0x080, &[1]).unwrap(),
    ];
    for f in &junk {
        rig.drive_end.send(f).unwrap();
        rig.master_end.send(f).unwrap();
    }
    assert!(
        rig.run(&mut m, 200, |m, _| !m.all_running()).is_none(),
        "{:?}",
        m.phase(0)
    );
    assert_eq!(m.bad_frames(0), 2);
    assert_eq!(rig.drive.state(0), Some(OperationEnabled));
}
