"""Benchmark: first-order EsA against scipy.signal.place_poles and SLICOT SB01BD.

Run: ``.venv/bin/python benchmarks/esa.py [--sizes 10 50 100 200] [--repeat 3]``

Seeded random systems (A and B standard normal, poles -1, ..., -n), m = n/2, n,
1.5 n, 2 n. For each method: median wall time (one BLAS thread), kappa of the
unit-column modal matrix, ``||K||_F`` and the largest relative pole error; then
the ratios of the peers' gains and times to ours, side by side, and a markdown
table for the README. ``overactuated`` uses ``assign(target="min-gain")``
(m >= n) and the under-actuated solver (m = n/2). YT is skipped in the
under-actuated case above n = 50 (O(n^5) per sweep: minutes to half an hour).
A second part certifies min-gain with :func:`gain_lower_bound` on small cases.

Timings are noisy: the machine is shared; medians over ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.signal import place_poles
from threadpoolctl import threadpool_limits

from overactuated.esa import assign, gain_lower_bound


def pole_error(A, B, K, poles):
    lam = np.linalg.eigvals(A - B @ K)
    cost = np.abs(poles[:, None] - lam[None, :])
    r, c = linear_sum_assignment(cost)
    return float(np.max(cost[r, c] / np.abs(poles[r])))


def kappa_of(A, B, K, X=None):
    if X is None:
        _, X = np.linalg.eig(A - B @ K)
    X = X / np.linalg.norm(X, axis=0)
    return float(np.linalg.cond(X))


def timed(func, repeat):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = func()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times)


def run_case(n, m, seed, repeat, methods):
    rng = np.random.default_rng(seed)
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, m))
    poles = -np.arange(1.0, n + 1)
    rows = {}
    res, t = timed(lambda: assign(A, B, poles), repeat)
    rows["overactuated"] = (t, res.kappa, res.gain_norm, pole_error(A, B, res.gain, poles))
    if m >= n:
        # relative Riemannian gradient at the min-gain target (~1e-9 when converged)
        print(f"\n  [n={n} m={m}] min-gain: {res.iterations} trust-region iterations, "
              f"relative gradient {res.target_gradient:.1e}")
    for meth in ("KNV0", "YT"):
        if meth not in methods:
            continue
        if meth == "YT" and m < n and n > 50:
            rows[meth] = None
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fsf, t = timed(lambda meth=meth: place_poles(A, B, poles, method=meth, maxiter=30), repeat)
        K = fsf.gain_matrix
        rows[meth] = (t, kappa_of(A, B, K, fsf.X), float(np.linalg.norm(K)), pole_error(A, B, K, poles))
    if "SB01BD" in methods:
        import control

        K, t = timed(lambda: control.place_varga(A, B, poles), repeat)
        K = np.asarray(K)
        rows["SB01BD"] = (t, kappa_of(A, B, K), float(np.linalg.norm(K)), pole_error(A, B, K, poles))
    return rows


def fmt(x, spec):
    return "-" if x is None else format(x, spec)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 50, 100, 200])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-certify", action="store_true")
    args = ap.parse_args()
    methods = ["KNV0", "YT"]
    try:
        import control
        import slycot  # noqa: F401

        control.place_varga  # noqa: B018
        methods.append("SB01BD")
    except ImportError:
        print("slycot not installed: SB01BD (control.place_varga) skipped")
    peers = methods
    table = []
    with threadpool_limits(1):
        for n in args.sizes:
            for m in (n // 2, n, (3 * n) // 2, 2 * n):
                rep = args.repeat if n <= 50 else 1
                rows = run_case(n, m, args.seed, rep, methods)
                table.append((n, m, rows))
                ours = rows["overactuated"]
                print(f"\nn = {n}, m = {m} (median of {rep})")
                print(f"  {'method':13s} {'time [s]':>10s} {'kappa':>10s} {'||K||_F':>10s} "
                      f"{'pole err':>9s} {'K/K_ours':>9s} {'t/t_ours':>9s}")
                for name, row in rows.items():
                    if row is None:
                        print(f"  {name:13s} skipped (O(n^5) under-actuated sweep)")
                        continue
                    t, kap, g, e = row
                    print(f"  {name:13s} {t:10.4f} {kap:10.3g} {g:10.4g} {e:9.1e} "
                          f"{g / ours[2]:9.3f} {t / ours[0]:9.2f}")

    print("\n### README table (kappa, ||K||_F, time in s; ratios = peer / overactuated)\n")
    head = "| n | m | overactuated: kappa, ‖K‖_F, t |"
    for p in peers:
        head += f" {p}: kappa, ‖K‖_F, t | {p} ‖K‖ ratio |"
    print(head)
    print("|" + "---|" * (3 + 2 * len(peers)))
    for n, m, rows in table:
        o = rows["overactuated"]
        line = f"| {n} | {m} | {o[1]:.3g}, {o[2]:.4g}, {o[0]:.3g} |"
        for p in peers:
            r = rows.get(p)
            if r is None:
                line += " skipped | - |"
            else:
                line += f" {r[1]:.3g}, {r[2]:.4g}, {r[0]:.3g} | {r[2] / o[2]:.2f} |"
        print(line)

    print("\n### Goals")
    for n, m, rows in table:
        o = rows["overactuated"]
        if m == n:
            print(f"  n={n} m=n: place_poles YT ||K|| / ours = {rows['YT'][2] / o[2]:.2f} (goal >= 5), "
                  f"kappa - 1 = {o[1] - 1:.1e}")
            if n <= 10 and not args.no_certify:
                # Where the ratio falls short, is it the optimiser or the system? The convex
                # lower bound over all orthonormal targets answers that.
                rng = np.random.default_rng(args.seed)
                A, B = rng.standard_normal((n, n)), rng.standard_normal((n, m))
                lb = gain_lower_bound(A, B, -np.arange(1.0, n + 1)).value
                print(f"    same system: ours / gain_lower_bound = {o[2] / lb:.9f} "
                      "(1 = no orthonormal target has a smaller gain)")
        if m == (3 * n) // 2:
            print(f"  n={n} m=1.5n: place_poles YT ||K|| / ours = {rows['YT'][2] / o[2]:.2f} (goal >= 1.5), "
                  f"kappa - 1 = {o[1] - 1:.1e}")
        if m >= n and "SB01BD" in rows:
            print(f"  n={n} m={m}: ours / SB01BD ||K|| = {o[2] / rows['SB01BD'][2]:.3f} (goal <= 1.10), "
                  f"SB01BD kappa = {rows['SB01BD'][1]:.2g}")
        if n == 100 and m == 150:
            print(f"  min-gain at n=100, m=150: {o[0]:.2f} s (goal < 2 s)")

    if args.no_certify:
        return
    print("\n### Certificate: min-gain vs gain_lower_bound (real poles -1..-n, m = n + 0..3)")
    gaps = []
    for seed in range(60):
        rng = np.random.default_rng(1000 + seed)
        n = int(rng.integers(2, 7))
        m = n + int(rng.integers(0, 4))
        A, B = rng.standard_normal((n, n)), rng.standard_normal((n, m))
        poles = -np.arange(1.0, n + 1)
        lb = gain_lower_bound(A, B, poles).value
        gaps.append(assign(A, B, poles).gain_norm / lb - 1)
    gaps = np.array(gaps)
    print(f"  {gaps.size} systems: within 0.2 %: {int(np.sum(gaps <= 2e-3))}, median gap "
          f"{100 * np.median(gaps):.2e} %, max gap {100 * gaps.max():.3f} %, min {100 * gaps.min():.1e} %")


if __name__ == "__main__":
    main()
