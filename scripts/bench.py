#!/usr/bin/env python3
"""Benchmark: every stage against its bound, measured in the same run. Prints one table, writes JSON.

Rows: the core (one paper case, multirate and continuous: wall, real-time factor, us per plant derivative); the
bound for the graph (a bare rclpy publish/subscribe round trip within one process and between two, EventsExecutor
and SingleThreadedExecutor); the floor of the protocol on rclpy (its two messages per inner step as raw bytes,
with and without a recorder, no work); the graph in lockstep (multi-process and composed, with the ratio of its
wall time per inner step to the round trips the protocol needs times the bound); real time (loop periods, jitter,
missed deadlines, latency); the recorder (messages per second, messages lost, bag size per simulated minute with
and without zstd); memory (peak RSS per node process and of the composed process). Each graph row and the whole
run report the host's steal time (CPU time the hypervisor gave to other tenants), which decides the real-time rows;
with ``--max-steal PCT`` each graph row first waits (at most ``--max-wait`` s) for a host that steals at most PCT%.

Usage: python scripts/bench.py [--quick] [--commands] [--out docs/bench.json] [--max-steal PCT [--max-wait S]]
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import json
import os
import platform
import re
import resource
import subprocess
import sys
import time
import tempfile
import timeit
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
import f18_sil  # noqa: E402

#: the keys of f18_sil.PROCESS_ENV that the user's environment does not set: the commands timed here start without
#: them, as from a user's shell (each sets them itself), while this process runs as the command's own would
ADDED_ENV = [k for k in f18_sil.PROCESS_ENV if k not in os.environ]
f18_sil.own_process()  # one BLAS thread, before numpy's import

CASE = "paper-fc1-turn"


def _compiled_derivative_us(plant, x, n: int) -> float:
    import numba

    import f18_sil.core.compiled  # noqa: F401 - registers the eom functions with numba
    from f18_sim.core import eom

    @numba.njit
    def loop(x, c, n):
        s = 0.0
        for i in range(n):
            s += eom.rhs(x, 0.01 + 1e-9 * i, 0.0, -0.01, 0.0, c)[9]
        return s

    loop(x, plant.coefficients, 10)
    t0 = time.perf_counter()
    loop(x, plant.coefficients, n)
    return (time.perf_counter() - t0) / n * 1e6


def dispatch_row(n: int = 20000) -> dict:
    """One call of the inner law (inner_update, a node's step) through each engine's entry, on the same arguments:
    the ahead-of-time module behind its guard, the module's function alone, numba's dispatcher; best of three."""
    import numpy as np

    from f18_inner_ctrl.core.inner import inner_update
    from f18_sil.core import closed_loop as cl
    from f18_sil.core import native, scenario as sc
    from f18_sil.core.compiled import jit

    cfg = sc.load(CASE, ["duration_s=1"]).config
    st = cl.inner_stepper(cfg, "reference")
    x = np.ascontiguousarray(cl.plant_stepper(cfg, "reference").x)
    args = (st.S, st.K, st.c_nominal, x, 0.0)
    variants = native.state()["entries"].get("f18_inner_ctrl.core.inner.inner_update") or []
    calls = {"numba's dispatcher": jit(inner_update)}
    if variants:
        calls.update({"the module, guarded": native.entry(inner_update), "the module alone": variants[0][0]})
    row = {"stage": "core: one call of the inner law (a node's step) by entry", "calls": n}
    for name, f in calls.items():
        f(*args)
        best = min(timeit.timeit(lambda: f(*args), number=n) for _ in range(3))
        row[f"{name} [us]"] = best / n * 1e6
    row["ahead-of-time module"] = native.status()
    return row


def core_rows(duration_s: float) -> list[dict]:
    from f18_sil.core import scenario as sc
    from f18_sil.core.closed_loop import simulate
    from f18_sil.core.closed_loop import compiled_loop
    from f18_sim.core.eom import Plant

    rows = []
    scen = sc.load(CASE, [f"duration_s={duration_s}"])
    plant = Plant(scen.config.truth)
    x = plant.trim_state()
    n = 20000
    us = timeit.timeit(lambda: plant.derivative_list(x, 0.01, 0.0, -0.01, 0.0), number=n) / n * 1e6
    us_fast = _compiled_derivative_us(plant, x, 1_000_000)
    t0 = time.perf_counter()
    compiled_loop()
    load_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    simulate(sc.load(CASE, ["duration_s=0.01"], "continuous").config, "continuous", "fast")
    load_continuous_s = time.perf_counter() - t0
    for mode, engine in (("multirate", "fast"), ("multirate", "reference"), ("continuous", "fast"),
                         ("continuous", "reference")):
        walls = []
        for _ in range(3 if engine == "fast" else 1):  # the fast run is short: best of three
            t0 = time.perf_counter()
            res = simulate(sc.load(CASE, [f"duration_s={duration_s}"], mode).config, mode, engine)
            walls.append(time.perf_counter() - t0)
        wall = min(walls)
        row = {"stage": f"core {mode}, {engine}", "sim_s": res.t_final_s, "wall_s": wall,
               "real_time_factor": res.t_final_s / wall,
               "us_per_plant_derivative": us_fast if engine == "fast" else us,
               "target": (">= 200x real time" if mode == "multirate" else ">= 5x real time") if engine == "fast"
               else ""}
        if engine == "fast":
            row["compile_or_cache_load_s"] = load_s if mode == "multirate" else load_continuous_s
        rows.append(row)
    rows.append(dispatch_row())
    return rows


def batch_rows(n_runs: int, duration_s: float) -> list[dict]:
    from f18_sil.core import scenario as sc
    from f18_sil.core.campaign import CampaignSpec, run_campaign
    from f18_sil.core.metrics import acceptance_of

    scen = sc.load(CASE, [f"duration_s={duration_s}"])
    res = run_campaign(scen.config, acceptance_of(scen.resolved), CampaignSpec(runs=n_runs, seed=1),
                       tuple(scen.resolved["uncertainty"]["coefficients"]))
    s = res["summary"]
    return [{"stage": f"batch uncertainty campaign ({n_runs} runs x {duration_s:g} s)", "runs": n_runs,
             "workers": s["workers"], "wall_s": s["wall_s"], "runs_per_min": s["runs_per_min"],
             "projected_1000_runs_s": 1000 * s["wall_s"] / n_runs, "accepted": s["accepted"],
             "target": "1000 runs of the 80 s turn within 60 s on 2 cores"}]


def _noop(i: int) -> int:
    return i


def cluster_rows(n_runs: int, duration_s: float, workers: int = 2) -> list[dict]:
    """The campaign on the process pool and on a local Dask cluster of as many workers, the same runs (A/B in one
    run), the cost per run, and the scheduler's overhead per task (trivial tasks through the same cluster)."""
    import statistics
    import tempfile

    from distributed import Client, LocalCluster

    from f18_sil.cluster import ResultStore, design_task, run_on_cluster
    from f18_sil.core import scenario as sc
    from f18_sil.core.campaign import CampaignSpec, run_campaign
    from f18_sil.core.metrics import acceptance_of

    scen = sc.load(CASE, [f"duration_s={duration_s}"])
    names = tuple(scen.resolved["uncertainty"]["coefficients"])
    spec = CampaignSpec(runs=n_runs, seed=1, workers=workers)
    rule = acceptance_of(scen.resolved)
    pool = run_campaign(scen.config, rule, spec, names)
    pool_wall = pool["summary"]["wall_s"]
    with tempfile.TemporaryDirectory(prefix="f18-bench-cluster-") as d:
        store = ResultStore(Path(d), names)
        info = run_on_cluster(design_task, (scen.config, rule, 1, names, spec.factor_range),
                              [(i, None) for i in range(n_runs)], n_runs, f"local:{workers}", store)
        got = store.rows()
        keys = ("factors", "end_state", "metrics", "accepted", "why")  # all but the wall time and the worker
        same = sorted(got) == list(range(n_runs)) and all(
            {k: got[r["index"]][k] for k in keys} == {k: r[k] for k in keys}
            for r in json.loads(json.dumps(pool["runs"])))
        rows_c = list(got.values())
    per_run = statistics.mean(r["wall_s"] for r in rows_c)
    n_noop = 2000
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as lc, \
            Client(lc) as client:
        client.gather(client.map(_noop, range(100)))  # warm
        t0 = time.perf_counter()
        client.gather(client.map(_noop, range(n_noop), pure=False))
        overhead = (time.perf_counter() - t0) / n_noop
    loop_s = info["wall_s"] - info["t_connect_s"]
    out = [{"stage": f"campaign of {n_runs} runs x {duration_s:g} s, process pool ({workers} workers)",
            "wall_s": pool_wall, "runs_per_s": n_runs / pool_wall},
           {"stage": f"the same on --cluster local:{workers}", "wall_s": info["wall_s"],
            "of_which_cluster_start_s": info["t_connect_s"], "runs_per_s": n_runs / info["wall_s"],
            "throughput_vs_pool": pool_wall / info["wall_s"],
            "throughput_vs_pool_after_start": pool_wall / loop_s, "results_equal_the_pool": same,
            "target": "at least 0.9 of the process pool's throughput"},
           {"stage": "per run and per task", "run_wall_s_mean": per_run,
            "scheduler_overhead_per_task_s": overhead, "trivial_tasks": n_noop}]
    rpt = 16  # runs per task on a large cluster (f18_sil.cluster.run_on_cluster's cap)
    proj = {}
    for n in (2, 16, 64, 256, 1024):
        compute = 1e6 * per_run / n
        sched = 1e6 / rpt * overhead  # the scheduler served the trivial tasks at 1/overhead per s
        proj[f"{n} workers"] = max(compute, sched)
    out.append({"stage": "projected: 10^6 runs", "wall_s_by_workers": proj, "runs_per_task": rpt,
                "runs_per_task_here": info["runs_per_task"],
                "assumes": "each worker as fast as one here, 16 runs per task, and the scheduler no faster than it "
                           "served the trivial tasks"})
    return out


PINGPONG = r'''
import os, sys, time, rclpy, rclpy.serialization
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from rclpy.qos import QoSProfile, HistoryPolicy, ReliabilityPolicy, DurabilityPolicy
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
role, executor_name, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
ping_topic, pong_topic = "ping" + sys.argv[4], "pong" + sys.argv[4]  # a pair of its own (no earlier run's endpoints)
qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.VOLATILE)
rclpy.init()
ex = SingleThreadedExecutor() if executor_name == "single" else EventsExecutor()
msg = Float64MultiArray(); msg.data = [0.0] * 18
keep = []
def make(name, sub_topic, pub_topic, on):
    node = Node(name); pub = node.create_publisher(Float64MultiArray, pub_topic, qos)
    if executor_name == "listener":  # taken in Fast DDS's receive thread, as f18_sil.ros.delivery does (bytes)
        import ctypes
        from f18_sil.ros import identity
        libs = identity._libs()
        on_new = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_size_t)
        reader = identity.GidReader(node, Float64MultiArray, sub_topic, qos)
        def taken(_user_data, _count):
            identity.keep_thread_state()  # as ListenerSubscription does
            while (got_one := reader.take_one()) is not None:
                on(pub, got_one[1])
        set_callback = libs.rcl.rcl_subscription_set_on_new_message_callback
        set_callback.argtypes = [ctypes.c_void_p, on_new, ctypes.c_void_p]
        keep.append((reader, on_new(taken), set_callback, on_new))
        set_callback(reader.handle.pointer, keep[-1][1], None)
    else:
        node.create_subscription(Float64MultiArray, sub_topic, lambda m: on(pub, m), qos)
    ex.add_node(node); return pub
got = [0]
raw = rclpy.serialization.serialize_message(msg)
if executor_name == "listener":  # the whole chain in the receive threads; this thread waits for its end
    import threading
    done = threading.Event()
    def back(pub, m):
        got[0] += 1
        if got[0] < want: pub.publish(raw)
        else: done.set()
else:
    def back(pub, m): got[0] += 1
def echo(pub, m): pub.publish(m)
def leave():
    # as a node process of a launch ends (f18_sil.ros.entry.end_process): no listener callback from here on, and no
    # static destructors. A receive thread inside a callback when Python finalizes never comes back from it, and
    # Fast DDS's participant destructor at exit waits for that thread (the ping hung at its exit, its round trip
    # printed)
    for reader, _, set_callback, kind in keep:
        set_callback(reader.handle.pointer, kind(), None)
    sys.stdout.flush()
    os._exit(0)
if role in ("echo", "both"):
    make("echo", ping_topic, pong_topic, echo)
if role in ("ping", "both"):
    ping = make("ping", pong_topic, ping_topic, lambda pub, m: back(pub, m))
    t_end = time.monotonic() + 20
    while (ping.get_subscription_count() < 1) and time.monotonic() < t_end:
        ex.spin_once(timeout_sec=0.05)
    # one exchange before the timing, sent again until it comes back: the echo's writer may match this reader only
    # after this writer matched the echo's reader, and what it answers before that is lost (VOLATILE)
    want, first = 1, raw if executor_name == "listener" else msg
    while got[0] < 1 and time.monotonic() < t_end:
        ping.publish(first)
        t_again = time.monotonic() + 0.2
        while got[0] < 1 and time.monotonic() < t_again:
            ex.spin_once(timeout_sec=0.01)
    for _ in range(20): ex.spin_once(timeout_sec=0.01)  # an answer to a repeat lands here, not in the timing
    got[0] = 0
    if executor_name == "listener":
        done.clear()
    t0 = time.perf_counter()
    if executor_name == "listener":
        want = n
        ping.publish(raw)
        done.wait(120)
    else:
        for i in range(n):
            want = got[0] + 1
            ping.publish(msg)
            while got[0] < want:
                ex.spin_once(timeout_sec=1.0)
    print("RTT_US", (time.perf_counter() - t0) / n * 1e6, flush=True)
else:
    t_end = time.monotonic() + 60
    while time.monotonic() < t_end:
        ex.spin_once(timeout_sec=0.05)
leave()
'''


SKELETON = r'''
import sys, time, rclpy
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from rclpy.qos import QoSProfile, HistoryPolicy, ReliabilityPolicy, DurabilityPolicy
from rclpy.experimental import EventsExecutor
from rclpy.serialization import serialize_message
from rclpy.task import Future
n, n_readers = int(sys.argv[1]), int(sys.argv[2])
qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.VOLATILE)
rclpy.init()
ex = EventsExecutor()
m = Float64MultiArray(); m.data = [0.0] * 36
raw = serialize_message(m)
got = [0]
a, b = Node("plant"), Node("inner")
pa = a.create_publisher(Float64MultiArray, "state", qos)
pb = b.create_publisher(Float64MultiArray, "surface", qos)
def on_pong(r):
    got[0] += 1
    if got[0] < n:
        pa.publish(r)
b.create_subscription(Float64MultiArray, "state", pb.publish, qos, raw=True)
a.create_subscription(Float64MultiArray, "surface", on_pong, qos, raw=True)
seen = [0]
def on_rec(r): seen[0] += 1
readers = []
for i in range(n_readers):
    r = Node(f"recorder{i}")
    r.create_subscription(Float64MultiArray, "state", on_rec, qos, raw=True)
    r.create_subscription(Float64MultiArray, "surface", on_rec, qos, raw=True)
    readers.append(r)
for nd in [a, b] + readers:
    ex.add_node(nd)
t_end = time.monotonic() + 20
while (pa.get_subscription_count() < 1 + n_readers or pb.get_subscription_count() < 1 + n_readers) \
        and time.monotonic() < t_end:
    ex.spin_once(timeout_sec=0.05)
for _ in range(20): ex.spin_once(timeout_sec=0.01)
t0 = time.perf_counter()
pa.publish(raw)
while got[0] < n:
    ex.spin_until_future_complete(Future(), timeout_sec=0.05)
print("RTT_US", (time.perf_counter() - t0) / n * 1e6, seen[0], flush=True)
'''


INTRA_SKELETON = r'''
import sys, time, rclpy
from rclpy.node import Node
from rclpy.experimental import EventsExecutor
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray
from f18_sil.ros import interfaces as itf
from f18_sil.ros.intra import IntraProcess
from f18_sil.ros.run import spin_graph_once
n, n_readers = int(sys.argv[1]), int(sys.argv[2])
rclpy.init()
ex, bus = EventsExecutor(), IntraProcess()
m = Float64MultiArray(); m.data = [0.0] * 36
raw = serialize_message(m)
a, b = Node("plant"), Node("inner")
ex.add_node(a); ex.add_node(b)
pa = bus.publisher("/state", itf.BlockingPublisher(a.create_publisher(Float64MultiArray, "state", itf.LOCKSTEP_QOS)))
pb = bus.publisher("/surface", itf.BlockingPublisher(b.create_publisher(Float64MultiArray, "surface",
                                                                          itf.LOCKSTEP_QOS)))
got, seen = [0], [0]
def on_pong(r):
    got[0] += 1
    if got[0] < n:
        pa.publish(raw)
bus.subscribe("/state", lambda r: pb.publish(raw))
bus.subscribe("/surface", on_pong)
def record(r):
    seen[0] += 1
for _ in range(n_readers):
    bus.subscribe("/state", record); bus.subscribe("/surface", record)
for _ in range(20): ex.spin_once(timeout_sec=0.01)
t0 = time.perf_counter()
pa.publish(raw)
while got[0] < n:
    spin_graph_once(ex, bus, 0.05)
print("RTT_US", (time.perf_counter() - t0) / n * 1e6, seen[0], flush=True)
'''


def skeleton_rows(n: int, domain: int) -> list[dict]:
    """The floor of any graph on rclpy with this protocol: the two messages of an inner step as raw bytes, spun as
    the graph spins (a poll period per call), with and without a recorder node reading both, and no work at all."""
    from f18_sil.ros.launch import child_env

    env = child_env(domain)
    rows = []
    # over DDS, and within the process (f18_sil.ros.intra: launch --composed), each spun as its graph spins
    for script, where in ((SKELETON, "one process, raw"), (INTRA_SKELETON, "within the process")):
        for readers in (0, 1):
            out = subprocess.run([sys.executable, "-c", script, str(n), str(readers)], env=env, capture_output=True,
                                 text=True, timeout=120).stdout
            m = re.search(r"RTT_US ([0-9.]+)", out)
            rows.append({"stage": f"floor: protocol skeleton, {where}, {readers} recorder",
                         "round_trip_us": float(m.group(1)) if m else float("nan"), "n": n})
    return rows


_PAIRS = itertools.count()


def round_trip_us(where: str, executor: str, n: int, env: dict) -> float:
    """One bare publish/subscribe round trip (``PINGPONG``), in one process or between two, mean over ``n``. Each
    measurement has topics of its own, so that it never matches the endpoints a killed echo leaves in the domain's
    discovery until their lease ends."""
    pair = f"_{os.getpid()}_{next(_PAIRS)}"
    if where == "one process":
        out = subprocess.run([sys.executable, "-c", PINGPONG, "both", executor, str(n), pair], env=env,
                             capture_output=True, text=True, timeout=120).stdout
    else:
        echo = subprocess.Popen([sys.executable, "-c", PINGPONG, "echo", executor, str(n), pair], env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            out = subprocess.run([sys.executable, "-c", PINGPONG, "ping", executor, str(n), pair], env=env,
                                 capture_output=True, text=True, timeout=120).stdout
        finally:
            echo.kill()
    m = re.search(r"RTT_US ([0-9.]+)", out)
    return float(m.group(1)) if m else float("nan")


def round_trip_rows(n: int, domain: int) -> list[dict]:
    from f18_sil.ros.launch import child_env

    env = child_env(domain)
    rows = [{"stage": f"bound: round trip, {where}, {executor}",
             "round_trip_us": round_trip_us(where, executor, n, env), "n": n}
            for executor in ("events", "single") for where in ("one process", "two processes")]
    # as a launch's nodes take their loop inputs (f18_sil.ros.delivery), with its Fast DDS profile
    with launch_profile_env(domain) as env:
        rows.append({"stage": "bound: round trip, two processes, listener",
                     "round_trip_us": round_trip_us("two processes", "listener", n, env), "n": n})
    return rows


@contextlib.contextmanager
def launch_profile_env(domain: int):  # type: ignore[no-untyped-def]
    """child_env(domain) with the Fast DDS profile a launch gives its processes (f18_sil.ros.launch.FASTDDS_PROFILE)
    in a temporary file of its own."""
    from f18_sil.ros.launch import FASTDDS_PROFILE, PROFILE_VARS, child_env

    with tempfile.TemporaryDirectory(prefix="f18-bench-profile-") as work:
        path = Path(work) / "fastdds_profile.xml"
        path.write_text(FASTDDS_PROFILE)
        yield {**child_env(domain), **{v: str(path) for v in PROFILE_VARS}}


def cpu_jiffies() -> tuple[int, int]:
    """(steal, total) CPU time of this machine so far, in jiffies (/proc/stat; zeros where there is none). Steal is
    the time the hypervisor gave this VM's CPUs to other tenants while they had work: here it ranged from 0 to 17%
    of a row's CPU time, and the real-time rows fail at the top of that range whatever the code does."""
    try:
        f = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]]
    except (OSError, ValueError, IndexError):
        return 0, 0
    return f[7], sum(f)


