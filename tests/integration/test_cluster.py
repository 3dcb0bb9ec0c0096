"""Campaigns on Dask (f18_sil/cluster.py): a real scheduler and two workers started as separate processes with the
dask CLI; one worker killed mid-campaign; every run's result equal to the process pool's; an interrupted campaign
resumed, computing only the missing runs."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")
pytest.importorskip("pyarrow")

ROOT = Path(__file__).resolve().parents[2]
DASK = str(Path(sys.executable).parent / "dask")
CASE = ["paper-fc1-turn"]  # 80 s runs: long enough to kill a worker while it holds some


def _campaign(out: Path, runs: int, *extra: str, **kw):  # type: ignore[no-untyped-def]
    return subprocess.Popen([sys.executable, "-m", "f18_sil.cli", "campaign", *CASE, "--runs", str(runs), "--quiet",
                             "--out", str(out), *extra], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, **kw)


def _pool_csv(tmp_path: Path, runs: int) -> str:
    p = _campaign(tmp_path / "pool", runs, "--workers", "2")
    out, err = p.communicate(timeout=900)
    assert p.returncode == 0, err
    return (tmp_path / "pool" / "campaign.csv").read_text()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_worker_killed_mid_campaign_costs_only_its_runs(tmp_path):
    from distributed import Client

    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES="3")
    procs = [subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        workers = {}
        for name in ("a", "b"):
            workers[name] = subprocess.Popen([DASK, "worker", address, "--nthreads", "1", "--no-nanny",
                                              "--no-dashboard", "--name", name], cwd=ROOT, env=env,
                                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            procs.append(workers[name])
        with Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=120)
            camp = _campaign(tmp_path / "dask", 40, "--cluster", address)

            def in_memory(dask_scheduler):  # type: ignore[no-untyped-def]
                return sum(1 for k, ts in dask_scheduler.tasks.items() if str(k).startswith("f18-run")
                           and ts.state == "memory")

            t_end = time.monotonic() + 300
            while client.run_on_scheduler(in_memory) < 6 and time.monotonic() < t_end and camp.poll() is None:
                time.sleep(0.05)
            assert camp.poll() is None, "the campaign ended before a worker could be killed"
            workers["a"].kill()  # SIGKILL: no goodbye to the scheduler
            workers["a"].wait()
            out, err = camp.communicate(timeout=900)
        assert camp.returncode == 0, err
        summary = json.loads((tmp_path / "dask" / "summary.json").read_text())
        assert summary["runs"] == 40 and summary["cluster"]["computed_now"] == 40
        assert summary["cluster"]["retried"] >= 1, summary["cluster"]  # a run worker a held went to worker b
        assert (tmp_path / "dask" / "campaign.csv").read_text() == _pool_csv(tmp_path, 40)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait()


def test_an_interrupted_campaign_resumes_with_only_the_missing_runs(tmp_path):
    import pyarrow.parquet as pq

    out = tmp_path / "dask"
    # the first part file is written after 50 runs or 5 s (cluster.FLUSH_ROWS, FLUSH_S): 120 runs on one worker
    # outlast it by several seconds (0.1 s a run here), so that the kill comes with some runs on disk, not all
    runs = 120
    camp = _campaign(out, runs, "--cluster", "local:1", start_new_session=True)
    t_end = time.monotonic() + 300
    while not list((out / "results").glob("part-*.parquet")) and time.monotonic() < t_end and camp.poll() is None:
        time.sleep(0.05)
    assert camp.poll() is None, "the campaign ended before it could be interrupted"
    os.killpg(camp.pid, signal.SIGKILL)  # the campaign and its local workers, at once: a killed job
    camp.communicate(timeout=60)
    on_disk = sum(pq.read_table(p).num_rows for p in (out / "results").glob("part-*.parquet"))
    assert 0 < on_disk < runs
    again = _campaign(out, runs, "--cluster", "local:2", "--resume")
    _, err = again.communicate(timeout=900)
    assert again.returncode == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["cluster"]["computed_now"] == runs - on_disk and summary["cluster"]["from_earlier"] == on_disk
    assert (out / "campaign.csv").read_text() == _pool_csv(tmp_path, runs)
    # another campaign's arguments are refused there, naming what differs; nothing is computed
    other = _campaign(out, 40, "--cluster", "local:1", "--resume", "--seed", "2")
    _, err = other.communicate(timeout=120)
    assert other.returncode == 2 and "holds another campaign" in err


def test_a_campaign_file_runs_the_same_on_the_pool_and_the_cluster_and_any_run_reruns_alone(tmp_path):
    """A campaign file (Latin hypercube over per-coefficient design and inner factors, the actuator lag, the
    command delay and the turbulence seed): the process pool and a local Dask cluster give the same campaign.csv;
    ``campaign rerun`` reproduces a run from the campaign's record, in-process and through the graph."""
    import csv

    (tmp_path / "c.yaml").write_text(
        "scenario: paper-fc1-turn\nset: [duration_s=12]\nruns: 6\nseed: 3\nsampling: latin_hypercube\n"
        "dispersions:\n  - {key: uncertainty.factors, range: [0.3, 1.7]}\n"
        "  - {key: uncertainty.inner_factors, range: [0.8, 1.2]}\n  - {key: actuators.lag_s, range: [0.0, 0.05]}\n"
        "  - {key: rates.command_delay_steps, range: [0, 2]}\n  - {key: turbulence.seed, seed: true}\n")
    out = {}
    for name, extra in (("pool", ["--workers", "2"]), ("dask", ["--cluster", "local:2"])):
        r = subprocess.run([sys.executable, "-m", "f18_sil.cli", "campaign", "--file", str(tmp_path / "c.yaml"),
                            "--out", str(tmp_path / name), "--quiet", *extra], capture_output=True, text=True,
                           timeout=600, cwd=ROOT)
        assert r.returncode == 0, r.stderr
        out[name] = (tmp_path / name / "campaign.csv").read_text()
    assert out["pool"] == out["dask"]
    rows = list(csv.DictReader(out["pool"].splitlines()))
    assert len({r["factor_turbulence.seed"] for r in rows}) == 6  # each run its own gusts
    assert len({r["factor_rates.command_delay_steps"] for r in rows}) > 1
    summary = json.loads((tmp_path / "pool" / "summary.json").read_text())
    assert summary["sampling"] == "latin_hypercube" and len(summary["dispersions"]) == 6 + 5 + 3
    lo, hi = summary["accepted_ci95"]
    assert 0.0 <= lo <= summary["accepted_fraction"] <= hi <= 1.0
    worst = summary["worst_runs"]["max_abs_error_ft[y]"][0]
    assert float(rows[worst["index"]]["max_abs_error_y_ft"]) == float(f"{worst['value']:.6g}")
    for extra in (["--out", str(tmp_path / "again")], ["--launch", "--bag-dir", str(tmp_path / "bags")]):
        r = subprocess.run([sys.executable, "-m", "f18_sil.cli", "campaign", "rerun", str(tmp_path / "pool"), "--run",
                            str(worst["index"]), *extra], capture_output=True, text=True, timeout=600, cwd=ROOT)
        assert r.returncode == 0 and "the campaign row, to its printed digits" in r.stdout, r.stdout + r.stderr
