#!/usr/bin/env python3
"""The docking with a tumbling target (`examples/docking.toml`) in the same Gauss
pseudospectral transcription as `translation::docking::reference`, in CasADi with IPOPT
(MUMPS): an independent solver's check of the reference's minimum `t_f`.

Usage (a Python with `pip install casadi numpy`):

    cargo run --release -- solve examples/docking.toml --samples 401 --csv /tmp/guess.csv
    python3 scripts/casadi_docking.py --guess /tmp/guess.csv --mode full --nodes 40

Transcription (as the reference's): states `[r, v, q, omega, p, omega_t]` (the chaser's CW
position and velocity, its attitude and body rate, the target's attitude and body rate),
controls the body force and torque within their bounds; N Legendre-Gauss nodes, the state
polynomial through tau_0 = -1 and the nodes, collocation `D X = (t_f / 2) f(X, U)`, the final
state by Gauss quadrature; final conditions: the ports coincide with equal velocities, and in
the full mode `vec((p q_dock)^* q) = 0` and `R(q) omega = R(p) omega_t`; the keep-out sphere
at the nodes. Clohessy-Wiltshire translation, the attitude dynamics as if the CW frame were
inertial (the default convention), the case's numbers fixed below. Variables in the
reference's units (positions, velocities and rates by their largest magnitudes on the
guess, controls by their bounds, time by the guess's `t_f`). Exact Hessians (CasADi's AD),
IPOPT's defaults otherwise (tolerance 1e-8). The guess (an `idvd solve` CSV of the same
docking, IDVD or pseudospectral) is interpolated linearly at the nodes.
"""
import argparse
import csv
import time

import casadi as ca
import numpy as np

from casadi_gpm import diff_matrix, lg_nodes, quat_mul

# the case of examples/docking.toml
MU, A = 3.986e14, 7071e3
MASS = 100.0
INERTIA_C = np.diag([1000.0, 2000.0, 1000.0])
INERTIA_T = np.diag([1000.0, 2000.0, 1000.0])
FORCE_MAX, TORQUE_MAX = 0.1, 1.0
PORT_C = [0.0, 1.01, 0.0]
PORT_T = [0.0, 1.01, 0.0]
R0, V0 = [0.0, -10.0, 0.0], [0.0, 0.0, 0.0]
Q0, W0 = [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0]
P0 = [0.05, 0.0, 0.0, float(np.sqrt(1.0 - 0.05**2))]
WT0 = [0.0, 0.0349, 0.017453]
Q_DOCK = [0.0, 0.0, 1.0, 0.0]
KEEP_OUT = 2.0
STATES = ["x", "y", "z", "vx", "vy", "vz", "q1", "q2", "q3", "q4", "wx", "wy", "wz",
          "tq1", "tq2", "tq3", "tq4", "twx", "twy", "twz"]
CONTROLS = ["Fx", "Fy", "Fz", "Tx", "Ty", "Tz"]


def conj(q):
    return ca.vertcat(-q[0], -q[1], -q[2], q[3])


def rotate(q, v):
    """R(q) v = vec(q (v, 0) q^*)."""
    return quat_mul(quat_mul(q, ca.vertcat(v, 0)), conj(q))[0:3]


def euler(inertia, w, torque):
    """Euler's equations I w' = T - w x I w."""
    iw = ca.mtimes(ca.DM(inertia), w)
    return ca.mtimes(ca.DM(np.linalg.inv(inertia)), torque - ca.cross(w, iw))


def rhs(x, u):
    n = np.sqrt(MU / A**3)
    r, v, q, w, p, wt = x[0:3], x[3:6], x[6:10], x[10:13], x[13:17], x[17:20]
    drift = ca.vertcat(3 * n * n * r[0] + 2 * n * v[1], -2 * n * v[0], -n * n * r[2])
    acc = drift + rotate(q, u[0:3]) / MASS
    return ca.vertcat(
        v,
        acc,
        0.5 * quat_mul(q, ca.vertcat(w, 0)),
        euler(INERTIA_C, w, u[3:6]),
        0.5 * quat_mul(p, ca.vertcat(wt, 0)),
        euler(INERTIA_T, wt, ca.DM.zeros(3)),
    )


def final_conditions(x, mode):
    """The ports' position and velocity mismatch, and in the full mode the relative
    attitude's vector part and the relative angular velocity."""
    r, v, q, w, p, wt = x[0:3], x[3:6], x[6:10], x[10:13], x[13:17], x[17:20]
    pc, pt = rotate(q, ca.DM(PORT_C)), rotate(p, ca.DM(PORT_T))
    wc, wtc = rotate(q, w), rotate(p, wt)
    out = [r + pc - pt, v + ca.cross(wc, pc) - ca.cross(wtc, pt)]
    if mode == "full":
        e = quat_mul(conj(quat_mul(p, ca.DM(Q_DOCK))), q)
        out += [e[0:3], wc - wtc]
    return out