def steal_pct(before: tuple[int, int], after: tuple[int, int]) -> float | None:
    total = after[1] - before[1]
    return 100.0 * (after[0] - before[0]) / total if total > 0 else None


BUSY = "import time\nend = time.monotonic() + {s}\nwhile time.monotonic() < end:\n    pass\n"


def probe_steal(seconds: float = 5.0) -> float | None:
    """The host's steal over ``seconds`` with every core busy (a busy loop per core): the share of CPU time a row
    starting now would lose. An idle VM shows little steal whatever the host does, hence the load."""
    j0 = cpu_jiffies()
    procs = [subprocess.Popen([sys.executable, "-c", BUSY.format(s=seconds)]) for _ in range(os.cpu_count() or 1)]
    for p in procs:
        p.wait()
    return steal_pct(j0, cpu_jiffies())


def wait_for_quiet_host(max_steal_pct: float | None, max_wait_s: float) -> dict:
    """With ``--max-steal``: probe until the host's steal is at most ``max_steal_pct``, for at most ``max_wait_s``;
    the row then runs anyway and says so. Without it: nothing (the row still reports the steal during it)."""
    if max_steal_pct is None:
        return {}
    t0 = time.monotonic()
    while True:
        p = probe_steal()
        waited = time.monotonic() - t0
        if p is None or p <= max_steal_pct or waited >= max_wait_s:
            out = {"steal_probe_pct": p, "waited_for_quiet_host_s": round(waited, 1),
                   "quiet_host": p is None or p <= max_steal_pct}
            print(f"  host steal probe {p if p is None else round(p, 1)}% after {waited:.0f} s "
                  f"({'quiet' if out['quiet_host'] else f'above {max_steal_pct:g}%, running anyway'})", flush=True)
            return out
        time.sleep(min(25.0, max(0.0, max_wait_s - waited)))


