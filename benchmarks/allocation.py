"""Latency and accuracy of the allocators, side by side in one run.

    .venv/bin/python benchmarks/allocation.py [--samples N] [--reference-samples K]

Per case (ADMIRE 3x4, an octorotor 3x8, random 6x16): median and p99 latency of
the default ``Constrained`` call (DAQP path), of the bare DAQP model update + solve,
of the CVXPY/Clarabel reference, of pinv+clip (``PinvClip``, with the same per-call
checks and result object) and of the raw ``clip(P v)`` alone; DAQP iterations cold
(fresh workspace) vs hot (0 when the call was answered on the kept working set
without a DAQP solve; the share of such calls is reported); moment error of SLS vs
pinv+clip;
``max |u - u*|`` against the CVXPY reference and, where enumeration is feasible
(m <= 8), against brute-force KKT enumeration. Also the batch rate of
``MinimumNorm`` for 3 x 10. BLAS is pinned to one thread. On a shared machine the
absolute times are noisy: compare the ratios, quote the medians.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from threadpoolctl import threadpool_limits

from overactuated.allocation import Constrained, MinimumNorm  # noqa: E402
from overactuated.allocation.baselines import PinvClip  # noqa: E402
from overactuated.allocation.models import admire, multirotor_x8, random_model  # noqa: E402


def demand_sequence(model, N, seed=0):
    """Smooth demands ``B u_t`` with ``u_t`` swinging to 1.3x the limits: some unattainable."""
    rng = np.random.default_rng(seed)
    m = model.B.shape[1]
    t = np.arange(N) * model.dt
    w = rng.uniform(0.5, 3.0, m)
    ph = rng.uniform(0, 2 * np.pi, m)
    mid = 0.5 * (model.lower + model.upper)
    half = 0.5 * (model.upper - model.lower)
    U = mid + 1.3 * half * np.sin(np.outer(t, w) + ph)
    return U @ model.B.T


def timed(fn, V):
    out, sec = [], []
    clock = time.perf_counter
    for v in V:
        t0 = clock()
        r = fn(v)
        sec.append(clock() - t0)
        out.append(r)
    return out, np.array(sec) * 1e6


def bare_daqp(alloc, V):
    """The persistent DAQP update+solve only (what the wrapper adds is the rest)."""
    f = alloc._fast
    m = f._m
    sec = []
    clock = time.perf_counter
    for v in V:
        rhs = f.M_rhs @ v
        f._bu[:m] = alloc.upper
        f._bl[:m] = alloc.lower
        f._bu[m:] = rhs
        f._bl[m:] = rhs
        t0 = clock()
        f._model.update(bupper=f._bu, blower=f._bl)
        f._model.solve()
        sec.append(clock() - t0)
    return np.array(sec) * 1e6


def run_case(model, N, K, brute_max):
    B, lo, hi = model.B, model.lower, model.upper
    V = demand_sequence(model, N)
    alloc = Constrained(B, lo, hi)
    pinv = PinvClip(B, lo, hi)
    alloc(V[0])
    res, t_fast = timed(alloc, V)
    cnt = {}
    for r in res:
        cnt[r.solver] = cnt.get(r.solver, 0) + 1
    sat = np.array([r.status == "saturated" for r in res])
    it_hot = np.array([r.iterations for r in res])
    # cold: a fresh workspace per demand (no previous working set)
    it_cold = np.array([Constrained(B, lo, hi)(v).iterations for v in V[: min(N, 300)]])
    t_bare = bare_daqp(alloc, V)
    pres, t_pinv = timed(pinv, V)
    P = pinv.P
    _, t_raw = timed(lambda v: np.minimum(np.maximum(P.dot(v), lo), hi), V)
    err_sls = np.linalg.norm(np.array([v - B @ r.u for v, r in zip(V, res)]), axis=1)
    err_pinv = np.linalg.norm(np.array([v - B @ r.u for v, r in zip(V, pres)]), axis=1)
    ref = Constrained(B, lo, hi, solver="cvxpy")
    idx = np.linspace(0, N - 1, K).astype(int)
    rres, t_ref = timed(ref, V[idx])
    dev_ref = max(np.max(np.abs(res[i].u - r.u)) for i, r in zip(idx, rres))
    dev_bf = None
    if B.shape[1] <= brute_max:
        from overactuated.allocation.exhaustive import sls_reference

        sel = idx[: max(4, K // 5)] if B.shape[1] > 5 else idx
        dev_bf = max(np.max(np.abs(res[i].u - sls_reference(B, V[i], lo, hi))) for i in sel)
    violation = max(max(np.max(r.u - hi), np.max(lo - r.u)) for r in res)
    return {
        "case": f"{model.name} {B.shape[0]}x{B.shape[1]}",
        "saturated_share": sat.mean(),
        "fast_med": np.median(t_fast), "fast_p99": np.percentile(t_fast, 99),
        "fast_med_exact": np.median(t_fast[~sat]) if (~sat).any() else np.nan,
        "fast_med_sat": np.median(t_fast[sat]) if sat.any() else np.nan,
        "bare_med": np.median(t_bare),
        "ref_med": np.median(t_ref), "ref_p99": np.percentile(t_ref, 99),
        "pinv_med": np.median(t_pinv), "pinv_p99": np.percentile(t_pinv, 99), "raw_med": np.median(t_raw),
        "kept": np.mean(it_hot == 0),
        "it_cold": np.mean(it_cold), "it_hot": np.mean(it_hot), "it_hot_med": np.median(it_hot),
        "rms_sls": np.sqrt(np.mean(err_sls ** 2)), "rms_pinv": np.sqrt(np.mean(err_pinv ** 2)),
        "dev_ref": dev_ref, "dev_bf": dev_bf, "violation": violation, "solvers": cnt,
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=3000)
    ap.add_argument("--reference-samples", type=int, default=60)
    ap.add_argument("--brute-max", type=int, default=8, help="largest m for brute-force enumeration")
    args = ap.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    rows = []
    with threadpool_limits(1):
        for model in (admire(), multirotor_x8(), random_model(6, 16, seed=1)):
            rows.append(run_case(model, args.samples, args.reference_samples, args.brute_max))
        mn = MinimumNorm(np.random.default_rng(0).standard_normal((3, 10)))
        Vb = np.random.default_rng(1).standard_normal((1_000_000, 3))
        mn(Vb[:1000])
        reps = []
        for _ in range(5):
            t0 = time.perf_counter()
            mn(Vb)
            reps.append(time.perf_counter() - t0)
        rate = Vb.shape[0] / np.median(reps)
    print(f"# allocation benchmark ({args.samples} demands per case; load average {load:.1f} on "
          f"{os.cpu_count()} cores; BLAS pinned to 1 thread; times in microseconds per call)\n")
    print("| case | saturated | SLS default med / p99 | (exact / saturated med) | bare DAQP solve med "
          "| CVXPY ref med / p99 | pinv+clip med / p99 | raw clip(P v) med | CVXPY / SLS | SLS / pinv+clip |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['case']} | {100 * r['saturated_share']:.0f} % | "
              f"{r['fast_med']:.1f} / {r['fast_p99']:.1f} | "
              f"{r['fast_med_exact']:.1f} / {r['fast_med_sat']:.1f} | {r['bare_med']:.1f} | "
              f"{r['ref_med']:.0f} / {r['ref_p99']:.0f} | {r['pinv_med']:.1f} / {r['pinv_p99']:.1f} | "
              f"{r['raw_med']:.1f} | "
              f"{r['ref_med'] / r['fast_med']:.0f}x | {r['fast_med'] / r['pinv_med']:.1f}x |")
    print("\n| case | DAQP iterations cold / hot (mean) | calls on the kept working set "
          "| RMS moment error SLS / pinv+clip | max abs(u - u*) vs brute force | vs CVXPY ref "
          "| max bound violation | solvers used |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        bf = "n/a (m too large)" if r["dev_bf"] is None else f"{r['dev_bf']:.1e}"
        print(f"| {r['case']} | {r['it_cold']:.2f} / {r['it_hot']:.2f} | {100 * r['kept']:.0f} % | "
              f"{r['rms_sls']:.4g} / {r['rms_pinv']:.4g} "
              f"({r['rms_sls'] / r['rms_pinv']:.2f}x) | {bf} | {r['dev_ref']:.1e} | {r['violation']:.1e} | "
              f"{r['solvers']} |")
    print(f"\nMinimumNorm batch, 3 x 10, 1e6 demands in one call: {rate / 1e6:.1f} million allocations/s")


if __name__ == "__main__":
    main()
