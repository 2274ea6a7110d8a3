#!/usr/bin/env python3
"""Generate golden reference vectors for the robust "minimax-rt" MPC step with an
UNCERTAIN INITIAL STATE (state-estimate ellipsoid), as an S-procedure SDP.

Output (relative to the repository root):
  tests/golden/minimax_rt_xest.json

Same model, weights, Pw, Peta, residual vector and SDP as make_minimax_golden.py
("minimax-rt"), except that the controller only knows the estimate xhat_0:

  x_0 = xhat_0 + e,   e' Pe e <= 1                  (true initial state)
  u_0 = -K xhat_0 + v_0                              (y_0 = xhat_0 = x_0 - e)
  u_j = -K (x_j + eta_j) + v_j            (j >= 1, unchanged)
  x_{j+1} = A x_j + B u_j + w_j           (with the TRUE x_0)
  d = (w_0..w_{N-1}, eta_1..eta_N, e)     (length 4N+2, 2N+1 blocks)
  E = [Q^.5 (y_j - r_j)]_{j=1..N} ++ [R^.5 u_j]_{j=0..N-1} = e0 + Ev v + G d
  minimize gamma over (v, tau >= 0 (2N+1), gamma, s) s.t.
    [[blkdiag(tau_b P_b) - G'G, -G'e(v)], [-e(v)'G, gamma - sum(tau) - s]] >> 0,
    s >= ||e(v)||^2,
    |unom_ji(v)| <= umax - t_ji,  t_ji = sum_b ||P_b^{-1/2} h_ji,b||_2
    (sum over all 2N+1 blocks, including e).

Everything is computed with numpy / scipy / cvxpy only (model helpers, the
minimax-rt affine maps and the minimax-rt SDP are imported from
make_minimax_golden.py in this directory); nothing is read from the Rust code.
Deterministic (fixed RNG seed, no timing in the JSON) and self-checking: aborts
with an AssertionError if a check fails.

Usage:  python3 tools/reference/make_minimax_xest_golden.py [--out DIR] [--only SUBSTR]
"""

import os
import sys
import time

import numpy as np
import scipy
import scipy.linalg
import cvxpy as cp

sys.dont_write_bytecode = True   # no __pycache__ next to the scripts
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import make_minimax_golden as rt  # noqa: E402  (model, helpers, minimax-rt SDP)

SCHEMA_VERSION = 1

Q, R = rt.Q, rt.R

ACTIVE_TOL = rt.ACTIVE_TOL              # 1e-6 on the polished solution
ACTIVE_TOL_LOOSE = rt.ACTIVE_TOL_LOOSE  # 1e-5 on the CLARABEL solution
INACTIVE_MARGIN = 1e-4
GAMMA_RTOL = 1e-5
V_ATOL = rt.V_ATOL
CERT_RTOL = rt.CERT_RTOL
N_SAMPLES = 2000
N_ASCENT = 40
SEED = 20240613
MAX_BYTES = 1_500_000
CONSISTENCY_RTOL = 1e-5   # gamma_xest(Pe = 1e12 I) vs gamma_rt (observed in the report)
# solver options and ladders: make_minimax_golden.py's (rt.solve_all)

