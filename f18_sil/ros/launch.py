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
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from collections.abc import Callable
from typing import Any, Iterator

import yaml

from f18_sil import own_process
from f18_sil.core import scenario as sc
from f18_sim.core.errors import F18SilError as F18SilErrorBase

ROLES = ("recorder", "reference", "outer", "inner", "plant")  # start order: the plant (owner of time) last
WORK_DIR_NAME = ".launch"  # inside the run folder: the parameters file, the manifest, the abort reason
POLL_S = 0.02  # how often the launcher looks at its children: a death is seen within this
RECORDER_GRACE_S = 20.0  # after the plant's end: the recorder closes by itself within this, or is stopped
STOPPED_S = 0.5  # a node stopped (SIGSTOP, state T) this long is a hung node: the run is ended
DOMAIN_IDS = range(1, 102)  # 0 is the default domain others use; 101 is the last id valid with the default ports


#: The Fast DDS profile of a launch's processes (unless the user names one; numbers: docs/PERFORMANCE.md).
#: Participants: 30 initial announcements 100 ms apart instead of 5. A launch starts five participants over one to
#: two seconds on two cores; one whose five announcements came before another's receiver listened was found only
#: at the next periodic one, 3 s later.
#: Writers: NACKs for a sample ignored for 5 ms after it was sent (``nackSupressionDuration``, Fast DDS's default
#: 0). With 0, every sample to a reliable reader starts a timer that expires at once and wakes the writer's event
#: thread, which then contends for the writer's lock with the next write: two to three wake-ups per inner step in
#: each of the plant and inner processes. A sample lost on the way is sent again after at most 5 ms instead of at
#: once; nothing else changes (reliability, the KEEP_ALL back-pressure).
NACK_SUPPRESSION_NS = 5_000_000
#: Writers: a heartbeat every 100 ms while a reader has not acknowledged everything (Fast DDS's default: 3 s). A
#: reader that falls behind (a loaded host; the recorder beside a loop at SCHED_FIFO) can lose samples at its
#: shared-memory port, and learns of the gap only from a heartbeat: at 3 s, a recorder on one core beside the
#: lockstep loop at SCHED_FIFO closed its 10 s run with 483 of its 501 /clock messages missing (the plant had
#: gone); at 100 ms it completed.
HEARTBEAT_PERIOD_NS = 100_000_000


def fastdds_profile(nack_suppression_ns: int = NACK_SUPPRESSION_NS) -> str:
    """:data:`FASTDDS_PROFILE`, or the same with another ``nackSupressionDuration`` (0: Fast DDS's own)."""
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="f18_sil_launch" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <initialAnnouncements>
              <count>30</count>
              <period><sec>0</sec><nanosec>100000000</nanosec></period>
            </initialAnnouncements>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="f18_sil_writers" is_default_profile="true">
      <times>
        <nackSupressionDuration><sec>0</sec><nanosec>{int(nack_suppression_ns)}</nanosec></nackSupressionDuration>
        <heartbeatPeriod><sec>0</sec><nanosec>{HEARTBEAT_PERIOD_NS}</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
"""


FASTDDS_PROFILE = fastdds_profile()
PROFILE_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")  # Fast DDS 2.x, 3.x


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
                engine: str = "fast", node_params: dict[str, Any] | None = None,
                foxglove_port: int | None = None, nodes: dict[str, str] | None = None,
                foxglove_wait: bool = False) -> RunSetup:
    from f18_sil.core.safe_io import OutputError
    from f18_sil.ros.rosparams import write_params_file
    from f18_sil.core.closed_loop import schedule_of

    cfg = scen.config
    run_id = run_id or f"{scen.name}-{time.strftime('%Y%m%dT%H%M%S', time.gmtime())}-{os.getpid()}"
    bag_dir = Path(bag_root) / run_id
    try:
        Path(bag_root).mkdir(parents=True, exist_ok=True)
        bag_dir.mkdir()  # exclusive: a run never writes into a folder it did not create
    except FileExistsError:
        raise OutputError(f"bag folder {str(bag_dir)!r} exists already; pick another --bag-dir or run id") from None
    except OSError as exc:
        raise OutputError(f"--bag-dir = {str(bag_root)!r}: the run folder cannot be created: {exc.strerror}") from None
    # the launch's own files (parameters, manifest, abort reason): inside the run folder, removed at the end
    work = bag_dir / WORK_DIR_NAME
    try:
        work.mkdir()
        params_file = write_params_file(scen.resolved, work / "params.yaml",
                                        {"engine": engine, **(node_params or {})})
        mf = work / "manifest.yaml"
        r = cfg.rates
        manifest = {
            "run_id": run_id, "bag_dir": str(bag_dir), "dt_ns": round(1e9 / r.plant_hz),
            "expected_counts": schedule_of(cfg).expected_counts(),
            "scenario_yaml": yaml.safe_dump(scen.resolved, sort_keys=False),
            "params_json": json.dumps(cfg.truth.to_dict()), "compression": compression, "engine": engine,
            # the recorder refuses to start below 1 MB free per simulated second (docs/PERFORMANCE.md: bag sizes)
            "expected_bag_bytes": int(cfg.duration_s * 1.0e6),
            "foxglove_port": foxglove_port,  # the recorder serves the live view (f18_sil.ros.liveview); None: off
            "foxglove_wait": bool(foxglove_wait and foxglove_port),  # the recorder is ready once a client subscribed
            "verify_publishers": True,  # the recorder records only the publishers announced in this run
            # what runs each role (f18-<role>, a user's PKG.MODULE:FUNCTION, or "external"): in the bag's record
            "nodes": nodes or {r: f"f18-{r}" for r in ROLES if r != "recorder"},
            "start_timeout_s": float((node_params or {}).get("start_timeout_s", 60.0)),
        }
        mf.write_text(yaml.safe_dump(manifest, sort_keys=False))
        (work / "fastdds_profile.xml").write_text(FASTDDS_PROFILE)
    except OSError as exc:  # a full disk: what this call created is removed again, nothing is left half-written
        _remove_work_dir(work)
        with contextlib.suppress(OSError):
            bag_dir.rmdir()
        raise OutputError(f"--bag-dir = {str(bag_root)!r}: the run's files cannot be written: {exc.strerror}") from None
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
    own_process(env)  # the nodes' (what the command has set already, when it is one)
    return env


def fastdds_env(setup: RunSetup) -> dict[str, str]:
    """The environment that gives a launch's processes :data:`FASTDDS_PROFILE`, or nothing when the user names a
    Fast DDS profile of their own (theirs is kept)."""
    if any(os.environ.get(v) for v in PROFILE_VARS):
        return {}
    path = str(setup.work_dir / "fastdds_profile.xml")
    return {v: path for v in PROFILE_VARS}


def _script(name: str) -> list[str]:
    exe = Path(sys.executable).parent / name
    if exe.exists():
        return [str(exe)]
    found = shutil.which(name)
    return [found] if found else [sys.executable, "-c", f"import sys; from f18_sil.ros.entry import "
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


SWAPPABLE = ("reference", "outer", "inner")  # the plant owns time and the record; the recorder is the record


@dataclass(frozen=True)
class Swaps:
    """Roles run by the user's code: ``nodes`` role -> ``PKG.MODULE:FUNCTION`` (started by the launcher, as ``ros2 run``
    would start a console script), ``external`` the roles the user starts (the launcher waits for them)."""

    nodes: dict[str, str] = field(default_factory=dict)
    external: tuple[str, ...] = ()

    def implementation(self, role: str) -> str:
        """What runs ``role`` in this launch, as the run's record says it."""
        return self.nodes.get(role) or ("external" if role in self.external else f"f18-{role}")


