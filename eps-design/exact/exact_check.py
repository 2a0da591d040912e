#!/usr/bin/env python3
"""An exact check of a delay-dependent certificate, independent of the rig's code.

Usage: exact_check.py CERT.json [CERT.json ...]  |  exact_check.py --self-test

Every inequality (DD1)-(DD10) of docs/controller.md ("The delay-dependent route") is rebuilt
from the matrices the certificate records, in exact rational arithmetic (every float of the
file is the dyadic rational it denotes; the envelope and the driver torque's column are
rebuilt exactly from the recorded parameters), and its definiteness decided exactly: a
symmetric M is positive definite when every leading principal minor is positive (Sylvester),
which fraction-free Gaussian elimination (Bareiss) computes in integers, or, with
python-flint installed, when the characteristic polynomial's coefficients alternate in sign
(Descartes' rule, exact for real-rooted polynomials; `--self-test` holds the two to each
other); semidefinite when the elimination with symmetric pivoting meets no negative pivot and only zero rows at zero
pivots. Nothing here calls the rig's code, and no floating-point figure decides a verdict.

Besides the verdict, each strict inequality's relative margin is confirmed exactly: the
largest delta of 1e-2, 1e-3, ..., 1e-16 for which M - delta * s * I stays definite, s the
largest |diagonal entry| of M (definiteness of M - delta s I is monotone in delta and implies
M's). gmpy2, python-flint and numpy are used when installed, for speed only: numpy's
eigenvalue estimate picks the delta the exact test starts from. The factor e^{-alpha h} of a certificate under
the driver's torque is not rational; the inequalities are affine in it, so they are checked at a
rational lower and upper bound of it, which covers every value between.

A certificate over a parameter box is checked over the cover it records
(delay_dependent.robust.directions, which the rig's loader holds to the ones it derives from
the parameters): (DD1) bordered by the directions' rows and the multipliers, (DD10) each
multiplier, and the current bound at K_c's two ends. A functional per corner of K_m and M_r
(delay_dependent.corners) is checked at the stated parameters and at each corner, every
corner with its own plant matrices (A and B), decision matrices and cover and the file's X,
Y and objective. Not covered: a box file written before the directions were recorded (reported,
exit 2); the vertex check; and what makes the corners cover the box between them (the loop
affine in K_m, 1/M_r and 1/J_m, B_w and C independent of them, and W one for all corners
when J_m is one of them: the rig's loader refuses a file or model where they are not, and a
unit test holds the interpolation).

Exit status: 0 every inequality of every file holds exactly, 1 one does not, 2 a file
cannot be read or is of a kind this check does not cover.
"""

import json
import math
import sys
from fractions import Fraction

try:  # Optional speed: exact rationals and integers in GMP, an eigenvalue estimate to start from.
    import gmpy2

    # gmpy2's rationals are exact like Fraction (mpq of a float is the dyadic rational it
    # denotes) and multiply-add in C: the matrix products that are most of the check's time
    # run several times faster.
    Fraction, MPZ, DIVEXACT = gmpy2.mpq, gmpy2.mpz, gmpy2.divexact
except ImportError:
    MPZ, DIVEXACT = int, lambda a, b: a // b
try:
    import numpy as np
except ImportError:
    np = None
try:  # Optional speed: the characteristic polynomial of an integer matrix, in C.
    import flint
except ImportError:
    flint = None

N = 8
THETA_C, OMEGA_C, THETA_M, OMEGA_M, X_R, V_R = 0, 1, 2, 3, 4, 5


def fr(v):
    return Fraction(v)


def mat(rows):
    return [[fr(v) for v in r] for r in rows]


def zeros(r, c):
    return [[Fraction(0)] * c for _ in range(r)]


def eye(n):
    m = zeros(n, n)
    for i in range(n):
        m[i][i] = Fraction(1)
    return m


def add(a, b):
    return [[x + y for x, y in zip(ra, rb)] for ra, rb in zip(a, b)]


def scale(a, s):
    return [[x * s for x in r] for r in a]


def tr(a):
    return [list(r) for r in zip(*a)]


def mul(a, b):
    bt = tr(b)
    return [[sum((x * y for x, y in zip(r, c)), Fraction(0)) for c in bt] for r in a]


