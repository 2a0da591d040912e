#!/usr/bin/env python3
"""A PID controller for any plant on the EPS HIL rig, its signals bound by name.

It reads one plant output (--measure) and drives one plant input (--drive) towards a constant
setpoint: u = kp e + ki integral(e) + kd de/dt, e = setpoint - y, the derivative taken on the
measurement (no kick at the start), u saturated at +-limit with the integrator held while
saturated (anti-windup). The plant's other inputs are left at 0.

    python3 pid_controller.py --measure omega --drive V --setpoint 10 --kp 0.5 --ki 5

The rig instance comes from --instance or EPS_HIL_INSTANCE (set by `monitor run`). Exit codes
as every rig process: 0 ok, 1 the run failed (no plant, plant gone), 2 bad input (among them
a plant without the named signals).
"""

import argparse
import math
import os
import sys

from rig import UsageError, main_of, serve


class Pid:
    """A discrete PID at the rig's period (the period from the samples' times)."""

    def __init__(self, setpoint, kp, ki, kd, limit):
        for name, v in [("setpoint", setpoint), ("kp", kp), ("ki", ki), ("kd", kd)]:
            if not math.isfinite(v):
                raise UsageError(f"--{name} must be a finite number, got {v}")
        if not (math.isfinite(limit) and limit > 0):
            raise UsageError(f"--limit must be a positive number, got {limit}")
        self.setpoint, self.kp, self.ki, self.kd, self.limit = setpoint, kp, ki, kd, limit
        self.integral, self.last = 0.0, None

    def update(self, t, y):
        e = self.setpoint - y
        dt = t - self.last[0] if self.last else 0.0
        dy = (y - self.last[1]) / dt if self.last and dt > 0 else 0.0
        self.last = (t, y)
        u = self.kp * e + self.ki * (self.integral + e * dt) - self.kd * dy
        if abs(u) < self.limit:
            self.integral += e * dt
        return max(-self.limit, min(self.limit, u)) if math.isfinite(u) else 0.0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--measure", required=True, help="the plant output to control")
    ap.add_argument("--drive", required=True, help="the plant input to drive")
    ap.add_argument("--setpoint", type=float, required=True)
    ap.add_argument("--kp", type=float, default=0.0)
    ap.add_argument("--ki", type=float, default=0.0)
    ap.add_argument("--kd", type=float, default=0.0)
    ap.add_argument("--limit", type=float, default=math.inf, help="|u| bound (default none)")
    ap.add_argument("--instance", default=os.environ.get("EPS_HIL_INSTANCE"))
    ap.add_argument("--name", default="python-pid", help="name in every command (16 bytes)")
    ap.add_argument("--idle-timeout", type=float, default=10.0)
    a = ap.parse_args()

    def body():
        if not a.instance:
            raise UsageError("--instance or EPS_HIL_INSTANCE is required")
        limit = a.limit if math.isfinite(a.limit) else sys.float_info.max
        law = Pid(a.setpoint, a.kp, a.ki, a.kd, limit)

        def step(t, y):
            return [law.update(t, y[0])]

        who = f"the PID on {a.measure} -> {a.drive}"
        return serve(step, a.instance, a.name, a.idle_timeout, [a.measure], [a.drive], who)

    return main_of("python-pid", body)


if __name__ == "__main__":
    sys.exit(main())