def parse_swaps(node_specs: list[str], external: list[str], cwd: str | None = None) -> Swaps:
    """``--node ROLE=PKG.MODULE:FUNCTION`` and ``--external ROLE``, checked before anything starts: the role, each
    once, and the module findable from the launcher's working directory (the node's Python starts there)."""
    import importlib.util
    import re

    ident = r"[A-Za-z_][A-Za-z0-9_]*"
    nodes: dict[str, str] = {}
    for item in node_specs:
        role, eq, spec = item.partition("=")
        if role not in SWAPPABLE or not eq:
            raise sc.ScenarioError(f"--node {item[:80]!r}: expected ROLE=PKG.MODULE:FUNCTION with ROLE one of "
                                   f"{list(SWAPPABLE)}")
        if not re.fullmatch(rf"{ident}(\.{ident})*:{ident}", spec):
            raise sc.ScenarioError(f"--node {item[:80]!r}: {spec[:60]!r} is not PKG.MODULE:FUNCTION (dotted Python "
                                   "names, e.g. examples.ndi_inner:main)")
        if role in nodes:
            raise sc.ScenarioError(f"--node {role}=...: given twice")
        module = spec.split(":")[0]
        where = cwd or os.getcwd()
        sys.path.insert(0, where)
        try:
            found = importlib.util.find_spec(module)
        except (ImportError, ValueError):
            found = None
        finally:
            sys.path.remove(where)
        if found is None:
            raise sc.ScenarioError(f"--node {role}={spec}: module {module!r} not found (looked in the working "
                                   f"directory {where}, PYTHONPATH and the installed packages)")
        nodes[role] = spec
    ext: list[str] = []
    for role in external:
        if role not in SWAPPABLE:
            raise sc.ScenarioError(f"--external {role[:40]!r} is out of range; allowed: one of {list(SWAPPABLE)}")
        if role in nodes or role in ext:
            raise sc.ScenarioError(f"--external {role}: that role is given twice (--node or --external)")
        ext.append(role)
    return Swaps(nodes, tuple(ext))


def node_command(role: str, setup: RunSetup, namespace: str = "/f18", real_time_factor: float = 0.0,
                 group: tuple[str, ...] = (), user: str = "") -> list[str]:
    """The command line of one node's process, as ``ros2 run`` would start it; with ``group``, the one process of
    those controller nodes (``python -m f18_sil.ros.entry group ROLES``); with ``user``, the user's entry point
    PKG.MODULE:FUNCTION (``python -m f18_sil.ros.entry user ROLE SPEC``)."""
    if user:
        cmd = [sys.executable, "-m", "f18_sil.ros.entry", "user", role, user]
    elif group:
        cmd = [sys.executable, "-m", "f18_sil.ros.entry", "group", ",".join(group)]
    else:
        cmd = _script(f"f18-{role}")
    if role == "recorder":
        cmd += ["--manifest", str(setup.manifest_file)]
    cmd += ros_args(setup, role, namespace, real_time_factor)
    return cmd


def ros_args(setup: RunSetup, role: str, namespace: str = "/f18", real_time_factor: float = 0.0) -> list[str]:
    """The ``--ros-args`` every node of the run gets: the namespace, the run's parameters file, sim time."""
    args = ["--ros-args", "-r", f"__ns:={namespace}", "--params-file", str(setup.params_file)]
    if role != "plant":
        args += ["-p", "use_sim_time:=true"]
    elif real_time_factor:
        args += ["-p", f"real_time_factor:={float(real_time_factor)}"]
    return args


