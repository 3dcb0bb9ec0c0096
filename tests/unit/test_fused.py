"""f18_sim.core.fused.fma, the exact fused multiply-add of Python, against glibc's fma (a C library's, rounded by
other code) and against the compiled engine's (the processor's instruction); the Eq. (31) product that uses it,
f18_inner_ctrl.core.inner.matvec3, against exact rational arithmetic and against numpy's BLAS product, which the
results were first computed with; and the guard against numba's inliner losing a name."""

from __future__ import annotations

import ctypes
import ctypes.util
import itertools
import math
import warnings
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from f18_inner_ctrl.core.inner import matvec3
from f18_sim.core.fused import fma

SPECIAL = [0.0, -0.0, 1.0, -1.0, 3.0, 1.0 / 3.0, 1.0 + 2.0**-52, 5e-324, -5e-324, 3 * 5e-324, 2.2250738585072014e-308,
           -2.2250738585072014e-308, 1e-160, -1e-160, 1e160, 1.7976931348623157e308, -1.7976931348623157e308, math.inf,
           -math.inf, math.nan]


def bits(v: float) -> bytes:
    return np.float64(v).tobytes() if not math.isnan(v) else b"nan"  # every nan alike, -0.0 apart from 0.0


def triples(n: int, seed: int) -> list[tuple[float, float, float]]:
    """Random operands of every magnitude, products that cancel against c, and results near the subnormal and the
    overflow thresholds."""
    rng = np.random.default_rng(seed)
    out = [tuple(float(v) for v in rng.standard_normal(3) * 10.0 ** rng.integers(-310, 308, 3)) for _ in range(n)]
    for _ in range(n):
        a, b = (float(v) for v in rng.standard_normal(2))
        out.append((a, b, -(a * b) * (1.0 + int(rng.integers(-4, 5)) * 2.0**-52)))
        a, b = (float(v) for v in rng.standard_normal(2) * 2.0 ** rng.integers(-560, -500, 2))
        out.append((a, b, float(rng.standard_normal()) * 2.0**-1060))
        a, b = (float(v) for v in rng.standard_normal(2) * 2.0**511.9)
        out.append((a, b, float(rng.standard_normal()) * 1e308))
    return out + list(itertools.product(SPECIAL, repeat=3))


def test_fma_rounds_once_as_the_c_library_does() -> None:
    name = ctypes.util.find_library("m")
    if not name:
        pytest.skip("no C math library to compare with")
    libm = ctypes.CDLL(name)
    libm.fma.restype, libm.fma.argtypes = ctypes.c_double, [ctypes.c_double] * 3
    cases = triples(20000, 1)
    wrong = [(a, b, c) for a, b, c in cases if bits(fma(a, b, c)) != bits(libm.fma(a, b, c))]
    assert not wrong, f"{len(wrong)} of {len(cases)} differ, e.g. {wrong[:3]}"
    # and it is not the product rounded first: that differs on most of the cancelling ones
    assert sum(bits(fma(a, b, c)) != bits(a * b + c) for a, b, c in cases) > 10000


def test_the_compiled_fma_is_the_python_one() -> None:
    import numba

    import f18_sil.core.compiled  # noqa: F401 - replaces fma in compiled code

    @numba.njit
    def all_fma(a, b, c, out):  # type: ignore[no-untyped-def]
        for i in range(a.shape[0]):
            out[i] = fma(a[i], b[i], c[i])

    cases = np.array(triples(5000, 2))
    with np.errstate(all="ignore"):
        got = np.empty(len(cases))
        all_fma(cases[:, 0], cases[:, 1], cases[:, 2], got)
    want = [fma(a, b, c) for a, b, c in cases.tolist()]
    assert [bits(v) for v in got] == [bits(v) for v in want]


def fma_rational(a: float, b: float, c: float) -> float:
    """a*b + c rounded once, in Fraction arithmetic (another route than fused.fma's integer ratios); an exact zero
    takes the sign that a*b + c gives it."""
    q = Fraction(a) * Fraction(b) + Fraction(c)
    return float(q) if q != 0 else a * b + c


def exact_row(b: np.ndarray, s: float, v: np.ndarray) -> float:
    """0 + round(b2 v2 + round(b0 v0 + round(b1 v1))), b = round(s B[i]), in rational arithmetic."""
    b0, b1, b2 = (float(b[j] * s) for j in range(3))
    v0, v1, v2 = (float(x) for x in v)
    return 0.0 + fma_rational(b2, v2, fma_rational(b0, v0, b1 * v1))


