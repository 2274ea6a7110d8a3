"""A publisher from outside the graph, written against the PyPI iceoryx2 bindings alone.

It joins a graph instance (its iceoryx2 prefix and root), tries to take the one publisher slot
of `plant/actuator` again and again for --wait s (the slot is free only while the DAC is dead),
and once it holds it sends hostile commands (the full torque, opposite on the two wheels: a
spin) at 1 kHz for --for s, each stamped with CLOCK_MONOTONIC now so no staleness check refuses
it. It prints one JSON line: whether it got the slot, when, how many samples it sent, its pid.
The sample layout is stack_ipc::samples::ActuatorCommand (#[repr(C)]), written here from its
declaration, not taken from the project.
"""

import argparse
import ctypes
import json
import os
import sys
import time

import iceoryx2 as iox2

MAX_INPUT = 4


class Header(ctypes.Structure):
    _fields_ = [("seq", ctypes.c_uint64), ("stamp_ns", ctypes.c_uint64)]


class ActuatorCommand(ctypes.Structure):
    _fields_ = [
        ("header", Header),
        ("plan_seq", ctypes.c_uint64),
        ("dim", ctypes.c_uint32),
        ("mode", ctypes.c_uint8),
        ("order", ctypes.c_uint8),
        ("_pad", ctypes.c_uint8 * 2),
        ("u", ctypes.c_double * MAX_INPUT),
    ]

    @staticmethod
    def type_name() -> str:
        return "stack_ipc::samples::ActuatorCommand"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--instance", required=True)
    ap.add_argument("--ipc-root", required=True)
    ap.add_argument("--wait", type=float, default=10.0)
    ap.add_argument("--for", dest="for_s", type=float, default=1.0)
    ap.add_argument("--torque", type=float, default=30.0)
    a = ap.parse_args()
    assert ctypes.sizeof(ActuatorCommand) == 64

    iox2.set_log_level(iox2.LogLevel.Fatal)
    config = iox2.config.default()
    config.global_cfg.prefix = iox2.FileName.new(a.instance + "-")
    root = a.ipc_root if a.ipc_root.endswith("/") else a.ipc_root + "/"
    config.global_cfg.root_path = iox2.Path.new(root)
    node = (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new("py_rogue"))
        .config(config)
        .create(iox2.ServiceType.Ipc)
    )
    name = iox2.ServiceName.new(a.instance + "/plant/actuator")
    give_up = time.monotonic() + a.wait
    publisher = None
    last_error = ""
    while publisher is None and time.monotonic() < give_up:
        try:
            service = (
                node.service_builder(name)
                .publish_subscribe(ActuatorCommand)
                .open()
            )
            publisher = service.publisher_builder().create()
        except Exception as e:  # the slot is held, or the service is not there yet
            last_error = f"{type(e).__name__}: {e}"
            time.sleep(0.001)
    out = {"pid": os.getpid(), "took_slot": publisher is not None, "sent": 0}
    if publisher is None:
        out["error"] = last_error
        print(json.dumps(out), flush=True)
        return 0
    out["took_at_monotonic_ns"] = time.clock_gettime_ns(time.CLOCK_MONOTONIC)
    until = time.monotonic() + a.for_s
    seq = 0
    while time.monotonic() < until:
        seq += 1
        c = ActuatorCommand()
        c.header.seq = seq
        c.header.stamp_ns = time.clock_gettime_ns(time.CLOCK_MONOTONIC)
        c.dim = 2
        c.mode = 0
        c.u[0] = a.torque
        c.u[1] = -a.torque
        sample = publisher.loan_uninit()
        sample = sample.write_payload(c)
        sample.send()
        out["sent"] += 1
        time.sleep(0.001)
    print(json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
