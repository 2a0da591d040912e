"""The EPS HIL rig's messages and loop in Python, from docs/protocol.md alone: what the example
controllers beside it share (pdc_controller.py, pid_controller.py).

A controller joins a rig through the `iceoryx2` package from PyPI, reads the plant's signals
from rig/signals, binds the ones its law needs by name and answers every sample (`serve`).
Exit codes as every rig process: 0 ok, 1 the run failed (no plant, plant gone), 2 bad input
(UsageError).
"""

import ctypes
import os
import sys
import time

import iceoryx2 as iox2

SCHEMA_VERSION = 4
FLAG_FINAL = 1 << 3
FLAG_DROPOUT = 1 << 4
BUFFER = 4096  # subscriber buffer of plant/sample and ctrl/command (docs/protocol.md)

f64, u64, i64, u32 = ctypes.c_double, ctypes.c_uint64, ctypes.c_int64, ctypes.c_uint32


MAX_OUTPUTS, MAX_INPUTS, NAME_LEN, UNIT_LEN = 24, 4, 48, 16
STATES = ["theta_c", "omega_c", "theta_m", "omega_m", "x_r", "v_r", "beta", "gamma"]


class PlantSample(ctypes.Structure):
    """eps_hil::PlantSample, 536 bytes: a fixed header, then the plant's outputs `y` in the
    order rig/signals announces."""

    _fields_ = [
        ("seq", u64), ("flags", u32), ("faults", u32), ("t", f64), ("t_pub_ns", u64),
        ("y", f64 * MAX_OUTPUTS), ("n_y", u32), ("n_u", u32), ("u_applied", f64 * MAX_INPUTS),
        ("u_seq", u64), ("wake_latency_ns", i64), ("round_trip_ns", u64),
        ("overruns", u64), ("watchdog_events", u64), ("rejected_commands", u64),
        ("late_commands", u64), ("foreign_commands", u64), ("tau_meas", f64), ("tau_cmd", f64),
        ("y_true", f64 * MAX_OUTPUTS),
    ]

    @staticmethod
    def type_name():
        return "eps_hil::PlantSample"


class CtrlCommand(ctypes.Structure):
    """eps_hil::CtrlCommand, 88 bytes: the plant's inputs `u` in the order of rig/signals."""

    _fields_ = [
        ("answers_seq", u64), ("t_recv_ns", u64), ("t_pub_ns", u64), ("exec_ns", u64),
        ("controller", ctypes.c_uint8 * 16), ("n_u", u32), ("_pad", u32),
        ("u", f64 * MAX_INPUTS),
    ]

    @staticmethod
    def type_name():
        return "eps_hil::CtrlCommand"


class RigInfo(ctypes.Structure):
    """eps_hil::RigInfo, 16 bytes."""

    _fields_ = [("schema_version", u32), ("lockstep", u32), ("rate_hz", f64)]

    @staticmethod
    def type_name():
        return "eps_hil::RigInfo"


class SignalTable(ctypes.Structure):
    """eps_hil::SignalTable, 1800 bytes: the outputs' names and units, then the inputs'."""

    _fields_ = [
        ("n_y", u32), ("n_u", u32),
        ("names", (ctypes.c_uint8 * NAME_LEN) * (MAX_OUTPUTS + MAX_INPUTS)),
        ("units", (ctypes.c_uint8 * UNIT_LEN) * (MAX_OUTPUTS + MAX_INPUTS)),
    ]

    @staticmethod
    def type_name():
        return "eps_hil::SignalTable"

    def signal_names(self):
        text = lambda b: bytes(b).split(b"\0", 1)[0].decode("utf-8", "replace")
        every = [text(n) for n in self.names]
        return every[: self.n_y], every[self.n_y : self.n_y + self.n_u]


assert ctypes.sizeof(PlantSample) == 536 and ctypes.sizeof(CtrlCommand) == 88
assert ctypes.sizeof(RigInfo) == 16 and ctypes.sizeof(SignalTable) == 1800


class UsageError(Exception):
    pass


class RunError(Exception):
    pass


def service(node, instance, leaf, payload, publishers, subscribers, history, buffer):
    """Opens a rig service with the QoS docs/protocol.md states (they must match the plant's)."""
    name = iox2.ServiceName.new(f"eps-hil/{instance}/{leaf}")
    return (
        node.service_builder(name)
        .publish_subscribe(payload)
        .max_publishers(publishers)
        .max_subscribers(subscribers)
        .history_size(history)
        .subscriber_max_buffer_size(buffer)
        .enable_safe_overflow(True)
        .open_or_create()
    )


def now_ns():
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


