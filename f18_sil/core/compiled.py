"""The just-in-time compiled engine: the laws' own functions, compiled with numba as they are. No arithmetic lives
here.

Each model and controller package writes its step functions once, as plain functions of arrays, tuples and named
tuples (:data:`f18_sil.core.kernels.SOURCES` lists them). This module registers them with numba, so that a compiled
function calling another one compiles the callee too, and :func:`jit` returns the compiled form of an entry point
(the whole loop :func:`f18_sil.core.loop.run_loop`, or a node's step function). The readable engine calls the same
functions uncompiled; an edit of a law changes both. The one exception, :data:`f18_sil.core.kernels.REPLACED`, is
a numerical test (is B_s singular?) that compiled code answers by another route, the same answer, faster there;
and the fused multiply-add (:data:`f18_sil.core.kernels.INTRINSICS`) is the processor's instruction in compiled
code, the exact operation in Python.
The same functions compiled ahead of time with these options (:mod:`f18_sil.core.aot`) run without numba's import
(:mod:`f18_sil.core.native`, which falls back to this module).

The compiled code is cached on disk (numba ``cache=True``) in a directory keyed by a hash of every source file
listed there: numba itself checks only the time stamp of the file the entry point is defined in, and the laws it
inlines live in other files. Set ``NUMBA_CACHE_DIR`` to put the cache elsewhere.

The entry points compile with numba's ``error_model="numpy"``: a division by zero gives inf or nan, as numpy's does
(and the envelope check ends the run on it), instead of a check and a Python exception at every division; the
arithmetic is the same, so the results are bit for bit those of the Python error model, and faster
(docs/PERFORMANCE.md).
"""

from __future__ import annotations

import hashlib
import os
import warnings
from pathlib import Path
from typing import Any, Callable

import numba
from llvmlite import ir
from numba.core import types
from numba.core.errors import NumbaIRAssumptionWarning
from numba.extending import intrinsic, overload, register_jitable

from f18_sil.core.kernels import INLINED, INTRINSICS, REPLACED, SOURCES, source_files


def guard_inliner() -> None:
    """Make numba's warning that its IR inliner lost a name of one of the functions of INLINED an error: a name
    such a function assigns on two paths (an if, a conditional expression) can be lost, and the code compiled then
    computes other numbers (numba issue 7802; tests/unit/test_fused.py also checks their sources)."""
    warnings.filterwarnings("error", message=r"variable '(%s)_v\d+_" % "|".join(INLINED),
                            category=NumbaIRAssumptionWarning)


guard_inliner()


@intrinsic
def _llvm_fma(typingctx, a, b, c):  # type: ignore[no-untyped-def]
    """a*b + c rounded once: LLVM's fma, the processor's instruction where it has one, else libm's fma."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return builder.call(builder.module.declare_intrinsic("llvm.fma", [ir.DoubleType()] * 3), args)

    return sig, codegen


_MACHINE = {"fma": lambda a, b, c: _llvm_fma(a, b, c)}

for _mod, _names in SOURCES:
    for _name in _names:
        register_jitable(inline="always" if _name in INLINED else "never")(getattr(_mod, _name))
for _mod, _name, _by in REPLACED:  # compiled as register_jitable compiles a function, the replacement in its place
    overload(getattr(_mod, _name), jit_options={"inline": "never"}, strict=False)(
        lambda *args, _impl=getattr(_mod, _by): _impl)
for _mod, _name in INTRINSICS:
    overload(getattr(_mod, _name), strict=False)(lambda *args, _impl=_MACHINE[_name]: _impl)


def _cache_dir() -> str:
    """A cache directory per version of the compiled sources and of numba."""
    h = hashlib.sha256(numba.__version__.encode())
    for path in source_files():
        h.update(path.read_bytes())
    h.update(Path(__file__).read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return str(base / "f18-sil" / "numba" / h.hexdigest()[:16])


_compiled: dict[Callable[..., Any], Callable[..., Any]] = {}
JIT_OPTIONS = {"cache": True, "error_model": "numpy"}


def jit(fn: Callable[..., Any]) -> Callable[..., Any]:
    """The compiled form of the plain function ``fn`` (one of :data:`SOURCES`), made once per process; numba
    compiles it on its first call, or loads it from the cache."""
    if fn not in _compiled:
        if os.environ.get("NUMBA_CACHE_DIR"):
            _compiled[fn] = numba.njit(**JIT_OPTIONS)(fn)
        else:
            saved = numba.config.CACHE_DIR
            numba.config.CACHE_DIR = _cache_dir()
            try:
                _compiled[fn] = numba.njit(**JIT_OPTIONS)(fn)
            finally:
                numba.config.CACHE_DIR = saved
    return _compiled[fn]

