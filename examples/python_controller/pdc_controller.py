#!/usr/bin/env python3
"""A PDC controller for the EPS HIL rig in Python, written from docs/protocol.md alone.

It reads the same certificate as `ctrl-proc run --cert`, joins a rig through the `iceoryx2`
package from PyPI, and answers every plant sample with u = k_b C x - (h1 F1 x + h2 F2 x)
(k_b the boost of a delay-dependent certificate, 0 for Theorem 2's), saturated at the
certificate's current limit, the sector memberships h computed from omega_c as
docs/controller.md defines them.

    python3 pdc_controller.py --cert CERT.json [--instance NAME]

The rig instance comes from --instance or EPS_HIL_INSTANCE (set by `monitor run`). Exit codes
as every rig process: 0 ok, 1 the run failed (no plant, plant gone), 2 bad input.
"""

import argparse
import json
import math
import os
import sys

from rig import STATES, UsageError, main_of, serve


class Pdc:
    """The certificate's law: u = k_b T_sen - sum_i h_i(omega_c) F_i x, |u| <= imax, with
    T_sen = C x and the boost k_b of a delay-dependent certificate (0 for Theorem 2's)."""

    def __init__(self, path):
        try:
            with open(path, encoding="utf-8") as f:
                c = json.load(f)
        except (OSError, ValueError) as e:
            raise UsageError(f"{path}: cannot read the certificate: {e}") from e
        for field in ("F", "params", "membership"):
            if field not in c:
                raise UsageError(f"{path}: field '{field}' is missing")
        if not c.get("success", False):
            raise UsageError(f"{path}: field 'success': the design was infeasible")
        if c["membership"] != "sector":
            raise UsageError(f"{path}: field 'membership': only 'sector' is implemented here")
        self.F = [list(map(float, row)) for row in c["F"]]
        if len(self.F) != 2 or any(len(r) != 8 for r in self.F):
            raise UsageError(f"{path}: field 'F': expected two rows of 8 gains")
        method = c.get("method", "delay-independent")
        if method == "delay-dependent":
            try:
                kb = float(c["kb"])
                row = [float(v) for v in c["C"][0]]
            except (KeyError, IndexError, TypeError, ValueError) as e:
                raise UsageError(f"{path}: fields 'kb' and 'C' of a delay-dependent law: {e}") from e
            if len(row) != 8:
                raise UsageError(f"{path}: field 'C': expected a row of 8")
            self.boost = [kb * v for v in row]
        elif method == "delay-independent":
            self.boost = [0.0] * 8
        else:
            raise UsageError(f"{path}: field 'method': '{method}' is not a law this example runs")
        p = c["params"]
        try:
            self.d_cc, self.w_s_c = float(p["d_cc"]), float(p["w_s_c"])
            self.lo, self.hi = float(p["omega_c_min"]), float(p["omega_c_max"])
        except (KeyError, TypeError, ValueError) as e:
            raise UsageError(f"{path}: field 'params': {e}") from e
        self.imax = float(c.get("imax") or 80.0)
        z_small = 0.0 if self.lo <= 0.0 <= self.hi else min(abs(self.lo), abs(self.hi))
        z_large = max(abs(self.lo), abs(self.hi))
        self.g_hi, self.g_lo = self.g_c(z_small), self.g_c(z_large)

    def g_c(self, z):
        """Equivalent column friction damping d s(z)/z, s the smooth sign (docs/model.md)."""
        if z == 0.0:
            return self.d_cc / self.w_s_c
        return self.d_cc * (z / math.sqrt(z * z + self.w_s_c * self.w_s_c)) / z

    def update(self, x):
        z = min(max(x[1], self.lo), self.hi)
        h2 = (self.g_hi - self.g_c(z)) / (self.g_hi - self.g_lo) if self.g_hi > self.g_lo else 0.0
        h2 = min(max(h2, 0.0), 1.0)
        h1 = 1.0 - h2
        u = sum(k * xi for k, xi in zip(self.boost, x))
        u -= sum((h1 * a + h2 * b) * xi for a, b, xi in zip(self.F[0], self.F[1], x))
        if math.isnan(u):
            return 0.0
        return min(max(u, -self.imax), self.imax)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cert", required=True, help="certificate JSON of a PDC design")
    ap.add_argument("--instance", default=os.environ.get("EPS_HIL_INSTANCE"))
    ap.add_argument("--name", default="python-pdc", help="name in every command (16 bytes)")
    ap.add_argument("--idle-timeout", type=float, default=10.0)
    a = ap.parse_args()

    def body():
        if not a.instance:
            raise UsageError("--instance or EPS_HIL_INSTANCE is required")
        law = Pdc(a.cert)
        step = lambda t, x: [law.update(x)]
        return serve(step, a.instance, a.name, a.idle_timeout, STATES, ["I_m"], "the PDC")

    return main_of("python-pdc", body)


if __name__ == "__main__":
    sys.exit(main())