def put(m, r0, c0, blk):
    """Adds blk into m at (r0, c0)."""
    for i, row in enumerate(blk):
        for j, v in enumerate(row):
            m[r0 + i][c0 + j] += v


def block(rows):
    """A block matrix from a list of rows of blocks."""
    out = []
    for brow in rows:
        for i in range(len(brow[0])):
            out.append([v for b in brow for v in b[i]])
    return out


def sym_from(v, m):
    """The symmetric m x m matrix of its upper triangle, column by column."""
    out = zeros(m, m)
    k = 0
    for col in range(m):
        for row in range(col + 1):
            out[row][col] = out[col][row] = v[k]
            k += 1
    return out


def to_integers(m):
    """m times the least common multiple of its denominators: the same signs of minors."""
    lcm = 1
    for r in m:
        for v in r:
            lcm = lcm * v.denominator // math.gcd(lcm, v.denominator)
    return [[int(v * lcm) for v in r] for r in m]


def positive_definite(m):
    """Whether the symmetric m is positive definite, decided exactly: from its characteristic
    polynomial when python-flint is installed, else from its leading minors. Both criteria
    are of symmetric matrices only, so an asymmetric one is an error, not a verdict."""
    n = len(m)
    if any(m[i][j] != m[j][i] for i in range(n) for j in range(i)):
        raise ValueError("a posed matrix is not exactly symmetric")
    if flint is not None:
        return positive_definite_charpoly(m)
    return positive_definite_bareiss(m)


def positive_definite_charpoly(m):
    """det(xI - M) of a symmetric M has n real roots, so by Descartes' rule of signs (exact
    for a polynomial whose roots are all real) every root is positive exactly when its n + 1
    coefficients are nonzero and alternate in sign. The polynomial of the integer matrix is
    FLINT's, exact; about nine times faster than the elimination below on a 73 x 73 block."""
    c = flint.fmpz_mat(to_integers(m)).charpoly().coeffs()
    signs = [(v > 0) - (v < 0) for v in c]
    return len(signs) == len(m) + 1 and all(a == -b != 0 for a, b in zip(signs, signs[1:]))


def positive_definite_bareiss(m):
    """Every leading principal minor > 0 (Sylvester), by Bareiss elimination in integers (each
    division exact, so the entries stay integers; gmpy2's integers when installed, for speed)."""
    a = [[MPZ(v) for v in r] for r in to_integers(m)]
    n = len(a)
    prev = MPZ(1)
    for k in range(n):
        akk, row_k = a[k][k], a[k]
        if akk <= 0:
            return False
        tail_k = row_k[k + 1 :]
        for i in range(k + 1, n):
            row_i = a[i]
            aik = row_i[k]
            row_i[k + 1 :] = [
                DIVEXACT(x * akk - aik * y, prev) for x, y in zip(row_i[k + 1 :], tail_k)
            ]
        prev = akk
    return True


def positive_semidefinite(m):
    """Exact LDL' with symmetric pivoting on the largest remaining diagonal entry: PSD when
    every pivot is >= 0 and a zero pivot leaves only a zero remainder."""
    a = [list(r) for r in m]
    n = len(a)
    rest = list(range(n))
    while rest:
        p = max(rest, key=lambda i: a[i][i])
        if a[p][p] < 0:
            return False
        if a[p][p] == 0:
            return all(a[i][j] == 0 for i in rest for j in rest)
        rest.remove(p)
        piv = a[p][p]
        for i in rest:
            f = a[i][p] / piv
            if f == 0:
                continue
            for j in rest:
                a[i][j] -= f * a[p][j]
    return True


def shifted(m, delta):
    """m - delta * s * I, s its largest |diagonal entry|."""
    s = max(abs(m[i][i]) for i in range(len(m)))
    out = [list(r) for r in m]
    for i in range(len(m)):
        out[i][i] -= delta * s
    return out


DELTAS = [Fraction(1, 10**k) for k in range(2, 17)]


