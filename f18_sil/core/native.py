"""The compiled engine without numba at run time: the laws' own functions (:mod:`f18_sil.core.kernels`), compiled
ahead of time by :mod:`f18_sil.core.aot` into one extension module, and loaded here by a process that never imports
numba (a node's start-up is then its interpreter, numpy and rclpy; docs/PERFORMANCE.md).

The module is built from the same functions, with the same options, as numba's just-in-time engine
(:mod:`f18_sil.core.compiled`), for the argument types the runs use; its results are the just-in-time engine's bit
for bit (tests/crosscheck/test_native.py). It lives in the user's cache (``~/.cache/f18-sil/native/<key>``), keyed
by the text of every compiled source, numba's, numpy's and Python's versions: an edit of a law makes it stale, and
every call then goes to the just-in-time engine until ``python -m f18_sil.core.aot`` (``make native``) builds it
again. ``F18_SIL_NATIVE=0`` turns it off (the just-in-time engine only).

An exported function trusts the types of its arguments (a float32 array where float64 was compiled reads garbage),
so each call goes through a guard generated from the argument types it was built for, which reproduces numba's own
typing (``numba.typeof``: dtype, dimensions, layout, writability; tuples element by element). A call the
guard does not accept goes to the just-in-time engine, which compiles for whatever it is given, as before.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import json
import os
import platform
import stat
import sys
from pathlib import Path
from typing import Any, Callable

import numpy as np

from f18_sil.core.kernels import source_files

MODULE_NAME = "_f18_native"
MANIFEST = "manifest.json"
FORMAT = 2
MAX_MODULE_BYTES = 256 << 20
MAX_MANIFEST_BYTES = 4 << 20
#: the scalar types as numba types them (numba.typeof), by the Python types that map to them
SCALARS = {"float64": (float, np.float64), "int64": (int, np.int64), "bool": (bool, np.bool_)}
INT64_MIN, INT64_END = -(1 << 63), 1 << 63


def enabled() -> bool:
    return os.environ.get("F18_SIL_NATIVE", "1") != "0"


def cache_root() -> Path:
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "f18-sil" / "native"


def _numba_version_text() -> bytes:
    """numba's version file, read without importing numba (b"" when numba is absent)."""
    spec = importlib.util.find_spec("numba")
    if spec is None or not spec.origin:
        return b""
    from f18_sim.core.files import read_capped

    try:
        return read_capped(Path(spec.origin).parent / "_version.py", "numba's version file", 1 << 20)
    except Exception:  # noqa: BLE001 - no readable version file: a key that no built module has
        return b"?"


def key() -> str:
    """The hash of everything the built module depends on: the compiled sources, the build's recipe
    (:mod:`f18_sil.core.aot`, :mod:`f18_sil.core.compiled`'s options), numba, numpy and Python; the manifest's
    layout is :data:`FORMAT`."""
    here = Path(__file__).parent
    h = hashlib.sha256(f"{FORMAT} {sys.implementation.cache_tag} {platform.machine()} {np.__version__}".encode())
    h.update(_numba_version_text())
    for path in [*source_files(), here / "aot.py", here / "compiled.py"]:
        h.update(path.read_bytes())
    return h.hexdigest()


def folder(k: str | None = None) -> Path:
    """Where the module built for the current sources is (or would be)."""
    return cache_root() / (k or key())[:16]


# --- guards: numba's typing of the arguments, for the types an entry was built for -------------------------------

def _scalar_types(name: str) -> tuple[type, ...]:
    if name not in SCALARS:
        raise ValueError(f"unknown scalar type {name!r}")
    return SCALARS[name]


def _class_of(path: str) -> type:
    module, _, qualname = path.partition(":")
    obj: Any = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    if not isinstance(obj, type):
        raise ValueError(f"{path} is not a class")
    return obj