# the JSON "description"
DESCRIPTION = (
    "Robust minimax MPC step ('minimax-rt') with an uncertain initial state "
    "(state-estimate ellipsoid), S-procedure SDP. Model/weights/Pw/Peta as "
    "minimax_rt.json: wheelchair M=50 Iw=0.05 Iv=2 r=0.2 l=0.10 c=0.05, ZOH dt=0.1; "
    "Q=diag(125,15), R=diag(0.55,0.15); K = LQR gain. True x_0 = x0hat + e, "
    "e'Pe e<=1. u_0 = -K x0hat + v_0 (y_0 = x0hat); y_j = x_j+eta_j, "
    "u_j = -K y_j + v_j (j>=1); x_{j+1}=A x_j+B u_j+w_j with the true x_0. "
    "d=(w_0..w_{N-1},eta_1..eta_N,e) (4N+2, 2N+1 blocks), Pw=diag(1/sw^2), "
    "Peta=diag(1/seta^2), Pe=diag(1/se^2). E=[Q^.5(y_j-r_j)]_{j=1..N} ++ "
    "[R^.5 u_j]_{j=0..N-1} = e0 + Ev v + G d (G 4N x (4N+2); G[:, :4N], e0, Ev "
    "identical to minimax-rt with x0 = x0hat). min gamma s.t. "
    "[[blkdiag(tau_b P_b)-G'G, -G'e(v)],[-e(v)'G, gamma-sum(tau)-s]] PSD, "
    "s>=||e(v)||^2, tau>=0 (2N+1, d block order, last = e), "
    "|unom_j[i]| <= umax - t[j][i], t[j][i] = sum_b ||P_b^{-1/2} h_{ji,b}|| over "
    "all 2N+1 blocks; t_e = the e-block term alone. u0 = -K x0hat + v[0]. "
    "Top level: CLARABEL (tol 1e-9, congruence-scaled LMI, identical problem); "
    "'polished': Newton/KKT refinement (v to ~1e-8, gamma to ~1e-12) with the "
    "worst-case d_worst, null in the S-procedure hard case. active[j][i]: bound "
    "active at the exact optimum. crosscheck: SCS (eps 1e-10), CVXOPT (Schur "
    "form), CLARABEL on the unscaled LMI (null where Pe=1e12). compare_rt "
    "(consistency case, Pe=1e12 I): gamma of the ordinary minimax-rt SDP for "
    "the same case computed with make_minimax_golden.run_case. Matrices "
    "row-major nested lists.")

SW = rt.SW_NOMINAL          # Pw = diag(1/0.01^2, 1/0.03^2)
SETA = rt.SETA              # Peta = diag(1/0.02^2, 1/0.02^2)
SE_SMALL = (0.05, 0.05)     # Pe = diag(1/0.05^2, 1/0.05^2)
SE_LARGE = (0.2, 0.1)       # Pe = diag(1/0.2^2, 1/0.1^2)
SE_TINY = (1e-6, 1e-6)      # Pe = diag(1e12, 1e12)  (consistency with minimax-rt)


tolist = rt.tolist


# --------------------------------------------------------------------------
# Affine maps  E = e0 + Ev v + G d,   u_j = uc_j + uV_j v + uD_j d
# --------------------------------------------------------------------------

e_block = rt.e_block


def build_affine_xest(A, B, K, N, xhat0, refs):
    """Propagate (const, v-part, d-part) of every quantity exactly
    (make_minimax_golden.build_affine with the e block)."""
    return rt.build_affine(A, B, K, N, xhat0, refs, uncertain_x0=True)


def simulate_xest(A, B, K, N, xhat0, refs, v, d):
    """Direct simulation of the stated recurrences (cross-check of G, e, u):
    returns (E, inputs)."""
    return rt.simulate_E(A, B, K, N, xhat0, refs, v, d, uncertain_x0=True, inputs=True)


def block_P(N, Pw, Peta, Pe):
    return [Pw] * N + [Peta] * N + [Pe]


# The SDP formulations (rt.solve_all), the Newton polish with its active-set
# loop and their checks are make_minimax_golden.py's: they take one tau per
# 2x2 block of Pblocks, here 2N+1 (the e block last).


# --------------------------------------------------------------------------
# Cases
# --------------------------------------------------------------------------

