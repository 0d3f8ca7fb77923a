"""Smoke test of the ``allocation-admire`` study and the direct allocation on a shifted box."""

from __future__ import annotations

import json

import numpy as np
from test_allocation_constrained import ADMIRE_B, ADMIRE_HI, ADMIRE_LO

from overactuated.allocation import Direct
from overactuated.allocation.exhaustive import sls_reference
from overactuated.studies import run_studies


def test_allocation_admire_quick(tmp_path):
    res = run_studies(["allocation-admire"], tmp_path, quick=True, echo=lambda *a, **k: None)
    numbers = json.loads((tmp_path / "allocation-admire" / "results.json").read_text())
    rows = numbers["methods"]
    assert set(rows) == {"pinv+clip", "redistributed pinv", "daisy chain", "direct (LP)", "WLS", "SLS"}
    # SLS minimises the error at each sample within its box; on this (deterministic) trajectory that
    # also gives the smallest RMS error of all six, and WLS (gamma = 1e6) is within 1e-4 of it
    assert all(rows["SLS"]["rms_moment_error"] <= r["rms_moment_error"] + 1e-5 for r in rows.values())
    assert abs(rows["WLS"]["rms_moment_error"] - rows["SLS"]["rms_moment_error"]) < 1e-4
    assert numbers["attainable_facets"] == 8
    assert 0 < numbers["outside_attainable_fraction"] < 1
    folder = tmp_path / "allocation-admire"
    assert all((folder / f"{s}.png").exists() for s in ("moment_error", "attainable_set"))
    assert "SLS" in res["allocation-admire"].markdown


def test_direct_with_a_box_that_excludes_zero():
    lo = np.array([0.1, -0.5, 0.2, -0.5])
    hi = np.array([0.4, 0.5, 0.5, 0.5])
    alloc = Direct(ADMIRE_B, ADMIRE_LO, ADMIRE_HI)
    u_in = np.array([0.2, 0.1, 0.3, 0.0])
    v = ADMIRE_B @ u_in  # attainable within the shifted box
    res = alloc(v, lo, hi)
    assert np.all(res.u >= lo) and np.all(res.u <= hi)
    np.testing.assert_allclose(res.achieved, v, atol=1e-9)
    far = alloc(np.array([-3.0, 0.0, 0.0]), lo, hi)  # the ray may miss: still within the box
    assert np.all(far.u >= lo) and np.all(far.u <= hi)
    # SLS on the same box does at least as well in the 2-norm
    sls = sls_reference(ADMIRE_B, np.array([-3.0, 0.0, 0.0]), lo, hi)
    assert np.linalg.norm(ADMIRE_B @ sls - [-3, 0, 0]) <= np.linalg.norm(far.unallocated) + 1e-9
