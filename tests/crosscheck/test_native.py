"""The ahead-of-time module (f18_sil.core.native, built by f18_sil.core.aot) against numba's just-in-time engine:
every exported function computes the same bits as the just-in-time compile of the same plain function, on the
arguments the graph's steppers, the two loops and the metrics give it in every preset; its guard accepts exactly the
arguments numba types as the signature it was built for; a process that runs it never imports numba; and a module
that is stale, broken or not a regular file is not used.

The module is built for the checkout's sources first (``make native`` has done it when the suite runs through
``make test``; otherwise the first test here builds it, about a minute)."""

from __future__ import annotations

import collections
import copy
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from f18_refgen.core.reference import N_ROW_COLUMNS as N_REF_COLUMNS
from f18_sil.core import closed_loop as cl
from f18_sil.core import native
from f18_sil.core import scenario as sc
from f18_sil.core.errors import F18SilError
from f18_sil.core.metrics import metrics_of_run
from f18_sim.core.stepper import N_ROW_COLUMNS

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def module_entries():
    if not native.enabled():
        pytest.skip("F18_SIL_NATIVE=0: the ahead-of-time module is off in this run")
    if native.state()["why"] and shutil.which(os.environ.get("CC", "cc")) is None:
        pytest.skip("no C compiler here: the ahead-of-time module cannot be built (numba's engine runs)")
    if native.state()["why"]:
        r = subprocess.run([sys.executable, "-m", "f18_sil.core.aot"], cwd=ROOT, capture_output=True, text=True,
                           timeout=900)
        assert r.returncode == 0, r.stderr
        native._STATE.clear()
        native._WRAPPERS.clear()
    assert not native.state()["why"], native.status()
    return native.state()["entries"]


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape and \
            np.array_equal(a, b, equal_nan=True)
    if isinstance(a, tuple):
        return isinstance(b, tuple) and type(a) is type(b) and len(a) == len(b) and all(map(_same, a, b))
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return type(a) is type(b) and a == b


def _twin_engine(entries, calls):
    """jit_of's stand-in: each call runs the module's function (its guard must accept the arguments) and numba's
    just-in-time compile of the same function on a deep copy, and asserts that results and arguments agree."""
    from f18_sil.core.compiled import jit

    def twin(fn):
        name = f"{fn.__module__}.{fn.__qualname__}"
        assert name in entries, f"{name} is not in the ahead-of-time module"
        jitted = jit(fn)

        def both(*args):
            for symbol, specs, _ in entries[name]:
                if native.guard(specs)(*args):
                    break
            else:
                raise AssertionError(f"the module's guard refuses the arguments of {name}")
            copies = copy.deepcopy(args)
            got, want = symbol(*args), jitted(*copies)
            assert _same(got, want), f"{name} returned {got!r}, numba's compile {want!r}"
            for i, (a, b) in enumerate(zip(args, copies)):
                assert _same(a, b), f"{name}: argument {i} differs after the call"
            calls[name] += 1
            return got
        return both

    return lambda engine: twin


def _drive_nodes(cfg) -> None:
    """The four nodes' steppers in the graph's order on the plant grid, for the whole run."""
    plant, ref, outer, inner = (cl.role_stepper(cfg, role, "fast", warm=True)
                                for role in ("plant", "reference", "outer", "inner"))
    sensors = cl.sensor_model(cfg, "fast")
    s, env = cl.schedule_of(cfg), cl.envelope_constants(cfg)
    plant.first_row(env, -1, np.empty(N_ROW_COLUMNS))
    refs = ref.next_rows(s.n_steps + 1)
    assert refs.shape[1] == N_REF_COLUMNS
    delta, thrust_rate = np.zeros(3), 0.0
    block = np.empty((s.n_inner, N_ROW_COLUMNS))
    for k in range(0, s.n_steps, s.n_inner):
        x = sensors.state(k, plant.x)
        if k % s.n_outer == 0:
            out = outer.update(x, refs[k, 2:14].reshape(4, 3), sensors.accel(k, plant.accel_at(plant.x, delta)))
            thrust_rate = float(out.u_c[0])
            inner.on_outer(out.u_c[1:], k * s.dt_s)
        delta = inner.update(x, k * s.dt_s)
        done, status, _ = plant.step_rows(delta, thrust_rate, env, -1, block, 0, s.n_inner)
        assert status == 0, f"the driven loop left the envelope at step {k + done}"
        plant.true_accel_ned(plant.x, delta, plant.k)
    plant.advance(delta, thrust_rate)


