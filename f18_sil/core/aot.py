"""Builds the ahead-of-time module that :mod:`f18_sil.core.native` loads: every entry point of the compiled engine
(the plain functions of :mod:`f18_sil.core.kernels`), compiled by numba's ahead-of-time compiler (``numba.pycc``)
with the options of the just-in-time engine (:data:`f18_sil.core.compiled.JIT_OPTIONS`: numpy's error model), for
the argument types the runs give them, into one extension module that needs numpy but not numba.

The argument types are those numba's just-in-time engine compiles when every preset runs (each node's stepper, the
multirate loop, the continuous loop); a call of other types goes to the just-in-time engine, as before. The build
takes about a minute (numba compiles everything again, and a C compiler builds numba's runtime into the module); the
module goes to ``~/.cache/f18-sil/native/<key>`` once it is complete (a temporary folder renamed), and is used by the
next process.

Usage: python -m f18_sil.core.aot [--check]   (``make native``; --check: only say whether it is up to date, exit 1
if not)
"""

from __future__ import annotations

import argparse
import errno
import hashlib
import inspect
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

#: numba's error model in the module's entry points: the same as the just-in-time engine's
PROBE = "probe_divide"


def probe_divide(a: float, b: float) -> float:
    """Compiled into the module to show its error model: numpy's gives inf for 1/0 (the Python model raises)."""
    return a / b


def _type_spec(t: Any) -> list:
    """The JSON description of a numba type that :class:`f18_sil.core.native._Guard` tests arguments against."""
    from numba.core import types

    if isinstance(t, types.Boolean):
        return ["scalar", "bool"]
    if isinstance(t, types.Integer) and t.bitwidth == 64 and t.signed:
        return ["scalar", "int64"]
    if isinstance(t, types.Float) and t.bitwidth == 64:
        return ["scalar", "float64"]
    if isinstance(t, types.NoneType):
        return ["none"]
    if isinstance(t, types.Array) and not isinstance(t, types.NestedArray):
        import numpy as np

        # not its alignment: numba.typeof does not type by it, and neither does the guard
        return ["array", np.dtype(str(t.dtype)).str, t.ndim, t.layout, not t.mutable]
    if isinstance(t, (types.NamedTuple, types.NamedUniTuple)):
        cls = t.instance_class
        return ["named", f"{cls.__module__}:{cls.__qualname__}", [_type_spec(e) for e in t.types]]
    if isinstance(t, (types.Tuple, types.UniTuple)):
        return ["tuple", [_type_spec(e) for e in t.types]]
    raise TypeError(f"no ahead-of-time guard for the type {t}")


def _returns_without_numba(t: Any) -> bool:
    """Whether the module can hand this return type to Python without numba (a named tuple needs numba's
    unpickler for its class)."""
    from numba.core import types

    if isinstance(t, (types.NamedTuple, types.NamedUniTuple)):
        return False
    if isinstance(t, (types.Tuple, types.UniTuple)):
        return all(_returns_without_numba(e) for e in t.types)
    return isinstance(t, (types.Boolean, types.Integer, types.Float, types.NoneType, types.Array))


def collect_signatures() -> dict[Any, list[Any]]:
    """{plain function: [numba signature, ...]}: what the just-in-time engine compiles when every preset runs
    through each node's stepper, the multirate loop and, where defined, the continuous loop."""
    os.environ["F18_SIL_NATIVE"] = "0"  # this process compiles with numba: nothing of an older module is used
    import numpy as np

    from f18_sil.core import compiled
    from f18_sil.core import scenario as sc
    from f18_sil.core.closed_loop import check_continuous, plant_stepper, sensor_model, simulate, warm_up
    from f18_sil.core.errors import F18SilError
    from f18_sil.core.metrics import metrics_of_run

    for name in sc.PRESETS:
        cfg = sc.load(name, ["duration_s=0.1"]).config
        warm_up(cfg)
        metrics_of_run(simulate(cfg, "multirate", "fast"))
        plant_stepper(cfg, "fast").advance(np.zeros(3), 0.0)
        sensors = sensor_model(cfg, "fast")  # the controller nodes' own measurements
        sensors.state(0, plant_stepper(cfg, "reference").x)
        sensors.accel(0, np.zeros(3))
        try:
            check_continuous(cfg)
        except F18SilError:
            continue
        simulate(sc.load(name, ["duration_s=0.1"], "continuous").config, "continuous", "fast")
    out: dict[Any, list[Any]] = {}
    for fn, disp in compiled._compiled.items():
        out[fn] = [disp.overloads[s].signature for s in disp.signatures]
    return out


