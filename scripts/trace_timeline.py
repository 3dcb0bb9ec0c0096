#!/usr/bin/env python3
"""Where the time goes between a state and its command: a launch with every callback and publish of the loop timed
(steady clock, in every node process), and the median timeline of an inner step, at outer steps and elsewhere.

The launch is the ordinary one (``f18-sil launch``); the timing is added from outside by a ``sitecustomize`` module
on the children's PYTHONPATH that wraps the nodes' callbacks, the steppers' updates, rclpy's ``Publisher.publish``
and the sim-time ``TimeSource`` callback. Each process writes its events at exit. Then, for each inner step k, every
event that starts within one inner period after the plant began publishing step k is placed on that step's
timeline (its first occurrence), and the table gives the median start and end of each, in ms after that moment.
The wrappers cost about 1 us each, so the timeline is a little slower than an untraced run.

Usage: python scripts/trace_timeline.py [SCENARIO] [--duration S] [--out FILE.json] [-- LAUNCH ARGS ...]
e.g.   python scripts/trace_timeline.py -- --real-time 1 --set rates.command_delay_steps=1 --group outer,inner
"""

from __future__ import annotations

import collections
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

SITECUSTOMIZE = r'''
import os
if os.environ.get("F18_TRACE_DIR"):
    import atexit, json, time
    from f18_sil.ros import nodes as N
    from f18_inner_ctrl.core.stepper import InnerStepper
    from f18_outer_ctrl.core.stepper import OuterStepper
    import rclpy.publisher as P
    import rclpy.time_source as TS
    LOG = []
    mono = time.monotonic

    def wrap(cls, name, tag):
        f = getattr(cls, name)

        def timed(self, *a):
            t0 = mono()
            r = f(self, *a)
            LOG.append((tag, t0, mono()))
            return r
        setattr(cls, name, timed)

    for cls, name, tag in ((N.PlantNode, "_publish_ticks", "plant: publish step"),
                           (N.PlantNode, "_on_surface", "plant: surface_cmd callback"),
                           (N.PlantNode, "_on_thrust", "plant: thrust_rate_cmd callback"),
                           (N.PlantNode, "_publish_clock_odom", "plant: /clock + odom"),
                           (N.OuterNode, "_on_state", "outer: outer_state callback"),
                           (N.OuterNode, "_on_reference", "outer: reference callback"),
                           (N.InnerNode, "_on_state", "inner: state callback"),
                           (N.InnerNode, "_on_omega", "inner: omega_v_cmd callback"),
                           (N.ReferenceNode, "_on_clock", "reference: /clock callback"),
                           (OuterStepper, "update", "outer: law"),
                           (InnerStepper, "update", "inner: law"),
                           (TS.TimeSource, "clock_callback", "sim-time TimeSource: /clock callback")):
        if hasattr(cls, name):
            wrap(cls, name, tag)
    _publish = P.Publisher.publish

    def publish(self, msg):
        t0 = mono()
        r = _publish(self, msg)
        LOG.append(("publish " + self.topic_name.replace(os.environ.get("F18_TRACE_NS", "/f18") + "/", ""), t0,
                    mono()))
        return r
    P.Publisher.publish = publish

    def dump():  # written aside, then renamed: a process killed while writing leaves no half file
        path = os.path.join(os.environ["F18_TRACE_DIR"], f"{os.getpid()}.json")
        with open(path + ".part", "w") as fh:
            json.dump(LOG, fh)
        os.replace(path + ".part", path)
    atexit.register(dump)
'''


def timelines(events: list[tuple[str, float, float]], step_starts: list[float], window_s: float) -> dict:
    """For each step start, the first occurrence of every event starting within ``window_s`` after it: the median
    (start, end) offsets in ms, and in how many steps the event occurred."""
    import numpy as np

    events = sorted(events, key=lambda e: e[1])
    starts = np.array([e[1] for e in events])
    seen: dict[str, list[tuple[float, float]]] = collections.defaultdict(list)
    for t0 in step_starts:
        i, j = np.searchsorted(starts, t0), np.searchsorted(starts, t0 + window_s)
        first: dict[str, tuple[float, float]] = {}
        for tag, a, b in events[i:j]:
            first.setdefault(tag, (a - t0, b - t0))
        for tag, v in first.items():
            seen[tag].append(v)
    out = {}
    for tag, v in seen.items():
        a = np.array(v) * 1e3
        out[tag] = {"start_ms": float(np.median(a[:, 0])), "end_ms": float(np.median(a[:, 1])), "n": len(v)}
    return dict(sorted(out.items(), key=lambda kv: kv[1]["start_ms"]))