def _launch(extra: list[str], bag_dir: Path, duration_s: float) -> dict:
    cmd = [sys.executable, "-m", "f18_sil.cli", "launch", CASE, "--set", f"duration_s={duration_s}",
           "--bag-dir", str(bag_dir), "--no-plots"] + extra
    t0, j0 = time.perf_counter(), cpu_jiffies()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=3600)
    wall, j1 = time.perf_counter() - t0, cpu_jiffies()
    from f18_sil.bag import read_bag

    bag = sorted(bag_dir.iterdir())[-1]
    c = read_bag(bag)
    run_id = bag.name
    rss = {}
    # each node's log in the run's folder (logs/), as the launcher writes it (older versions: a folder in /tmp)
    for log in [*bag.glob("logs/*.log"), *Path("/tmp").glob(f"f18-{run_id}-*/**/*.log")]:
        m = re.findall(r"peak_rss_kb=(\d+)", log.read_text(errors="replace"))
        if m:
            rss[log.stem] = int(m[-1]) / 1024
    mcap = next(bag.glob("*.mcap"))
    return {"rc": r.returncode, "launch_wall_s": wall, "host_steal_pct": steal_pct(j0, j1), "stats": c.loop_stats,
            "counts": c.counts,
            "bag_bytes": mcap.stat().st_size, "end": c.end_state, "rss_mb": rss,
            "expected": json.loads(c.metadata.get("f18_sil.end", {}).get("counts", "{}"))}