def build(where: Path, log: Any = print) -> Path:
    """Compile the module into a temporary folder beside ``where``, check it in a fresh process, and rename the
    folder to ``where``. Returns ``where``."""
    from f18_sil.core import native

    signatures = collect_signatures()
    from numba.core import types
    import numba.pycc.compiler as pycc_compiler

    from f18_sil.core.compiled import JIT_OPTIONS, guard_inliner

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numba.pycc announces its deprecation (numba 0.68)
        from numba.pycc import CC

    entries: dict[str, list[dict[str, Any]]] = {}
    cc = CC(native.MODULE_NAME)
    cc.target_cpu = ""  # generic x86-64 (or the machine's architecture): the module runs on any host of a cluster
    cc.verbose = False
    n = 0
    for fn, sigs in signatures.items():
        name = f"{fn.__module__}.{fn.__qualname__}"
        for sig in sigs:
            try:
                spec = [_type_spec(t) for t in sig.args]
            except TypeError as exc:
                log(f"  {name}: left to the just-in-time engine ({exc})")
                continue
            if not _returns_without_numba(sig.return_type):
                log(f"  {name}: left to the just-in-time engine (it returns {sig.return_type})")
                continue
            symbol = f"e{n}"
            n += 1
            cc.export(symbol, sig)(fn)
            entries.setdefault(name, []).append({"symbol": symbol, "spec": spec,
                                                 "params": list(inspect.signature(fn).parameters)})
    cc.export(PROBE, types.float64(types.float64, types.float64))(probe_divide)

    class _Flags(pycc_compiler.Flags):  # the just-in-time engine's error model (pycc has no option for it)
        def __init__(self, *a: Any, **k: Any) -> None:
            super().__init__(*a, **k)
            self.error_model = JIT_OPTIONS["error_model"]

    where.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{where.name}-", dir=where.parent))
    try:
        cc.output_dir = str(tmp)
        saved = pycc_compiler.Flags
        pycc_compiler.Flags = _Flags
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                guard_inliner()  # but not that one
                cc.compile()
        finally:
            pycc_compiler.Flags = saved
        module_file = tmp / cc.output_file
        _check_in_fresh_process(module_file)
        manifest = {"format": native.FORMAT, "key": native.key(), "module": cc.output_file,
                    "module_sha256": hashlib.sha256(module_file.read_bytes()).hexdigest(), "entries": entries}
        (tmp / native.MANIFEST).write_text(json.dumps(manifest, indent=1))
        try:
            os.rename(tmp, where)
        except OSError as exc:
            if exc.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                raise
            log(f"  {where} was built meanwhile by another process: that one is kept")
            shutil.rmtree(tmp)  # ours, made above
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)  # ours, made above
        raise
    return where


CHECK = """
import importlib.util, math, sys
spec = importlib.util.spec_from_file_location({name!r}, {path!r})
m = importlib.util.module_from_spec(spec)
spec.loader.exec_module(m)
assert "numba" not in sys.modules, "the module imported numba"
r = m.{probe}(1.0, 0.0)
assert r == math.inf, f"1/0 gave {{r}}: not numpy's error model"
"""


def _check_in_fresh_process(module_file: Path) -> None:
    """The module loads in a process without numba and divides by zero as numpy does."""
    from f18_sil.core import native

    code = CHECK.format(name=native.MODULE_NAME, path=str(module_file), probe=PROBE)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    if r.returncode:
        raise RuntimeError(f"the built module fails its check: {r.stderr.strip().splitlines()[-1:]}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m f18_sil.core.aot", description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="only say whether the module is up to date (exit 1 if not)")
    args = ap.parse_args(argv)
    from f18_sil.core import native

    where = native.folder()
    current = native.enabled() and not native.state()["why"]
    if args.check:
        print(native.status())
        return 0 if current else 1
    if current:
        print(f"the ahead-of-time module is up to date: {where}")
        return 0
    if not native.enabled():
        print("python -m f18_sil.core.aot: F18_SIL_NATIVE=0 turns the module off; nothing built")
        return 0
    if shutil.which(os.environ.get("CC", "cc")) is None:
        print(f"python -m f18_sil.core.aot: no C compiler ({os.environ.get('CC', 'cc')}) to build numba's runtime "
              "into the module; the just-in-time engine runs instead", file=sys.stderr)
        return 3
    t0 = time.perf_counter()
    try:
        build(where)
    except OSError as exc:
        print(f"python -m f18_sil.core.aot: cannot write {where.parent} ({exc.strerror or exc}); the just-in-time "
              "engine runs instead", file=sys.stderr)
        return 3
    print(f"built the ahead-of-time module in {time.perf_counter() - t0:.0f} s: {where}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
