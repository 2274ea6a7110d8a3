#!/usr/bin/env python3
"""Golden vectors for the Youla-Kucera robustification of the flexible-arm MPC.

Output (relative to the repository root):
  tests/golden/arm_youla.json -- H-inf optimal FIR Youla parameter (nQ = 3) on top of
      the delta-u MPC + Kalman predictor of tests/golden/arm_design.json:
      "rmpc0": min ||W_u T_ub||_inf, "rmpc1": min ||W_u T_ub|| + 50 ||W_y T_yb||,
      plus the plain MPC (Theta = 0) norms "mpc0".

Input: tests/golden/arm_design.json (a_d, b_d, c_z, c_y, ts, dkalman.gain = K2,
mpc.l2 = L2).  Nothing is read from the Rust code.

Method (own derivation, see tools/reference/README.md): closed loop in the
coordinates x1 = (x_a, weight states), x2 = (eps = x_a - xhat, x_Q); the BRL
with Lyapunov matrix P and the congruence T = [[X1, -X1 P12], [0, I]]
(X1 = P1^-1, S = P2 - P12' X1 P12, Z = X1 P12) gives an LMI that is linear in
(X1, S, Z, Theta, gamma) and lossless (Scherer 2000).  Solved with cvxpy +
CLARABEL (tol 1e-9) with Theta scaled by S_U and re-solved in coordinates
where X1 and S are ~identity; cross-checked with SCS.  Every Theta is verified by
python-control linfnorm (slycot ab13dd) of a closed loop assembled
independently in (x_a, xhat, x_Q) coordinates.

Deterministic and self-checking (AssertionError if a check fails).

Usage:  python3 tools/reference/make_youla_golden.py [--out DIR] [--design FILE] [--no-scs]
"""

import json
import os
import sys
import time

import numpy as np
import scipy
import scipy.linalg as sla
import cvxpy as cp
import clarabel
import scs
import control
import slycot

sys.dont_write_bytecode = True   # no __pycache__ next to the scripts
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402  (paths, --out, JSON writer)

SCHEMA_VERSION = 1
NQ = 3
MOTOR = 1.0 / 400.0 ** 2          # T_ub in motor-side units
WU = (0.95, 0.05)                 # W_u(z) = (1 - 0.95 z^-1)/0.05
WY = (0.9, 0.1)                   # W_y(z) = (1 - 0.9 z^-1)/0.1
C_OBJ = (1.0, 50.0)               # rmpc1: 1 * gamma_0 + 50 * gamma_CS
S_U = 3e4                         # Theta = S_U * Theta' (Theta maps rad -> N m)
CLARABEL_OPTS = dict(tol_gap_abs=1e-9, tol_gap_rel=1e-9, tol_feas=1e-9, max_iter=500)
SCS_OPTS = dict(eps_abs=1e-9, eps_rel=1e-9, max_iters=200000)
N_RECENTER = 4                    # re-solves in recentred coordinates
T0 = time.time()


def log(msg):
    print(f"[{time.time() - T0:7.1f}s] {msg}", flush=True)


def L(a):
    return np.asarray(a, dtype=float).tolist()


# --------------------------------------------------------------------------
# Plant / controller data
# --------------------------------------------------------------------------
def load_design(path):
    d = json.load(open(path))
    ad, bd = np.array(d["a_d"]), np.array(d["b_d"])
    cz, cy = np.array(d["c_z"]), np.array(d["c_y"])
    K2, L2 = np.array(d["dkalman"]["gain"]), np.array(d["mpc"]["l2"])
    assert ad.shape == (8, 8) and bd.shape == (8, 2) and cz.shape == (4, 8) and cy.shape == (2, 8)
    assert K2.shape == (10, 4) and L2.shape == (2, 10)
    A = np.block([[ad, bd], [np.zeros((2, 8)), np.eye(2)]])
    B = np.vstack([bd, np.eye(2)])
    C = np.hstack([cz, np.zeros((4, 2))])
    E = np.vstack([np.eye(2), np.zeros((2, 2))])          # b enters the measured motor angles
    Ssel = np.hstack([np.eye(2), np.zeros((2, 2))])        # e_Q = S e
    nq2 = 2 * NQ
    AQ = np.zeros((nq2, nq2))
    for i in range(1, NQ):
        AQ[2 * i:2 * i + 2, 2 * i - 2:2 * i] = np.eye(2)
    BQ = np.zeros((nq2, 2))
    BQ[:2] = np.eye(2)
    return dict(A=A, B=B, C=C, E=E, S=Ssel, AQ=AQ, BQ=BQ, K2=K2, L2=L2,
                Cu=np.hstack([np.zeros((2, 8)), np.eye(2)]),     # u(k-1) = [0 I] x_a
                Cy=np.hstack([cy, np.zeros((2, 2))]), ts=float(d["ts"]))


