#!/usr/bin/env python3
"""kfc-nmpc (SQP over clarabel) against CasADi + IPOPT on the same OCP and the same states.

The OCP is SPEC section 5 as posed by crates/nmpc/src/problem.rs: N steps of dt, the forward
Euler kinematic bicycle (kfc_bicycle::model::euler_step), cost sum u'Ru + sum (X_ref - X)'Q(X_ref - X),
bounds |u| <= u_max, rate limits |u_{j+1} - u_j| <= rate*dt and |u_0 - u_applied| <= rate*dt0.
Every number (N, dt, Q, R, bounds, rates, wheelbase) and every step's data (measured state,
heading-unwrapped reference, last applied input) come from the JSON the Rust replay example
exports; nothing is restated here.

In one run this script
  1. runs `cargo run --release -p kfc-benches --example replay -- --export ...`, which replays the
     closed-loop IMS lap of benches/benches/nmpc_step.rs through kfc-nmpc, times every step and
     exports every step's OCP;
  2. solves every exported OCP with CasADi's nlpsol('ipopt') (multiple shooting, exact Hessian,
     warm start from the previous solution shifted by one control period), timing each call;
  3. prints median / p99 / max of both, the ratio, the steps over the 10 ms budget of a 100 Hz
     loop, and how far IPOPT's u_0 is from ours.

Usage (outside CI; `pip install casadi`):
    python3 benches/casadi/compare.py [--horizon 10] [--iterations 1] [--steps 3663]
        [--ipopt-tol 1e-8] [--replay-args "..."]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import casadi as ca
import numpy as np

BUDGET_S = 0.010
ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))


def export(horizon, iterations, extra):
    path = os.path.join(tempfile.mkdtemp(prefix="kfc-casadi-"), "ocp.json")
    cmd = ["cargo", "run", "--release", "-q", "-p", "kfc-benches", "--example", "replay", "--",
           "--horizon", str(horizon), "--iterations", str(iterations), "--export", path] + extra
    print("$", " ".join(cmd), flush=True)
    out = subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True).stdout
    print(out.strip())
    with open(path) as f:
        return json.load(f)


def build_solver(doc, ipopt_tol):
    """The OCP as an NLP in w = [X_0, u_0, X_1, u_1, ..., X_N] with parameters
    p = [x0 (4), X_ref,1..N (4N), u_applied (2), delta0 (2)]."""
    n, dt = doc["horizon"], doc["dt_s"]
    q = np.diag(doc["q_diag"])
    r = np.diag(doc["r_diag"])
    u_max = np.array(doc["u_max"])
    rate = np.array(doc["rate_max"]) * dt
    l = doc["lf_m"] + doc["lr_m"]

    xs = ca.SX.sym("x", 4)
    us = ca.SX.sym("u", 2)
    # forward Euler of the kinematic bicycle (kfc_bicycle::model::derivative / euler_step)
    xdot = ca.vertcat(xs[3] * ca.cos(xs[2]), xs[3] * ca.sin(xs[2]), xs[3] * ca.tan(us[1]) / l, us[0])
    f = ca.Function("f", [xs, us], [xs + dt * xdot])

    p = ca.SX.sym("p", 4 + 4 * n + 4)
    x0, xref = p[0:4], ca.reshape(p[4:4 + 4 * n], 4, n)
    u_applied, delta0 = p[4 + 4 * n:6 + 4 * n], p[6 + 4 * n:8 + 4 * n]
    X = [ca.SX.sym(f"X{i}", 4) for i in range(n + 1)]
    U = [ca.SX.sym(f"U{j}", 2) for j in range(n)]
    w, lbw, ubw = [], [], []
    g, lbg, ubg = [], [], []
    cost = 0
    for i in range(n + 1):
        w.append(X[i]); lbw += [-ca.inf] * 4; ubw += [ca.inf] * 4
        if i < n:
            w.append(U[i]); lbw += list(-u_max); ubw += list(u_max)
    g.append(X[0] - x0); lbg += [0] * 4; ubg += [0] * 4
    for j in range(n):
        cost += ca.mtimes([U[j].T, r, U[j]])
        e = xref[:, j] - X[j + 1]
        cost += ca.mtimes([e.T, q, e])
        g.append(X[j + 1] - f(X[j], U[j])); lbg += [0] * 4; ubg += [0] * 4
    # rate limits: first step against the applied input (u_applied + delta0 as parameters:
    # g = u_0 - u_applied in [-delta0, delta0] written as two one-sided rows)
    g.append(U[0] - u_applied - delta0); lbg += [-ca.inf] * 2; ubg += [0] * 2
    g.append(U[0] - u_applied + delta0); lbg += [0] * 2; ubg += [ca.inf] * 2
    for j in range(1, n):
        g.append(U[j] - U[j - 1]); lbg += list(-rate); ubg += list(rate)
    nlp = {"x": ca.vertcat(*w), "p": p, "f": cost, "g": ca.vertcat(*g)}
    opts = {"ipopt.print_level": 0, "print_time": False, "record_time": True, "ipopt.sb": "yes",
            "ipopt.tol": ipopt_tol}
    solver = ca.nlpsol("ocp", "ipopt", nlp, opts)
    return solver, (np.array(lbw), np.array(ubw), np.array(lbg), np.array(ubg))


def shift(w, n, frac):
    """The previous solution [X_0, u_0, ..., X_N] shifted by `frac` of a stage (linear between
    stages, last held): the same warm start kfc-nmpc uses for its inputs."""
    X = np.array([w[6 * i:6 * i + 4] for i in range(n + 1)])
    U = np.array([w[6 * j + 4:6 * j + 6] for j in range(n)])
    pos = np.arange(n + 1) + frac
    k = np.minimum(np.floor(pos).astype(int), n)
    a = (pos - np.floor(pos))[:, None]
    Xs = (1 - a) * X[k] + a * X[np.minimum(k + 1, n)]
    ku = np.minimum(k[:n], n - 1)
    Us = (1 - a[:n]) * U[ku] + a[:n] * U[np.minimum(ku + 1, n - 1)]
    out = []
    for i in range(n + 1):
        out += list(Xs[i])
        if i < n:
            out += list(Us[i])
    return np.array(out)


def stats(t):
    t = np.sort(np.asarray(t))
    q = lambda p: t[int(round((len(t) - 1) * p))]
    return q(0.5), q(0.99), t[-1], int(np.sum(t > BUDGET_S))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--horizon", type=int, default=10)
    ap.add_argument("--iterations", type=int, default=1, help="kfc-nmpc SQP iterations (1 = RTI, 20 = converged)")
    ap.add_argument("--steps", type=int, default=0, help="solve only the first K steps with IPOPT (0 = all)")
    ap.add_argument("--ipopt-tol", type=float, default=1e-8, help="IPOPT tol (its default 1e-8)")
    ap.add_argument("--replay-args", default="", help="extra arguments for the replay example")
    a = ap.parse_args()

    doc = export(a.horizon, a.iterations, a.replay_args.split())
    steps = doc["steps"][: a.steps or None]
    n = doc["horizon"]
    solver, (lbw, ubw, lbg, ubg) = build_solver(doc, a.ipopt_tol)
    frac = doc["period_s"] / doc["dt_s"]

    t_ipopt, t_ipopt_internal, du0, fails, iters = [], [], [], 0, 0
    w0 = None
    for s in steps:
        x0 = np.array(s["x0"])
        if w0 is None:
            # cold start (first step only): the measured state repeated, zero inputs.
            w0 = np.concatenate([np.concatenate([x0, [0.0, 0.0]]) for _ in range(n)] + [x0])
        p = np.concatenate([x0, np.array(s["xref"][1:]).reshape(-1), s["u_applied"], s["delta0"]])
        t0 = time.perf_counter()
        sol = solver(x0=w0, p=p, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg)
        t_ipopt.append(time.perf_counter() - t0)
        st = solver.stats()
        t_ipopt_internal.append(st.get("t_wall_total", float("nan")))
        iters += st.get("iter_count", 0)
        if not st["success"]:
            fails += 1
        w = np.array(sol["x"]).ravel()
        du0.append(np.abs(w[4:6] - np.array(s["plan"][0])))
        w0 = shift(w, n, frac)
    t_rust = [s["time_us"] * 1e-6 for s in steps]

    mode = "RTI" if doc["sqp_iterations"] == 1 else f"SQP <= {doc['sqp_iterations']} iterations (converged)"
    print(f"\nN = {n}, dt = {doc['dt_s']} s, {len(steps)} states of the IMS lap; kfc-nmpc {mode}; IPOPT tol {a.ipopt_tol}")
    rows = [("kfc-nmpc (clarabel)", t_rust), ("CasADi + IPOPT (call)", t_ipopt), ("IPOPT t_wall_total", t_ipopt_internal)]
    for name, t in rows:
        med, p99, mx, over = stats(t)
        print(f"  {name:<24} median {med * 1e6:9.1f} us  p99 {p99 * 1e6:9.1f} us  max {mx * 1e6:9.1f} us  steps over 10 ms: {over}")
    mr, pr, _, _ = stats(t_rust)
    mi, pi, _, _ = stats(t_ipopt)
    print(f"  ratio IPOPT / kfc-nmpc: median {mi / mr:.0f}x, p99 {pi / pr:.0f}x; "
          f"IPOPT iterations/step {iters / len(steps):.2f}, failures {fails}")
    du0 = np.array(du0)
    print(f"  |u_0 IPOPT - u_0 kfc-nmpc|: median {np.median(du0[:, 0]):.2e} m/s^2, {np.median(du0[:, 1]):.2e} rad; "
          f"max {du0[:, 0].max():.2e} m/s^2, {du0[:, 1].max():.2e} rad")


if __name__ == "__main__":
    sys.exit(main())
