"""The launcher: ``f18-sil launch SCENARIO [--set k=v ...] [--bag-dir DIR] [--domain-id N] [--composed]``.

It validates the scenario (exit 2 on bad input, before anything starts), writes one ROS parameters file and a run
manifest, picks a ROS domain no other launch on this machine holds (a lock file per domain id), starts each node as
its own process the way ``ros2 run`` would (console scripts with ``--ros-args -r __ns:=/f18 --params-file ...``),
each in its own process group, waits for the plant to end the run, lets the recorder close the bag, stops every other
process (SIGINT, then SIGTERM, then SIGKILL on a budget), and prints the metrics from the bag beside the paper's.
Exit code 0 only if the run completed.
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import yaml

from f18_sil.core import scenario as sc

ROLES = ("recorder", "reference", "outer", "inner", "plant")  # start order: the plant (owner of time) last
DOMAIN_IDS = range(1, 102)  # 0 is the default domain others use; 101 is the last id valid with the default ports


@dataclass
class RunSetup:
    run_id: str
    bag_dir: Path
    work_dir: Path
    params_file: Path
    manifest_file: Path
    manifest: dict[str, Any]
    scenario: sc.Scenario
    lockstep_timeout_s: float = 10.0  # the plant's watchdog threshold (--node-param lockstep_timeout_s)


def prepare_run(scen: sc.Scenario, bag_root: Path, run_id: str | None = None, compression: str = "none",
                engine: str = "fast", node_params: dict[str, Any] | None = None) -> RunSetup:
    from f18_sil.ros.rosparams import write_params_file
    from f18_sil.ros.run import expected_counts

    cfg = scen.config
    run_id = run_id or f"{scen.name}-{time.strftime('%Y%m%dT%H%M%S', time.gmtime())}-{os.getpid()}"
    bag_dir = Path(bag_root) / run_id
    if bag_dir.exists():
        raise sc.ScenarioError(f"bag folder {bag_dir} exists already; pick another --bag-dir or run id")
    work = Path(tempfile.mkdtemp(prefix=f"f18-{run_id}-"))
    params_file = write_params_file(scen.resolved, work / "params.yaml", {"engine": engine, **(node_params or {})})
    r = cfg.rates
    manifest = {
        "run_id": run_id, "bag_dir": str(bag_dir), "dt_ns": round(1e9 / r.plant_hz),
        "expected_counts": expected_counts(cfg.duration_s, r.plant_hz, r.inner_hz, r.outer_hz),
        "scenario_yaml": yaml.safe_dump(scen.resolved, sort_keys=False),
        "params_json": json.dumps(cfg.truth.to_dict()), "compression": compression, "engine": engine,
        # measured: 35 MB per simulated minute uncompressed; the recorder refuses to start below 1 MB per second
        "expected_bag_bytes": int(cfg.duration_s * 1.0e6),
    }
    mf = work / "manifest.yaml"
    mf.write_text(yaml.safe_dump(manifest, sort_keys=False))
    return RunSetup(run_id, bag_dir, work, params_file, mf, manifest, scen,
                    float((node_params or {}).get("lockstep_timeout_s", 10.0)))


@contextlib.contextmanager
def domain_lease(requested: int | None = None) -> Iterator[int]:
    """An exclusive ROS_DOMAIN_ID for this launch: a flock on /tmp/f18-sil-domain-<id>.lock, held until exit."""
    ids = [requested] if requested is not None else list(DOMAIN_IDS)
    for d in ids:
        fh = open(f"/tmp/f18-sil-domain-{d}.lock", "w")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            continue
        try:
            yield d
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
            fh.close()
        return
    raise sc.ScenarioError(f"no free ROS domain id in {ids[0]}..{ids[-1]} (another launch holds each)")


def child_env(domain_id: int) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; it would override the range above
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    return env


def _script(name: str) -> list[str]:
    exe = Path(sys.executable).parent / name
    if exe.exists():
        return [str(exe)]
    found = shutil.which(name)
    return [found] if found else [sys.executable, "-c", f"import sys; from f18_sil.ros.run import "
                                                        f"{name[4:]}_main as m; sys.exit(m())"]


GROUPABLE = ("reference", "outer", "inner")


def parse_group(text: str | None) -> tuple[str, ...]:
    """``--group`` ROLES: two or more of the controller nodes, comma-separated, each once. The plant keeps its own
    process (it paces real time between events) and so does the recorder (time-shared in real time)."""
    if not text:
        return ()
    roles = tuple(r.strip() for r in text.split(","))
    if len(roles) < 2 or len(set(roles)) != len(roles) or not set(roles) <= set(GROUPABLE):
        raise sc.ScenarioError(f"--group = {text!r} is out of range; allowed: two or three of {list(GROUPABLE)}, "
                               "comma-separated, each once (e.g. outer,inner)")
    return tuple(r for r in GROUPABLE if r in roles)


def node_command(role: str, setup: RunSetup, namespace: str = "/f18", real_time_factor: float = 0.0,
                 group: tuple[str, ...] = ()) -> list[str]:
    """The command line of one node's process, as ``ros2 run`` would start it; with ``group``, the one process of
    those controller nodes (``python -m f18_sil.ros.group ROLES``)."""
    cmd = [sys.executable, "-m", "f18_sil.ros.group", ",".join(group)] if group else _script(f"f18-{role}")
    if role == "recorder":
        cmd += ["--manifest", str(setup.manifest_file)]
    cmd += ["--ros-args", "-r", f"__ns:={namespace}", "--params-file", str(setup.params_file)]
    if role != "plant":
        cmd += ["-p", "use_sim_time:=true"]
    elif real_time_factor:
        cmd += ["-p", f"real_time_factor:={float(real_time_factor)}"]
    return cmd


def _die_with_parent() -> None:
    """preexec_fn: the child gets SIGTERM if the launcher dies (no orphaned node left in a domain)."""
    import ctypes

    PR_SET_PDEATHSIG = 1
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def stop(proc: subprocess.Popen, budget_s: float = 5.0) -> int:
    """SIGINT, then SIGTERM, then SIGKILL to the process group, each with a share of the budget. Each signal is
    followed by SIGCONT, so that a stopped (SIGSTOP) node handles it instead of holding it pending."""
    for sig, share in ((signal.SIGINT, 0.6), (signal.SIGTERM, 0.3), (signal.SIGKILL, 0.1)):
        if proc.poll() is not None:
            break
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)
            os.killpg(proc.pid, signal.SIGCONT)
        try:
            proc.wait(timeout=max(0.2, budget_s * share))
        except subprocess.TimeoutExpired:
            continue
    return proc.wait()


def _fifo(priority: int) -> None:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))


def rt_priority_allowed(priority: int) -> str | None:
    """None if a child of this process may run at SCHED_FIFO ``priority``, else why not (no CAP_SYS_NICE, no
    RLIMIT_RTPRIO, or no SCHED_FIFO on this OS)."""
    if not hasattr(os, "SCHED_FIFO"):
        return "this OS has no SCHED_FIFO"
    try:
        subprocess.run(["true"], preexec_fn=functools.partial(_fifo, priority), check=True, timeout=10)
    except (subprocess.SubprocessError, OSError) as exc:
        return f"SCHED_FIFO priority {priority} refused ({exc})"
    return None


def launch_processes(setup: RunSetup, domain_id: int, timeout_s: float, log_dir: Path,
                     real_time_factor: float = 0.0, rt_priority: int = 0,
                     group: tuple[str, ...] = ()) -> tuple[int, dict[str, int]]:
    """Start the five processes (the roles in ``group`` share one); return (plant exit code, every role's exit
    code)."""
    env = child_env(domain_id)
    procs: dict[str, subprocess.Popen] = {}
    logs = {}
    log_dir.mkdir(parents=True, exist_ok=True)
    try:
        for role in ROLES:
            if role in group and group[0] in procs:
                procs[role] = procs[group[0]]  # the group's process, started with its first role (same order)
                continue
            name = "+".join(group) if role in group else role
            logs[name] = open(log_dir / f"{name}.log", "w")
            # real time: the loop's nodes go to SCHED_FIFO once started (f18_sil.ros.run.raise_priority); the
            # recorder stays time-shared (KEEP_ALL buffers it)
            prio = rt_priority if real_time_factor and role != "recorder" else 0
            procs[role] = subprocess.Popen(node_command(role, setup, real_time_factor=real_time_factor,
                                                        group=group if role in group else ()),
                                           env=dict(env, F18_RT_PRIORITY=str(prio)), stdout=logs[name],
                                           stderr=subprocess.STDOUT, start_new_session=True,
                                           preexec_fn=_die_with_parent)
        deadline = time.monotonic() + timeout_s
        plant_rc = None
        while plant_rc is None:
            plant_rc = procs["plant"].poll()
            # a controller gone before the plant: the run cannot complete (the recorder may finish first: it closes
            # as soon as the end state and every message are in, while the plant still waits for acknowledgements)
            if plant_rc is None and procs["recorder"].poll() not in (None, 0):
                # the recording failed (a write error, a full disk): a run that cannot be recorded is stopped
                stop(procs["plant"])
                plant_rc = 3
                break
            early = [r for r in ("reference", "outer", "inner") if procs[r].poll() is not None]
            if early and plant_rc is None:
                # a controller is gone: the plant's own watchdog ends the run, naming the missing command; give it
                # its threshold (a node that refused its parameters exits at once: no need to wait then)
                refused = any(procs[r].returncode == 2 for r in early)
                wait_s = 0.5 if refused else setup.lockstep_timeout_s + 2.0
                try:
                    plant_rc = procs["plant"].wait(timeout=wait_s)
                except subprocess.TimeoutExpired:
                    stop(procs["plant"])
                    plant_rc = 2 if refused else 3
                break
            if plant_rc is None and time.monotonic() > deadline:
                stop(procs["plant"])
                plant_rc = 3
                break
            time.sleep(0.05)
        # the recorder closes by itself once the end state and every message are in; a plant that ended abnormally
        # (killed, crashed) may never have sent its end state: then the recorder is stopped after a short grace
        try:
            procs["recorder"].wait(timeout=20.0 if plant_rc in (0, 2, 3) else 2.0)
        except subprocess.TimeoutExpired:
            pass
        codes = {}
        for role in ("inner", "outer", "reference", "plant", "recorder"):  # the recorder stops last
            codes[role] = stop(procs[role])
        return plant_rc, codes
    finally:
        for p in procs.values():
            if p.poll() is None:
                stop(p, 1.0)
        for f in logs.values():
            f.close()


NODE_PARAMS = {"lockstep_timeout_s": float, "start_timeout_s": float, "max_held_steps": int,
               "inject_nan_state_at_step": int, "inject_nan_command_at_step": int}


def parse_node_params(items: list[str]) -> dict[str, Any]:
    """``NAME=VALUE`` node parameters outside the scenario (liveness thresholds, fault injection)."""
    out: dict[str, Any] = {}
    for item in items:
        name, _, raw = item.partition("=")
        if name not in NODE_PARAMS:
            raise sc.ScenarioError(f"--node-param {item!r}: unknown name; allowed: {sorted(NODE_PARAMS)}")
        try:
            out[name] = NODE_PARAMS[name](raw)
        except ValueError:
            raise sc.ScenarioError(f"--node-param {item!r}: {raw!r} is not a {NODE_PARAMS[name].__name__}") from None
    return out


def cmd_launch(args: Any) -> int:
    from f18_sil.bag import BagError, bag_metrics, read_bag
    from f18_sil.core.metrics import PAPER_RESULTS, metrics_table

    if "ROS_LOCALHOST_ONLY" in os.environ:
        print("f18-sil launch: ROS_LOCALHOST_ONLY is set; it is deprecated in Jazzy and overrides "
              "ROS_AUTOMATIC_DISCOVERY_RANGE: unset it (the launcher isolates each run itself)", file=sys.stderr)
        return 2
    try:
        scen = sc.load(args.scenario, args.set, "multirate")
        from f18_sil.core.preflight import check_reference

        check_reference(scen.config)  # condition (14) along the whole reference, before any node starts
        group = parse_group(getattr(args, "group", None))
        if group and args.composed:
            raise sc.ScenarioError("--group and --composed exclude each other (--composed puts every node in one "
                                   "process)")
        if not 0 <= args.rt_priority <= 99:
            raise sc.ScenarioError(f"--rt-priority = {args.rt_priority} is out of range; allowed: 0 (off) .. 99")
        if args.domain_id is not None and args.domain_id not in DOMAIN_IDS:
            raise sc.ScenarioError(f"--domain-id = {args.domain_id} is out of range; allowed: 1..101")
        setup = prepare_run(scen, Path(args.bag_dir), compression=args.compression,
                            engine=getattr(args, "engine", "fast"),
                            node_params=parse_node_params(getattr(args, "node_param", None) or []))
        Path(args.bag_dir).mkdir(parents=True, exist_ok=True)
        free, need = shutil.disk_usage(args.bag_dir).free, setup.manifest["expected_bag_bytes"]
        if free < need:
            raise sc.ScenarioError(f"--bag-dir {args.bag_dir}: {free / 1e6:.0f} MB free; the run needs about "
                                   f"{need / 1e6:.0f} MB (1 MB per simulated second)")
    except sc.ScenarioError as exc:
        print(f"f18-sil launch: {exc}", file=sys.stderr)
        return 2
    rt_priority = 0
    if args.real_time:
        rt_priority = args.rt_priority
        why = rt_priority_allowed(rt_priority) if rt_priority else None
        if why:
            print(f"f18-sil launch: {why}: the nodes run time-shared (expect more missed deadlines)", file=sys.stderr)
            rt_priority = 0
    if setup.manifest["engine"] == "fast":
        from f18_sil.core.fast import warm_up

        try:
            took = warm_up(scen.config)  # the nodes then load the compiled code instead of all compiling at once
        except OSError as exc:  # the cache cannot be written (a full disk, a file-size limit): nothing started
            print(f"f18-sil launch: cannot write the compiled-code cache ({exc}); free space in "
                  f"~/.cache/f18-sil or run with --engine reference", file=sys.stderr)
            return 2
        if took > 2.0:
            print(f"compiled the fast path in {took:.0f} s (once per version of the sources)", flush=True)
    t0 = time.perf_counter()
    try:
        with domain_lease(args.domain_id) as domain:
            layout = ("composed" if args.composed else f"{'+'.join(group)} in one process, the others one each"
                      if group else "one process per node")
            print(f"{setup.run_id}: ROS_DOMAIN_ID={domain}, bag {setup.bag_dir}, {layout}", flush=True)
            if args.composed:
                env = child_env(domain)
                cmd = [sys.executable, "-m", "f18_sil.ros.composed", str(setup.manifest_file), str(setup.params_file),
                       str(args.real_time or 0.0)]
                with open(setup.work_dir / "composed.log", "w") as log:
                    proc = subprocess.Popen(cmd, env=dict(env, F18_RT_PRIORITY=str(rt_priority)), stdout=log,
                                            stderr=subprocess.STDOUT, start_new_session=True,
                                            preexec_fn=_die_with_parent)
                    try:
                        plant_rc = proc.wait(timeout=args.timeout)
                    except subprocess.TimeoutExpired:
                        plant_rc = stop(proc) or 3
                codes = {"composed": plant_rc}
            else:
                plant_rc, codes = launch_processes(setup, domain, args.timeout, setup.work_dir / "logs",
                                                   args.real_time or 0.0, rt_priority, group)
    except sc.ScenarioError as exc:
        print(f"f18-sil launch: {exc}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - t0
    if plant_rc == 2:
        print(f"f18-sil launch: a node refused its parameters; logs in {setup.work_dir}", file=sys.stderr)
        _print_logs(setup.work_dir)
        return 2
    try:
        contents = read_bag(setup.bag_dir)
    except BagError as exc:
        print(f"f18-sil launch: run ended (codes {codes}) but the bag is unreadable: {exc}", file=sys.stderr)
        _print_logs(setup.work_dir)
        return 3 if plant_rc == 3 else 1
    metrics = bag_metrics(contents)
    (setup.bag_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    if not args.no_plots:
        from f18_sil.plots import plot_run

        plot_run(contents.series, setup.bag_dir / "figures", scen.name)
    paper = PAPER_RESULTS.get(scen.name)
    mode = f"real time x{args.real_time:g}" if args.real_time else "lockstep"
    cols = {"paper": paper, f"ours (graph, {mode})": metrics} if paper else {f"ours (graph, {mode})": metrics}
    sim = metrics["t_final_s"]
    print(f"{setup.run_id}: {contents.end_state} ({contents.reason}); {sim:.2f} s simulated in {wall:.1f} s wall "
          f"({sim / wall:.2f}x real time); exit codes {codes}")
    print(metrics_table(cols))
    print(f"bag: {setup.bag_dir}")
    if contents.loop_stats:
        print(format_loop_stats(contents.loop_stats))
    if contents.end_state != "COMPLETED":
        _print_logs(setup.work_dir)
    if contents.end_state == "COMPLETED" and plant_rc == 0:
        return 0
    # a node that failed on its own (exit 1: an internal error) is an internal error; anything else that ended the
    # run early (a fault, a killed or stopped node, a failed recording) is an abort
    return 1 if 1 in codes.values() else 3


def format_loop_stats(st: dict[str, Any]) -> str:
    """Loop timing as seen from the plant (steady clock)."""
    lines = [f"loop timing: {st.get('sim_s', 0):.2f} s simulated in {st.get('wall_s', 0):.2f} s wall "
             f"(x{st.get('real_time_factor_achieved', 0):.2f} real time"
             + (f", requested x{st['real_time_factor_requested']:g}" if st.get("real_time_factor_requested") else
                ", lockstep") + ")"]
    for loop in ("inner", "outer"):
        d = st.get(loop, {})
        lat, per = d.get("latency", {}), d.get("period", {})
        row = f"  {loop}: latency state->command p50/p99/max {lat.get('p50_ms', float('nan')):.3f}/" \
              f"{lat.get('p99_ms', float('nan')):.3f}/{lat.get('max_ms', float('nan')):.3f} ms"
        if per:
            row += f"; period p50/p99/max {per['p50_ms']:.3f}/{per['p99_ms']:.3f}/{per['max_ms']:.3f} ms " \
                   f"(nominal {d.get('nominal_period_ms', 0):.3f})"
        if "missed_deadlines" in d:
            row += f"; jitter p99 {d.get('jitter_p99_ms', 0):.3f} ms; missed {d['missed_deadlines']}/{d['deadlines']}"
        lines.append(row)
        at_outer = d.get("latency_at_outer_steps")
        if at_outer:
            lines.append(f"    at outer steps (the inner command waits for the outer one): latency p50/p99/max "
                         f"{at_outer['p50_ms']:.3f}/{at_outer['p99_ms']:.3f}/{at_outer['max_ms']:.3f} ms")
    if "plant_step_lateness" in st and st["plant_step_lateness"]:
        late = st["plant_step_lateness"]
        lines.append(f"  plant step lateness p50/p99/max {late['p50_ms']:.3f}/{late['p99_ms']:.3f}/"
                     f"{late['max_ms']:.3f} ms")
    return "\n".join(lines)


def _print_logs(work_dir: Path, tail: int = 15) -> None:
    for log in sorted(work_dir.rglob("*.log")):
        lines = log.read_text(errors="replace").splitlines()[-tail:]
        if lines:
            print(f"--- {log.name} (last {len(lines)} lines)", file=sys.stderr)
            print("\n".join(lines), file=sys.stderr)
