"""The tool's own processes (the command, the nodes) start with one BLAS thread unless the user says otherwise
(f18_sil.PROCESS_ENV): set before numpy's import, which is when OpenBLAS reads it."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from f18_sil import PROCESS_ENV

THREADS = "import os, sys; {pre}import numpy; print(len(os.listdir('/proc/self/task')))"


def _threads(pre: str, env_extra: dict[str, str]) -> int:
    env = {k: v for k, v in os.environ.items() if k not in PROCESS_ENV}
    env.update(env_extra)
    r = subprocess.run([sys.executable, "-c", THREADS.format(pre=pre)], capture_output=True, text=True, env=env,
                       timeout=120, check=True)
    return int(r.stdout.split()[-1])


@pytest.mark.skipif(not os.path.isdir("/proc/self/task") or (os.cpu_count() or 1) < 2,
                    reason="counts the threads in /proc; OpenBLAS starts none of its own on one core")
def test_own_process_leaves_numpy_one_thread_and_the_users_setting_alone() -> None:
    assert _threads("", {}) > 1  # what numpy starts by itself here: the test can fail
    assert _threads("import f18_sil; f18_sil.own_process(); ", {}) == 1
    assert _threads("import f18_sil; f18_sil.own_process(); ", {"OPENBLAS_NUM_THREADS": "2"}) > 1


def test_the_entry_modules_set_it_before_numpy_is_imported() -> None:
    """The command's main and the nodes' entries call own_process first: their modules must not import numpy."""
    code = "import sys, f18_sil.cli, f18_sil.ros.entry; print('numpy' in sys.modules)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert r.stdout.split()[-1] == "False"


def test_the_launchers_children_get_it_unless_set(monkeypatch: pytest.MonkeyPatch) -> None:
    from f18_sil.ros.launch import child_env

    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    assert child_env(7)["OPENBLAS_NUM_THREADS"] == "1"
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "4")
    assert child_env(7)["OPENBLAS_NUM_THREADS"] == "4"
