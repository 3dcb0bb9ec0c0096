"""Campaigns on a Dask cluster (dask.distributed): ``f18-sil campaign ... --cluster local[:N]`` (a LocalCluster of N
worker processes on this machine) or ``--cluster tcp://HOST:PORT`` (a scheduler already running: on a batch system
through dask-jobqueue, on Kubernetes, or ``dask scheduler`` / ``dask worker`` by hand).

Run i is :func:`f18_sil.core.campaign.run_one` of index i, drawn from ``default_rng([seed, i])``, so its result is
bit for bit the same on any engine and any number of workers; a task holds a few runs (up to 16, at least eight
tasks per worker), which divides the scheduler's work and messages per run. A worker that dies costs only the tasks
it held: the scheduler gives them to another worker (``distributed.scheduler.allowed-failures``), and the summary
counts their runs (``retried``: the runs of tasks that were processing on more than one worker, from the
scheduler's transition log).

Results stream to disk as they complete: ``DIR/results/part-NNNNN.parquet`` (a Parquet dataset: one file per batch,
each written whole and renamed into place, so that an interrupted campaign leaves only complete files), with each
run's inputs, end state, metrics and the whole row as JSON (``row_json``: the exact floats). ``--resume`` reads them
back and computes only the runs that are missing.
"""

from __future__ import annotations

import json
import os
import re
import time
from pathlib import Path
from typing import Any

from f18_sil.core.errors import ScenarioError

RESULTS = "results"
SPEC_FILE = "campaign.json"
FLUSH_ROWS = 50  # a part file every this many results ...
FLUSH_S = 5.0  # ... or this often
MAX_PART_BYTES = 1 << 28  # a part file read back is checked against this size first


def parse_cluster(text: str) -> tuple[str, Any]:
    """``local`` / ``local:N`` (N worker processes, one thread each) or ``tcp://HOST:PORT``; ScenarioError naming
    ``--cluster`` and what is allowed otherwise."""
    m = re.fullmatch(r"local(?::(\d{1,4}))?", text)
    if m:
        n = int(m.group(1) or (os.cpu_count() or 1))
        if not 1 <= n <= 1024:
            raise ScenarioError(f"--cluster = {text!r}: {n} workers is out of range; allowed: 1..1024")
        return "local", n
    m = re.fullmatch(r"tcp://([A-Za-z0-9.\-]{1,253}|\[[0-9a-fA-F:]{2,45}\]):(\d{1,5})", text)
    if m and 1 <= int(m.group(2)) <= 65535:
        return "tcp", text
    raise ScenarioError(f"--cluster = {text[:80]!r} is out of range; allowed: local, local:N (N worker processes) "
                        "or tcp://HOST:PORT (a running Dask scheduler)")


def _columns(row: dict[str, Any], names: tuple[str, ...]) -> dict[str, Any]:
    m = row["metrics"]
    out: dict[str, Any] = {"index": row["index"], "end_state": row["end_state"], "accepted": bool(row["accepted"]),
                           "why": row["why"], "wall_s": float(row["wall_s"]), "worker": row.get("worker", "")}
    out.update({f"factor_{n}": float(row["factors"][n]) for n in names})
    for key, comps in (("max_abs_error_ft", "xyz"), ("final_abs_error_ft", "xyz"), ("rms_error_ft", "xyz"),
                       ("max_abs_deflection_deg", "are")):
        for c, v in zip(comps, m.get(key) or [None] * 3):
            out[f"{key}_{c}"] = None if v is None else float(v)
    for key in ("max_thrust_lbf", "max_abs_beta_deg", "t_final_s"):
        out[key] = None if m.get(key) is None else float(m[key])
    out["row_json"] = json.dumps(row)
    return out