def cases_3x3(n: int, seed: int) -> list[tuple[np.ndarray, float, np.ndarray]]:
    """The inner law's own B0^-1 (a zero in every row) perturbed, full random matrices, sparse ones with signed
    zeros; vectors with zeros of both signs."""
    rng = np.random.default_rng(seed)
    B_law = np.array([[0.05133343, 0.0, 0.06509568], [0.00880655, -0.0, -0.67971365], [-0.0, -0.16422304, -0.0]])
    out = []
    for k in range(n):
        if k % 3 == 0:
            B = B_law * (1.0 + 0.1 * rng.standard_normal((3, 3)))
        elif k % 3 == 1:
            B = rng.standard_normal((3, 3)) * 10.0 ** rng.integers(-5, 5, (3, 3))
        else:
            B = rng.standard_normal((3, 3))
            B[rng.random((3, 3)) < 0.4] = 0.0
            B[rng.random((3, 3)) < 0.2] *= -0.0
        v = rng.standard_normal(3) * 10.0 ** rng.integers(-6, 3, 3)
        if k % 5 == 0:
            v[rng.integers(0, 3)] = 0.0
        if k % 7 == 0:
            v[rng.integers(0, 3)] = -0.0
        out.append((B, float((1.0 + 0.3 * rng.standard_normal()) ** 2), v))
    return out


def test_matvec3_is_its_rational_formula() -> None:
    out = np.empty(3)
    for B, s, v in cases_3x3(3000, 3):
        matvec3(B, s, v, out)
        assert [bits(x) for x in out] == [bits(exact_row(B[i], s, v)) for i in range(3)]


def _has_fma() -> bool:
    try:
        return " fma " in f" {Path('/proc/cpuinfo').read_text()} ".replace("\n", " ")
    except OSError:
        return False


@pytest.mark.skipif(not _has_fma() or not np.__config__.CONFIG["Build Dependencies"]["blas"]["name"].startswith(
    "scipy-openblas"), reason="numpy's BLAS is OpenBLAS with FMA kernels only on x86-64 processors with FMA")
def test_matvec3_is_what_numpys_blas_computed() -> None:
    """On the machines the results were computed on, (s B) @ v is matvec3 to the bit: the law's numbers did not
    change when it stopped calling BLAS (tests/crosscheck/test_golden.py holds the runs')."""
    out = np.empty(3)
    for B, s, v in cases_3x3(30000, 4):
        matvec3(B, s, v, out)
        assert out.tobytes() == ((B * s) @ v).tobytes()


def delay_line(a: float, b: float) -> float:
    """Named as one of kernels.INLINED (numba names an inlined function's variables after it), with a name of
    two paths."""
    v = a if b > 0.0 else -a
    return v * 2.0


def test_an_inlined_function_that_loses_a_name_does_not_compile() -> None:
    """numba's inliner can lose a name assigned on two paths of a function it inlines, and the code then computes
    other numbers (it did, in gust_rhs): for the functions of kernels.INLINED, compiled.guard_inliner makes its
    warning an error."""
    import numba
    from numba.core.errors import NumbaIRAssumptionWarning
    from numba.extending import register_jitable

    from f18_sil.core.compiled import guard_inliner

    register_jitable(inline="always")(delay_line)

    @numba.njit(cache=False)
    def three(a, b):  # type: ignore[no-untyped-def]
        return delay_line(a, b) + 10.0 * delay_line(a, b + 1.0) + 100.0 * delay_line(a, b + 2.0)

    with warnings.catch_warnings():
        guard_inliner()
        with pytest.raises(NumbaIRAssumptionWarning, match="is not in scope"):
            three(1.0, -1.5)


def test_the_inlined_functions_assign_each_name_once() -> None:
    """The functions numba's inliner inlines (kernels.INLINED) assign each of their names on one path only: no name
    assigned twice, no conditional expression, no and/or whose value is kept (each makes a name of two paths)."""
    import ast
    import inspect
    import textwrap

    from f18_sil.core.kernels import INLINED, SOURCES

    fns = {name: getattr(mod, name) for mod, names in SOURCES for name in names if name in INLINED}
    assert set(fns) == set(INLINED)
    for name, fn in fns.items():
        tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
        tests = {id(n.test) for n in ast.walk(tree) if isinstance(n, (ast.If, ast.While))}
        assigned: dict[str, int] = {}
        for node in ast.walk(tree):
            targets = []
            if isinstance(node, ast.Assign):
                targets = node.targets
            elif isinstance(node, (ast.AugAssign, ast.AnnAssign, ast.For, ast.NamedExpr)):
                targets = [node.target]
                if isinstance(node, ast.AugAssign) and isinstance(node.target, ast.Name):
                    assigned[node.target.id] = assigned.get(node.target.id, 0) + 1  # x op= y: a second one
            while targets:  # names bound (x, or x and y of x, y = ...), not the arrays an item goes into
                t = targets.pop()
                if isinstance(t, ast.Name):
                    assigned[t.id] = assigned.get(t.id, 0) + 1
                elif isinstance(t, (ast.Tuple, ast.List)):
                    targets.extend(t.elts)
                elif isinstance(t, ast.Starred):
                    targets.append(t.value)
            assert not isinstance(node, ast.IfExp), f"{name}: a conditional expression, line {node.lineno}"
            if isinstance(node, ast.BoolOp):
                assert id(node) in tests, f"{name}: an and/or used as a value, line {node.lineno}"
        twice = sorted(n for n, k in assigned.items() if k > 1)
        assert not twice, f"{name} assigns {twice} more than once"