def read_guess(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["t"]) for r in rows])
    cols = {k: np.array([float(r[k]) for r in rows]) for k in STATES + CONTROLS}
    return t, cols


def solve(n, mode, guess, ipopt_options, tf_max_factor=3.0):
    gt, cols = guess
    tf0 = float(gt[-1])
    # the reference's units
    length = max(max(np.abs(cols[k]).max() for k in "xyz"), KEEP_OUT, 1e-3)
    speed = max(max(np.abs(cols[k]).max() for k in ["vx", "vy", "vz"]), length / tf0)
    rate = max(max(np.abs(cols[k]).max() for k in ["wx", "wy", "wz", "twx", "twy", "twz"]), 1.0 / tf0)
    xs = np.array([length] * 3 + [speed] * 3 + [1.0] * 4 + [rate] * 3 + [1.0] * 4 + [rate] * 3)
    us = np.array([FORCE_MAX] * 3 + [TORQUE_MAX] * 3)
    tau, w = lg_nodes(n)
    d = diff_matrix(np.concatenate([[-1.0], tau]), tau)
    opti = ca.Opti()
    Xs, Us, tfs = opti.variable(20, n), opti.variable(6, n), opti.variable()
    X, U, tf = ca.diag(ca.DM(xs)) @ Xs, ca.diag(ca.DM(us)) @ Us, tf0 * tfs
    x0 = ca.DM(R0 + V0 + Q0 + W0 + P0 + WT0)
    xsym, usym = ca.SX.sym("x", 20), ca.SX.sym("u", 6)
    f = ca.Function("f", [xsym, usym], [rhs(xsym, usym) / ca.DM(xs)]).map(n)
    F = f(X, U)
    xall = ca.horzcat(x0 / ca.DM(xs), Xs)
    opti.subject_to(ca.vec(ca.mtimes(xall, ca.DM(d).T) - tf / 2 * F) == 0)
    xf = (x0 / ca.DM(xs) + tf / 2 * ca.mtimes(F, ca.DM(w))) * ca.DM(xs)
    scales = [length, speed, 1.0, rate]
    for c, s in zip(final_conditions(xf, mode), scales):
        opti.subject_to(c / s == 0)
    opti.subject_to(opti.bounded(-1, ca.vec(Us), 1))
    r2 = ca.sum1(X[0:3, :] ** 2)
    opti.subject_to(ca.vec(r2 / KEEP_OUT**2 - 1) >= 0)
    opti.subject_to(opti.bounded(1e-3 * tf_max_factor, tfs, tf_max_factor))
    opti.minimize(tfs)
    times = (tau + 1) / 2 * tf0
    for k in range(n):
        opti.set_initial(Xs[:, k], [np.interp(times[k], gt, cols[s]) / xs[i] for i, s in enumerate(STATES)])
        opti.set_initial(Us[:, k], [np.interp(times[k], gt, cols[s]) / us[i] for i, s in enumerate(CONTROLS)])
    opti.set_initial(tfs, 1.0)
    g0 = opti.value(opti.g, opti.initial())
    lbg0, ubg0 = opti.value(opti.lbg, opti.initial()), opti.value(opti.ubg, opti.initial())
    viol = np.maximum(np.maximum(np.asarray(lbg0 - g0).ravel(), np.asarray(g0 - ubg0).ravel()), 0).max()
    print(f"guess: t_f {tf0:.4f}, largest constraint violation {viol:.1e}")
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "max_iter": 3000, **ipopt_options})
    t0 = time.perf_counter()
    try:
        sol = opti.solve()
        value = sol.value
    except RuntimeError:
        value = opti.debug.value
    wall = time.perf_counter() - t0
    stats = opti.stats()
    it = stats["iterations"]
    residuals = (it["inf_pr"][-1], it["inf_du"][-1])
    return float(value(tf)), stats["return_status"], stats["iter_count"], stats.get("t_wall_total", wall), residuals


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--guess", required=True, help="CSV from `idvd solve --csv` of the docking")
    ap.add_argument("--mode", choices=["full", "port"], default="full")
    ap.add_argument("--nodes", type=int, default=40)
    ap.add_argument("--warm", action="store_true",
                    help="start at the guess itself (bound_push, bound_frac and mu_init 1e-9)")
    a = ap.parse_args()
    opts = {"bound_push": 1e-9, "bound_frac": 1e-9, "mu_init": 1e-9} if a.warm else {}
    tf, status, iterations, wall, (inf_pr, inf_du) = solve(a.nodes, a.mode, read_guess(a.guess), opts)
    print(f"casadi+ipopt {a.mode} nodes {a.nodes}: t_f = {tf:.4f}  status {status}  "
          f"iterations {iterations}  primal infeasibility {inf_pr:.1e}  dual infeasibility "
          f"{inf_du:.1e}  IPOPT wall {wall:.2f} s")


if __name__ == "__main__":
    main()