class _Guard:
    """Generates the test of one argument list against one built signature, as one Python expression."""

    def __init__(self) -> None:
        self.consts: dict[str, Any] = {"_nd": np.ndarray, "_seen": {}, "_miss": object(), "_lo": INT64_MIN,
                                       "_hi": INT64_END}
        self._n = 0

    def _name(self, prefix: str, value: Any = None) -> str:
        self._n += 1
        name = f"_{prefix}{self._n}"
        if value is not None:
            self.consts[name] = value
        return name

    def expr(self, spec: list, v: str) -> str:
        kind = spec[0]
        if kind == "scalar":
            types = self._name("t", frozenset(_scalar_types(spec[1])))
            if spec[1] == "int64":
                return f"(type({v}) in {types} and _lo <= {v} < _hi)"
            return f"(type({v}) in {types})"
        if kind == "none":
            return f"({v} is None)"
        if kind == "array":
            _, dtype, ndim, layout, readonly = spec
            dt, f = self._name("d", np.dtype(dtype)), self._name("f")
            lay = {"C": f"{f}.c_contiguous", "F": f"(not {f}.c_contiguous and {f}.f_contiguous)",
                   "A": f"not ({f}.c_contiguous or {f}.f_contiguous)"}[layout]
            # numba types an array by dtype, dimensions, layout and writability, not by alignment (x86 loads
            # unaligned data alike): neither does this
            return (f"(type({v}) is _nd and {v}.ndim == {int(ndim)} and ({v}.dtype is {dt} or {v}.dtype == {dt}) "
                    f"and (({f} := {v}.flags) is not None) and {lay} and {f}.writeable is {not readonly})")
        if kind in ("tuple", "named"):
            items = spec[-1]
            cls = self._name("c", _class_of(spec[1])) if kind == "named" else "tuple"
            t = self._name("v")
            parts = [f"(type({t} := {v}) is {cls})", f"len({t}) == {len(items)}"]
            if len({json.dumps(s) for s in items}) == 1 and items and items[0][0] == "scalar" and len(items) > 4:
                types = self._name("t", frozenset(_scalar_types(items[0][1])))
                if items[0][1] == "int64":
                    parts.append(f"all(type(e) in {types} and _lo <= e < _hi for e in {t})")
                else:
                    parts.append(f"all(type(e) in {types} for e in {t})")
            else:
                parts += [self.expr(s, f"{t}[{i}]") for i, s in enumerate(items)]
            test = "(" + " and ".join(parts) + ")"
            # a tuple cannot change: once seen it is accepted by identity (its arrays are the steppers' own state,
            # made once per run; their type changes in place only by assigning an array's dtype or shape)
            return f"(_seen.get(id({v}), _miss) is {v} or _remember({v}, {test}))"
        raise ValueError(f"unknown argument type {kind!r}")


def _remember(seen: dict[int, Any], obj: Any, ok: bool) -> bool:
    if ok:
        if len(seen) > 512:
            seen.clear()
        seen[id(obj)] = obj  # held, so that its id cannot be reused by another object
    return ok


def _generate(name: str, params: list[str], cases: list[tuple[Any, list]], otherwise: Any, where: str) -> Any:
    """``def name(params)``: the first case whose argument types (specs) the arguments have is called (or returned,
    when it is not callable), else ``otherwise``."""
    g = _Guard()
    seen = g.consts["_seen"]
    g.consts["_remember"] = lambda obj, ok: _remember(seen, obj, ok)
    args = ", ".join(params)
    lines = [f"def {name}({args}):"]
    for i, (result, specs) in enumerate(cases):
        if len(specs) != len(params):
            raise ValueError(f"{len(specs)} argument types for {len(params)} parameters")
        g.consts[f"_s{i}"] = result
        test = " and ".join(g.expr(s, p) for s, p in zip(specs, params)) or "True"
        call = f"_s{i}({args})" if callable(result) else f"_s{i}"
        lines.append(f"    if {test}:\n        return {call}")
    g.consts["_otherwise"] = otherwise
    lines.append(f"    return _otherwise({args})" if callable(otherwise) else "    return _otherwise")
    namespace = dict(g.consts)
    exec(compile("\n".join(lines), where, "exec"), namespace)
    return namespace[name]


def guard(specs: list) -> Callable[..., bool]:
    """A test of an argument list against the argument types ``specs`` (as the manifest lists them): True when
    numba would type the arguments so."""
    return _generate("accepts", [f"a{i}" for i in range(len(specs))], [(True, specs)], False, "<native guard>")


def _jit_at_first_call(fn: Callable[..., Any]) -> Callable[..., Any]:
    """numba's compiled ``fn``, imported and compiled (or loaded from its cache) at the first call."""
    jitted: list[Callable[..., Any]] = []

    def compiled_at_first_call(*args: Any, **kwargs: Any) -> Any:
        if not jitted:
            from f18_sil.core.compiled import jit

            jitted.append(jit(fn))
        return jitted[0](*args, **kwargs)

    compiled_at_first_call.__wrapped__ = fn  # type: ignore[attr-defined]
    compiled_at_first_call.py_func = fn  # type: ignore[attr-defined]
    return compiled_at_first_call


def _wrapper(fn: Callable[..., Any], variants: list[tuple[Callable[..., Any], list]],
             params: list[str]) -> Callable[..., Any]:
    """``fn``'s callable: the first built variant whose guard accepts the arguments, else numba's compiled ``fn``."""
    wrapper = _generate(fn.__name__, params, variants, _jit_at_first_call(fn),
                        f"<native guard of {fn.__module__}.{fn.__qualname__}>")
    wrapper.__doc__, wrapper.__wrapped__ = fn.__doc__, fn
    wrapper.py_func = fn
    return wrapper


# --- loading -----------------------------------------------------------------------------------------------------

_STATE: dict[str, Any] = {}
#: where numba's runtime finds BLAS and LAPACK (numba.np.linalg): scipy's Cython modules, by their capsules
LINALG_MODULES = ("cython_blas", "cython_lapack")


