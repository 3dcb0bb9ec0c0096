"""The outer law's singularity test in compiled code, f18_outer_ctrl.core.smc.condition_bound (in place of
condition_number, LAPACK's SVD, which the readable engine runs): an upper bound of cond_2(B) that decides
``< MAX_CONDITION_B_S`` as np.linalg.cond does, against the condition number computed to 50 digits (mpmath's SVD)
and against LAPACK's, on matrices of known conditioning across and around the limit."""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest

import numba

from f18_outer_ctrl.core.smc import MAX_CONDITION_B_S, condition_bound, condition_number
from f18_sil.core.compiled import jit

LIMIT = MAX_CONDITION_B_S


def with_condition(rng: np.random.Generator, n: int, cond: float, scale: float = 1.0) -> np.ndarray:
    """A random n x n matrix U diag(s) V^T with singular values from ``scale`` down to ``scale`` / ``cond``."""
    u, _ = np.linalg.qr(rng.normal(size=(n, n)))
    v, _ = np.linalg.qr(rng.normal(size=(n, n)))
    s = scale * np.geomspace(1.0, 1.0 / cond, n)
    return (u * s) @ v.T


def exact_condition(b: np.ndarray) -> float:
    """cond_2 of the float matrix ``b`` as it is stored, from singular values computed with 50 digits."""
    with mpmath.workdps(50):
        s = mpmath.svd_r(mpmath.matrix(b.tolist()), compute_uv=False)
        values = [abs(s[i]) for i in range(s.rows)]
        return float(max(values) / min(values)) if min(values) > 0 else math.inf


def matrices(seed: int, count: int) -> list[np.ndarray]:
    """3 x 3 and 4 x 4 matrices (the engine reallocation's and B_s's sizes) with condition numbers 1 to 1e14,
    scaled by 1e-6 to 1e6 (B_s mixes ft/s^2 per lbf/s with ft/s^2 per rad/s), and some with unequal rows."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        n = 3 + i % 2
        b = with_condition(rng, n, 10.0 ** rng.uniform(0.0, 14.0), 10.0 ** rng.uniform(-6.0, 6.0))
        if i % 3 == 0:
            b = b * 10.0 ** rng.uniform(-4.0, 4.0, size=(n, 1))
        out.append(b)
    return out


CASES = matrices(1, 60)


@pytest.mark.parametrize("b", CASES, ids=lambda b: f"{b.shape[0]}x{b.shape[0]}")
def test_bounds_the_exact_condition_number(b: np.ndarray) -> None:
    """Either LAPACK's value (the certificate stepped aside), or a true upper bound below half the limit and
    within 2 n of the truth (the 1- and infinity-norms against the 2-norm, and ||R|| < 1/2)."""
    got = condition_bound(b, LIMIT)
    if got == np.linalg.cond(b):
        return
    exact = exact_condition(b)
    assert exact * (1.0 - 1e-15) <= got <= 2.0 * b.shape[0] * exact
    assert got < LIMIT / 2


def test_the_certificate_takes_most_cases() -> None:
    """It is the fast branch: every case below 1e8 is certified (the bound is at most 2 n cond), none above the
    limit."""
    for b in CASES:
        svd = np.linalg.cond(b)
        certified = condition_bound(b, LIMIT) != svd
        if svd < 1e8:
            assert certified, svd
        if svd >= LIMIT:
            assert not certified, svd


def test_decides_as_the_svd_across_the_limit() -> None:
    """Around the limit the certificate steps aside: the decision is np.linalg.cond's, and so is the value that a
    singular message quotes."""
    rng = np.random.default_rng(2)
    certified = 0
    for cond in np.geomspace(1e-3 * LIMIT, 1e3 * LIMIT, 400):
        b = with_condition(rng, 4, cond, 10.0 ** rng.uniform(-3.0, 3.0))
        svd = np.linalg.cond(b)
        got = condition_bound(b, LIMIT)
        assert (got < LIMIT) == (svd < LIMIT), cond
        if not got < LIMIT:
            assert got == svd
        if got != svd:
            certified += 1
            assert got < LIMIT / 2
    assert 50 < certified < 400  # both branches were taken


@pytest.mark.parametrize("b", [np.zeros((4, 4)), np.ones((4, 4)), np.diag([1.0, 1.0, 1.0, 0.0]),
                               np.array([[1.0, 2.0, 3.0, 4.0], [2.0, 4.0, 6.0, 8.0], [0.0, 1.0, 0.0, 1.0],
                                         [1.0, 0.0, 1.0, 0.0]]),
                               np.diag([1e300, 1.0, 1.0, 1e-300])],
                         ids=["zero", "ones", "rank3", "dependent-rows", "overflowing"])
def test_singular_matrices_get_the_svd_value(b: np.ndarray) -> None:
    svd = np.linalg.cond(b)
    got = condition_bound(b, LIMIT)
    assert not got < LIMIT
    assert got == svd or (math.isnan(got) and math.isnan(svd))


def test_compiled_code_runs_the_bound_and_python_the_svd() -> None:
    """Compiled, condition_number is condition_bound (f18_sil.core.kernels.REPLACED), bit for bit its Python run;
    in Python it is np.linalg.cond."""
    fast = jit(condition_bound)
    in_compiled_code = numba.njit(lambda b, limit: condition_number(b, limit))
    for b in matrices(3, 40):
        assert fast(b, LIMIT) == condition_bound(b, LIMIT) == in_compiled_code(b, LIMIT)
        assert condition_number(b, LIMIT) == np.linalg.cond(b)