def _die_with_parent() -> None:
    """preexec_fn: the child gets SIGTERM if the launcher dies (no orphaned node left in a domain)."""
    import ctypes

    PR_SET_PDEATHSIG = 1
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


#: The SCHED_FIFO priority of the loop's threads in a launch's plant and controller processes (their main and Fast
#: DDS receive threads: f18_sil.ros.run.fifo_threads) unless ``--rt-priority`` says otherwise: ros2_control's in
#: real time; in lockstep between processes the lowest, enough to keep time-shared threads from preempting the loop
#: (the same results, a loop about a quarter shorter); composed, none: the loop within one process gains nothing
#: from it (docs/PERFORMANCE.md, "The loop's processes at SCHED_FIFO").
RT_PRIORITY_REAL_TIME = 50
RT_PRIORITY_LOCKSTEP = 1


def rt_priority_of(requested: int | None, real_time: bool, composed: bool = False) -> int:
    """The priority a launch asks for: ``--rt-priority`` if given, else the mode's default."""
    if requested is not None:
        return requested
    if real_time:
        return RT_PRIORITY_REAL_TIME
    return 0 if composed else RT_PRIORITY_LOCKSTEP


def rt_priority_allowed(priority: int) -> str | None:
    """None if a child of this process may run at SCHED_FIFO ``priority``, else why not (no CAP_SYS_NICE and a
    lower RLIMIT_RTPRIO, or no SCHED_FIFO on this OS): a forked child tries it and exits with the error number."""
    if not hasattr(os, "SCHED_FIFO"):
        return "this OS has no SCHED_FIFO"
    pid = os.fork()
    if pid == 0:  # the child: the call, then out at once (nothing of the parent's state is touched)
        code = 0
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except OSError as exc:
            code = exc.errno or 1
        except BaseException:  # noqa: BLE001 - whatever happens, the child must not return into the parent's code
            code = 1
        os._exit(code)
    code = os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
    if code == 0:
        return None
    import resource

    soft, _ = resource.getrlimit(resource.RLIMIT_RTPRIO)
    return (f"SCHED_FIFO priority {priority} refused ({os.strerror(code) if code > 0 else f'exit {code}'}; this "
            f"process has no CAP_SYS_NICE, and RLIMIT_RTPRIO is {soft})")


def describe_exit(rc: int) -> str:
    """A child's end as a person reads it: ``killed by SIGKILL``, ``exit status 1``."""
    if rc < 0:
        try:
            return f"killed by {signal.Signals(-rc).name}"
        except ValueError:
            return f"killed by signal {-rc}"
    return f"exit status {rc}"