def definite_with_margin(m):
    """Whether m is positive definite, and the largest delta of DELTAS with m - delta s I
    positive definite (None when even the smallest fails or m is not). Definiteness of
    m - delta s I is monotone in delta, and it implies m's: the exact test starts at the
    delta a floating-point eigenvalue estimate suggests (numpy, when installed) and steps
    down; without numpy it bisects the grid. Only the exact tests decide."""
    s = max(abs(m[i][i]) for i in range(len(m)))
    if s == 0:
        return False, None
    start = 0
    if np is not None:
        est = np.linalg.eigvalsh(np.array([[float(v) for v in r] for r in m]))[0] / float(s)
        start = next((k for k, d in enumerate(DELTAS) if float(d) <= est), len(DELTAS))
        for k in range(start, len(DELTAS)):
            if positive_definite(shifted(m, DELTAS[k])):
                return True, DELTAS[k]
        return positive_definite(m), None
    if not positive_definite(shifted(m, DELTAS[-1])):
        return positive_definite(m), None
    lo, hi = len(DELTAS) - 1, -1  # DELTAS[lo] holds, DELTAS[hi] fails (-1: none tried)
    while lo - hi > 1:
        mid = (lo + hi) // 2
        if positive_definite(shifted(m, DELTAS[mid])):
            lo = mid
        else:
            hi = mid
    return True, DELTAS[lo]