class ResultStore:
    """The campaign's Parquet dataset in ``DIR/results`` (a folder of ours: DIR is created or checked by the
    caller). :meth:`add` buffers rows and writes a part file every FLUSH_ROWS rows or FLUSH_S seconds."""

    def __init__(self, folder: Path, names: tuple[str, ...]) -> None:
        self.folder = folder / RESULTS
        self.names = names
        self.folder.mkdir(exist_ok=True)
        self._buf: list[dict[str, Any]] = []
        self._t_flush = time.monotonic()
        self._next = 1 + max((int(p.stem.split("-")[1]) for p in self.parts()), default=-1)

    def parts(self) -> list[Path]:
        return sorted(p for p in self.folder.glob("part-*.parquet") if re.fullmatch(r"part-\d{5}", p.stem))

    def rows(self) -> dict[int, dict[str, Any]]:
        """Every run on disk, by index (each part file checked: a regular file, at most MAX_PART_BYTES)."""
        import pyarrow.parquet as pq

        from f18_sil.core.safe_io import read_capped

        out: dict[int, dict[str, Any]] = {}
        for p in self.parts():
            import io

            table = pq.read_table(io.BytesIO(read_capped(p, f"{RESULTS}/{p.name}", MAX_PART_BYTES, ScenarioError)),
                                  columns=["index", "row_json"])
            for i, js in zip(table.column("index").to_pylist(), table.column("row_json").to_pylist()):
                out[int(i)] = json.loads(js)
        return out

    def add(self, row: dict[str, Any]) -> None:
        self._buf.append(row)
        if len(self._buf) >= FLUSH_ROWS or time.monotonic() - self._t_flush >= FLUSH_S:
            self.flush()

    def flush(self) -> None:
        if not self._buf:
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pylist([_columns(r, self.names) for r in self._buf])
        path = self.folder / f"part-{self._next:05d}.parquet"
        tmp = path.with_suffix(".parquet.tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, path)  # whole, or not at all
        self._next += 1
        self._buf = []
        self._t_flush = time.monotonic()


def _with_worker(row: dict[str, Any]) -> dict[str, Any]:
    from distributed import get_worker

    row["worker"] = get_worker().address
    return row


def design_task(common: tuple, index: int, _extra: Any = None) -> dict[str, Any]:
    """Run ``index`` of a campaign of design-model factors (f18_sil.core.campaign.run_one) on a worker."""
    from f18_sil.core.campaign import run_one

    base, rule, seed, names, factor_range = common
    return _with_worker(run_one(base, rule, seed, index, names, factor_range))


def file_task(common: tuple, index: int, extra: tuple) -> dict[str, Any]:
    """Run ``index`` of a campaign file (f18_sil.core.campaign.run_dispersed) on a worker."""
    from f18_sil.core.campaign import run_dispersed

    resolved, truth, rule = common
    return _with_worker(run_dispersed(resolved, truth, rule, index, *extra))


def _chunk(task: Any, common: tuple, batch: list[tuple[int, Any]]) -> list[dict[str, Any]]:
    """A task of a few runs (the scheduler's work and the messages per run divided by their number)."""
    return [task(common, i, extra) for i, extra in batch]


def _retried(client: Any, keys: dict[str, int]) -> int:
    """Runs of the tasks the scheduler put into processing more than once (their worker died or left), from its
    transition log; ``keys``: task key -> its number of runs."""
    def retried_keys(dask_scheduler: Any, keys: list[str]) -> list[str]:  # type: ignore[no-untyped-def]
        out = []
        for k in keys:
            story = dask_scheduler.story(k)
            if sum(1 for t in story if len(t) > 2 and t[0] == k and t[2] == "processing") > 1:
                out.append(k)
        return out

    try:
        return sum(keys[k] for k in client.run_on_scheduler(retried_keys, keys=list(keys)))
    except Exception:  # noqa: BLE001 - a count we cannot get is reported as unknown, never as zero
        return -1


def run_on_cluster(task: Any, common: tuple, items: list[tuple[int, Any]], runs: int, cluster: str,
                   store: ResultStore, progress: Any = None, key: str = "f18-run",
                   chunk: int = 0) -> dict[str, Any]:
    """The runs of ``items`` ((index, extra) pairs) not yet in ``store``, as ``task(common, index, extra)`` on the
    cluster (``common`` sent to every worker once), ``chunk`` runs per task (0: up to 16, at least eight tasks per
    worker); returns {"computed": n, "retried": n, "workers": n, "wall_s": s, "t_connect_s": s, "runs_per_task":
    n}. Every result is in ``store`` (flushed) when it returns."""
    from distributed import Client, LocalCluster, as_completed

    kind, arg = parse_cluster(cluster)
    done = set(store.rows())
    todo = [(i, extra) for i, extra in items if i not in done]
    t0 = time.perf_counter()
    local = LocalCluster(n_workers=arg, threads_per_worker=1, processes=True, dashboard_address=None) \
        if kind == "local" else None
    try:
        with Client(local if local is not None else arg, timeout="30s") as client:
            t_connect = time.perf_counter() - t0
            n_workers = len(client.scheduler_info().get("workers", {}))
            common_f = client.scatter([common], broadcast=True)[0]  # one object (a tuple would be split)
            chunk = chunk or max(1, min(16, len(todo) // (8 * max(n_workers, 1))))
            batches = [todo[j:j + chunk] for j in range(0, len(todo), chunk)]
            futures = {client.submit(_chunk, task, common_f, b, key=f"{key}-{b[0][0]}-{len(b)}", pure=False): len(b)
                       for b in batches}
            n = 0
            try:
                for fut in as_completed(list(futures)):
                    for row in fut.result():
                        store.add(row)
                        n += 1
                    if progress:
                        progress(len(done) + n, runs)
            finally:
                store.flush()
            retried = _retried(client, {f.key: m for f, m in futures.items()})
    finally:
        if local is not None:
            local.close()
    return {"computed": len(todo), "retried": retried, "workers": n_workers,
            "wall_s": time.perf_counter() - t0, "t_connect_s": t_connect, "runs_per_task": chunk}