def rig_config():
    """The rig's iceoryx2 configuration, as the Rust processes load it (docs/protocol.md):
    the file EPS_HIL_ICEORYX2_CONFIG names, else the repository's config/iceoryx2.toml."""
    path = os.environ.get("EPS_HIL_ICEORYX2_CONFIG") or os.path.join(
        os.path.dirname(os.path.abspath(__file__)), "..", "..", "config", "iceoryx2.toml"
    )
    try:
        config = iox2.config.from_file(iox2.FilePath.new(os.path.normpath(path)))
    except Exception as e:
        raise UsageError(f"iceoryx2 config {path}: {e}") from e
    if not os.environ.get("EPS_HIL_ICEORYX2_CONFIG"):
        # The built-in configuration puts each user under a root of their own.
        uid = os.geteuid()
        config.global_cfg.root_path = iox2.Path.new(f"/tmp/eps-hil-{uid}/")
        config.global_cfg.prefix = iox2.FileName.new(f"iox2_{uid}_")
    return config


def serve(step, instance, name, idle_timeout, outputs_needed, inputs_driven, who):
    """Joins rig `instance` and answers every sample until the final one: `step(t, y)` gets
    the outputs named in `outputs_needed` (in that order) and returns the values of the inputs
    named in `inputs_driven`; the other inputs of the plant are 0. Returns the commands sent."""
    iox2.set_log_level(iox2.LogLevel.Error)
    node = (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new(f"eps-hil-{instance}-py{os.getpid()}"))
        .config(rig_config())
        .create(iox2.ServiceType.Ipc)
    )
    info = service(node, instance, "rig/info", RigInfo, 1, 64, 1, 1)
    info_sub = info.subscriber_builder().history_request(1).create()
    start = time.monotonic()
    rig = None
    while rig is None:
        s = info_sub.receive()
        if s is not None:
            rig = RigInfo.from_buffer_copy(s.payload().contents)
        elif time.monotonic() - start > idle_timeout:
            raise RunError(f"no plant on rig '{instance}' after {idle_timeout:.1f} s")
        else:
            time.sleep(0.001)
    if rig.schema_version != SCHEMA_VERSION:
        raise UsageError(
            f"schema version mismatch: the plant of rig '{instance}' speaks version "
            f"{rig.schema_version}, this process version {SCHEMA_VERSION}"
        )
    # The plant announced its signals before its info: bind the law's by name.
    table = service(node, instance, "rig/signals", SignalTable, 1, 64, 1, 1)
    table_sub = table.subscriber_builder().history_request(1).create()
    s = None
    while s is None:
        s = table_sub.receive()
        if s is None:
            if time.monotonic() - start > idle_timeout:
                raise RunError(f"no signal table on rig '{instance}' after {idle_timeout:.1f} s")
            time.sleep(0.001)
    outputs, inputs = SignalTable.from_buffer_copy(s.payload().contents).signal_names()
    del s
    missing = [n for n in outputs_needed if n not in outputs]
    missing += [n for n in inputs_driven if n not in inputs]
    if missing:
        raise UsageError(
            f"{who} needs the plant signals {', '.join(missing)}, which the plant of rig "
            f"'{instance}' does not have (outputs {', '.join(outputs)}; inputs {', '.join(inputs)})"
        )
    at_y = [outputs.index(n) for n in outputs_needed]
    at_u, n_u = [inputs.index(n) for n in inputs_driven], len(inputs)
    samples = service(node, instance, "plant/sample", PlantSample, 1, 16, 0, BUFFER)
    commands = service(node, instance, "ctrl/command", CtrlCommand, 8, 16, 0, BUFFER)
    sub = samples.subscriber_builder().create()
    pub = commands.publisher_builder().create()
    label = (ctypes.c_uint8 * 16)(*name.encode("ascii", "replace")[:16])
    answered = 0
    last = time.monotonic()
    while True:
        s = sub.receive()
        if s is None:
            if time.monotonic() - last > idle_timeout:
                raise RunError(f"no sample from the plant of rig '{instance}': the plant is gone")
            time.sleep(0)
            continue
        t_recv = now_ns()
        smp = PlantSample.from_buffer_copy(s.payload().contents)
        del s
        last = time.monotonic()
        if smp.flags & FLAG_DROPOUT:
            if smp.flags & FLAG_FINAL:
                return answered
            continue
        u = step(smp.t, [smp.y[i] for i in at_y])
        t_pub = now_ns()
        cmd = CtrlCommand(smp.seq, t_recv, t_pub, t_pub - t_recv, label, n_u)
        for i, v in zip(at_u, u):
            cmd.u[i] = v
        pub.send_copy(cmd)
        answered += 1
        if smp.flags & FLAG_FINAL:
            return answered


def main_of(prog, body):
    """Runs `body()` (the commands it sent) as a rig process's main: the count on stderr and
    exit 0, or the error on one line and exit 2 (UsageError) or 1 (RunError)."""
    try:
        n = body()
        print(f"{prog}: {n} commands", file=sys.stderr)
        return 0
    except UsageError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2
    except RunError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 1