def cases():
    """(label, N, xhat0, refs, umax, se, expect_active, consistency)"""
    base = {
        "x0_0_r_1_0": ((0.0, 0.0), (1.0, 0.0), 30.0, False),
        "x0_08_01_r_1_m03": ((0.8, 0.1), (1.0, -0.3), 30.0, False),
        "x0_0_r_1_0_umax4": ((0.0, 0.0), (1.0, 0.0), 4.0, True),
    }
    sel = [
        (5, "x0_0_r_1_0", "se005", SE_SMALL),
        (5, "x0_0_r_1_0", "se02_01", SE_LARGE),
        (5, "x0_08_01_r_1_m03", "se005", SE_SMALL),
        (5, "x0_08_01_r_1_m03", "se02_01", SE_LARGE),
        (5, "x0_0_r_1_0_umax4", "se005", SE_SMALL),
        (10, "x0_0_r_1_0", "se005", SE_SMALL),
        (10, "x0_08_01_r_1_m03", "se02_01", SE_LARGE),
        (10, "x0_0_r_1_0_umax4", "se005", SE_SMALL),
    ]
    out = []
    for N, name, tag, se in sel:
        x0, r, umax, act = base[name]
        pre = "active" if act else "inactive"
        out.append((f"{pre}_{name}_{tag}_N{N}", N, x0, [r] * N, umax, se, act, None))
    # consistency: negligible ellipsoid; minimax-rt label of the same case
    out.append(("consistency_active_x0_0_r_1_0_umax4_se1e-6_N5", 5, (0.0, 0.0),
                [(1.0, 0.0)] * 5, 4.0, SE_TINY, True, "active_x0_0_r_1_0_umax4_N5"))
    return out


# --------------------------------------------------------------------------
# One case
# --------------------------------------------------------------------------