#: the phases of a simulate, timed in one child process as cmd_simulate runs them
SIMULATE_PHASES = r"""
import json, sys, time, tempfile
from pathlib import Path
T = time.perf_counter
t0 = T()
from f18_sil import cli
from f18_sil.core import scenario as sc
from f18_sil.core.closed_loop import simulate
from f18_sil.core.metrics import metrics_of_run
from f18_sil.core.preflight import check_reference
t1 = T()
scen = sc.load(sys.argv[1], [], "multirate")
check_reference(scen.config)
t2 = T()
res = simulate(scen.config, "multirate", "fast")
t3 = T()
m = metrics_of_run(res)
t4 = T()
with tempfile.TemporaryDirectory() as d:
    save = getattr(cli, "save_npz", None)  # (older versions: numpy's own)
    if save is None:
        import numpy as np
        np.savez_compressed(Path(d) / "timeseries.npz", **res.as_arrays())
    else:
        save(Path(d) / "timeseries.npz", res.as_arrays())
    t5 = T()
    from f18_sil.plots import plot_run
    t6 = T()
    plot_run(res.as_arrays(), d, scen.name, scenario=scen.resolved, end=("COMPLETED", ""))
    t7 = T()
print(json.dumps({"imports_s": t1 - t0, "scenario_and_preflight_s": t2 - t1, "loop_s": t3 - t2,
                  "metrics_s": t4 - t3, "timeseries_npz_s": t5 - t4, "matplotlib_import_s": t6 - t5,
                  "figures_s": t7 - t6}))
"""