def weight_ss(a, k, ts):
    return control.ss(np.zeros((2, 2)), np.eye(2), -(a / k) * np.eye(2), np.eye(2) / k, ts)


# --------------------------------------------------------------------------
# Independent closed loop in (x_a, xhat, x_Q), for verification
# --------------------------------------------------------------------------
def closed_loop_direct(p, theta, out):
    """b -> u(k) (out='u', motor units) or b -> y = c_y x (out='y'), unweighted."""
    A, B, C, E, S, AQ, BQ, K2, L2 = (p[k] for k in ("A", "B", "C", "E", "S", "AQ", "BQ", "K2", "L2"))
    DQ, CQ = theta[:, :2], theta[:, 2:]
    n, nq = 10, AQ.shape[0]
    # e = y - C xhat = C x_a - C xhat + E b ; eQ = S e
    # du = -L2 xhat + CQ xQ + DQ eQ
    du_x = np.hstack([DQ @ S @ C, -L2 - DQ @ S @ C, CQ])     # du = du_x [x_a; xhat; xQ] + du_b b
    du_b = DQ @ S @ E
    Acl = np.vstack([
        np.hstack([A, np.zeros((n, n)), np.zeros((n, nq))]) + B @ du_x,
        np.hstack([K2 @ C, A - K2 @ C, np.zeros((n, nq))]) + B @ du_x,
        np.hstack([BQ @ S @ C, -BQ @ S @ C, AQ])])
    Bcl = np.vstack([B @ du_b, B @ du_b + K2 @ E, BQ @ S @ E])
    if out == "u":
        Ccl = MOTOR * (np.hstack([p["Cu"], np.zeros((2, n + nq))]) + du_x)
        Dcl = MOTOR * du_b
    else:
        Ccl = np.hstack([p["Cy"], np.zeros((2, n + nq))])
        Dcl = np.zeros((2, 2))
    return control.ss(Acl, Bcl, Ccl, Dcl, p["ts"])


def hinf_direct(p, theta, out):
    T = closed_loop_direct(p, theta, out)
    assert np.max(np.abs(np.linalg.eigvals(T.A))) < 1.0, "closed loop unstable"
    w = weight_ss(*(WU if out == "u" else WY), p["ts"])
    g, wpk = control.linfnorm(w * T, tol=1e-10)
    return float(g), float(wpk)


# --------------------------------------------------------------------------
# Structured blocks for the LMI: x1 = (x_a, x_W), x2 = (eps, x_Q), psi = [eQ; xQ]
#   x1+ = A1 x1 + (A12 + B1 Th C2) x2 + (Bw1 + B1 Th D2) b
#   x2+ = A2 x2 + Bw2 b
#   z   = C1 x1 + (Eo + D1 Th C2) x2 + (D0 + D1 Th D2) b
# --------------------------------------------------------------------------
def blocks(p, out):
    A, B, C, E, S, AQ, BQ, K2, L2 = (p[k] for k in ("A", "B", "C", "E", "S", "AQ", "BQ", "K2", "L2"))
    n, nq = 10, AQ.shape[0]
    a, k = WU if out == "u" else WY
    CW, DW = -(a / k) * np.eye(2), np.eye(2) / k
    Z2 = np.zeros
    # x_a+ = (A - B L2) x_a + B L2 eps + B Th psi        (du = -L2 (x_a - eps) + Th psi)
    if out == "u":
        # v = MOTOR u(k) = MOTOR ((Cu - L2) x_a + L2 eps + Th psi);  x_W+ = v;  z = CW x_W + DW v
        Va, Ve, Vth = MOTOR * (p["Cu"] - L2), MOTOR * L2, MOTOR * np.eye(2)
    else:
        Va, Ve, Vth = p["Cy"], Z2((2, n)), Z2((2, 2))
    A1 = np.block([[A - B @ L2, Z2((n, 2))], [Va, Z2((2, 2))]])
    A12 = np.block([[B @ L2, Z2((n, nq))], [Ve, Z2((2, nq))]])
    B1 = np.vstack([B, Vth])
    Bw1 = Z2((n + 2, 2))
    C1 = np.hstack([DW @ Va, CW])
    Eo = np.hstack([DW @ Ve, Z2((2, nq))])
    D1 = DW @ Vth
    D0 = Z2((2, 2))
    # eps+ = (A - K2 C) eps - K2 E b ; xQ+ = AQ xQ + BQ (S C eps + S E b)
    A2 = np.block([[A - K2 @ C, Z2((n, nq))], [BQ @ S @ C, AQ]])
    Bw2 = np.vstack([-K2 @ E, BQ @ S @ E])
    C2 = np.block([[S @ C, Z2((2, nq))], [Z2((nq, n)), np.eye(nq)]])
    D2 = np.vstack([S @ E, Z2((nq, 2))])
    return dict(A1=A1, A12=A12, B1=B1, Bw1=Bw1, C1=C1, Eo=Eo, D1=D1, D0=D0,
                A2=A2, Bw2=Bw2, C2=C2, D2=D2)