@pytest.mark.parametrize("preset", sc.PRESETS)
def test_every_exported_function_computes_the_bits_numba_compiles(preset, module_entries, monkeypatch):
    calls: collections.Counter = collections.Counter()
    monkeypatch.setattr(cl, "jit_of", _twin_engine(module_entries, calls))
    monkeypatch.setattr(native, "fast", _twin_engine(module_entries, calls)("fast"))  # the metrics' reductions
    overrides = ["duration_s=1.5", "maneuver.t_start_s=0.5"]  # into the maneuver within the run
    cfg = sc.load(preset, overrides).config
    _drive_nodes(cfg)
    res = cl.simulate(cfg, "multirate", "fast")
    assert not res.diverged
    metrics_of_run(res)
    try:
        cl.check_continuous(cfg)
    except F18SilError:  # a setting the continuous mode does not define
        pass
    else:
        assert not cl.simulate(sc.load(preset, overrides, "continuous").config, "continuous", "fast").diverged
    expected = {"f18_sil.core.loop.run_loop", "f18_sil.core.loop.reference_series", "f18_sim.core.stepper.plant_rows",
                "f18_sim.core.stepper.rk4_plant", "f18_outer_ctrl.core.smc.outer_update",
                "f18_inner_ctrl.core.inner.inner_update", "f18_inner_ctrl.core.inner.on_outer_sample",
                "f18_refgen.core.reference.reference_rows"}
    assert expected <= set(calls), f"not exercised: {sorted(expected - set(calls))}"
    if cfg.sensors.on:
        assert {"f18_sim.core.sensors.measure_state", "f18_sim.core.sensors.measure_accel"} <= set(calls)


def test_the_presets_exercise_every_function_of_the_module(module_entries, monkeypatch):
    """Taken over all presets, the comparison above reaches every exported function."""
    calls: collections.Counter = collections.Counter()
    monkeypatch.setattr(cl, "jit_of", _twin_engine(module_entries, calls))
    monkeypatch.setattr(native, "fast", _twin_engine(module_entries, calls)("fast"))
    for preset in sc.PRESETS:
        cfg = sc.load(preset, ["duration_s=0.2"]).config
        _drive_nodes(cfg)
        metrics_of_run(cl.simulate(cfg, "multirate", "fast"))
    cl.simulate(sc.load("paper-fc1-turn", ["duration_s=0.2"], "continuous").config, "continuous", "fast")
    assert set(module_entries) == set(calls)


class Pair(NamedTuple):
    a: float
    b: np.ndarray


def _values():
    base = np.zeros(6)
    unaligned = np.frombuffer(bytearray(8 * 6 + 1), dtype=np.float64, count=6, offset=1)
    readonly = np.zeros(6)
    readonly.setflags(write=False)
    return [1.0, np.float64(1.0), np.float32(1.0), 1, np.int64(1), np.int32(1), 2 ** 63, -2 ** 63, True, np.bool_(True),
            None, base, base.astype(np.float32), base.astype(np.int64), base[::2], base.reshape(2, 3),
            np.asfortranarray(base.reshape(2, 3)), base.reshape(2, 3)[:, ::2], readonly, unaligned,
            np.zeros(3, dtype=bool), np.float64(2.0) * np.ones((1, 1)), (1.0, 2.0), (1.0, 2), (1.0,) * 54,
            (1.0,) * 53 + (1,), (base, 1.0), Pair(1.0, base), Pair(1, base), Pair(1.0, base[::2]), (1.0, (2.0, True))]


def test_the_guard_accepts_exactly_what_numba_types_as_the_built_signature():
    """For every pair of example values, the guard made from numba's type of the first accepts the second if and
    only if numba.typeof gives the second the same type (dtype, dimensions, layout, writability, not
    alignment; tuples element by element, named tuples by class)."""
    import numba

    from f18_sil.core.aot import _type_spec

    values = _values()
    checked = 0
    for built in values:
        t = numba.typeof(built)
        try:
            accepts = native.guard([_type_spec(t)])
        except TypeError:  # a type the build never exports (float32, int32, uint64): no guard is made for it
            continue
        for v in values:
            want = numba.typeof(v) == t
            assert accepts(v) == want, f"built for {t}, given {numba.typeof(v)}: guard says {not want}"
            assert accepts(v) == want  # a second time: what the identity cache remembers
            checked += 1
    assert checked >= 20 * len(values)