def _whole(cmd: list[str], cwd: Path) -> tuple[float, subprocess.CompletedProcess]:
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=3600, cwd=cwd)
    return time.perf_counter() - t0, r


def command_rows(work: Path) -> list[dict]:
    """What a user waits for: whole commands, each a fresh process, and where the seconds of a simulate go."""
    rows = []
    wall, _ = _whole([sys.executable, "-c", "import f18_sil.cli"], work)
    rows.append({"stage": "command: python -c 'import f18_sil.cli' (interpreter and the CLI's imports)",
                 "wall_s": wall})
    for label, extra, target in (("f18-sil simulate, with figures", [], "<= 1.5 s whole"),
                                 ("f18-sil simulate --no-plots", ["--no-plots"], "<= 1.0 s whole")):
        out = work / f"sim{len(rows)}"
        wall, r = _whole([sys.executable, "-m", "f18_sil.cli", "simulate", CASE, "--out", str(out), "--quiet"]
                         + extra, work)
        m = re.search(r"simulated in ([0-9.]+) s wall", r.stdout)
        rows.append({"stage": f"command: {label} ({CASE}, 80 s)", "rc": r.returncode, "wall_s": wall,
                     "real_time_factor": 80.0 / wall, "loop_s_as_printed": float(m.group(1)) if m else None,
                     "target": target})
    r = subprocess.run([sys.executable, "-c", SIMULATE_PHASES, CASE], capture_output=True, text=True, timeout=3600,
                       cwd=work)
    phases = json.loads(r.stdout.strip().splitlines()[-1]) if r.returncode == 0 else {"error": r.stderr[-300:]}
    rows.append({"stage": f"command: simulate's phases ({CASE}, 80 s; one process)", **phases})
    for label, extra in (("f18-sil launch, duration 0.1 s, figures", []),
                         ("f18-sil launch, duration 0.1 s, --no-plots", ["--no-plots"])):
        bag_dir = work / f"launch{len(rows)}"
        wall, r = _whole([sys.executable, "-m", "f18_sil.cli", "launch", CASE, "--set", "duration_s=0.1",
                          "--bag-dir", str(bag_dir), "--quiet"] + extra, work)
        m = re.search(r"simulated in ([0-9.]+) s wall", r.stdout)
        rows.append({"stage": f"command: {label} (one process per node, recorded)", "rc": r.returncode,
                     "wall_s": wall, "graph_run_s_as_printed": float(m.group(1)) if m else None,
                     "target": "<= 3 s outside the loop"})
    for label, extra, target in (("f18-sil launch --composed --no-plots", ["--composed"], ">= 10x whole (<= 8 s)"),
                                 ("f18-sil launch --no-plots", [], ">= 5x whole (<= 16 s)")):
        bag_dir = work / f"launch{len(rows)}"
        wall, r = _whole([sys.executable, "-m", "f18_sil.cli", "launch", CASE, "--no-plots", "--bag-dir", str(bag_dir),
                          "--quiet"] + extra, work)
        m = re.search(r"loop timing: [0-9.]+ s simulated in ([0-9.]+) s wall", r.stdout)
        layout = "one process" if extra else "one process per node"
        rows.append({"stage": f"command: {label} ({CASE}, 80 s, {layout}, recorded)", "rc": r.returncode,
                     "wall_s": wall, "real_time_factor": 80.0 / wall,
                     "loop_s_as_printed": float(m.group(1)) if m else None, "target": target})
    sys.path.insert(0, str(ROOT / "scripts"))
    from launch_phases import trace_launch

    stage = "command: launch's phases (duration 0.1 s, figures, one process per node; traced)"
    try:
        traced = trace_launch([], CASE, 0.1)
        rows.append({"stage": stage, "whole_s": traced["whole_s"], "phases": dict(traced["phases"]),
                     "processes": traced["processes"], "f18_sil": traced["f18_sil"]})
    except (RuntimeError, ValueError) as exc:
        rows.append({"stage": stage, "error": str(exc)[-300:]})
    return rows