def closed_loop_blocks(bl, theta):
    """Weighted closed loop assembled from the structured blocks (x1, x2)."""
    Acl = np.block([[bl["A1"], bl["A12"] + bl["B1"] @ theta @ bl["C2"]],
                    [np.zeros((bl["A2"].shape[0], bl["A1"].shape[0])), bl["A2"]]])
    Bcl = np.vstack([bl["Bw1"] + bl["B1"] @ theta @ bl["D2"], bl["Bw2"]])
    Ccl = np.hstack([bl["C1"], bl["Eo"] + bl["D1"] @ theta @ bl["C2"]])
    Dcl = bl["D0"] + bl["D1"] @ theta @ bl["D2"]
    return Acl, Bcl, Ccl, Dcl


def transform(bl, T1, T2):
    """Blocks in coordinates x1 = T1 x1', x2 = T2 x2' (Theta unchanged)."""
    T1i, T2i = np.linalg.inv(T1), np.linalg.inv(T2)
    return dict(A1=T1i @ bl["A1"] @ T1, A12=T1i @ bl["A12"] @ T2, B1=T1i @ bl["B1"],
                Bw1=T1i @ bl["Bw1"], C1=bl["C1"] @ T1, Eo=bl["Eo"] @ T2, D1=bl["D1"], D0=bl["D0"],
                A2=T2i @ bl["A2"] @ T2, Bw2=T2i @ bl["Bw2"], C2=bl["C2"] @ T2, D2=bl["D2"])


# --------------------------------------------------------------------------
# The linear LMI
# --------------------------------------------------------------------------
def brl_lmi(bl, th):
    """Returns (constraints, gamma, vars) for ||T(th)||_inf <= gamma, th = cvxpy expression.

    BRL (x'Px Lyapunov): [[P, P A, P B, 0], [*, P, 0, C'], [*, *, gI, D'], [0, C, D, gI]] >= 0,
    congruence diag(T, T, I, I) with T = [[X1, -Z], [0, I]], Z = X1 P12."""
    n1, n2 = bl["A1"].shape[0], bl["A2"].shape[0]
    nw, nz = bl["Bw2"].shape[1], bl["C1"].shape[0]
    X1 = cp.Variable((n1, n1), symmetric=True)
    S = cp.Variable((n2, n2), symmetric=True)
    Z = cp.Variable((n1, n2))
    g = cp.Variable()
    A1, A2 = bl["A1"], bl["A2"]
    At12 = -A1 @ Z + Z @ A2 + bl["A12"] + bl["B1"] @ th @ bl["C2"]
    Bt1 = bl["Bw1"] + bl["B1"] @ th @ bl["D2"] + Z @ bl["Bw2"]
    Ct2 = bl["Eo"] + bl["D1"] @ th @ bl["C2"] - bl["C1"] @ Z
    Dt = bl["D0"] + bl["D1"] @ th @ bl["D2"]
    O = np.zeros
    Xd = cp.bmat([[X1, O((n1, n2))], [O((n2, n1)), S]])
    MA = cp.bmat([[A1 @ X1, At12], [O((n2, n1)), S @ A2]])
    MB = cp.bmat([[Bt1], [S @ bl["Bw2"]]])
    MC = cp.bmat([[bl["C1"] @ X1, Ct2]])
    n = n1 + n2
    M = cp.bmat([[Xd, MA, MB, O((n, nz))],
                 [MA.T, Xd, O((n, nw)), MC.T],
                 [MB.T, O((nw, n)), g * np.eye(nw), Dt.T],
                 [O((nz, n)), MC, Dt, g * np.eye(nz)]])
    return [0.5 * (M + M.T) >> 0], g, dict(X1=X1, S=S, Z=Z)