def _preload_linalg() -> None:
    """Load scipy's BLAS and LAPACK capsule modules by themselves, before the module's first matrix product or
    solve asks for them by name: importing them the usual way imports all of scipy.linalg first (0.2-0.3 s of a
    node's start-up, against 0.03 s for the two extension modules). Anything unexpected leaves it to that import."""
    if "scipy.linalg" in sys.modules:
        return
    spec = importlib.util.find_spec("scipy")
    if spec is None or not spec.origin:
        return
    linalg = Path(spec.origin).parent / "linalg"
    for leaf in LINALG_MODULES:
        name = f"scipy.linalg.{leaf}"
        if name in sys.modules:
            continue
        for suffix in importlib.machinery.EXTENSION_SUFFIXES:
            path = linalg / (leaf + suffix)
            if path.is_file():
                break
        else:
            return
        try:
            mspec = importlib.util.spec_from_file_location(name, path)
            if mspec is None or mspec.loader is None:
                return
            module = importlib.util.module_from_spec(mspec)
            mspec.loader.exec_module(module)
        except Exception:  # noqa: BLE001 - the usual import then happens, when the module asks for it
            return
        sys.modules[name] = module


def _load() -> dict[str, Any]:
    """{"entries": {qualified name: [(function, specs, params)]}, "why": why not (or ""), "folder": path}."""
    k = key()
    where = folder(k)
    if not enabled():
        return {"entries": {}, "why": "off (F18_SIL_NATIVE=0)", "folder": where}
    manifest_path, module_path = where / MANIFEST, where / (MODULE_NAME + importlib.machinery.EXTENSION_SUFFIXES[0])
    try:
        for path, cap in ((manifest_path, MAX_MANIFEST_BYTES), (module_path, MAX_MODULE_BYTES)):
            st = os.lstat(path)
            if not stat.S_ISREG(st.st_mode) or st.st_size > cap:
                return {"entries": {}, "why": f"refused: {path} is not a regular file of at most {cap} bytes",
                        "folder": where}
        from f18_sim.core.files import read_text_capped

        manifest = json.loads(read_text_capped(manifest_path, "native manifest", MAX_MANIFEST_BYTES))
    except FileNotFoundError:
        return {"entries": {}, "why": "not built for these sources (python -m f18_sil.core.aot builds it)",
                "folder": where}
    except Exception as exc:  # noqa: BLE001 - any fault here only means: not used
        return {"entries": {}, "why": f"refused: {manifest_path}: {exc}", "folder": where}
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT or manifest.get("key") != k:
        return {"entries": {}, "why": f"refused: {manifest_path} is not this version's", "folder": where}
    try:  # the bytes the build checked (a truncated shared object crashes the loader instead of failing)
        from f18_sim.core.files import read_capped

        data = read_capped(module_path, "native module", MAX_MODULE_BYTES)
        if hashlib.sha256(data).hexdigest() != manifest.get("module_sha256"):
            return {"entries": {}, "why": f"refused: {module_path} is not the module the build made (its hash "
                    "differs)", "folder": where}
    except Exception as exc:  # noqa: BLE001
        return {"entries": {}, "why": f"refused: {module_path}: {exc}", "folder": where}
    try:
        spec = importlib.util.spec_from_file_location(MODULE_NAME, module_path)
        if spec is None or spec.loader is None:
            raise ImportError("no loader")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        _preload_linalg()
        entries = {name: [(getattr(module, v["symbol"]), v["spec"], v["params"]) for v in variants]
                   for name, variants in manifest["entries"].items()}
    except Exception as exc:  # noqa: BLE001 - a module that does not load is not used; the JIT engine runs
        return {"entries": {}, "why": f"refused: {module_path} does not load ({exc})", "folder": where}
    return {"entries": entries, "why": "", "folder": where, "module": module}


def state() -> dict[str, Any]:
    if not _STATE:
        _STATE.update(_load())
    return _STATE


def status() -> str:
    """One line: whether this process runs the ahead-of-time module, and where it is."""
    s = state()
    if s["why"]:
        return f"ahead-of-time module: {s['why']}; {s['folder']}"
    return f"ahead-of-time module: in use, {len(s['entries'])} entry points, {s['folder']}"


_WRAPPERS: dict[Callable[..., Any], Callable[..., Any] | None] = {}


def entry(fn: Callable[..., Any]) -> Callable[..., Any] | None:
    """The ahead-of-time compiled ``fn`` (guarded), or None when it was not built (or the module is not in use)."""
    if fn not in _WRAPPERS:
        variants = state()["entries"].get(f"{fn.__module__}.{fn.__qualname__}")
        wrapper = None
        if variants:
            try:
                wrapper = _wrapper(fn, [(f, specs) for f, specs, _ in variants], variants[0][2])
            except (ValueError, ImportError, AttributeError, SyntaxError):
                wrapper = None  # a manifest this loader cannot read: the JIT engine
        _WRAPPERS[fn] = wrapper
    return _WRAPPERS[fn]


def fast(fn: Callable[..., Any]) -> Callable[..., Any]:
    """The compiled ``fn``: ahead of time when built for these sources, else numba's, imported and compiled (or
    loaded from its cache) at the first call, so that a stepper whose function is never called costs nothing."""
    native = entry(fn)
    return native if native is not None else _jit_at_first_call(fn)
