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


def test_a_launch_gives_its_processes_its_fastdds_profile_unless_the_user_names_one(
        tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    """f18_sil.ros.launch.FASTDDS_PROFILE: written with the run's own files, named to every process of the launch
    (both of Fast DDS's variable names), removed with the run's work folder, and a profile Fast DDS reads without an
    error; a user's own profile is kept."""
    import xml.etree.ElementTree as ET

    from f18_sil.core import scenario as sc
    from f18_sil.ros.launch import PROFILE_VARS, _remove_work_dir, fastdds_env, prepare_run

    for v in PROFILE_VARS:
        monkeypatch.delenv(v, raising=False)
    setup = prepare_run(sc.load("paper-fc1-turn", ["duration_s=0.1"]), tmp_path)
    path = setup.work_dir / "fastdds_profile.xml"
    assert fastdds_env(setup) == {v: str(path) for v in PROFILE_VARS}
    ns = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    part = ET.parse(path).getroot().find("d:profiles/d:participant", ns)
    assert part is not None and part.get("is_default_profile") == "true"
    ann = part.find("d:rtps/d:builtin/d:discovery_config/d:initialAnnouncements", ns)
    assert ann.find("d:count", ns).text == "30" and ann.find("d:period/d:nanosec", ns).text == "100000000"
    writer = ET.parse(path).getroot().find("d:profiles/d:data_writer", ns)
    assert writer is not None and writer.get("is_default_profile") == "true"
    assert writer.find("d:times/d:nackSupressionDuration/d:nanosec", ns).text == "5000000"
    beat = writer.find("d:times/d:heartbeatPeriod", ns)
    assert (beat.find("d:sec", ns).text, beat.find("d:nanosec", ns).text) == ("0", "100000000")
    code = ("import rclpy; rclpy.init(); n = rclpy.create_node('probe'); "
            "p = n.get_parameter('use_sim_time'); n.destroy_node(); rclpy.shutdown(); print('ok')")
    env = dict(os.environ, ROS_DOMAIN_ID="99", ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", **fastdds_env(setup))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0 and r.stdout.split()[-1] == "ok", r.stderr
    assert "XMLPARSER" not in r.stderr and "rror" not in r.stderr, r.stderr  # Fast DDS names a profile it refuses
    monkeypatch.setenv("FASTDDS_DEFAULT_PROFILES_FILE", str(tmp_path / "mine.xml"))
    assert fastdds_env(setup) == {}
    _remove_work_dir(setup.work_dir)
    assert not setup.work_dir.exists()