def run_case(A, B, K, label, N, xhat0, refs, umax, se, expect_active, rt_label,
             rng, rt_golden):
    xhat0 = np.array(xhat0, float)
    refs = [tuple(float(c) for c in r) for r in refs]
    Pw = np.diag([1.0 / SW[0] ** 2, 1.0 / SW[1] ** 2])
    Peta = np.diag([1.0 / SETA[0] ** 2, 1.0 / SETA[1] ** 2])
    Pe = np.diag([1.0 / se[0] ** 2, 1.0 / se[1] ** 2])
    Pb = block_P(N, Pw, Peta, Pe)
    nd = 4 * N + 2
    e0, Ev, G, u_aff = build_affine_xest(A, B, K, N, xhat0, refs)
    assert G.shape == (4 * N, nd) and Ev.shape == (4 * N, 2 * N) and e0.shape == (4 * N,)

    # (1) affine maps vs direct simulation
    for _ in range(5):
        vv = rng.standard_normal(2 * N)
        dd = 0.05 * rng.standard_normal(nd)
        E1, U1 = simulate_xest(A, B, K, N, xhat0, refs, vv, dd)
        E2 = e0 + Ev @ vv + G @ dd
        U2 = np.array([uc + uV @ vv + uD @ dd for (uc, uV, uD) in u_aff])
        assert np.allclose(E1, E2, rtol=1e-12, atol=1e-12), label
        assert np.allclose(U1, U2, rtol=1e-12, atol=1e-12), label
    # (2) the w/eta columns, e0, Ev and the nominal input maps are exactly
    # minimax-rt's (build_affine of make_minimax_golden.py with x0 = xhat0)
    e0_rt, Ev_rt, G_rt, uaff_rt = rt.build_affine(A, B, K, N, xhat0, refs)
    assert np.allclose(e0, e0_rt, rtol=1e-13, atol=1e-13), label
    assert np.allclose(Ev, Ev_rt, rtol=1e-13, atol=1e-13), label
    assert np.allclose(G[:, :4 * N], G_rt, rtol=1e-13, atol=1e-13), label
    # e enters exactly like a perturbation of x0 for j >= 1 (not through u_0):
    # the e-columns are the x0-sensitivity of minimax-rt's e0 minus the u_0 part
    Ge = G[:, e_block(N)]
    assert np.all(Ge[2 * N:2 * N + 2] == 0.0), label      # R^.5 u_0 rows
    for k in range(2):
        dx = np.zeros(2)
        dx[k] = 1.0
        e0p, _, _, _ = rt.build_affine(A, B, K, N, xhat0 + dx, refs)
        # perturbing x0 in minimax-rt also feeds back through u_0 = -K x0:
        # e-column = d e0_rt/d x0 + (effect of cancelling the -K dx in u_0)
        corr = Ev_rt[:, 0:2] @ (K @ dx)                   # v_0 += K dx restores u_0
        assert np.allclose(e0p - e0_rt + corr, Ge[:, k], rtol=1e-10, atol=1e-10), label

    t = rt.tightening(u_aff, Pb)
    t_rt = rt.tightening(uaff_rt, rt.block_P(N, Pw, Peta))
    Se = rt.inv_sqrt_psd(Pe)
    t_e = np.array([[np.linalg.norm(Se @ uD[i, e_block(N)]) for i in range(2)]
                    for (_, _, uD) in u_aff])
    assert np.allclose(t, t_rt + t_e, rtol=1e-13, atol=1e-15), label
    assert np.all(t[0] == 0.0), label           # u_0 sees neither d nor e
    assert np.all(t < umax), (label, "tightening >= umax", t.max(), umax)

    # recorded: CLARABEL, literal formulation (congruence-scaled, same problem)
    sol, scs, cvo, raw = rt.solve_all(label, e0, Ev, G, Pb, u_aff, t, umax,
                                      raw_errors=(AssertionError, cp.error.SolverError))
    # the unscaled LMI (P_e = 1e12) is out of reach of an IPM; required otherwise
    raw_required = max(np.max(P) for P in Pb) < 1e6
    assert raw is not None or not raw_required, (label, "unscaled CLARABEL not optimal")

    gam, v, tau = sol["gamma"], sol["v"], sol["tau"]
    vscale = max(1.0, float(np.max(np.abs(v))))
    others = [("SCS", scs), ("CVXOPT", cvo)] + ([("CLARABEL_unscaled", raw)] if raw else [])
    cross = {}
    for name, o in others:
        rel = abs(o["gamma"] - gam) / abs(gam)
        dv = float(np.max(np.abs(o["v"] - v)))
        assert rel <= GAMMA_RTOL, (label, name, gam, o["gamma"], rel)
        assert dv <= V_ATOL * vscale, (label, name, dv)
        cross[name] = {"gamma": o["gamma"], "gamma_rel_diff": rel, "max_abs_dv": dv,
                       "tol": o.get("tol")}
    if raw is None:
        cross["CLARABEL_unscaled"] = None

    unom = np.array([uc + uV @ v for (uc, uV, _) in u_aff])
    slack = (umax - t) - np.abs(unom)
    assert np.all(slack >= -1e-6), (label, slack.min())
    active = slack <= ACTIVE_TOL_LOOSE

    e = e0 + Ev @ v
    nominal_cost = float(e @ e)
    Es, _ = simulate_xest(A, B, K, N, xhat0, refs, v, np.zeros(nd))
    assert abs(float(Es @ Es) - nominal_cost) <= 1e-10 * max(1.0, nominal_cost)
    assert abs(sol["s"] - nominal_cost) <= 1e-6 * max(1.0, nominal_cost), label
    assert np.all(tau >= -1e-9), label

    # Newton polish (not in the S-procedure hard case)
    _, lam_min_sc, _ = rt.certified_gamma(e, G, Pb, np.maximum(tau, 0.0))
    pol, d_worst, blk, f_worst = None, None, None, None
    if lam_min_sc > 1e-6 * max(1.0, np.max(tau)) and np.all(tau > 1e-6):
        pol, act_p = rt.polish_active_set(e0, Ev, G, Pb, u_aff, t, umax, v, tau,
                                          slack <= ACTIVE_TOL_LOOSE, label)
        pol_rel, slack_p, ep = rt.check_polished(label, pol, act_p, slack, gam, v, vscale,
                                                 e0, Ev, G, Pb, u_aff, t, umax)
        active = act_p
        assert np.array_equal(active, slack_p <= ACTIVE_TOL), label
        Mp = scipy.linalg.block_diag(*[tb * P for tb, P in zip(pol["tau"], Pb)]) - G.T @ G
        Ss = scipy.linalg.block_diag(*[rt.inv_sqrt_psd(P) for P in Pb])
        Gs = G @ Ss     # solve in unit-ball coordinates (Pe = 1e12 is badly scaled)
        zw = np.linalg.solve(np.diag(np.repeat(pol["tau"], 2)) - Gs.T @ Gs, Gs.T @ ep)
        d_worst = Ss @ zw
        assert np.allclose(Mp @ d_worst, G.T @ ep, rtol=1e-7,
                           atol=1e-7 * np.max(np.abs(G.T @ ep))), label
        blk, f_worst, dv_scs = rt.check_worst_case(label, d_worst, ep, G, Pb, pol, scs["v"],
                                                   vscale)
        cross["SCS"]["max_abs_dv_vs_polished"] = dv_scs
        cross["CVXOPT"]["max_abs_dv_vs_polished"] = float(np.max(np.abs(cvo["v"] - pol["v"])))
        cross["CLARABEL_max_abs_dv_vs_polished"] = float(np.max(np.abs(v - pol["v"])))
        cross["CLARABEL_gamma_rel_diff_vs_polished"] = pol_rel
    else:
        assert np.all(slack[~active] > INACTIVE_MARGIN), (label, "borderline inactive")

    # certificate for CLARABEL's (v, tau); 2000 admissible d (incl. e; half
    # with every block on its boundary); local ascent
    gcert, lam_min, cdelta, D, vals, max_ratio, asc_ratio = rt.certificate_checks(
        label, rng, e, G, Pb, tau, gam, N_SAMPLES, N_ASCENT, CERT_RTOL)
    # robust input bounds along the samples (CLARABEL's v and, if any, polished v)
    for vv in [v] + ([pol["v"]] if pol is not None else []):
        Umax = 0.0
        for (uc, uV, uD) in u_aff:
            Umax = max(Umax, float(np.max(np.abs(uc + uV @ vv + D @ uD.T))))
        assert Umax <= umax + 1e-6, (label, "sampled input exceeds umax", Umax)
    # a few samples re-checked by direct simulation
    for k in (0, 1, N_SAMPLES - 1):
        Ek, _ = simulate_xest(A, B, K, N, xhat0, refs, v, D[k])
        assert abs(float(Ek @ Ek) - vals[k]) <= 1e-9 * max(1.0, vals[k]), label

    if expect_active:
        assert active.any(), (label, "expected an active robust input bound")
    else:
        assert not active.any(), (label, "unexpected active bound")
    inactive_margin = float(slack[~active].min()) if (~active).any() else None

    V = v.reshape(N, 2)
    u0 = -K @ xhat0 + V[0]
    assert np.allclose(u0, unom[0], rtol=0, atol=1e-12)

    # comparison with minimax-rt (same xhat0 as x0, Pw, Peta; no e block)
    compare = None
    if rt_label is not None:
        rt_case, _ = rt.run_case(A, B, K, rt_label, N, tuple(xhat0), refs, umax, SW,
                                 expect_active, np.random.default_rng(rt.SEED))
        g_rt = rt_case["gamma"]
        g_rt_p = rt_case["polished"]["gamma"] if rt_case["polished"] else None
        rel = abs(gam - g_rt) / g_rt
        assert rel <= CONSISTENCY_RTOL, (label, gam, g_rt, rel)
        compare = {"rt_label": rt_label, "gamma_rt": g_rt, "gamma_rt_polished": g_rt_p,
                   "gamma_rt_golden_file": rt_golden.get(rt_label),
                   "gamma_rel_diff": rel,
                   "u0_rt": rt_case["u0"],
                   "u0_rt_polished": rt_case["polished"]["u0"] if rt_case["polished"] else None}
        if pol is not None and g_rt_p is not None:
            # enlarging the uncertainty set can only increase the exact optimum
            assert pol["gamma"] >= g_rt_p * (1 - 1e-12), (label, pol["gamma"], g_rt_p)
            compare["gamma_polished_rel_diff"] = (pol["gamma"] - g_rt_p) / g_rt_p
            compare["u0_polished_max_abs_diff"] = float(np.max(np.abs(
                np.array(rt_case["polished"]["u0"]) - (-K @ xhat0 + pol["v"][:2]))))
        if rt_golden.get(rt_label) is not None:
            assert abs(rt_golden[rt_label] - g_rt) <= 1e-9 * g_rt, (label, "rt golden drift")

    polished = None if pol is None else \
        rt.polished_record(pol, K, xhat0, e0, Ev, d_worst, f_worst, blk)

    case = {
        "label": label,
        "N": N,
        "umax": umax,
        "x0hat": xhat0.tolist(),
        "r": [list(r) for r in refs],
        "sw": list(SW), "seta": list(SETA), "se": list(se),
        "Pw": tolist(Pw), "Peta": tolist(Peta), "Pe": tolist(Pe),
        "A": tolist(A), "B": tolist(B), "K": tolist(K),
        "G": tolist(G),
        "e0": e0.tolist(),
        "Ev": tolist(Ev),
        "t": tolist(t),
        "t_e": tolist(t_e),
        "gamma": gam,
        "v": tolist(V),
        "u0": u0.tolist(),
        "unom": tolist(unom),
        "tau": tau.tolist(),
        "s": sol["s"],
        "nominal_cost": nominal_cost,
        "active": active.tolist(),
        "any_active": bool(active.any()),
        "min_inactive_slack": inactive_margin,
        "status": "optimal",
        "solver": "CLARABEL",
        "solver_tol": sol["tol"],
        "polished": polished,
        "crosscheck": cross,
        "certificate": {
            "gamma_certified": gcert,
            "gamma_certified_rel_diff": abs(gcert - gam) / gam,
            "lambda_min_M_scaled": lam_min,
            "certificate_tau_delta": cdelta,
            "hard_case": pol is None,
            "n_samples": N_SAMPLES,
            "sample_max_ratio": max_ratio,
            "ascent_max_ratio": asc_ratio,
        },
        "compare_rt": compare,
    }
    timing = {k: (d_["wall"], d_["iters"]) for k, d_ in
              (("CLARABEL", sol), ("SCS", scs), ("CVXOPT", cvo), ("CLARABEL_unscaled", raw))
              if d_ is not None}
    return case, timing


