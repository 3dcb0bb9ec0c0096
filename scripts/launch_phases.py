#!/usr/bin/env python3
"""Where each second of an ``f18-sil launch`` goes, process by process: start-up (the interpreter, each big import,
the compiled code's load), ROS set-up, the handshake, the loop, the shutdown, and the launcher's own bag reading,
metrics and figures.

The launch is the ordinary one; the timing is added from outside, as scripts/trace_timeline.py does, by a
``sitecustomize`` module on every process's PYTHONPATH (so that any version of the code can be timed the same way):
it notes when the process began (``/proc/self/stat``), times each import of a module of the big packages (exclusive of
the packages it imports in turn), every call of numba's ``Dispatcher.compile`` (the compiled code's load from its
cache, or its compilation) and the ahead-of-time module's load, ``rclpy.init``, the first and last
``Publisher.publish`` of each topic, the node's ``spin_until`` and, in the launcher, its preflight, warm-up, node
processes, bag reading, metrics and figures. All times are CLOCK_BOOTTIME seconds, the clock ``/proc`` gives the
start in; each process writes its record at exit.

Usage: python scripts/launch_phases.py [SCENARIO] [--duration S] [--json] [-- LAUNCH ARGS ...]
e.g.   python scripts/launch_phases.py -- --no-plots
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

SITECUSTOMIZE = r'''
import os
if os.environ.get("F18_PHASES_DIR"):
    import atexit, builtins, json, resource, sys, time
    _clock = lambda: time.clock_gettime(time.CLOCK_BOOTTIME)
    _site = _clock()
    with open("/proc/self/stat") as _fh:
        _stat = _fh.read()
    _started = int(_stat[_stat.rindex(")") + 2:].split()[19]) / os.sysconf("SC_CLK_TCK")
    REC = {"pid": os.getpid(), "argv": sys.argv, "started": _started, "site": _site, "imports": {}, "calls": {},
           "first_publish": {}, "last_publish": {}}
    WATCH = ("numpy", "scipy", "numba", "llvmlite", "rclpy", "yaml", "matplotlib", "f18_sil", "f18_sim",
             "f18_refgen", "f18_outer_ctrl", "f18_inner_ctrl")
    CALLS = {"f18_sil.core.preflight": ["check_reference"], "f18_sil.core.compiled": ["warm_up"],
             "f18_sil.core.closed_loop": ["warm_up"], "f18_sil.core.native": ["_load"],
             "f18_sil.ros.launch": ["launch_processes", "stop_all"], "f18_sil.bag": ["read_bag", "bag_metrics"],
             "f18_sil.plots": ["plot_run"], "f18_sil.ros.run": ["spin_until", "freeze_heap"],
             "rclpy": ["init"], "numba.core.dispatcher": []}
    _done, _stack, _depth = set(), [], [0]  # _depth: numba compiles under way (their imports are theirs)

    def _timed(tag, f):
        def timed(*a, **k):
            t0 = _clock()
            try:
                return f(*a, **k)
            finally:
                REC["calls"].setdefault(tag, []).append((t0, _clock()))
        return timed

    def _patch():
        for mod, names in CALLS.items():
            m = sys.modules.get(mod)
            if mod in _done or m is None or getattr(m, "__spec__", None) is None:
                continue
            if getattr(m, "_initializing", False) or getattr(m.__spec__, "_initializing", False):
                continue  # still being imported: patched once its names exist
            _done.add(mod)
            for n in names:
                if hasattr(m, n):
                    setattr(m, n, _timed(n, getattr(m, n)))
            if mod == "numba.core.dispatcher":
                D = m.Dispatcher
                _compile = D.compile

                def compile(self, sig):
                    _depth[0] += 1
                    t0 = _clock()
                    try:
                        return _compile(self, sig)
                    finally:
                        _depth[0] -= 1
                        if _depth[0] == 0:  # nested compiles are inside the outer one's time
                            REC["calls"].setdefault("numba compile", []).append((t0, _clock()))
                D.compile = compile
        N = sys.modules.get("rclpy.node")
        if N is not None and "rclpy.node" not in _done and hasattr(N, "Node"):
            _done.add("rclpy.node")
            N.Node.__init__ = _timed("node", N.Node.__init__)
        P = sys.modules.get("rclpy.publisher")
        if P is not None and "rclpy.publisher" not in _done and hasattr(P, "Publisher"):
            _done.add("rclpy.publisher")
            _publish = P.Publisher.publish
            first, last = REC["first_publish"], REC["last_publish"]

            def publish(self, msg):
                t = _clock()
                topic = self.topic_name
                first.setdefault(topic, t)
                r = _publish(self, msg)
                last[topic] = _clock()
                return r
            P.Publisher.publish = publish

    _import = builtins.__import__

    def _loads(name, fromlist, level):
        """The watched package this import statement loads a module of, or "" (relative imports: their package's
        own import times them; inside a numba compile: the compile's time holds them)."""
        top = name.partition(".")[0] if level == 0 and not _depth[0] else ""
        if top not in WATCH:
            return ""
        m = sys.modules.get(name)
        if m is None:
            return top
        for x in fromlist or ():
            if x != "*" and f"{name}.{x}" not in sys.modules and x not in vars(m):
                return top  # "from pkg import sub": a submodule still to load
        return ""

    def __import__(name, globals=None, locals=None, fromlist=(), level=0):
        top = _loads(name, fromlist, level)
        if top:
            _stack.append(0.0)
            t0 = _clock()
            try:
                return _import(name, globals, locals, fromlist, level)
            finally:
                took = _clock() - t0
                inner = _stack.pop()
                REC["imports"][top] = REC["imports"].get(top, 0.0) + took - inner
                if _stack:
                    _stack[-1] += took
                _patch()
        r = _import(name, globals, locals, fromlist, level)
        if len(_done) < len(CALLS) + 2:  # the modules of CALLS, rclpy.node and rclpy.publisher
            _patch()
        return r
    builtins.__import__ = __import__

    def _dump():  # written aside, then renamed: a process killed while writing leaves no half file
        u = resource.getrusage(resource.RUSAGE_SELF)
        REC.update(exit=_clock(), cpu_s=u.ru_utime + u.ru_stime,
                   f18_sil_file=getattr(sys.modules.get("f18_sil"), "__file__", None))
        path = os.path.join(os.environ["F18_PHASES_DIR"], f"{os.getpid()}.json")
        with open(path + ".part", "w") as fh:
            json.dump(REC, fh)
        os.replace(path + ".part", path)
    atexit.register(_dump)
'''

ROLES = ("recorder", "reference", "outer", "inner", "plant")


def role_of(argv: list[str]) -> str:
    """The role of a node process from its command line (``f18-plant ...``, or a group's ``--group a,b``)."""
    name = Path(argv[0]).name if argv else ""
    for i, a in enumerate(argv):
        if a == "--group" and i + 1 < len(argv):
            return "+".join(argv[i + 1].split(","))
    if name.startswith("f18-") and name[4:] in ROLES:
        return name[4:]
    return "launcher" if name in ("cli.py", "f18-sil", "-m") or "f18_sil.cli" in " ".join(argv[:2]) else name


def _first(rec: dict, tag: str, end: bool = False) -> float | None:
    calls = rec["calls"].get(tag)
    return (calls[0][1] if end else calls[0][0]) if calls else None


def _total(rec: dict, tag: str) -> float:
    return sum(b - a for a, b in rec["calls"].get(tag, []))


def _set_up(rec: dict) -> float:
    """When a node process was set up: when it began to spin (its handshake then waits for the others), or, with
    no spin_until seen, its first publish (it announces itself), or its exit."""
    s = _first(rec, "spin_until")
    return s if s is not None else min(rec["first_publish"].values(), default=rec["exit"])


def phases(records: list[dict]) -> dict:
    """The launch's timeline from the processes' records: one row per process, and the whole command's phases
    (each a span of wall time; together they cover the command from its start to its exit)."""
    launcher = next((r for r in records if r["role"] == "launcher"), None)
    if launcher is None:
        raise ValueError("no record of the launcher")
    t0 = launcher["started"]
    kids = [r for r in records if r is not launcher]
    if not kids:
        raise ValueError("no record of a node process")
    plant = next((r for r in kids if "plant" in r["role"].split("+")), None)
    state = [k for k in (plant or {}).get("first_publish", {}) if k.endswith("/state")]
    if plant is None or not state:
        raise ValueError("the plant published no state (did the run start?)")
    first_step, last_step = plant["first_publish"][state[0]], plant["last_publish"][state[0]]
    spawned = min(k["started"] for k in kids)
    ready = [_set_up(k) for k in kids]
    processes_end = _first(launcher, "launch_processes", end=True) or max(k["exit"] for k in kids)
    read = [c for tag in ("read_bag", "bag_metrics") for c in launcher["calls"].get(tag, [])
            if c[0] >= processes_end]
    figures = launcher["calls"].get("plot_run", [])
    after_bag = max((b for _, b in read), default=processes_end)
    # the figures' span: from the bag's metrics to the last figure written (matplotlib's import included when it
    # is on this path, not when the launcher imported it during the run)
    figures_s = max(b for _, b in figures) - after_bag if figures else 0.0
    whole = [
        ("launcher start-up (interpreter, imports, preflight, warm-up)", spawned - t0),
        ("node start-up (to the last node set up)", max(ready) - spawned),
        ("handshake (every node set up to the first step)", first_step - max(ready)),
        ("the loop (first step to last step)", last_step - first_step),
        ("shutdown (last step to the last node's exit)", processes_end - last_step),
        ("the bag read back and its metrics", after_bag - processes_end),
        ("figures (matplotlib's import and the drawing)", figures_s),
        ("the rest (outputs written, exit)", launcher["exit"] - after_bag - figures_s),
    ]
    rows = []
    for r in sorted(records, key=lambda r: r["started"]):
        imports = r["imports"]
        rows.append({
            "process": r["role"],
            "started_s": r["started"] - t0,
            "interpreter_s": r["site"] - r["started"],
            "imports_s": {k: v for k, v in sorted(imports.items(), key=lambda kv: -kv[1]) if v >= 0.005},
            "compiled_code_s": _total(r, "numba compile") + _total(r, "_load"),
            "ros_set_up_s": _total(r, "init") + _total(r, "node"),
            "set_up_at_s": _set_up(r) - t0 if r is not launcher else None,
            "exit_s": r["exit"] - t0,
            "cpu_s": r["cpu_s"],
        })
    return {"whole_s": launcher["exit"] - t0, "phases": whole, "processes": rows,
            "first_step_s": first_step - t0, "last_step_s": last_step - t0}


def trace_launch(extra: list[str], scenario: str = "paper-fc1-turn", duration_s: float = 0.1,
                 python: str = sys.executable, code_root: Path | None = None) -> dict:
    """One traced launch in a temporary directory of its own; ``code_root`` puts another checkout's f18_sil first
    on every process's path (an A/B of two versions with one script)."""
    with tempfile.TemporaryDirectory(prefix="f18-phases-") as work:
        work_p = Path(work)
        (work_p / "site").mkdir()
        (work_p / "site" / "sitecustomize.py").write_text(SITECUSTOMIZE)
        (work_p / "events").mkdir()
        path = [str(work_p / "site")] + ([str(code_root)] if code_root else []) + [os.environ.get("PYTHONPATH", "")]
        env = dict(os.environ, F18_PHASES_DIR=str(work_p / "events"), PYTHONPATH=os.pathsep.join(path))
        cmd = [python, "-m", "f18_sil.cli", "launch", scenario, "--set", f"duration_s={duration_s:g}",
               "--bag-dir", str(work_p / "bags"), "--quiet"] + extra
        t0 = time.perf_counter()
        r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=3600, cwd=work)
        wall = time.perf_counter() - t0
        if r.returncode != 0:
            raise RuntimeError(f"the launch exited {r.returncode}: {r.stderr[-2000:]}")
        records = []
        for f in (work_p / "events").glob("*.json"):
            rec = json.loads(f.read_text())
            rec["role"] = role_of(rec["argv"])
            records.append(rec)
    out = phases(records)
    files = {r.get("f18_sil_file") for r in records if r.get("f18_sil_file")}
    return {**out, "wall_s_outside": wall, "f18_sil": sorted(files)}


def format_table(res: dict) -> str:
    L = [f"whole command {res['whole_s']:.2f} s (the launcher's start to its exit)", "",
         "| phase | s |", "|---|---|"]
    L += [f"| {name} | {s:.2f} |" for name, s in res["phases"]]
    L += ["", "| process | started [s] | interpreter [s] | imports [s] | compiled code [s] | rclpy.init, nodes [s] "
              "| set up at [s] | exit at [s] | CPU [s] |", "|---|---|---|---|---|---|---|---|---|"]
    for p in res["processes"]:
        imp = ", ".join(f"{k} {v:.2f}" for k, v in p["imports_s"].items())
        up = "" if p["set_up_at_s"] is None else f"{p['set_up_at_s']:.2f}"
        L.append(f"| {p['process']} | {p['started_s']:.2f} | {p['interpreter_s']:.2f} | {imp} | "
                 f"{p['compiled_code_s']:.2f} | {p['ros_set_up_s']:.2f} | {up} | {p['exit_s']:.2f} | "
                 f"{p['cpu_s']:.2f} |")
    return "\n".join(L)


def launch_script_parser(doc: str, default_duration_s: float, argv: list[str]
                         ) -> tuple[argparse.ArgumentParser, list[str], list[str]]:
    """The command line of a script that traces a launch (this one, trace_timeline.py): SCENARIO and --duration,
    then ``--`` and the launch's own arguments. Returns the parser, the script's arguments and the launch's."""
    extra: list[str] = []
    if "--" in argv:
        i = argv.index("--")
        argv, extra = argv[:i], argv[i + 1:]
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="paper-fc1-turn")
    ap.add_argument("--duration", type=float, default=default_duration_s,
                    help=f"simulated seconds (default {default_duration_s:g}; allowed (0, 600])")
    return ap, argv, extra


def check_duration(ap: argparse.ArgumentParser, duration_s: float) -> None:
    if not 0.0 < duration_s <= 600.0:
        ap.error(f"--duration = {duration_s:g} is out of range; allowed: (0, 600] (simulated seconds)")


def main() -> int:
    ap, argv, extra = launch_script_parser(__doc__, 0.1, sys.argv[1:])
    ap.add_argument("--json", action="store_true", help="print the result as JSON instead of tables")
    args = ap.parse_args(argv)
    check_duration(ap, args.duration)
    if "--composed" in extra:
        ap.error("--composed: one node process; its phases are the launcher's and that process's "
                 "(use the default layout or --group)")
    try:
        res = trace_launch(extra, args.scenario, args.duration)
    except (RuntimeError, ValueError) as exc:
        print(f"launch_phases: {exc}", file=sys.stderr)
        return 1
    print(json.dumps(res, indent=2) if args.json else format_table(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