def _version() -> str:
    """The checkout's commit (and "+changes" when its tree differs), or "unknown"."""
    try:
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, timeout=30).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=30).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return (head + ("+changes" if dirty else "")) if head else "unknown"


def command_rows_in_temp() -> list[dict]:
    import tempfile

    added = {k: os.environ.pop(k) for k in ADDED_ENV if k in os.environ}  # the user's environment for the commands
    try:
        with tempfile.TemporaryDirectory(prefix="f18-bench-") as work:
            return command_rows(Path(work))
    finally:
        os.environ.update(added)


def adjacent_bound_us(where: str, n: int) -> float:
    """The bound's round trip measured now, beside a graph row: on a shared host the round trip at the start of the
    bench can differ from the one a row meets minutes later (195 to 898 us across processes within one evening
    here), and a ratio to it then says more about the host than about the graph. As the row's loop goes: between
    processes taken in the receive threads with the launch's Fast DDS profile (f18_sil.ros.delivery), within one
    process through the EventsExecutor."""
    from f18_sil.ros.launch import child_env, domain_lease

    with domain_lease() as d:
        if where == "two processes":
            with launch_profile_env(d) as env:
                return round_trip_us(where, "listener", n, env)
        return round_trip_us(where, "events", n, child_env(d))


def graph_rows(duration_s: float, n_round_trips: int, work: Path, max_steal_pct: float | None = None,
               max_wait_s: float = 600.0) -> list[dict]:
    from f18_sil.core.schedule import Schedule

    rows = []
    for label, extra, bound_where in (("graph lockstep, multi-process", [], "two processes"),
                                      ("graph lockstep, composed", ["--composed"], "one process"),
                                      # the composed nodes over DDS, as between processes (before f18_sil.ros.intra)
                                      ("graph lockstep, composed over DDS", ["--composed", "--composed-over-dds"],
                                       "one process"),
                                      ("graph lockstep, multi-process, zstd", ["--compression", "zstd"],
                                       "two processes"),
                                      ("graph lockstep, outer+inner in one process", ["--group", "outer,inner"],
                                       "two processes"),
                                      ("graph real time x1, multi-process", ["--real-time", "1"], None),
                                      # the same with a computational delay of one plant step: 2 ms for each command
                                      ("graph real time x1, multi-process, command delay 1 step",
                                       ["--real-time", "1", "--set", "rates.command_delay_steps=1"], None),
                                      # the same with the outer and inner nodes in one process: omega_v_cmd, the
                                      # extra hop of the outer steps, stays in that process
                                      ("graph real time x1, outer+inner in one process, command delay 1 step",
                                       ["--real-time", "1", "--set", "rates.command_delay_steps=1", "--group",
                                        "outer,inner"], None)):
        print(f"{label} ...", flush=True)
        quiet = wait_for_quiet_host(max_steal_pct, max_wait_s)
        # the bound right before the row and right after it: the row's ratio takes their mean
        bounds = [adjacent_bound_us(bound_where, n_round_trips)] if bound_where else []
        res = _launch(extra, work / re.sub(r"\W+", "_", label), duration_s)
        if bound_where:
            bounds.append(adjacent_bound_us(bound_where, n_round_trips))
        st = res["stats"]
        n_inner = int(duration_s * 500)
        # a run that ended early is compared with the steps it reached, not with the planned ones; an abort at step
        # k publishes no final partial block (that is the last step's), so count the whole outer periods up to k
        n_end = int(round(min(duration_s, st.get("sim_s") or duration_s) * 1000))
        if res["end"] != "COMPLETED":
            n_end -= n_end % 20
        exp = Schedule(1e-3, 2, 20, 0, n_end).expected_counts()
        row = {"stage": label, "end": res["end"], "sim_s": st.get("sim_s"), "wall_s": st.get("wall_s"),
               "real_time_factor": st.get("real_time_factor_achieved"),
               # the whole command (start-up, the run, shutdown, the bag's metrics; no figures) beside the loop
               "whole_process_s": res["launch_wall_s"],
               "whole_real_time_factor": duration_s / res["launch_wall_s"] if res["launch_wall_s"] else None,
               "inner_latency_p50_ms": st.get("inner", {}).get("latency", {}).get("p50_ms"),
               "inner_latency_p99_ms": st.get("inner", {}).get("latency", {}).get("p99_ms"),
               "inner_period_p99_ms": st.get("inner", {}).get("period", {}).get("p99_ms"),
               # at outer steps the inner command waits for the outer one: one more hop and the outer law
               "inner_latency_at_outer_steps_p50_ms":
                   st.get("inner", {}).get("latency_at_outer_steps", {}).get("p50_ms"),
               "inner_latency_at_outer_steps_p99_ms":
                   st.get("inner", {}).get("latency_at_outer_steps", {}).get("p99_ms"),
               # lost: on the topics every mode publishes in full (the plant's and the reference's); in real time a
               # controller that falls behind skips samples, so its commands are "produced", not "lost"
               "messages_lost": sum(max(0, exp[t] - res["counts"].get(t, 0)) for t in exp
                                    if t.endswith(("/clock", "/state", "/reference", "/odom"))),
               "commands_produced_of_lockstep": f"{res['counts'].get('/f18/surface_cmd', 0)}/{exp['/f18/surface_cmd']}",
               "recorder_msgs_per_s": sum(res["counts"].values()) / st["wall_s"] if st.get("wall_s") else None,
               "bag_mb_per_sim_min": res["bag_bytes"] / 1e6 * 60.0 / duration_s,
               "peak_rss_mb": res["rss_mb"], "host_steal_pct": res["host_steal_pct"], **quiet}
        if bound_where and st.get("wall_s"):
            # the protocol's critical path per inner step: one plant->inner->plant round trip, plus at every 10th
            # step plant->outer->inner (one more round trip's worth of hops)
            trips = n_inner * 1.1
            bound_us = sum(bounds) / len(bounds)
            row.update({"bound": f"round trip, {bound_where}, events", "bound_round_trip_us_before": bounds[0],
                        "bound_round_trip_us_after": bounds[1], "bound_round_trip_us": bound_us,
                        "ratio_to_bound": st["wall_s"] / (trips * bound_us * 1e-6)})
            row["target"] = (">= 25x real time; whole >= 10x, <= 1.5x the floor" if label == "graph lockstep, composed"
                             else "(for comparison: the composed graph before its loop went within the process)"
                             if "over DDS" in label else ">= 5x real time whole, <= 1.5x bound")
        if "real time" in label:
            inner = st.get("inner", {})
            outer = st.get("outer", {})
            row.update({"missed_inner": inner.get("missed_deadlines"), "deadlines_inner": inner.get("deadlines"),
                        "missed_outer": outer.get("missed_deadlines"), "deadlines_outer": outer.get("deadlines"),
                        "inner_latency_max_ms": inner.get("latency", {}).get("max_ms"),
                        "inner_period_p50_ms": inner.get("period", {}).get("p50_ms"),
                        "jitter_p99_ms": inner.get("jitter_p99_ms"),
                        "target": "inner period p99 within 0.5 ms of 2 ms, no missed deadline"})
        rows.append(row)
    return rows