def _is_stopped(pid: int) -> bool:
    """True if the process is stopped by a signal (state T in /proc: SIGSTOP, SIGTSTP), not merely sleeping."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            return f.read(512).rsplit(b")", 1)[1].split()[0] == b"T"
    except (OSError, IndexError):
        return False


class Interrupts:
    """SIGINT and SIGTERM to the launcher, held as a request (the run is then ended ABORTED, in order) instead of
    an exception at an arbitrary point. ``with Interrupts() as intr:``; ``intr.signal`` is the first one received."""

    def __init__(self) -> None:
        self.signal: int | None = None
        self._old: dict[int, Any] = {}

    def _on(self, signum: int, _frame: Any) -> None:
        if self.signal is None:
            self.signal = signum

    def __enter__(self) -> Interrupts:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._on)
        return self

    def __exit__(self, *exc: Any) -> None:
        for sig, h in self._old.items():
            signal.signal(sig, h)

    @property
    def reason(self) -> str:
        return f"the launcher received {signal.Signals(self.signal).name}" if self.signal else ""


@dataclass
class Ending:
    """How a launch ended, as the launcher saw it: the plant's exit code, every process's, the fault it acted on
    (a death, a stopped node, an interrupt, the timeout; empty when the plant ended the run itself), and when the
    nodes and then every process had stopped (time.monotonic)."""

    plant_rc: int
    codes: dict[str, int]
    fault: str = ""
    t_fault: float | None = None
    t_stopped: float = 0.0  # every process, the recorder included (the bag closed)
    refused: bool = False
    t_nodes_stopped: float = 0.0  # the plant and the controllers: the run has ended
    exit_times: dict[str, float | None] = field(default_factory=dict)  # process -> when it was seen gone


def _write_abort_reason(setup: RunSetup, reason: str) -> None:
    """The reason the nodes put on the record when the launcher stops them (f18_sil.ros.run.abort_reason)."""
    try:
        tmp = setup.work_dir / "abort_reason.tmp"
        tmp.write_text(reason[:4000])
        tmp.replace(setup.work_dir / "abort_reason")
    except OSError:
        pass  # a full disk: the nodes fall back to a generic reason


def _signal_all(procs: list[subprocess.Popen], sig: int) -> None:
    for p in procs:
        if p.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, sig)
                os.killpg(p.pid, signal.SIGCONT)


def stop_all(procs: list[subprocess.Popen], budget_s: float = 3.0,
             exited: dict[int, float] | None = None) -> None:
    """SIGINT to every process at once, then SIGTERM, then SIGKILL, each with a share of the budget (each signal
    followed by SIGCONT, so that a stopped node handles it). ``exited``: pid -> when it was seen gone."""
    exited = {} if exited is None else exited
    for sig, share in ((signal.SIGINT, 0.6), (signal.SIGTERM, 0.3), (signal.SIGKILL, 0.1)):
        _signal_all(procs, sig)
        end = time.monotonic() + max(0.2, budget_s * share)
        while True:
            for p in procs:
                if p.pid not in exited and p.poll() is not None:
                    exited[p.pid] = time.monotonic()
            if all(p.pid in exited for p in procs) or time.monotonic() >= end:
                break
            time.sleep(0.005)
        if all(p.poll() is not None for p in procs):
            return


def watch(procs: dict[str, subprocess.Popen], names: dict[str, str], deadline: float, intr: Interrupts,
          plant_role: str = "plant", on_poll: Callable[[], None] | None = None,
          may_exit: tuple[str, ...] = ()) -> tuple[str, float | None, bool]:
    """Watch the children until the plant ends the run or a fault needs the launcher to end it: (fault, time of
    the fault, refused). A death is seen within POLL_S; a node stopped by a signal within STOPPED_S. ``on_poll``
    runs at every look (the progress bar). The roles in ``may_exit`` (a user's nodes) may end with exit status 0
    on their own (at the run's end state, say): if the run still needed them, the plant's watchdog ends it."""
    stopped_since: dict[str, float] = {}
    unique = {}
    for role, p in procs.items():
        unique.setdefault(p.pid, (role, p))
    while True:
        now = time.monotonic()
        if intr.signal is not None:
            return intr.reason, now, False
        for role, p in unique.values():
            rc = p.poll()
            name = names.get(role, role)
            if rc is not None:
                if role == plant_role and rc in (0, 3):
                    return "", None, False  # the plant ended the run itself, on the record
                if (role == "recorder" or role in may_exit) and rc == 0:
                    continue  # the recorder closed a complete record (it may finish before the plant exits)
                if rc == 2:  # a node that refused its parameters or could not start recording
                    return f"node {name} refused to start ({describe_exit(rc)})", now, True
                return f"node {name} died ({describe_exit(rc)})", now, False
            if _is_stopped(p.pid):
                since = stopped_since.setdefault(role, now)
                if now - since >= STOPPED_S:
                    return f"node {name} is stopped (state T: SIGSTOP) since {now - since:.1f} s", since, False
            else:
                stopped_since.pop(role, None)
        if now > deadline:
            return f"--timeout reached ({deadline - now:+.0f} s)", now, False
        if on_poll is not None:
            on_poll()
        time.sleep(POLL_S)


class RunProgress:
    """The launcher's progress bar of a run in simulated seconds, from the step the plant writes to the run's work
    folder (``F18_PROGRESS_FILE``; a file of ours, read capped)."""

    def __init__(self, setup: RunSetup, quiet: bool, on_start: Any = None) -> None:
        """``on_start``: called once, when the plant first reports (step 0, once it is set up: the plant is the
        node with the most to build, so the nodes' start-up is over then but for the handshake)."""
        from f18_sil.progress import Progress

        self.path = setup.work_dir / "progress"
        self.dt_s = 1e-9 * int(setup.manifest["dt_ns"])
        self.bar = Progress(setup.scenario.config.duration_s, setup.run_id, "sim s", quiet=quiet)
        self.on_start = on_start

    def poll(self) -> None:
        from f18_sim.core.files import read_text_capped

        try:
            k, _n = (int(v) for v in read_text_capped(self.path, "progress", 64).split())
        except (F18SilErrorBase, ValueError):
            return
        if self.on_start is not None:
            self.on_start, start = None, self.on_start
            start()
        self.bar.update(k * self.dt_s)

    def close(self) -> None:
        self.poll()
        self.bar.close()


def launch_processes(setup: RunSetup, domain_id: int, timeout_s: float, log_dir: Path,
                     real_time_factor: float = 0.0, rt_priority: int = 0,
                     group: tuple[str, ...] = (), intr: Interrupts | None = None,
                     progress: RunProgress | None = None, swaps: Swaps = Swaps()) -> Ending:
    """Start the five processes (the roles in ``group`` share one; a role of ``swaps.nodes`` runs the user's entry
    point, one of ``swaps.external`` is not started: the user starts it), watch them, end the run in order."""
    env = dict(child_env(domain_id), F18_ABORT_FILE=str(setup.work_dir / "abort_reason"),
               F18_PROGRESS_FILE=str(setup.work_dir / "progress"), **fastdds_env(setup))
    intr = intr or Interrupts()
    procs: dict[str, subprocess.Popen] = {}
    names: dict[str, str] = {}
    logs = {}
    log_dir.mkdir(parents=True, exist_ok=True)
    try:
        for role in ROLES:
            if intr.signal is not None:
                break
            if role in swaps.external:
                continue
            if role in group and group[0] in procs:
                procs[role] = procs[group[0]]  # the group's process, started with its first role (same order)
                names[role] = names[group[0]]
                continue
            name = "+".join(group) if role in group else role
            names[role] = name
            logs[name] = open(log_dir / f"{name}.log", "w")
            # the loop's nodes go to SCHED_FIFO once set up (f18_sil.ros.run.raise_priority); the recorder stays
            # time-shared (KEEP_ALL buffers it, and in lockstep holds the writers back when it falls behind)
            prio = rt_priority if role != "recorder" else 0
            procs[role] = subprocess.Popen(node_command(role, setup, real_time_factor=real_time_factor,
                                                        group=group if role in group else (),
                                                        user=swaps.nodes.get(role, "")),
                                           env=dict(env, F18_RT_PRIORITY=str(prio)), stdout=logs[name],
                                           stderr=subprocess.STDOUT, start_new_session=True,
                                           preexec_fn=_die_with_parent)
        if len(procs) < len(ROLES) - len(swaps.external):  # interrupted while starting
            fault, t_fault, refused = intr.reason, time.monotonic(), False
        else:
            fault, t_fault, refused = watch(procs, names, time.monotonic() + timeout_s, intr,
                                            on_poll=progress.poll if progress else None,
                                            may_exit=tuple(swaps.nodes))
        unique = list({p.pid: p for p in procs.values()}.values())
        exited: dict[int, float] = {}
        if fault:
            _write_abort_reason(setup, fault)
            rec = procs.get("recorder")
            nodes = [p for p in unique if p is not rec]
            # the plant and the controllers at once (the plant puts the reason on the record as it stops), then
            # the recorder, which drains what DDS delivered and closes the bag
            stop_all(nodes, 3.0, exited)
            t_nodes = time.monotonic()
            if rec is not None:
                stop_all([rec], 3.0, exited)
        else:
            # the plant ended the run: the recorder closes by itself once the end state and every message are in
            t_end = time.monotonic() + RECORDER_GRACE_S
            while procs["recorder"].poll() is None and intr.signal is None and time.monotonic() < t_end:
                time.sleep(POLL_S)
            stop_all([p for p in unique if p is not procs["recorder"]], 3.0, exited)
            t_nodes = time.monotonic()
            stop_all([procs["recorder"]], 3.0, exited)
        codes = {names[r]: procs[r].returncode for r in ROLES if r in procs}
        exit_times = {names[r]: exited.get(procs[r].pid) for r in ROLES if r in procs}
        plant_rc = procs["plant"].returncode if "plant" in procs else 3
        return Ending(2 if refused else plant_rc, codes, fault, t_fault, time.monotonic(), refused, t_nodes,
                      exit_times)
    finally:
        for p in procs.values():
            if p.poll() is None:
                stop_all([p], 1.0)
        for f in logs.values():
            f.close()


def parse_node_params(items: list[str]) -> dict[str, Any]:
    """``NAME=VALUE`` node parameters outside the scenario (liveness thresholds, fault injection), each checked
    against its range (f18_sil.ros.rosparams.NODE_PARAMS) before anything starts."""
    from f18_sil.ros.rosparams import node_param_value

    out: dict[str, Any] = {}
    for item in items:
        name, eq, raw = item.partition("=")
        if not eq:
            raise sc.ScenarioError(f"--node-param {item[:60]!r}: expected NAME=VALUE")
        out[name] = node_param_value(name, raw)
    return out


def _check_bag_root(text: str) -> tuple[Path, Path]:
    """``--bag-dir``: a folder (existing, or one the launcher may create; each run gets a new folder inside it).
    Returns (the path, its deepest existing ancestor)."""
    from f18_sil.core.safe_io import check_path_text, writable_ancestor

    p = check_path_text(text, "--bag-dir")
    return p, writable_ancestor(p, f"--bag-dir = {text!r}")


def _check_launch_args(args: Any) -> tuple[sc.Scenario, tuple[str, ...], dict[str, Any], Path, Swaps]:
    """Everything a launch needs, checked before anything starts or is written; F18SilError names the field."""
    from f18_sil.core.preflight import check_reference

    if "ROS_LOCALHOST_ONLY" in os.environ:
        raise sc.ScenarioError("ROS_LOCALHOST_ONLY is set; it is deprecated in Jazzy and overrides "
                               "ROS_AUTOMATIC_DISCOVERY_RANGE: unset it (the launcher isolates each run itself)")
    scen = sc.load(args.scenario, args.set, "multirate")
    check_reference(scen.config)  # condition (14) along the whole reference, before any node starts
    group = parse_group(getattr(args, "group", None))
    if group and args.composed:
        raise sc.ScenarioError("--group and --composed exclude each other (--composed puts every node in one "
                               "process)")
    swaps = parse_swaps(getattr(args, "node", None) or [], getattr(args, "external", None) or [])
    swapped = (*swaps.nodes, *swaps.external)
    if getattr(args, "composed_over_dds", False) and not args.composed:
        raise sc.ScenarioError("--composed-over-dds needs --composed (between processes the loop is over DDS anyway)")
    if swapped and args.composed:
        raise sc.ScenarioError(f"--node/--external ({', '.join(swapped)}) and --composed exclude each other "
                               "(--composed runs our nodes in one process; a user's node runs in its own)")
    if set(swapped) & set(group):
        raise sc.ScenarioError(f"--group = {','.join(group)} holds {', '.join(sorted(set(swapped) & set(group)))}, "
                               "which --node/--external give to the user's node")
    if args.rt_priority is not None and not 0 <= args.rt_priority <= 99:
        raise sc.ScenarioError(f"--rt-priority = {args.rt_priority} is out of range; allowed: 0 (off) .. 99")
    if args.real_time is not None and not (math.isfinite(args.real_time) and 0.0 < args.real_time <= 100.0):
        raise sc.ScenarioError(f"--real-time = {args.real_time} is out of range; allowed: (0, 100] sim s per wall s")
    if not (math.isfinite(args.timeout) and 0.0 < args.timeout <= 7 * 86400.0):
        raise sc.ScenarioError(f"--timeout = {args.timeout} is out of range; allowed: (0, 604800] s")
    node_params = parse_node_params(getattr(args, "node_param", None) or [])
    if args.domain_id is not None and args.domain_id not in DOMAIN_IDS:
        raise sc.ScenarioError(f"--domain-id = {args.domain_id} is out of range; allowed: 1..101")
    if getattr(args, "foxglove_wait", False) and getattr(args, "foxglove", None) is None:
        raise sc.ScenarioError("--foxglove-wait needs --foxglove (it starts the run once a Foxglove client watches)")
    if getattr(args, "foxglove", None) is not None:
        from f18_sil.ros.liveview import check_port

        try:
            check_port(args.foxglove)
        except ValueError as exc:
            raise sc.ScenarioError(str(exc)) from None
    bag_root, anc = _check_bag_root(args.bag_dir)
    free, need = shutil.disk_usage(anc).free, int(scen.config.duration_s * 1.0e6)
    if free < need:
        raise sc.ScenarioError(f"--bag-dir {args.bag_dir}: {free / 1e6:.0f} MB free; the run needs about "
                               f"{need / 1e6:.0f} MB (1 MB per simulated second)")
    return scen, group, node_params, bag_root, swaps


def external_instructions(role: str, setup: RunSetup, domain: int) -> str:
    """What the user needs to start an external node in this run: the domain, the namespace, the parameters file;
    docs/NODE_CONTRACT.md says what the node must do."""
    import shlex

    start = int(setup.manifest.get("start_timeout_s", 60))
    return (f"external {role}: the launcher waits for your node (docs/NODE_CONTRACT.md); start it on this run's "
            f"domain with its parameters:\n  ROS_DOMAIN_ID={domain} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST "
            + "".join(f"{k}={shlex.quote(v)} " for k, v in fastdds_env(setup).items())
            + f"<your node> {shlex.join(ros_args(setup, role))}\n  (the run ends ABORTED if it has not said ready "
            f"within start_timeout_s = {start} s; --node-param start_timeout_s=S gives more)")


def parse_external_instructions(line: str) -> tuple[dict[str, str], list[str]] | None:
    """The environment and the ``--ros-args`` of an external node from the command line that
    :func:`external_instructions` prints, or None if ``line`` is not that line (for scripts and tests that start
    the external node themselves)."""
    import shlex

    if "<your node>" not in line:
        return None
    try:
        words = shlex.split(line.strip())
    except ValueError:
        return None
    if "<your" not in words or "--ros-args" not in words:
        return None
    env = dict(w.split("=", 1) for w in words[:words.index("<your")] if "=" in w)
    return env, words[words.index("--ros-args"):]


def _run_composed_process(setup: RunSetup, domain: int, args: Any, rt_priority: int, intr: Interrupts,
                          progress: RunProgress | None = None) -> Ending:
    env = dict(child_env(domain), F18_ABORT_FILE=str(setup.work_dir / "abort_reason"),
               F18_RT_PRIORITY=str(rt_priority), F18_PROGRESS_FILE=str(setup.work_dir / "progress"),
               **fastdds_env(setup))
    cmd = [sys.executable, "-m", "f18_sil.ros.entry", "composed", str(setup.manifest_file), str(setup.params_file),
           str(args.real_time or 0.0), "dds" if getattr(args, "composed_over_dds", False) else "intra"]
    log_dir = setup.bag_dir / "logs"
    log_dir.mkdir(exist_ok=True)
    with open(log_dir / "composed.log", "w") as log:
        proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                                preexec_fn=_die_with_parent)
        try:
            fault, t_fault, refused = watch({"plant": proc}, {"plant": "composed"},
                                            time.monotonic() + args.timeout, intr,
                                            on_poll=progress.poll if progress else None)
            if fault:
                _write_abort_reason(setup, fault)
                stop_all([proc], 3.0)
        finally:
            if proc.poll() is None:
                stop_all([proc], 1.0)
    t = time.monotonic()
    return Ending(2 if refused else proc.returncode, {"composed": proc.returncode}, fault, t_fault, t, refused, t)


def _finish_outputs(setup: RunSetup, status: dict[str, Any], metrics: dict[str, Any] | None,
                    contents: Any, plots: bool, name: str) -> None:
    """metrics.json, status.json, the figures and the folder's marker (every file in it is the tool's own)."""
    from f18_sil.core.safe_io import files_below, write_marker

    d = setup.bag_dir
    if metrics is not None:
        (d / "metrics.json").write_text(json.dumps(metrics, indent=2))
    (d / "status.json").write_text(json.dumps(status, indent=2))
    if plots and contents is not None:
        _join_imports()
        from f18_sil.plots import plot_run

        plot_run(contents.series, d / "figures", name, scenario=contents.scenario,
                 end=(contents.end_state, contents.reason))
    files = files_below(d)
    write_marker(d, "f18-sil launch", sorted(f for f in files if not f.startswith(WORK_DIR_NAME + "/")))


def _remove_work_dir(work_dir: Path) -> None:
    """The launch's own hidden folder (created by prepare_run): its files, by name, then the folder if empty."""
    for f in ("params.yaml", "manifest.yaml", "fastdds_profile.xml", "abort_reason", "abort_reason.tmp", "progress",
              "progress.tmp"):
        with contextlib.suppress(OSError):
            (work_dir / f).unlink()
    with contextlib.suppress(OSError):
        work_dir.rmdir()


def cmd_launch(args: Any) -> int:
    from f18_sil.core.errors import F18SilError

    try:
        scen, group, node_params, bag_root, swaps = _check_launch_args(args)
    except F18SilError as exc:
        print(f"f18-sil launch: {exc}", file=sys.stderr)
        return 2
    rt_priority = rt_priority_of(args.rt_priority, bool(args.real_time), bool(args.composed))
    why = rt_priority_allowed(rt_priority) if rt_priority else None
    # lockstep's default refused (no CAP_SYS_NICE): said by the loop timing line only, the results being the same
    if why and (args.rt_priority is not None or args.real_time):
        print(f"f18-sil launch: {why}: the nodes run time-shared ("
              + ("expect more missed deadlines)" if args.real_time else "the same results, a slower loop)"),
              file=sys.stderr)
    if why:
        rt_priority = 0
    if args.engine == "fast":
        from f18_sil.core.closed_loop import warm_up

        try:
            took = warm_up(scen.config)  # the nodes then load the compiled code instead of all compiling at once
        except OSError as exc:  # the cache cannot be written (a full disk, a file-size limit): nothing started
            print(f"f18-sil launch: cannot write the compiled-code cache ({exc}); free space in "
                  f"~/.cache/f18-sil or run with --engine reference", file=sys.stderr)
            return 2
        if took > 2.0:
            print(f"compiled the fast path in {took:.0f} s (once per version of the sources; `make native` compiles "
                  "it ahead of time, so that the nodes start without numba)", flush=True)
    with Interrupts() as intr:
        try:
            with domain_lease(args.domain_id) as domain:
                setup = prepare_run(scen, bag_root, compression=args.compression, engine=args.engine,
                                    node_params=node_params, foxglove_port=getattr(args, "foxglove", None),
                                    nodes={r: swaps.implementation(r) for r in ROLES if r != "recorder"},
                                    foxglove_wait=getattr(args, "foxglove_wait", False))
                layout = ("composed" if args.composed else f"{'+'.join(group)} in one process, the others one "
                          "each" if group else "one process per node")
                print(f"{setup.run_id}: ROS_DOMAIN_ID={domain}, bag {setup.bag_dir}, {layout}", flush=True)
                for role, spec in swaps.nodes.items():
                    print(f"{role}: the user's node {spec} (python -m f18_sil.ros.entry user {role} {spec})",
                          flush=True)
                for role in swaps.external:
                    print(external_instructions(role, setup, domain), flush=True)
                if getattr(args, "foxglove", None) is not None:
                    print(f"Foxglove live view: open ws://127.0.0.1:{args.foxglove} in Foxglove (layout "
                          "f18_sil/data/foxglove_layout.json); it ends with the run"
                          + ("; the run starts once a client has subscribed" if args.foxglove_wait else ""), flush=True)
                t0 = time.perf_counter()
                # in lockstep only: a run in real time must not share its cores with an import
                bar = RunProgress(setup, getattr(args, "quiet", False),
                                  on_start=None if args.real_time else functools.partial(
                                      _import_meanwhile, not args.no_plots, setup.manifest["expected_counts"],
                                      _block_rows(scen), setup.bag_dir))
                try:
                    if args.composed:
                        ending = _run_composed_process(setup, domain, args, rt_priority, intr, bar)
                    else:
                        ending = launch_processes(setup, domain, args.timeout, setup.bag_dir / "logs",
                                                  args.real_time or 0.0, rt_priority, group, intr, bar, swaps)
                finally:
                    bar.close()
                wall = time.perf_counter() - t0
        except F18SilError as exc:
            print(f"f18-sil launch: {exc}", file=sys.stderr)
            return 2
        return _report(setup, ending, wall, args, scen)


def _block_rows(scen: sc.Scenario) -> dict[str, tuple[int, ...]]:
    """The row counts of the state and reference blocks a run of ``scen`` publishes (their layouts learnt ahead)."""
    from f18_sil.core.closed_loop import schedule_of

    sched = schedule_of(scen.config)
    return {"state": sched.state_block_rows(), "reference": sched.reference_block_rows()}


def _import_meanwhile(plots: bool, expected_counts: dict[str, int],
                      block_rows: dict[str, tuple[int, ...]] | None = None, bag_dir: Path | None = None) -> None:
    """What the report after the run needs, prepared in a thread while a lockstep run starts and goes on, from the
    plant's first report on (set up: the handshake that follows leaves the cores idle; before, the node processes'
    start-up has every core): for a bag the nodes' codecs will read, the reader's imports and the codecs
    (:func:`f18_sil.bag.warm_readers`, about 0.5 s of CPU, the layouts of the run's blocks among them), with
    figures, matplotlib's import (about 0.4 s), and then the bag in ``bag_dir`` read as the recorder writes it
    (:class:`f18_sil.bag.BagFollower`) until the report stops it. The report waits for the thread. A failure here
    is left to the report's own import and reading to raise."""
    import importlib

    def load() -> None:
        bag = None
        with contextlib.suppress(Exception):
            bag = importlib.import_module("f18_sil.bag")
            if bag.wants_codecs(expected_counts):
                bag.warm_readers(block_rows)
        if plots:
            with contextlib.suppress(Exception):
                importlib.import_module("f18_sil.plots")
        if bag is not None and bag_dir is not None and not _REPORT_DUE.is_set():
            follower = bag.BagFollower(bag_dir, stop=_REPORT_DUE)
            _FOLLOWERS.append(follower)
            follower.follow_here()

    _REPORT_DUE.clear()
    thread = threading.Thread(target=load, name="import-report", daemon=True)
    thread.start()
    _IMPORTING.append(thread)


#: the threads started by :func:`_import_meanwhile`, joined before the bag is read (and so before the figures, which
#: draw their second page in a forked process: only a process with no other thread forks); the event that ends
#: their following of the bag, and the follower whose reading the report finishes
_IMPORTING: list[Any] = []
_REPORT_DUE = threading.Event()
_FOLLOWERS: list[Any] = []


def _join_imports() -> Any:
    """Joins the threads of :func:`_import_meanwhile`; the bag's follower, if one was started, or None."""
    _REPORT_DUE.set()
    while _IMPORTING:
        _IMPORTING.pop().join()
    follower = _FOLLOWERS.pop() if _FOLLOWERS else None
    _FOLLOWERS.clear()
    return follower


def _report(setup: RunSetup, ending: Ending, wall: float, args: Any, scen: sc.Scenario) -> int:
    """After the run: the bag read back (its intact prefix, for an aborted run), metrics, status and figures
    written, the table printed; the exit code."""
    from f18_sil.bag import BagError, bag_metrics, read_bag
    from f18_sil.core.metrics import PAPER_RESULTS, engine_verdict, metrics_table

    def after(t: float) -> float | None:
        return t - ending.t_fault if ending.t_fault else None

    status: dict[str, Any] = {"run_id": setup.run_id, "exit_codes": ending.codes,
                              "launcher_fault": ending.fault or None,
                              "nodes_stopped_monotonic_s": ending.t_nodes_stopped,
                              "stopped_monotonic_s": ending.t_stopped,
                              "nodes_stopped_after_fault_s": after(ending.t_nodes_stopped),
                              "stop_after_fault_s": after(ending.t_stopped),
                              "exited_after_fault_s": {n: after(t) if t else None
                                                       for n, t in ending.exit_times.items()}}
    follower = _join_imports()
    if ending.refused:
        if follower is not None:
            follower.close()
        print(f"f18-sil launch: {ending.fault}: a node refused its parameters; logs in {setup.bag_dir / 'logs'}",
              file=sys.stderr)
        _print_logs(setup.bag_dir / "logs")
        status.update(end_state="REJECTED", reason=ending.fault)
        _write_final(setup, status, None, None, False, scen.name)
        return 2
    contents, metrics, unreadable = None, None, ""
    try:
        contents = read_bag(setup.bag_dir, follower=follower)
        metrics = bag_metrics(contents)
        status.update(end_state=contents.end_state, reason=contents.reason, bag=contents.kind)
    except BagError as exc:
        unreadable = str(exc)
        status.update(end_state="ABORTED", reason=ending.fault or unreadable, bag=exc.kind)
    if ending.fault and status["end_state"] == "COMPLETED":  # a fault after the plant's last step: still a fault
        status.update(end_state="ABORTED", reason=f"{ending.fault} (after the run's last step)")
    if not _write_final(setup, status, metrics, contents, not args.no_plots, scen.name):
        return 3
    if unreadable:
        print(f"f18-sil launch: run ended (codes {ending.codes}{'; ' + ending.fault if ending.fault else ''}) but "
              f"the bag is unreadable: {unreadable}", file=sys.stderr)
        _print_logs(setup.bag_dir / "logs")
        return 1 if 1 in ending.codes.values() and not ending.fault else 3
    assert contents is not None and metrics is not None
    paper = PAPER_RESULTS.get(scen.name)
    mode = f"real time x{args.real_time:g}" if args.real_time else "lockstep"
    cols = {"paper": paper, f"ours (graph, {mode})": metrics} if paper else {f"ours (graph, {mode})": metrics}
    sim = metrics["t_final_s"]
    print(f"{setup.run_id}: {status['end_state']} ({status['reason']}); {sim:.2f} s simulated in {wall:.1f} s wall "
          f"({sim / wall:.2f}x real time); exit codes {ending.codes}")
    if ending.fault:
        print(f"  ended by the launcher: {ending.fault}; the plant and the controllers stopped "
              f"{status['nodes_stopped_after_fault_s']:.2f} s after it, the bag was closed after "
              f"{status['stop_after_fault_s']:.2f} s")
    print(metrics_table(cols))
    if engine_verdict(metrics):
        print(engine_verdict(metrics))
    print(f"bag: {setup.bag_dir}")
    if contents.loop_stats:
        print(format_loop_stats(contents.loop_stats))
    if status["end_state"] != "COMPLETED":
        _print_logs(setup.bag_dir / "logs")
    if status["end_state"] == "COMPLETED" and ending.plant_rc == 0:
        return 0
    # a node that failed on its own (exit 1: an internal error) is an internal error; anything else that ended the
    # run early (a fault, a killed or stopped node, a failed recording, an interrupt) is an abort
    return 1 if 1 in ending.codes.values() and not ending.fault else 3


def _write_final(setup: RunSetup, status: dict[str, Any], metrics: dict[str, Any] | None, contents: Any,
                 plots: bool, name: str) -> bool:
    """Write the run's outputs; on a failed write (a full disk) one message and False (exit 3): the bag is left
    as the recorder closed it (TRUNCATED if its own write failed)."""
    try:
        _finish_outputs(setup, status, metrics, contents, plots, name)
    except OSError as exc:
        print(f"f18-sil launch: {setup.run_id}: {status.get('end_state')} ({status.get('reason')}); the results "
              f"could not be written to {setup.bag_dir}: {exc.strerror or exc}; the bag is what the recorder "
              "closed", file=sys.stderr)
        return False
    finally:
        _remove_work_dir(setup.work_dir)
    return True


def format_loop_stats(st: dict[str, Any]) -> str:
    """Loop timing as seen from the plant (steady clock)."""
    lines = [f"loop timing: {st.get('sim_s', 0):.2f} s simulated in {st.get('wall_s', 0):.2f} s wall "
             f"(x{st.get('real_time_factor_achieved', 0):.2f} real time"
             + (f", requested x{st['real_time_factor_requested']:g}" if st.get("real_time_factor_requested") else
                ", lockstep") + (f", {st['scheduling']}" if st.get("scheduling") else "") + ")"]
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


def _print_logs(log_dir: Path, tail: int = 15) -> None:
    for log in sorted(log_dir.glob("*.log")):
        lines = log.read_text(errors="replace").splitlines()[-tail:]
        if lines:
            print(f"--- {log.name} (last {len(lines)} lines)", file=sys.stderr)
            print("\n".join(lines), file=sys.stderr)