def test_a_call_the_guard_refuses_goes_to_numba_and_gives_its_result(module_entries):
    from f18_inner_ctrl.core.inner import inner_update
    from f18_sil.core.compiled import jit

    cfg = sc.load("paper-fc1-turn", ["duration_s=1"]).config
    st_native, st_jit = cl.inner_stepper(cfg, "fast"), cl.inner_stepper(cfg, "fast")
    x = np.asfortranarray(np.stack([cl.plant_stepper(cfg, "reference").x] * 2))[0]  # a strided view: layout 'A'
    assert not x.flags.c_contiguous
    guarded = native.entry(inner_update)
    guarded(st_native.S, st_native.K, st_native.c_nominal, x, 0.01)
    jit(inner_update)(st_jit.S, st_jit.K, st_jit.c_nominal, np.ascontiguousarray(x), 0.01)
    assert _same(st_native.S, st_jit.S)
    assert len(jit(inner_update).signatures) >= 1


def test_the_module_divides_by_zero_as_numpy_does(module_entries):
    """The just-in-time engine's error model (numpy's: inf, no exception), which numba.pycc does not set itself."""
    assert native.state()["module"].probe_divide(1.0, 0.0) == math.inf


FRESH = """
import sys
from f18_sil.core import closed_loop as cl, native, scenario as sc
for preset in ("paper-fc1-turn", "realistic-fc1-turn"):
    cfg = sc.load(preset, ["duration_s=0.5"]).config
    cl.warm_up(cfg)
    for role in cl.STEPPERS:
        cl.role_stepper(cfg, role, "fast")
    assert not cl.simulate(cfg).diverged
    print(sorted(m for m in ("numba", "llvmlite", "scipy.linalg") if m in sys.modules))
print(native.status())
"""


def test_a_process_that_runs_the_module_never_imports_numba(module_entries):
    """Nor scipy.linalg for the module's matrix products and solves (its BLAS and LAPACK are loaded alone); a
    realistic preset's turbulence filter design imports scipy.linalg itself."""
    r = subprocess.run([sys.executable, "-c", FRESH], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    paper, realistic, status = r.stdout.strip().splitlines()[-3:]
    assert status.startswith("ahead-of-time module: in use"), status
    assert paper == "[]", f"the paper preset imported {paper}"
    assert realistic == "['scipy.linalg']", f"the realistic preset imported {realistic}"


STATUS = "from f18_sil.core import native; print(native.status())"


@pytest.mark.parametrize("damage", ["truncated", "symlink", "other key", "oversized", "missing", "no symbol"])
def test_a_stale_or_damaged_module_is_not_used(damage, module_entries, tmp_path):
    """A copy of the built folder in a cache of the test's own, damaged; a fresh process says why it is not used
    (and runs the just-in-time engine, which is not started here)."""
    src = native.folder()
    cache = tmp_path / "cache"
    dst = cache / "f18-sil" / "native" / src.name
    shutil.copytree(src, dst)
    so = next(dst.glob(native.MODULE_NAME + ".*"))
    if damage == "truncated":
        so.write_bytes(so.read_bytes()[:4096])
    elif damage == "symlink":
        real = tmp_path / "real.so"
        so.rename(real)
        so.symlink_to(real)
    elif damage == "other key":
        manifest = json.loads((dst / native.MANIFEST).read_text())
        manifest["key"] = "0" * 64
        (dst / native.MANIFEST).write_text(json.dumps(manifest))
    elif damage == "oversized":
        with open(so, "ab") as fh:
            fh.truncate(native.MAX_MODULE_BYTES + 1)
    elif damage == "no symbol":  # a manifest naming a function the module does not have
        manifest = json.loads((dst / native.MANIFEST).read_text())
        next(iter(manifest["entries"].values()))[0]["symbol"] = "e999"
        (dst / native.MANIFEST).write_text(json.dumps(manifest))
    else:
        (dst / native.MANIFEST).unlink()
    r = subprocess.run([sys.executable, "-c", STATUS], cwd=ROOT, capture_output=True, text=True, timeout=120,
                       env=dict(os.environ, XDG_CACHE_HOME=str(cache)))
    assert r.returncode == 0, r.stderr
    expected = {"truncated": "its hash differs", "symlink": "not a regular file", "other key": "not this version's",
                "oversized": "not a regular file", "missing": "not built", "no symbol": "does not load"}[damage]
    assert expected in r.stdout, r.stdout
    assert "in use" not in r.stdout


def test_the_module_is_off_with_f18_sil_native_0(module_entries):
    r = subprocess.run([sys.executable, "-c", STATUS], cwd=ROOT, capture_output=True, text=True, timeout=120,
                       env=dict(os.environ, F18_SIL_NATIVE="0"))
    assert r.returncode == 0 and "off (F18_SIL_NATIVE=0)" in r.stdout, r.stdout + r.stderr