def _f(v, fmt: str = ".3g") -> str:
    return "-" if v is None else (format(v, fmt) if isinstance(v, (int, float)) else str(v))


def table(rows: list[dict]) -> str:
    """One line per stage: the headline numbers and the target."""
    lines = []
    for r in rows:
        st = r["stage"]
        if "round_trip_us" in r:
            res = f"round trip {_f(r['round_trip_us'])} us"
        elif "calls" in r:  # the dispatch row: one call per entry
            res = ", ".join(f"{k} {_f(v)}" for k, v in r.items() if k.endswith("[us]"))
        elif st.startswith("core"):
            res = (f"{_f(r['wall_s'])} s wall, x{_f(r['real_time_factor'])} real time, "
                   f"{_f(r['us_per_plant_derivative'])} us/derivative")
        elif st.startswith("batch"):
            res = (f"{r['runs']} runs in {_f(r['wall_s'])} s on {r['workers']} workers ({_f(r['runs_per_min'])}/min); "
                   f"1000 runs: {_f(r['projected_1000_runs_s'])} s")
        elif st.startswith("graph"):
            res = f"{r.get('end')}, x{_f(r.get('real_time_factor'))} real time"
            if r.get("whole_real_time_factor"):
                res += f" (whole command x{_f(r['whole_real_time_factor'])})"
            if "ratio_to_bound" in r:
                res += (f", {_f(r['ratio_to_bound'])}x bound (round trip {_f(r['bound_round_trip_us_before'])}/"
                        f"{_f(r['bound_round_trip_us_after'])} us before/after)")
            res += f", inner latency p50/p99 {_f(r.get('inner_latency_p50_ms'))}/{_f(r.get('inner_latency_p99_ms'))} ms"
            if "missed_inner" in r:
                res += (f", missed {r['missed_inner']}/{r['deadlines_inner']} inner, "
                        f"{r.get('missed_outer')}/{r.get('deadlines_outer')} outer, "
                        f"period p99 {_f(r['inner_period_p99_ms'])} ms")
            res += f", lost {r.get('messages_lost')}, {_f(r.get('bag_mb_per_sim_min'))} MB/sim min"
            if r.get("host_steal_pct") is not None:
                res += f", host steal {r['host_steal_pct']:.1f}%"
            if r.get("quiet_host") is False:
                res += (f" (started at {_f(r.get('steal_probe_pct'), '.1f')}% after waiting "
                        f"{r['waited_for_quiet_host_s']} s)")
        elif "phases" in r:
            res = f"whole {_f(r['whole_s'])} s: " + ", ".join(f"{k} {_f(v)}" for k, v in r["phases"].items())
        else:
            res = ", ".join(f"{k} {_f(v)}" for k, v in r.items() if k != "stage")
        lines.append((st, res, r.get("target", "")))
    w0 = max(len(a) for a, _, _ in lines)
    w1 = max(len(b) for _, b, _ in lines)
    out = [f"{'stage':<{w0}}  {'result':<{w1}}  target", "-" * (w0 + w1 + 10)]
    out += [f"{a:<{w0}}  {b:<{w1}}  {c}" for a, b, c in lines]
    return "\n".join(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short runs (10 s core, 5 s graph)")
    ap.add_argument("--out", default=None,
                    help="the JSON file to write: a new one, or one this script wrote before (with --overwrite); "
                         "default docs/bench.json, with --commands docs/bench_commands.json")
    ap.add_argument("--overwrite", action="store_true", help="replace --out if this script wrote it before")
    ap.add_argument("--batch", type=int, default=None, metavar="N",
                    help="runs in the batch campaign row (default 1000; --quick: 40)")
    ap.add_argument("--max-steal", type=float, default=None, metavar="PCT",
                    help="before each graph row, wait until a 5 s probe with every core busy shows at most PCT%% "
                         "host steal (a VM shared with other tenants); default: run at once")
    ap.add_argument("--max-wait", type=float, default=600.0, metavar="S",
                    help="with --max-steal: the longest wait per row, then the row runs anyway (default 600)")
    ap.add_argument("--cluster", action="store_true",
                    help="only the campaign rows: the process pool against a local Dask cluster (--batch runs), "
                         "into --out (default docs/bench_cluster.json)")
    ap.add_argument("--commands", action="store_true",
                    help="only the whole-command rows (simulate, launch, imports, a launch's phases), into --out")
    ap.add_argument("--label", default=None, help="the version's name in the JSON (default: the checkout's commit; "
                    "give one when PYTHONPATH puts another checkout's code first, for an A/B of two versions)")
    args = ap.parse_args()
    args.out = args.out or str(ROOT / "docs" / ("bench_commands.json" if args.commands else
                                                "bench_cluster.json" if args.cluster else "bench.json"))
    if args.max_steal is not None and not 0.0 <= args.max_steal <= 100.0:
        ap.error(f"--max-steal = {args.max_steal:g} is out of range; allowed: [0, 100] (percent)")
    if not 0.0 <= args.max_wait <= 86400.0:
        ap.error(f"--max-wait = {args.max_wait:g} is out of range; allowed: [0, 86400] (seconds)")
    from f18_sil.core.errors import F18SilError
    from f18_sil.core.safe_io import OutputFiles

    try:  # before any row runs: an --out the script may not write is refused at once
        out_file, out_name = OutputFiles.for_file(args.out, "--out", args.overwrite, "bench")
        out_file.check([out_name])
    except F18SilError as exc:
        ap.error(str(exc))
    args.batch = args.batch or (40 if args.quick else 1000)
    core_s, graph_s, n_rt = (10.0, 5.0, 500) if args.quick else (80.0, 80.0, 3000)
    from f18_sil.ros.launch import domain_lease

    import tempfile

    j0 = cpu_jiffies()
    if args.cluster:
        rows = cluster_rows(args.batch, core_s)
    elif args.commands:
        rows = command_rows_in_temp()
    else:
        rows = core_rows(core_s)
        j0 = cpu_jiffies()
        with domain_lease() as d:
            if args.max_steal is not None:
                print("bound and floor rows ...", flush=True)
                wait_for_quiet_host(args.max_steal, args.max_wait)
            rows += round_trip_rows(n_rt, d)
            rows += skeleton_rows(10 * n_rt, d)
        rows += command_rows_in_temp()
        with tempfile.TemporaryDirectory(prefix="f18-bench-") as work:
            rows += graph_rows(graph_s, n_rt, Path(work), args.max_steal, args.max_wait)
        rows += batch_rows(args.batch, core_s)
        rows.append({"stage": "this process",
                     "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024})
    out = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
           "date": time.strftime("%Y-%m-%d %H:%M"), "quick": args.quick and not args.commands,
           "commands_only": args.commands, "version": args.label or _version(),
           "host_steal_pct": steal_pct(j0, cpu_jiffies()), "rows": rows}
    out_file.write_text(out_name, json.dumps(out, indent=1))
    print(table(rows))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