def main() -> int:
    from launch_phases import check_duration, launch_script_parser  # (this script's folder is on sys.path)

    ap, argv, extra = launch_script_parser(__doc__, 10.0, sys.argv[1:])
    ap.add_argument("--out", default=None, help="write the timelines as JSON (a new file, or one this script wrote "
                                                "before with --overwrite)")
    ap.add_argument("--overwrite", action="store_true", help="replace --out if this script wrote it before")
    args = ap.parse_args(argv)
    check_duration(ap, args.duration)
    if args.out:
        from f18_sil.core.errors import F18SilError
        from f18_sil.core.safe_io import OutputFiles

        try:  # refused before the launch, not after it
            out_file, out_name = OutputFiles.for_file(args.out, "--out", args.overwrite, "trace_timeline")
            out_file.check([out_name])
        except F18SilError as exc:
            ap.error(str(exc))
    if "--composed" in extra:
        ap.error("--composed: one process, one thread: there is no concurrency to trace; use the default layout "
                 "or --group")
    sys.path.insert(0, str(ROOT))
    from f18_sil.core import scenario as sc

    try:
        scen = sc.load(args.scenario, ["duration_s=%g" % args.duration])
    except sc.ScenarioError as exc:
        print(f"trace_timeline: {exc}", file=sys.stderr)
        return 2
    rates = scen.config.rates
    n_inner, n_outer = round(rates.plant_hz / rates.inner_hz), round(rates.plant_hz / rates.outer_hz)
    with tempfile.TemporaryDirectory(prefix="f18-trace-") as work:
        work_p = Path(work)
        (work_p / "site").mkdir()
        (work_p / "site" / "sitecustomize.py").write_text(SITECUSTOMIZE)
        (work_p / "events").mkdir()
        env = dict(os.environ, F18_TRACE_DIR=str(work_p / "events"),
                   PYTHONPATH=os.pathsep.join([str(work_p / "site"), str(ROOT), os.environ.get("PYTHONPATH", "")]))
        cmd = [sys.executable, "-m", "f18_sil.cli", "launch", args.scenario, "--set", f"duration_s={args.duration:g}",
               "--bag-dir", str(work_p / "bags"), "--no-plots"] + extra
        r = subprocess.run(cmd, env=env, capture_output=True, text=True)
        print(r.stdout[-3000:], end="")
        if r.returncode == 2:
            print(r.stderr, file=sys.stderr)
            return 2
        events = []
        for f in (work_p / "events").glob("*.json"):
            events += [tuple(e) for e in json.loads(f.read_text())]
        lost = len(list((work_p / "events").glob("*.part")))
        if lost:
            print(f"trace_timeline: {lost} process(es) were stopped while writing their events; their events are "
                  "missing from the timelines", file=sys.stderr)
    # one inner period of wall time (real time x FACTOR; in lockstep the same span, several steps)
    rt = 1.0
    if "--real-time" in extra:
        i = extra.index("--real-time")
        try:
            rt = float(extra[i + 1])
        except (IndexError, ValueError):
            rt = 1.0
    window_s = n_inner / rates.plant_hz / rt
    # the plant's publish of step k: its _publish_ticks calls, one per plant step reached; those at inner steps
    ticks = sorted(e[1] for e in events if e[0] == "plant: publish step")
    state_pubs = sorted(e[1] for e in events if e[0] == "publish state")
    outer_pubs = sorted(e[1] for e in events if e[0] == "publish outer_state")
    if not state_pubs:
        print("trace_timeline: no state was published (did the run start?)", file=sys.stderr)
        return 1
    import numpy as np

    # each inner step's start is the _publish_ticks call that published its state block
    tick_arr = np.array(ticks)
    inner_starts = [float(tick_arr[np.searchsorted(tick_arr, t, side="right") - 1]) for t in state_pubs]
    outer_set = {float(tick_arr[np.searchsorted(tick_arr, t, side="right") - 1]) for t in outer_pubs}
    at_outer = [t for t in inner_starts if t in outer_set]
    others = [t for t in inner_starts if t not in outer_set]
    result = {"launch": cmd[3:], "window_ms": window_s * 1e3, "n_outer_steps": len(at_outer),
              "n_other_inner_steps": len(others), "outer_steps": timelines(events, at_outer, window_s),
              "other_inner_steps": timelines(events, others, window_s),
              "plant_steps_per_inner_step": n_inner, "plant_steps_per_outer_step": n_outer}
    for key, label, n in (("outer_steps", "at outer steps", len(at_outer)),
                          ("other_inner_steps", "at the other inner steps", len(others))):
        print(f"\ntimeline {label} ({n} steps; median ms after the plant began publishing the step; first "
              f"occurrence within {window_s * 1e3:.3g} ms)")
        w = max((len(t) for t in result[key]), default=len("event"))  # a run too short for one kind of step
        print(f"  {'event':<{w}}  start    end   in % of steps")
        for tag, v in result[key].items():
            print(f"  {tag:<{w}}  {v['start_ms']:5.3f}  {v['end_ms']:5.3f}  {100.0 * v['n'] / max(n, 1):5.1f}")
    if args.out:
        out_file.write_text(out_name, json.dumps(result, indent=1))
        print(f"wrote {args.out}")
    return 0 if r.returncode == 0 else r.returncode


if __name__ == "__main__":
    sys.exit(main())
