import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from overactuated.errors import NotPositiveDefiniteError, RankError
from overactuated.linalg import weighted_pinv, weighted_solve


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 6), extra=st.integers(0, 6), seed=st.integers(0, 2**31 - 1))
def test_weighted_pinv_is_weighted_min_norm(n, extra, seed):
    rng = np.random.default_rng(seed)
    m = n + extra
    B = rng.standard_normal((n, m))
    X = rng.standard_normal((m, m))
    W = X @ X.T + 0.5 * np.eye(m)
    P = weighted_pinv(B, W)
    np.testing.assert_allclose(B @ P, np.eye(n), atol=1e-9 * np.linalg.cond(B @ W @ B.T))
    np.testing.assert_allclose(P, W @ B.T @ np.linalg.inv(B @ W @ B.T), rtol=1e-7, atol=1e-9)
    # Minimum W^-1 norm: any other solution u + z (B z = 0) is not smaller.
    y = rng.standard_normal(n)
    u = P @ y
    Winv = np.linalg.inv(W)
    Z = np.linalg.svd(B)[2][n:].T
    if Z.size:
        z = Z @ rng.standard_normal(Z.shape[1])
        assert u @ Winv @ u <= (u + z) @ Winv @ (u + z) + 1e-9
    np.testing.assert_allclose(weighted_pinv(B), np.linalg.pinv(B), rtol=1e-7, atol=1e-10)


def test_weighted_pinv_errors():
    with pytest.raises(RankError, match="full row rank"):
        weighted_pinv(np.array([[1.0, 2.0], [2.0, 4.0]]))
    with pytest.raises(NotPositiveDefiniteError, match="weight"):
        weighted_pinv(np.eye(2), -np.eye(2))
    np.testing.assert_allclose(weighted_solve(np.eye(2), np.ones(2)), np.ones(2))