class Route:
    """The certificate's route, every matrix an exact rational."""

    def __init__(self, c):
        dd = c["delay_dependent"]
        self.placement = c["placement"]
        self.h = fr(dd["h_s"])
        self.lam = fr(dd["lambda"])
        self.eps = None if c["eps"] is None else fr(c["eps"])
        self.t_scale = [fr(v) for v in c["scaling"]]
        self.s_u = fr(c["input_scale"])
        self.kb = fr(c["kb"])
        self.a_s = [mat(a) for a in c["A1_scaled"]]
        self.a_d_s = mat(c["A2_scaled"][0])
        self.b_s = mat(c["B1_scaled"])
        self.cmat = mat(c["C"])
        self.imax = c["imax"]
        p = {k: fr(v) for k, v in c["params"].items()}
        self.p = p
        # f_ref = -k_b C T / s_u: the boost as a state feedback, scaled.
        t = [[self.t_scale[j] if i == j else Fraction(0) for j in range(N)] for i in range(N)]
        self.f_ref = scale(mul(self.cmat, t), -self.kb / self.s_u)
        self.x = mat(c["X"])
        self.q = mat(c["Q"])
        self.pm = mat(dd["P"])
        self.s = mat(dd["S"])
        self.r = mat(dd["R"])
        self.s12 = mat(dd["S12"])
        self.y = [mat(y) for y in c["Y"]]
        sector = dd.get("sector")
        self.sector = sector is not None and self.imax is not None
        self.w = fr(sector["W"]) if self.sector else Fraction(0)
        self.z = [mat(z) for z in sector["Z"]] if self.sector else [zeros(1, N)] * 2
        dist = dd.get("disturbance")
        self.dist = dist
        if dist:
            self.a = fr(dist["alpha"]) * self.h
            self.mu = fr(dist["mu"])
            # B_2 T_d enters omega_c' with 1/J_c; scaled: T^-1 B_2.
            self.b_w = zeros(N, 1)
            self.b_w[OMEGA_C][0] = 1 / (p["J_c"] * self.t_scale[OMEGA_C])
            self.td_max = fr(dist["td_max"])
        else:
            self.a, self.mu = Fraction(0), Fraction(0)
        self.t_obj = fr(c["objective_a"]) ** 2 / self.s_u**2 * (1 + Fraction(1, 10**9))
        robust = dd.get("robust")
        self.directions, self.thetas, self.kc_rel = [], [], None
        if robust:
            self.kc_rel = fr(robust["rel"].get("K_c", 0))
            flat = [fr(v) for v in robust["multipliers"]]
            at = 0
            for d in robust.get("directions", []):
                m = len(d["rows"])
                self.thetas.append(sym_from(flat[at : at + m * (m + 1) // 2], m))
                at += m * (m + 1) // 2
                self.directions.append(
                    {
                        "param": d["param"],
                        "kind": d["kind"],
                        "rows": d["rows"],
                        "a": [mat(a) for a in d["a"]],
                        "b": [fr(v) for v in d["b"]],
                        "bf": mat(d["bf"]),
                        "bw": [fr(v) for v in d["bw"]],
                    }
                )
            if at != len(flat):
                raise ValueError("delay_dependent.robust.multipliers: not the cover's count")

    def kx(self, j, f_ref=None):
        return add(self.y[j], mul(self.f_ref if f_ref is None else f_ref, self.x))

    def direction_row(self, d, a, i, j, dim):
        """Row a of direction d's part of the descriptor's L over xi (io, time unit h)."""
        n, h = N, self.h
        l = [Fraction(0)] * dim
        ax = mul([d["a"][i][a]], self.x)[0]
        bkx = add(scale(self.y[j], d["b"][a]), mul([d["bf"][a]], self.x))[0]
        for k in range(n):
            l[k] = ax[k] * h
            l[2 * n + k] = -bkx[k] * h
        sec = 1 if self.sector else 0
        if self.sector:
            l[6 * n] = -h * self.w * d["b"][a]
        if self.dist:
            l[6 * n + sec] = h * self.td_max * d["bw"][a]
        return l

    def phi_robust(self, i, j, decay):
        """(DD1) over the box's cover: Phi_ij bordered by the directions' rows and the
        multipliers (the S-procedure); Phi_ij itself without a box."""
        phi = self.phi(i, j, decay)
        if not self.directions:
            return phi
        n, dim, lam = N, len(phi), self.lam
        k = sum(len(d["rows"]) for d in self.directions)
        out = zeros(dim + k, dim + k)
        put(out, 0, 0, phi)
        at = dim
        for d, theta in zip(self.directions, self.thetas):
            rows = d["rows"]
            for a, ra in enumerate(rows):
                for b, rb in enumerate(rows):
                    t = theta[a][b]
                    out[ra][rb] += t
                    out[ra][n + rb] += t * lam
                    out[n + ra][rb] += t * lam
                    out[n + ra][n + rb] += t * lam * lam
                    out[at + a][at + b] = -t
                l = self.direction_row(d, a, i, j, dim)
                for c in range(dim):
                    out[at + a][c] = l[c]
                    out[c][at + a] = l[c]
            at += len(rows)
        return out

    def loop(self, i, j):
        bkx = mul(self.b_s, self.kx(j))
        if self.placement == "io":
            m, nd = mul(self.a_s[i], self.x), scale(bkx, -1)
        else:
            m = add(mul(self.a_s[i], self.x), scale(bkx, -1))
            nd = mul(self.a_d_s, self.x)
        return scale(m, self.h), scale(nd, self.h)

    def psi(self):
        z = zeros(N, N)
        rt = block([[self.r, z], [z, scale(self.r, 3)]])
        return block([[rt, self.s12], [tr(self.s12), rt]])

    def gamma(self, dim):
        rows = [[1, 0, -1, 0, 0, 0], [1, 0, 1, 0, -2, 0], [0, 0, 1, -1, 0, 0], [0, 0, 1, 1, 0, -2]]
        g = zeros(4 * N, dim)
        for br, row in enumerate(rows):
            for bc, v in enumerate(row):
                for k in range(N):
                    g[br * N + k][bc * N + k] = Fraction(v)
        return g

    def phi(self, i, j, decay):
        """(DD1)'s Phi_ij at the factor `decay` = e^{-alpha h} (1 without a disturbance)."""
        m, nd = self.loop(i, j)
        lam, n = self.lam, N
        one_minus_eps = 1 - (self.eps if self.eps is not None else 1)
        sec = 1 if self.sector else 0
        dim = 6 * n + sec + (1 if self.dist else 0)
        ph = zeros(dim, dim)
        put(ph, 0, 0, add(add(add(m, tr(m)), add(self.q, self.s)), scale(self.pm, self.a)))
        put(ph, 0, n, add(add(self.pm, scale(self.x, -1)), scale(tr(m), lam)))
        put(ph, n, n, add(scale(add(self.x, tr(self.x)), -lam), self.r))
        put(ph, 0, 2 * n, nd)
        put(ph, n, 2 * n, scale(nd, lam))
        put(ph, 2 * n, 2 * n, scale(self.q, -one_minus_eps * decay))
        put(ph, 3 * n, 3 * n, scale(self.s, -decay))
        if self.sector:
            bw = scale(self.b_s, -self.w * self.h)
            read = 2 if self.placement == "io" else 0
            put(ph, 0, 6 * n, bw)
            put(ph, n, 6 * n, scale(bw, lam))
            put(ph, read * n, 6 * n, scale(tr(self.z[j]), -1))
            ph[6 * n][6 * n] += -2 * self.w
        if self.dist:
            k = 6 * n + sec
            bw = scale(self.b_w, self.td_max * self.h)
            for r in range(n):
                ph[r][k] = bw[r][0]
                ph[n + r][k] = lam * bw[r][0]
            ph[k][k] = -self.mu
        # The symmetric matrix of the upper triangle (the blocks are posed above the diagonal).
        sym = [[ph[min(r, c)][max(r, c)] for c in range(dim)] for r in range(dim)]
        g = self.gamma(dim)
        return add(sym, scale(mul(mul(tr(g), self.psi()), g), -decay))

    def envelope(self):
        """E = sum_k z_k z_k', z_k = T^-1 S^-1 r_k e_k: the envelope's half-axis ends in scaled
        coordinates (exact, from the recorded parameters)."""
        p = self.p
        env = [fr(v) for v in ENVELOPE]
        s = eye(N)
        s[THETA_C][X_R] = -1 / p["r_p"]
        s[OMEGA_C][V_R] = -1 / p["r_p"]
        s[THETA_M][X_R] = -p["G_g"] / p["r_p"]
        s[OMEGA_M][V_R] = -p["G_g"] / p["r_p"]
        s_inv = inverse_unit_upper(s)
        e = zeros(N, N)
        for k in range(N):
            v = [s_inv[i][k] * env[k] / self.t_scale[i] for i in range(N)]
            for a in range(N):
                for b in range(N):
                    e[a][b] += v[a] * v[b]
        return e

    def inequalities(self, decays):
        """(name, sense, matrix) of every inequality, in the rig's order and names."""
        out = []
        pairs = (
            [(i, j) for i in range(len(self.a_s)) for j in range(2)]
            if self.placement == "io"
            else [(0, 0), (1, 1)]
        )
        for i, j in pairs:
            for d in decays:
                out.append((f"(DD1) Phi_{i + 1}{j + 1} < 0", "nd", self.phi_robust(i, j, d), d is decays[0]))
        for d, theta in zip(self.directions, self.thetas):
            out.append((f"(DD10) Theta > 0 of {d['param']} ({d['kind']})", "pd", theta))
        if self.placement == "paper":
            for d in decays:
                both = add(self.phi(0, 1, d), self.phi(1, 0, d))
                out.append(("(DD1) Phi_12 + Phi_21 < 0", "nd", both, d is decays[0]))
        out.append(("(DD2) Psi >= 0 (reciprocally convex)", "psd", self.psi()))
        out.append(("(DD3) P > 0", "pd", self.pm))
        out.append(("(DD3) R > 0", "pd", self.r))
        out.append(("(DD3) S >= 0", "psd", self.s))
        if self.eps is not None:
            out.append(("(DD3) Q >= 0", "psd", self.q))
        if self.dist:
            out.append(("(DD9) alpha - mu >= 0", "psd", [[self.a - self.mu]]))
        p0 = add(add(self.pm, self.q), self.s)
        dd4 = add(add(add(self.x, tr(self.x)), scale(p0, -1)), scale(self.envelope(), -1))
        out.append(("(DD4) envelope inside V <= 1", "psd", dd4))
        premise = min(abs(self.p["omega_c_min"]), abs(self.p["omega_c_max"]))
        w = premise / self.t_scale[OMEGA_C]
        xc = [[self.x[OMEGA_C][k]] for k in range(N)]
        out.append(("(DD5) premise range", "psd", block([[self.pm, xc], [tr(xc), [[w * w]]]])))
        if self.sector:
            out.append(("(DD8) sector multiplier W > 0", "pd", [[self.w]]))
        for j in range(2):
            # With a box, the boost's F_b = -k_b C T / s_u moves with K_c alone, and C is
            # proportional to K_c: the bound at K_c's two ends.
            ends = [("", None)]
            if self.kc_rel is not None:
                ends = [(f" at K_c's {e} end", scale(self.f_ref, 1 + sg * self.kc_rel)) for e, sg in (("low", -1), ("high", 1))]
            for end, f_ref in ends if self.imax is not None else []:
                kx = self.kx(j, f_ref)
                kx = add(kx, scale(self.z[j], -1)) if self.sector else kx
                name = "(DD8) saturation region" if self.sector else "(DD6) current limit"
                one = [[Fraction(1)]]
                out.append((f"{name} rule {j + 1}{end}", "psd", block([[self.pm, tr(kx)], [kx, one]])))
            t = [[self.t_obj]]
            yj = self.y[j]
            out.append((f"(DD7) objective bound rule {j + 1}", "psd", block([[self.pm, tr(yj)], [yj, t]])))
        return [q if len(q) == 4 else q + (True,) for q in out]


ENVELOPE = [0.05, 5.0, 0.03, 100.0, 3.5e-3, 0.042, 0.05, 0.3]


def inverse_unit_upper(s):
    """The inverse of a unit triangular matrix (here upper), by back substitution."""
    n = len(s)
    inv = eye(n)
    for col in range(n):
        for i in range(n - 1, -1, -1):
            acc = inv[i][col] - sum((s[i][k] * inv[k][col] for k in range(i + 1, n)), Fraction(0))
            inv[i][col] = acc
    return inv


def decays(route):
    """Rational bounds on e^{-alpha h}: [1] without a disturbance."""
    if not route.dist:
        return [Fraction(1)]
    v = math.exp(-float(route.a))
    lo, hi = Fraction(math.nextafter(math.nextafter(v, 0), 0)), Fraction(math.nextafter(math.nextafter(v, 2), 2))
    return [lo, hi]


def agrees_with_recorded(path, c, inequalities):
    """Whether the matrices posed here are the rig's: each one's extreme eigenvalues (numpy,
    in floating point) against those the certificate records for the same inequality, in the
    rig's order, to 1e-6 of the matrix's largest |eigenvalue|. A check of other matrices than
    the rig's would prove nothing about its claim. None without numpy."""
    if np is None:
        return None
    ours = [q for q in inequalities if q[3]]
    recorded = c["lmis"]
    if len(ours) != len(recorded):
        print(f"{path}: {len(ours)} inequalities posed here, {len(recorded)} recorded by the rig")
        return False
    for (name, _, m, _), r in zip(ours, recorded):
        w = np.linalg.eigvalsh(np.array([[float(v) for v in row] for row in m]))
        size = max(abs(w[0]), abs(w[-1]), abs(r["max_eig"]), abs(r["min_eig"]))
        off = max(abs(w[-1] - r["max_eig"]), abs(w[0] - r["min_eig"]))
        if not r["name"].startswith(name.split(" ")[0]) or off > 1e-6 * size:
            print(f"{path}: '{name}' is not the rig's '{r['name']}' (eigenvalues off by {off:.3e})")
            return False
    print(f"{path}: the {len(ours)} matrices posed here have the extreme eigenvalues the rig recorded")
    return True


def corner_documents(c):
    """Each corner of a functional per corner (delay_dependent.corners) as a certificate of
    its own: the file with the corner's parameters, plant matrices, decision matrices other
    than X, Y and the objective, cover and recorded checks in place of the file's."""
    part = c["delay_dependent"].get("corners")
    if not part:
        return []
    out = []
    for k, corner in enumerate(part["corners"]):
        cc = json.loads(json.dumps(c))
        dd = cc["delay_dependent"]
        del dd["corners"]
        cc["params"].update(corner["params"])
        cc["A1_scaled"] = corner["A1_scaled"]
        if "B1_scaled" in corner:
            cc["B1_scaled"] = corner["B1_scaled"]
        cc["Q"] = corner["Q"]
        for f in ("P", "S", "R", "S12"):
            dd[f] = corner[f]
        if corner.get("sector") is not None:
            dd["sector"] = corner["sector"]
        if corner.get("mu") is not None:
            dd["disturbance"]["mu"] = corner["mu"]
        dd["robust"]["multipliers"] = corner["multipliers"]
        dd["robust"]["directions"] = corner.get("directions", [])
        cc["lmis"] = corner["lmis"]
        at = ", ".join(f"{n} = {v}" for n, v in corner["params"].items())
        out.append((f"corner {k} ({at})", cc))
    return out


def check(path):
    with open(path) as f:
        c = json.load(f)
    if c.get("method") != "delay-dependent":
        print(f"{path}: not a delay-dependent certificate: not covered", file=sys.stderr)
        return 2
    robust = c["delay_dependent"].get("robust")
    if robust and not robust.get("directions") and any(v > 0 for v in robust["rel"].values()):
        print(f"{path}: a parameter box written without its cover's directions: not covered by the exact check", file=sys.stderr)
        return 2
    documents = [(path, c)] + [(f"{path} {label}", cc) for label, cc in corner_documents(c)]
    worst, margins = 0, []
    for label, doc in documents:
        code, margin = check_document(label, doc)
        worst = max(worst, code)
        margins.extend([margin] if margin is not None else [])
    if worst:
        return worst
    corners = f" and each of its {len(documents) - 1} corners" if len(documents) > 1 else ""
    print(
        f"{path}: every inequality holds in exact arithmetic for the recorded matrices{corners}; "
        f"the strict ones with a relative margin of at least {float(min(margins)):.0e}"
    )
    return 0


def check_document(path, c):
    """0 and the smallest confirmed margin when every inequality of `c` holds exactly, else
    1 (or 2: not the rig's matrices) and None."""
    route = Route(c)
    failed = 0
    margins = []
    inequalities = route.inequalities(decays(route))
    same = agrees_with_recorded(path, c, inequalities)
    if same is False:
        return 1, None
    for name, sense, m, _ in inequalities:
        if sense in ("nd", "pd"):
            ok, margin = definite_with_margin(scale(m, -1) if sense == "nd" else m)
        else:
            ok, margin = positive_semidefinite(m), None
        if margin is not None:
            margins.append(margin)
        said = "holds" if ok else "FAILS"
        extra = f", margin {float(margin):.0e} of its scale confirmed" if margin is not None else ""
        print(f"{path}: {name}: {said} exactly{extra}")
        failed += not ok
    if failed:
        print(f"{path}: {failed} inequalities fail in exact arithmetic")
        return 1, None
    return 0, min(margins)


def self_test():
    """The two exact tests of definiteness agree on matrices whose answer is known: G'G + tI is
    definite for t > 0, semidefinite and singular at t = 0 (G of fewer rows than columns), and
    has a negative eigenvalue for t < 0; each with rational entries of wide range."""
    cases = 0
    for n, rows in ((2, 1), (3, 2), (6, 4), (9, 8), (12, 5)):
        g = [
            [Fraction((7 * i + 3 * j * j + 1) % 11 - 5, 2 ** ((i * j) % 9)) for j in range(n)]
            for i in range(rows)
        ]
        gg = mul(tr(g), g)
        tiny = Fraction(1, 10**9)
        for t, expect in ((tiny, True), (Fraction(0), False), (-tiny, False)):
            m = add(gg, scale(eye(n), t))
            bareiss = positive_definite_bareiss(m)
            got = (bareiss, positive_definite_charpoly(m) if flint is not None else bareiss)
            if got != (expect, expect):
                print(f"self-test: n = {n}, t = {t}: expected {expect}, got {got}")
                return 1
            cases += 1
    method = "both methods" if flint is not None else "Bareiss only (python-flint not installed)"
    print(f"self-test: {cases} matrices of known definiteness decided right by {method}")
    return 0


def main(argv):
    if argv[1:] == ["--self-test"]:
        return self_test()
    if len(argv) < 2:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        return 2
    worst = 0
    for path in argv[1:]:
        try:
            worst = max(worst, check(path))
        except (OSError, ValueError, KeyError, TypeError, IndexError) as e:
            print(f"{path}: cannot check: {e}", file=sys.stderr)
            worst = 2
    return worst


if __name__ == "__main__":
    sys.exit(main(sys.argv))