def solve(bls, coeffs, coords, solver, tag):
    """min sum c_i gamma_i over shared Theta = S_U Theta'; bls[i] in original coordinates,
    coords[i] = (T1, T2)."""
    thp = cp.Variable((2, 2 * (NQ + 1)))
    th = S_U * thp
    cons, gams, vs = [], [], []
    for bl, (T1, T2) in zip(bls, coords):
        c, g, v = brl_lmi(transform(bl, T1, T2), th)
        cons += c
        gams.append(g)
        vs.append(v)
    prob = cp.Problem(cp.Minimize(sum(c * g for c, g in zip(coeffs, gams))), cons)
    t = time.time()
    if solver == "CLARABEL":
        prob.solve(solver=cp.CLARABEL, **CLARABEL_OPTS)
    else:
        prob.solve(solver=cp.SCS, **SCS_OPTS)
    log(f"  {tag} {solver}: status={prob.status} obj={prob.value!r} gammas="
        f"{[float(g.value) for g in gams]} ({time.time() - t:.1f}s)")
    assert prob.status in ("optimal", "optimal_inaccurate"), prob.status
    theta = S_U * thp.value
    X = [(v["X1"].value, v["S"].value) for v in vs]
    return dict(theta=theta, gammas=[float(g.value) for g in gams], status=prob.status,
                obj=float(prob.value), X=X)


def sqrtm_sym(M):
    w, V = np.linalg.eigh(0.5 * (M + M.T))
    assert w.min() > 0, f"not positive definite: min eig {w.min()}"
    return (V * np.sqrt(w)) @ V.T, w


def init_coords(bl, ts):
    """Well-scaled start: x = Td xn (Td = sqrt of the controllability-gramian diagonal of the
    Theta = 0 loop), then the BRL DARE of the Theta = 0 loop at 1.2 ||T(0)||_inf with a small
    regularisation gives P > 0; start coordinates make its X1 and S the identity."""
    n1 = bl["A1"].shape[0]
    A, B, C, D = closed_loop_blocks(bl, np.zeros((2, 2 * (NQ + 1))))
    g0 = control.linfnorm(control.ss(A, B, C, D, ts), tol=1e-10)[0]
    Wc = sla.solve_discrete_lyapunov(A, B @ B.T)
    td = np.sqrt(np.diag(Wc))
    An, Bn, Cn = A * (1 / td)[:, None] * td[None, :], B / td[:, None], C * td[None, :]
    gam = 1.2 * g0
    P = sla.solve_discrete_are(An, Bn, Cn.T @ Cn + 1e-2 * np.eye(len(A)), D.T @ D - gam ** 2 * np.eye(2),
                               s=Cn.T @ D)
    R = gam ** 2 * np.eye(2) - D.T @ D - Bn.T @ P @ Bn
    assert np.linalg.eigvalsh(P).min() > 0 and np.linalg.eigvalsh(R).min() > 0
    P1, P12, P2 = P[:n1, :n1], P[:n1, n1:], P[n1:, n1:]
    X1 = np.linalg.inv(P1)
    S = P2 - P12.T @ X1 @ P12
    r1, _ = sqrtm_sym(X1)
    r2, _ = sqrtm_sym(S)
    return (np.diag(td[:n1]) @ r1, np.diag(td[n1:]) @ np.linalg.inv(r2))


def verify(p, theta, outs):
    return [hinf_direct(p, theta, o)[0] for o in outs]


