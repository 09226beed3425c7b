#!/usr/bin/env python3
"""The same Gauss pseudospectral transcription as `solvers::pseudospectral`, in CasADi with
IPOPT (MUMPS), as a speed and accuracy comparison for `idvd`'s reference solver.

Usage (a Python with `pip install casadi numpy`):

    cargo run --release -- solve examples/table2_case1_180.toml --samples 401 --csv /tmp/idvd.csv --quiet
    python3 scripts/casadi_gpm.py --guess /tmp/idvd.csv --nodes 100 --repeat 3

Transcription (identical to ours): N Legendre-Gauss nodes, the state polynomial through
tau_0 = -1 and the nodes, collocation D X = (t_f / 2) f(X, U), the final state by Gauss
quadrature, final conditions vec(q_f^* q(t_f)) = 0 and omega(t_f) = omega_f, |T_i| <= 1,
rest-to-rest 180 deg about z (Table 2, Case 1) unless --inertia / --angle are given. The guess
is the IDVD CSV linearly interpolated at the nodes. Exact Hessians (CasADi's AD), IPOPT's
defaults otherwise; the time reported is IPOPT's wall time for the solve (CasADi's
`t_wall_total`), the median over --repeat solves.
"""
import argparse
import csv
import statistics
import time

import casadi as ca
import numpy as np


def lg_nodes(n):
    x, w = np.polynomial.legendre.leggauss(n)
    return x, w


def diff_matrix(support, targets):
    """D[k][j] = l_j'(targets[k]) for the Lagrange basis on `support`."""
    m = len(support)
    bw = np.array([1.0 / np.prod([support[j] - support[k] for k in range(m) if k != j]) for j in range(m)])
    d = np.zeros((len(targets), m))
    for r, t in enumerate(targets):
        i = int(np.argmin(np.abs(support - t)))
        if abs(support[i] - t) < 1e-15:
            for j in range(m):
                if j != i:
                    d[r, j] = (bw[j] / bw[i]) / (support[i] - support[j])
            d[r, i] = -d[r].sum()
        else:
            s = np.sum(bw / (t - support))
            s1 = np.sum(-bw / (t - support) ** 2)
            for j in range(m):
                a = bw[j] / (t - support[j])
                a1 = -bw[j] / (t - support[j]) ** 2
                d[r, j] = (a1 * s - a * s1) / (s * s)
    return d


def quat_mul(a, b):
    # scalar last, Hamilton
    ax, ay, az, aw = a[0], a[1], a[2], a[3]
    bx, by, bz, bw = b[0], b[1], b[2], b[3]
    return ca.vertcat(
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def rhs(x, u, inertia):
    q, w = x[0:4], x[4:7]
    qd = 0.5 * quat_mul(q, ca.vertcat(w, 0))
    iw = ca.vertcat(inertia[0] * w[0], inertia[1] * w[1], inertia[2] * w[2])
    g = ca.cross(w, iw)
    wd = ca.vertcat(*[(u[i] - g[i]) / inertia[i] for i in range(3)])
    return ca.vertcat(qd, wd)


def read_guess(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["t"]) for r in rows])
    x = np.array([[float(r[k]) for k in ["q1", "q2", "q3", "q4", "wx", "wy", "wz"]] for r in rows])
    u = np.array([[float(r[k]) for k in ["Tx", "Ty", "Tz"]] for r in rows])
    return t, x, u


def build_and_solve(n, inertia, q0, qf, guess):
    tau, w = lg_nodes(n)
    support = np.concatenate([[-1.0], tau])
    d = diff_matrix(support, tau)
    opti = ca.Opti()
    X = opti.variable(7, n)
    U = opti.variable(3, n)
    tf = opti.variable()
    x0 = ca.DM(q0 + [0.0, 0.0, 0.0])
    # the dynamics as one SX function mapped over the nodes, the collocation as a matrix
    # product (CasADi's recommended form; the per-node MX loop is 10x slower to build)
    xs, us = ca.SX.sym("x", 7), ca.SX.sym("u", 3)
    f = ca.Function("f", [xs, us], [rhs(xs, us, inertia)]).map(n)
    F = f(X, U)
    xall = ca.horzcat(x0, X)
    opti.subject_to(ca.vec(ca.mtimes(xall, ca.DM(d).T) - tf / 2 * F) == 0)
    xf = x0 + tf / 2 * ca.mtimes(F, ca.DM(w))
    qfc = ca.DM([-qf[0], -qf[1], -qf[2], qf[3]])
    e = quat_mul(qfc, xf[0:4])
    opti.subject_to(e[0:3] == 0)
    opti.subject_to(xf[4:7] == 0)
    opti.subject_to(opti.bounded(-1, ca.vec(U), 1))
    opti.subject_to(opti.bounded(0.01, tf, 50))
    opti.minimize(tf)
    gt, gx, gu = guess
    tg = gt[-1]
    times = (tau + 1) / 2 * tg
    for k in range(n):
        opti.set_initial(X[:, k], [np.interp(times[k], gt, gx[:, i]) for i in range(7)])
        opti.set_initial(U[:, k], [np.interp(times[k], gt, gu[:, i]) for i in range(3)])
    opti.set_initial(tf, tg)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes"})
    t0 = time.perf_counter()
    sol = opti.solve()
    wall = time.perf_counter() - t0
    stats = opti.stats()
    return float(sol.value(tf)), stats["iter_count"], stats["return_status"], stats.get("t_wall_total", wall), wall


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--guess", required=True, help="IDVD CSV from `idvd solve --csv` (t, q, w, T columns)")
    ap.add_argument("--nodes", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--inertia", type=float, nargs=3, default=[1.0, 1.0, 1.0])
    ap.add_argument("--angle", type=float, default=180.0, help="slew angle about z, degrees")
    a = ap.parse_args()
    h = np.radians(a.angle) / 2
    q0 = [0.0, 0.0, 0.0, 1.0]
    qf = [0.0, 0.0, float(np.sin(h)), float(np.cos(h))]
    guess = read_guess(a.guess)
    runs = [build_and_solve(a.nodes, a.inertia, q0, qf, guess) for _ in range(a.repeat)]
    tf, it, status, _, _ = runs[-1]
    med_solve = statistics.median(r[3] for r in runs)
    med_wall = statistics.median(r[4] for r in runs)
    print(f"casadi+ipopt nodes {a.nodes}: t_f = {tf:.5f}  status {status}  iterations {it}  "
          f"IPOPT wall {med_solve:.3f} s, solve() wall {med_wall:.3f} s (median of {a.repeat})")


if __name__ == "__main__":
    main()
