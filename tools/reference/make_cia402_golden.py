#!/usr/bin/env python3
"""Golden vectors for the CANopen / CiA 402 core (drivers/canopen), from the Python `canopen`
package (pinned in requirements.txt). Nothing is read from the Rust code.

Output: tests/golden/cia402_canopen.json with
  statusword_masks  -- canopen.profiles.p402.State402.SW_MASK (state: [mask, value])
  statusword_states -- BaseNode402.state's decoding (first matching mask, else UNKNOWN) of
                       every statusword low byte 0..=255
  transitions       -- State402.TRANSITIONTABLE as [from, to, controlword]
  path_to_operation_enabled -- the (state, controlword) steps BaseNode402's state setter takes
                       from each state to OPERATION ENABLED, assuming each step succeeds
  nmt               -- NMT_COMMANDS and NMT_STATES (heartbeat bytes)
  sdo               -- request and response frames of transfers between canopen's SdoClient
                       and canopen's SdoServer (a LocalNode), wired back to back without a
                       bus: expedited downloads of 1, 2 and 4 bytes, an upload, a download to
                       a read-only object and an upload of a missing object (aborts); then
                       segmented: an upload of the 29-byte device name 0x1008, a download of
                       a 12-byte axis label 0x2001 and its upload
  abort_codes       -- canopen.sdo.exceptions.SdoAbortedError.CODES

Usage:  python3 tools/reference/make_cia402_golden.py [--out DIR]
"""

import argparse
import json
import os

import canopen
from canopen.nmt import NMT_COMMANDS, NMT_STATES
from canopen.objectdictionary import ODVariable, datatypes
from canopen.profiles.p402 import State402
from canopen.sdo.client import SdoClient
from canopen.sdo.exceptions import SdoAbortedError


def decode(sw):
    for state, (mask, bits) in State402.SW_MASK.items():
        if sw & mask == bits:
            return state
    return "UNKNOWN"


def path_to_enabled(start):
    # BaseNode402.state setter: direct transition if in the table, else next_state_indirect.
    steps, state = [], start
    for _ in range(10):
        if state == "OPERATION ENABLED":
            return steps
        if (state, "OPERATION ENABLED") in State402.TRANSITIONTABLE:
            nxt = "OPERATION ENABLED"
        else:
            nxt = State402.next_state_indirect(state)
        steps.append([state, State402.TRANSITIONTABLE[(state, nxt)]])
        state = nxt
    raise AssertionError(f"no path from {start}")


class Wire:
    """A network stand-in: what one side sends, the other side receives at once."""

    def __init__(self, log, deliver):
        self.log, self.deliver = log, deliver

    def send_message(self, can_id, data):
        self.log.append([can_id, list(bytes(data))])
        self.deliver(can_id, bytes(data), 0.0)


DEVICE_NAME = "stack-sim-cia402 torque drive"


def sdo_exchanges():
    od = canopen.ObjectDictionary()
    for name, index, dtype, access in [
        ("Controlword", 0x6040, datatypes.UNSIGNED16, "rw"),
        ("Statusword", 0x6041, datatypes.UNSIGNED16, "ro"),
        ("Modes of operation", 0x6060, datatypes.INTEGER8, "rw"),
        ("Rated torque", 0x6076, datatypes.UNSIGNED32, "rw"),
    ]:
        v = ODVariable(name, index, 0)
        v.data_type, v.access_type, v.default = dtype, access, 0
        od.add_object(v)
    # String objects, read and written by segmented transfers (more than 4 bytes): the
    # simulated drive's device name (stack_canopen::drive::DEVICE_NAME) and its axis label.
    for name, index, access, default in [
        ("Manufacturer device name", 0x1008, "const", DEVICE_NAME),
        ("Axis label", 0x2001, "rw", "axis 1"),
    ]:
        v = ODVariable(name, index, 0)
        v.data_type, v.access_type, v.default = datatypes.VISIBLE_STRING, access, default
        od.add_object(v)
    server = canopen.LocalNode(5, od)
    client = SdoClient(0x605, 0x585, od)
    client.RESPONSE_TIMEOUT = 0.01
    log = []
    client.network = Wire(log, server.sdo.on_request)
    server.sdo.network = Wire(log, client.on_response)
    server.network = server.sdo.network
    out = []

    def run(name, fn):
        start = len(log)
        result = None
        try:
            r = fn()
            result = list(r) if isinstance(r, (bytes, bytearray)) else None
        except SdoAbortedError as e:
            result = {"abort": e.code}
        out.append({"name": name, "frames": log[start:], "result": result})

    run("download_u8_6060", lambda: client.download(0x6060, 0, bytes([10])))
    run("download_u16_6040", lambda: client.download(0x6040, 0, (0x000F).to_bytes(2, "little")))
    run("download_u32_6076", lambda: client.download(0x6076, 0, (1500).to_bytes(4, "little")))
    run("upload_u16_6040", lambda: client.upload(0x6040, 0))
    run("download_read_only_6041", lambda: client.download(0x6041, 0, bytes([1, 0])))
    run("upload_missing_6099", lambda: client.upload(0x6099, 0))
    run("upload_segmented_1008", lambda: client.upload(0x1008, 0))
    run("download_segmented_2001", lambda: client.download(0x2001, 0, b"left wheel 1"))
    run("upload_segmented_2001", lambda: client.upload(0x2001, 0))
    assert bytes(out[6]["result"]) == DEVICE_NAME.encode(), out[6]
    assert bytes(out[8]["result"]) == b"left wheel 1", out[8]
    assert out[3]["result"] == [0x0F, 0x00], out[3]
    assert out[4]["result"] == {"abort": 0x06010002}, out[4]
    assert out[5]["result"] == {"abort": 0x06020000}, out[5]
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="tests/golden")
    a = ap.parse_args()
    golden = {
        "canopen_version": canopen.__version__,
        "statusword_masks": {k: list(v) for k, v in State402.SW_MASK.items()},
        "statusword_states": [decode(sw) for sw in range(256)],
        "transitions": [[f, t, cw] for (f, t), cw in State402.TRANSITIONTABLE.items()],
        "path_to_operation_enabled": {
            s: path_to_enabled(s)
            for s in State402.SW_MASK
            if s not in ("NOT READY TO SWITCH ON", "FAULT REACTION ACTIVE")
        },
        "nmt": {"commands": NMT_COMMANDS, "states": {str(k): v for k, v in NMT_STATES.items()}},
        "sdo": sdo_exchanges(),
        "abort_codes": {str(k): v for k, v in SdoAbortedError.CODES.items()},
    }
    path = os.path.join(a.out, "cia402_canopen.json")
    with open(path, "w") as f:
        json.dump(golden, f, indent=1, sort_keys=True)
        f.write("\n")
    print(f"wrote {path} (canopen {canopen.__version__})")


if __name__ == "__main__":
    main()