def run_case(p, outs, coeffs, label, use_scs):
    log(f"case {label}: outputs {outs}, coefficients {coeffs}")
    bls = [blocks(p, o) for o in outs]
    coords = [init_coords(bl, p["ts"]) for bl in bls]
    history = []
    for it in range(N_RECENTER + 1):
        r = solve(bls, coeffs, coords, "CLARABEL", f"{label} iter {it}")
        hv = verify(p, r["theta"], outs)
        conds = []
        new = []
        for (T1, T2), (X1, S) in zip(coords, r["X"]):
            r1, w1 = sqrtm_sym(X1)
            r2, w2 = sqrtm_sym(S)
            conds.append([float(w1.max() / w1.min()), float(w2.max() / w2.min())])
            # x1 = X1^{1/2} x1' (X1' = I), x2 = S^{-1/2} x2' (S' = I), composed with the current coords
            new.append((T1 @ r1, T2 @ np.linalg.inv(r2)))
        dth = None if it == 0 else float(np.abs(r["theta"] - theta_prev).max() / np.abs(r["theta"]).max())
        theta_prev = r["theta"]
        log(f"  verified hinf {hv}, cond(X1), cond(S) = {conds}, max|dTheta|/max|Theta| vs previous = {dth}")
        history.append(dict(iteration=it, gamma=r["gammas"], hinf_verified=hv, status=r["status"],
                            cond_x1_s=conds, theta_rel_change=dth))
        coords = new
    rec = r
    # recorded = last re-solve; its gammas and the verified norms must agree
    for g, h in zip(rec["gammas"], hv):
        assert h <= g * (1 + 1e-6) + 1e-9, (g, h)
        assert abs(g - h) <= 1e-5 * g, (g, h)
    # the previous re-solve gives the same optimum
    prev = history[-2]
    assert abs(sum(c * g for c, g in zip(coeffs, prev["gamma"])) - rec["obj"]) <= 1e-6 * rec["obj"]
    # a closed loop assembled from the structured blocks equals the direct one
    for bl, o, h in zip(bls, outs, hv):
        Acl, Bcl, Ccl, Dcl = closed_loop_blocks(bl, rec["theta"])
        hb = control.linfnorm(control.ss(Acl, Bcl, Ccl, Dcl, p["ts"]), tol=1e-10)[0]
        assert abs(hb - h) <= 1e-7 * h, (hb, h)
    # local optimality of the recorded Theta (the LMI is lossless, so its optimum is global):
    # random perturbations never lower the verified objective
    obj_v = float(sum(c * h for c, h in zip(coeffs, hv)))
    rng = np.random.default_rng(20240611)
    worst = np.inf
    for rel in (1e-4, 1e-3, 1e-2):
        for _ in range(30):
            dth = rng.standard_normal(rec["theta"].shape)
            th = rec["theta"] + rel * np.abs(rec["theta"]).max() * dth / np.abs(dth).max()
            worst = min(worst, sum(c * h for c, h in zip(coeffs, verify(p, th, outs))) / obj_v - 1)
    log(f"  90 random Theta perturbations: min relative objective change {worst:.3e}")
    assert worst >= -1e-7, worst
    out = {"gamma": rec["gammas"], "hinf_verified": hv, "objective": rec["obj"],
           "objective_verified": obj_v,
           "coefficients": list(coeffs), "outputs": ["wu_tub" if o == "u" else "wy_tyb" for o in outs],
           "theta": L(rec["theta"]), "solver": "CLARABEL " + clarabel.__version__,
           "solver_options": CLARABEL_OPTS, "status": rec["status"],
           "theta_scale": S_U, "recentering": history, "perturbation_min_rel_change": float(worst)}
    if use_scs:
        try:
            rs = solve(bls, coeffs, coords, "SCS", f"{label} cross-check")
            hs = verify(p, rs["theta"], outs)
            log(f"  SCS verified hinf {hs}")
            obj_s = float(sum(c * h for c, h in zip(coeffs, hs)))
            out["scs"] = {"gamma": rs["gammas"], "hinf_verified": hs, "objective_verified": obj_s,
                          "theta": L(rs["theta"]), "solver": "SCS " + scs.__version__,
                          "solver_options": SCS_OPTS, "status": rs["status"]}
            # SCS is a first-order method: only the verified objective is compared
            assert obj_s >= out["objective_verified"] * (1 - 1e-6), "SCS better than CLARABEL"
            out["scs"]["rel_diff_objective_verified"] = obj_s / out["objective_verified"] - 1
        except Exception as exc:          # recorded, not fatal: CLARABEL is the reference
            log(f"  SCS failed: {exc!r}")
            out["scs"] = {"error": repr(exc)}
    return out