def main():
    args, (coeffs, A, B, K, P), rt_golden, rng = rt.setup(__doc__, SEED)
    out_cases = []
    for (label, N, x0, refs, umax, se, act, rt_label) in rt.selected(cases(), args.only):
        t0 = time.perf_counter()
        c, tm = run_case(A, B, K, label, N, x0, refs, umax, se, act, rt_label,
                         rng, rt_golden)
        out_cases.append(c)
        cc, ce = c["crosscheck"], c["certificate"]
        raw = cc["CLARABEL_unscaled"]
        print(f"{label:<48} N={N:<2} umax={umax:<4} gamma={c['gamma']:.10g} "
              f"pol={'-' if c['polished'] is None else format(c['polished']['gamma'], '.12g')} "
              f"nom={c['nominal_cost']:.6g} active={int(np.sum(c['active']))} "
              f"tmax={max(map(max, c['t'])):.3f} te_max={max(map(max, c['t_e'])):.3g} "
              f"tau_e={c['tau'][-1]:.4g} "
              f"dg_scs={cc['SCS']['gamma_rel_diff']:.1e} "
              f"dg_cvx={cc['CVXOPT']['gamma_rel_diff']:.1e} "
              f"dg_raw={'-' if raw is None else format(raw['gamma_rel_diff'], '.1e')} "
              f"ratio={ce['sample_max_ratio']:.4f}/{ce['ascent_max_ratio']:.6f} "
              f"u0={c['u0']}", flush=True)
        if c["compare_rt"] is not None:
            print(f"      compare_rt: {c['compare_rt']}", flush=True)
        print("      times [s] (wall / iters): " + "; ".join(
            f"{k} {w:.2f}/{it}" for k, (w, it) in tm.items())
            + f"; case total {time.perf_counter() - t0:.1f}", flush=True)

    rt.write_golden(args.out, "minimax_rt_xest.json", SCHEMA_VERSION, DESCRIPTION,
                    rt.generator_info("tools/reference/make_minimax_xest_golden.py"),
                    rt.model_record(coeffs, A, B, K, P),
                    {"active": ACTIVE_TOL, "active_loose": ACTIVE_TOL_LOOSE,
                     "inactive_margin": INACTIVE_MARGIN, "gamma_rtol": GAMMA_RTOL,
                     "v_atol": V_ATOL, "cert_rtol": CERT_RTOL,
                     "consistency_rtol": CONSISTENCY_RTOL},
                    out_cases, MAX_BYTES)
    print("all cross-checks passed")


if __name__ == "__main__":
    main()