def make_youla(design_path, use_scs):
    p = load_design(design_path)
    log(f"loaded {design_path}")
    z = np.zeros((2, 2 * (NQ + 1)))
    mpc0 = {}
    for o, key in (("u", "wu_tub"), ("y", "wy_tyb")):
        g, w = hinf_direct(p, z, o)
        bl = blocks(p, o)
        hb = control.linfnorm(control.ss(*closed_loop_blocks(bl, z), p["ts"]), tol=1e-10)[0]
        assert abs(hb - g) <= 1e-8 * g, (hb, g)
        mpc0[key] = g
        mpc0[key + "_peak_omega"] = w
    log(f"mpc0 (Theta = 0): {mpc0}")
    # Theta affine check: random Theta, direct vs block assembly
    rng = np.random.default_rng(1)
    thr = 1e3 * rng.standard_normal((2, 2 * (NQ + 1)))
    for o in ("u", "y"):
        Td = closed_loop_direct(p, thr, o)
        Ab, Bb, Cb, Db = closed_loop_blocks(blocks(p, o), thr)
        w = weight_ss(*(WU if o == "u" else WY), p["ts"])
        for om in (3.0, 50.0, 300.0, 600.0):
            zz = np.exp(1j * om * p["ts"])
            f1 = np.asarray((w * Td)(zz))
            f2 = Cb @ np.linalg.solve(zz * np.eye(Ab.shape[0]) - Ab, Bb) + Db
            assert np.abs(f1 - f2).max() <= 1e-7 * np.abs(f1).max() + 1e-10, (o, om)
    log("direct (x_a, xhat, x_Q) and structured (x1, x2) closed loops agree")
    res = {"schema_version": SCHEMA_VERSION, "nq": NQ, "ts": p["ts"], "mpc0": mpc0}
    res["rmpc0"] = run_case(p, ["u"], (1.0,), "rmpc0", use_scs)
    res["rmpc1"] = run_case(p, ["u", "y"], C_OBJ, "rmpc1", use_scs)
    # consistency between the cases
    assert res["rmpc0"]["hinf_verified"][0] <= mpc0["wu_tub"]
    assert res["rmpc1"]["hinf_verified"][0] >= res["rmpc0"]["hinf_verified"][0] * (1 - 1e-6)
    assert res["rmpc1"]["objective_verified"] <= mpc0["wu_tub"] + 50 * mpc0["wy_tyb"]
    res["conventions"] = {
        "theta": "Theta = [D_Q, C_Q] = [Q0, Q1, Q2, Q3] (2 x 8), du = -L2 xhat + C_Q x_Q + D_Q e_Q, "
                 "x_Q = [e_Q(k-1); e_Q(k-2); e_Q(k-3)], e_Q = first two innovation components",
        "wu_tub": "||W_u T_ub||_inf, T_ub: b -> u(k) / 400^2, W_u = (1 - 0.95 z^-1)/0.05",
        "wy_tyb": "||W_y T_yb||_inf, T_yb: b -> c_y x, W_y = (1 - 0.9 z^-1)/0.1",
        "hinf_verified": "control.linfnorm(tol=1e-10) (slycot ab13dd) of the closed loop with the returned Theta",
    }
    return res


def main():
    ap = common.out_dir_parser(__doc__)
    ap.add_argument("--design", default=os.path.join(common.GOLDEN_DIR, "arm_design.json"))
    ap.add_argument("--no-scs", action="store_true", help="skip the SCS cross-check")
    args = ap.parse_args()
    res = make_youla(args.design, not args.no_scs)
    res["generator"] = {"script": "tools/reference/make_youla_golden.py", "numpy": np.__version__,
                        "scipy": scipy.__version__, "cvxpy": cp.__version__,
                        "clarabel": clarabel.__version__, "scs": scs.__version__,
                        "control": control.__version__, "slycot": slycot.__version__}
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "arm_youla.json")
    size = common.write_json(path, res)
    log(f"wrote {path} ({size} bytes)")
    log("all cross-checks passed")


if __name__ == "__main__":
    main()
