#!/usr/bin/env python3
"""Fault campaign: inject each fault at several onsets into real launches, check the end state and the bag; and
drive every command with hostile input.

Faults, all through ``f18-sil launch`` (one process per node) unless noted:
  kill-<role>     SIGKILL of a node process mid-run (death -> every node stopped: from the run's status.json)
  stop-<role>     SIGSTOP of a node process mid-run (a hang)
  signal-<SIG>    SIGINT or SIGTERM to the launcher mid-run
  input:<case>    a hostile input to a command (a scenario file, --set, --node-param, a bag, a read path)
  out:<case>      a hostile output path (a user's folder, a file, a symlink, ...): refused, nothing touched
  disk-simulate   simulate under a 20 kB file-size limit: exit 3, nothing written
  dos:<case>      a FIFO, a 3 GiB sparse file, zeros after the MCAP magic: refused at once
  nan-state       a nan in the plant state at a step (fault-injection parameter of the plant)
  nan-command     a nan surface command at a step (fault-injection parameter of the inner node)
  disk-full       a 300 kB file-size limit (RLIMIT_FSIZE) on the run: the recorder's write fails
  bad-scenario    a refused value (nothing may start, nothing may be written)
  message-*       duplicate, delay, reorder or drop of a command topic, or /clock frozen (a proxy node, one process)
  truncated-bag   a recorded bag cut at a fraction of its length (offline)
  mutated-bag     a recorded bag with random bit flips (offline)

Then a soak of consecutive launches: leaked processes, RSS, open files and /dev/shm entries of this process.

Prints a table and writes docs/RELIABILITY.md (with --write-doc). Usage:
    python scripts/fault_campaign.py [--quick] [--write-doc] [--soak N]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

CASE = "paper-fc1-turn"
TIMEOUT_S = 2.0  # the plant's lockstep_timeout_s in this campaign
DEATH_TARGET_S = 1.0  # a node's death (or a signal to the launcher) -> every node stopped
STOPPED_S = 0.5  # the launcher's threshold for a node stopped by a signal (f18_sil.ros.launch.STOPPED_S)


def _children(pid: int) -> list[tuple[int, str]]:
    """(pid, command line) of every descendant of ``pid`` (from /proc)."""
    kids: dict[int, list[int]] = {}
    cmd: dict[int, str] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            kids.setdefault(ppid, []).append(int(d.name))
            cmd[int(d.name)] = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except (OSError, ValueError, IndexError):
            continue
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        for c in kids.get(p, []):
            out.append((c, cmd.get(c, "")))
            todo.append(c)
    return out


def _node_pid(launcher_pid: int, role: str) -> int | None:
    for pid, cmdline in _children(launcher_pid):
        if re.search(rf"f18-{role}\b", cmdline):
            return pid
    return None


def launch(bag_root: Path, duration_s: float, extra: list[str], fault=None, onset_s: float = 0.0,
           preexec=None) -> dict:
    """One launch; ``fault(launcher_pid) -> float | None`` runs ``onset_s`` (wall) after the recording started (the
    bag past 100 kB: the plant is stepping) and returns the wall time of the injection."""
    cmd = [sys.executable, "-m", "f18_sil.cli", "launch", CASE, "--set", f"duration_s={duration_s}", "--no-plots",
           "--bag-dir", str(bag_root), "--node-param", f"lockstep_timeout_s={TIMEOUT_S}"] + extra
    t0 = time.monotonic()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, preexec_fn=preexec)
    t_fault = None
    if fault is not None:
        t_up = None
        while p.poll() is None and time.monotonic() - t0 < 120:
            if t_up is None and any(f.stat().st_size > 100_000 for f in bag_root.glob("*/*.mcap")):
                t_up = time.monotonic()
            if t_up is not None and time.monotonic() - t_up >= onset_s:
                t_fault = fault(p.pid)
                break
            time.sleep(0.02)
    out, _ = p.communicate(timeout=600)
    t_end = time.monotonic()
    bags = [d for d in bag_root.iterdir() if d.is_dir()] if bag_root.exists() else []
    return {"rc": p.returncode, "out": out, "wall_s": t_end - t0, "t_fault": t_fault, "t_end": t_end,
            "bag": max(bags, key=lambda d: d.stat().st_mtime) if bags else None}


def _signal_node(role: str, sig: int):
    def inject(launcher_pid: int) -> float | None:
        pid = _node_pid(launcher_pid, role)
        if pid is None:
            return None
        os.kill(pid, sig)
        return time.monotonic()
    return inject


def _signal_launcher(sig: int):
    def inject(launcher_pid: int) -> float:
        os.kill(launcher_pid, sig)
        return time.monotonic()
    return inject


def _status(bag: Path | None) -> dict:
    try:
        return json.loads((bag / "status.json").read_text()) if bag is not None else {}
    except (OSError, ValueError):
        return {}


def message_fault(bag_root: Path, topic: str, fault: str, onset: int, param, duration_s: float) -> dict:
    cmd = [sys.executable, "-m", "f18_sil.ros.faultproxy", topic, fault, str(onset)] + ([param] if param else []) + [
        "--set", f"duration_s={duration_s}", "--bag-dir", str(bag_root), "--lockstep-timeout", str(TIMEOUT_S)]
    t0 = time.monotonic()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("{")]
    out = json.loads(lines[-1]) if lines else {"end_state": "NONE", "reason": r.stderr[-300:], "dropped": [],
                                                "bag": None}
    out["wall_s"] = time.monotonic() - t0
    return out


def _snapshot(root: Path) -> dict[str, object]:
    """Every entry below ``root``: its type, size, mtime and inode, and the content of small files."""
    out: dict[str, object] = {}
    for dirpath, dnames, fnames in os.walk(root, followlinks=False):
        for n in dnames + fnames:
            q = os.path.join(dirpath, n)
            st = os.lstat(q)
            small = os.path.isfile(q) and not os.path.islink(q) and st.st_size < 1 << 20
            out[os.path.relpath(q, root)] = (st.st_mode, st.st_size, st.st_mtime_ns, st.st_ino,
                                             Path(q).read_bytes() if small else None)
    return out


def _user_tree(root: Path) -> Path:
    """A user's folder the tool must never touch: documents, a file, a symlink loop, a FIFO, a big sparse file."""
    home = root / "home"
    (home / "docs").mkdir(parents=True)
    (home / "docs" / "thesis.tex").write_text("years of work")
    (home / "notes.txt").write_text("keep me")
    (home / "a_file").write_text("a file, not a folder")
    (home / "loop").symlink_to(home / "loop")
    os.mkfifo(home / "fifo")
    with open(home / "sparse.bin", "wb") as f:
        f.truncate(3 * 2**30)
    with open(home / "zeros.mcap", "wb") as f:
        f.write(b"\x89MCAP0\r\n")
        f.truncate(3 * 2**30)
    return home


def hostile_cases(work: Path, bag: Path | None) -> list[dict]:
    """Every hostile input and output path through the CLI, each in its own process: the exit code,
    no traceback, one message, and nothing touched in the user's folder."""
    home = _user_tree(work / "hostile")
    scen_dir = work / "hostile" / "scenarios"
    scen_dir.mkdir()
    files = {"binary": b"\xff\xfe\x00\x01binary", "latin1": "name: caf\xe9".encode("latin-1"), "empty": b"",
             "list": b"[]", "false": b"false", "zero": b"0", "bigint": b"duration_s: 1" + b"0" * 400,
             "null": b"outer: {k_v0: null}", "deep": b"a:" + b" [" * 5000, "name-slash": b"name: a/b",
             "name-long": b"name: " + b"n" * 300,
             "segments": b"maneuver: {type: piecewise, segments: [{t_start_s: 0, V_ft_s: abc}]}",
             "segments-type": b"maneuver: {type: piecewise, segments: [7]}",
             "python-tag": b"!!python/object:os.system {}"}
    for k, v in files.items():
        (scen_dir / f"{k}.yaml").write_bytes(v)
    shared = json.loads((ROOT / "f18_sim" / "data" / "f18_params.json").read_text())
    del shared["FC1"]["trim"]
    (scen_dir / "params-keyerror.json").write_text(json.dumps(shared))
    out = str(work / "hostile" / "out")
    sim = [sys.executable, "-m", "f18_sil.cli", "simulate"]
    tiny = ["--set", "duration_s=0.05", "--no-plots"]
    cases: list[tuple[str, list[str], int]] = []
    for k in files:
        cases.append((f"input:scenario-{k}", sim + [str(scen_dir / f"{k}.yaml"), "--out", out] + tiny, 2))
    for name, val in (("params-devzero-like", str(home / "fifo")), ("params-sparse-3GiB", str(home / "sparse.bin")),
                      ("params-loop", str(home / "loop")), ("params-keyerror", str(scen_dir / "params-keyerror.json")),
                      ("params-folder", str(home / "docs"))):
        cases.append((f"input:{name}", sim + ["paper-fc1-turn", "--set", f"params.file={val}", "--out", out]
                      + tiny, 2))
    for name, kv in (("set-empty", "outer.k_v0="), ("set-null", "outer.k_v0=null"),
                     ("set-bigint", "duration_s=" + "9" * 400), ("set-name-slash", "name=a/b"),
                     ("set-section", "outer=1")):
        cases.append((f"input:{name}", sim + ["paper-fc1-turn", "--set", kv, "--out", out, "--no-plots"], 2))
    cases.append(("input:campaign-seed-negative", [sys.executable, "-m", "f18_sil.cli", "campaign", "paper-fc1-turn",
                                                   "--runs", "2", "--seed", "-1", "--out", out], 2))
    la = [sys.executable, "-m", "f18_sil.cli", "launch", "paper-fc1-turn", "--set", "duration_s=0.1", "--bag-dir",
          str(work / "hostile" / "bags")]
    for name, extra in (("node-param-1e30", ["--node-param", "inject_nan_state_at_step=1e30"]),
                        ("node-param-nan", ["--node-param", "lockstep_timeout_s=nan"]),
                        ("node-param-negative", ["--node-param", "max_held_steps=-5"]),
                        ("real-time-nan", ["--real-time", "nan"]),
                        ("bag-dir-a-file", ["--bag-dir", str(home / "a_file")])):
        cases.append((f"input:launch-{name}", la + extra, 2))
    me = [sys.executable, "-m", "f18_sil.cli", "metrics"]
    for name, target in (("dos:bag-fifo", home / "fifo"), ("dos:bag-zeros-3GiB", home / "zeros.mcap"),
                         ("dos:bag-loop", home / "loop"), ("input:bag-folder", home / "docs")):
        cases.append((name, me + [str(target)], 2))
    if bag is not None:
        crafted = work / "hostile" / "crafted"
        crafted.mkdir()
        data = next(bag.glob("*.mcap")).read_bytes()
        (crafted / "tail.mcap").write_bytes(data + bytes(1 << 20))
        for i in range(1, 9):
            (crafted / f"cut{i}.mcap").write_bytes(data[:-i])
        cases.append(("input:bag-zeros-appended", me + [str(crafted / "tail.mcap")], 2))
        for i in range(1, 9):
            cases.append((f"input:bag-cut-{i}-bytes", me + [str(crafted / f"cut{i}.mcap")], 3))
        cases.append(("input:metrics-json-pipe", ["bash", "-o", "pipefail", "-c",
                                                  " ".join(me + [str(bag), "--json"]) + " | head -c 20"], 0))
    for name, target, extra in (("out:user-folder", home, []), ("out:user-folder-overwrite", home, ["--overwrite"]),
                                ("out:a-file", home / "a_file", []), ("out:inside-a-file", home / "a_file" / "x", []),
                                ("out:symlink-loop", home / "loop", []), ("out:fifo", home / "fifo", []),
                                ("out:too-long", home / ("x" * 300), []), ("out:empty", "", [])):
        cases.append((name, sim + ["paper-fc1-turn", "--out", str(target), *extra] + tiny, 2))
        cases.append((name.replace("out:", "out:campaign-"), [sys.executable, "-m", "f18_sil.cli", "campaign",
                                                               "paper-fc1-turn", "--runs", "2", "--out", str(target),
                                                               *extra], 2))
        if bag is not None:
            cases.append((name.replace("out:", "out:plot-"), [sys.executable, "-m", "f18_sil.cli", "plot", str(bag),
                                                               "--out", str(target), *extra], 2))
    cases.append(("out:reproduce-paper-into-user-folder", [sys.executable, str(ROOT / "scripts" / "reproduce_paper.py"),
                                                           "--quick", "--out", str(home)], 2))
    def fsize() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))

    rows = []
    for name, cmd, expect in cases + [("disk-simulate", sim + ["paper-fc1-turn", "--set", "duration_s=5",
                                                               "--no-plots", "--out", out], 3)]:
        before = _snapshot(home)
        t0 = time.monotonic()
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=str(work / "hostile"),
                           preexec_fn=fsize if name == "disk-simulate" else None)
        wall = time.monotonic() - t0
        text = r.stdout + r.stderr
        after = _snapshot(home)
        touched = sorted(k for k in set(before) | set(after) if before.get(k, b"?") != after.get(k, b"?"))
        traceback = "Traceback" in text
        err_lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
        one_line = expect == 0 or len(err_lines) == 1
        ok = r.returncode == expect and not traceback and not touched and one_line
        rows.append({"fault": name, "onset_s": "-", "rc": r.returncode, "expected_rc": expect,
                     "end": "REJECTED" if r.returncode == 2 else "ABORTED" if r.returncode == 3 else "OK",
                     "bag": "-", "end_ok": ok, "bag_ok": True, "stop_latency_s": None, "threshold_s": None,
                     "traceback": traceback, "touched": touched, "wall_s": wall,
                     "reason": (err_lines[-1] if err_lines else r.stdout.strip()[-100:])[:160]})
        print(f"  {name:<40} rc {r.returncode} ({expect}) {wall:6.2f} s {'ok' if ok else 'UNEXPECTED'}"
              + (" TRACEBACK" if traceback else "") + (f" TOUCHED {touched}" if touched else ""), flush=True)
    return rows


def record_message(rows: list[dict], fault: str, topic: str, onset: int, expect: str, res: dict,
                   duration_s: float) -> None:
    from f18_sil.bag import BagError, read_bag
    from f18_sil.core import scenario as sc
    from f18_sil.core.closed_loop import simulate

    end = res["end_state"]
    kind, same = "NONE", False
    if res.get("bag"):
        try:
            c = read_bag(res["bag"])
            kind = c.kind
            if expect == "COMPLETED":
                core = simulate(sc.load(CASE, [f"duration_s={duration_s}"]).config, "multirate")
                same = bool((c.series["x"] == core.x).all() and (c.series["delta_rad"] == core.delta_rad).all())
        except BagError as exc:
            kind = f"unreadable {exc.kind}"
    if expect == "COMPLETED":
        ok, detail = end == "COMPLETED" and same, f"{topic}: bit for bit the clean run: {same}"
    else:
        d = res.get("dropped") or []
        ok = end == "ABORTED" and bool(d) and f"step {d[0]} " in res["reason"]
        if fault.endswith("freeze"):  # time stops at the onset: the run ends one outer period after it, at the latest
            k = int(re.findall(r"step (\d+)", res["reason"])[0]) if "step " in res["reason"] else -1
            ok = end == "ABORTED" and bool(d) and d[0] <= k <= d[0] + 20
        detail = f"{topic} stamped {d[:1]}{' and after' if len(d) > 1 else ''} dropped; {res['reason']}"
    rows.append({"fault": fault, "onset_s": f"k={onset}", "rc": None, "expected_rc": None, "end": end, "bag": kind,
                 "end_ok": ok, "bag_ok": kind == "COMPLETE", "stop_latency_s": None,
                 "threshold_s": TIMEOUT_S if expect == "ABORTED" else None, "reason": detail[:200]})
    print(f"  {fault:<16} k={onset:<6} {topic:<15} end {end:<10} {'ok' if ok else 'UNEXPECTED'}", flush=True)


def _lost_bound(bag: Path | None) -> str:
    """What a SIGKILL of the recorder can lose: the open chunk (64 KiB), in messages of this bag's mix."""
    from f18_sil.bag import scan
    from f18_sil.ros.recorder import CHUNK_BYTES

    if bag is None:
        return "no bag"
    s = scan(bag)
    if not s.messages:
        return "no intact message"
    mean = sum(len(m.data) for m in s.messages) / len(s.messages)
    return (f"the open chunk ({CHUNK_BYTES // 1024} KiB, about {CHUNK_BYTES / mean:.0f} messages) and what DDS had "
            "delivered but the recorder not yet taken are lost")


def _classify(bag: Path | None) -> tuple[str, str]:
    from f18_sil.bag import BagError, read_bag, scan

    if bag is None:
        return "NONE", ""
    s = scan(bag)
    try:
        c = read_bag(bag)
        return s.kind, c.end_state
    except BagError as exc:
        if exc.kind == "EMPTY":
            return s.kind, s.metadata.get("f18_sil.end", {}).get("end_state", "EMPTY")
        return s.kind, f"unreadable: {exc.kind}"


def run_campaign(quick: bool, only: list[str] | None = None) -> tuple[list[dict], list[str]]:
    onsets = (2.0,) if quick else (1.0, 3.0)
    # long enough that the latest onset (3 s of wall time after the recording starts) falls inside the run at the
    # graph's lockstep speed (about 6x here: 60 s take about 10 s)
    duration = 60.0
    rows: list[dict] = []
    notes: list[str] = []
    work = Path(tempfile.mkdtemp(prefix="f18-faults-"))

    def want(name: str) -> bool:
        return not only or any(name.startswith(o) for o in only)

    def record(fault: str, onset, expect_rc: int, expect_end: str, expect_kind: str, res: dict, threshold,
               reason_re: str) -> None:
        kind, end = _classify(res["bag"])
        latency = closed = None
        if res.get("t_fault"):  # the fault -> the plant and controllers stopped, and the bag closed (status.json)
            st = _status(res["bag"])
            latency = (st["nodes_stopped_monotonic_s"] - res["t_fault"]) if st.get("nodes_stopped_monotonic_s") \
                else (res["t_end"] - res["t_fault"])
            closed = (st["stopped_monotonic_s"] - res["t_fault"]) if st.get("stopped_monotonic_s") else None
        reason = re.findall(r": (COMPLETED|ABORTED|TRUNCATED) \((.*?)\); ", res["out"])
        text = reason[-1][1] if reason else res["out"].strip().splitlines()[-1:] and res["out"].strip()[-300:]
        ok_end = res["rc"] == expect_rc and (expect_end in (end, "*")) and re.search(reason_re, res["out"]) is not None
        rows.append({"fault": fault, "onset_s": onset, "rc": res["rc"], "expected_rc": expect_rc, "end": end,
                     "bag": kind, "end_ok": bool(ok_end), "bag_ok": kind == expect_kind,
                     "stop_latency_s": latency, "threshold_s": threshold, "reason": str(text)[:160],
                     "traceback": "Traceback" in res["out"], "bag_closed_s": closed,
                     "exit_s": res["t_end"] - (res["t_fault"] or res["t_end"])})
        print(f"  {fault:<16} onset {onset!s:<4} rc {res['rc']} end {end:<10} bag {kind:<9} "
              f"{'ok' if ok_end and kind == expect_kind else 'UNEXPECTED'}"
              + (f"  stop {latency:.2f} s" if latency else ""), flush=True)

    for role in ("inner", "outer", "reference", "plant"):
        for onset in onsets if want(f"kill-{role}") else ():
            res = launch(work / f"kill-{role}-{onset}", duration, [], _signal_node(role, signal.SIGKILL), onset)
            record(f"kill-{role}", onset, 3, "ABORTED", "COMPLETE", res, DEATH_TARGET_S,
                   rf"node {role} died \(killed by SIGKILL\)")
    for sig in (signal.SIGINT, signal.SIGTERM):
        for onset in onsets if want(f"signal-{sig.name}") else ():
            res = launch(work / f"signal-{sig.name}-{onset}", duration, [], _signal_launcher(sig), onset)
            record(f"signal-{sig.name}", onset, 3, "ABORTED", "COMPLETE", res, DEATH_TARGET_S,
                   rf"the launcher received {sig.name}")
    for onset in onsets if want("kill-recorder") else ():
        res = launch(work / f"kill-recorder-{onset}", duration, [], _signal_node("recorder", signal.SIGKILL), onset)
        record("kill-recorder", onset, 3, "TRUNCATED", "TRUNCATED", res, None, r"TRUNCATED")
        stopped = re.findall(r"interrupted at step (\d+)", res["out"])
        rows[-1]["reason"] += "; " + _lost_bound(res["bag"]) + (
            f"; the plant was stopped at step {stopped[-1]}" if stopped else "")
    for role in ("inner", "plant"):
        for onset in onsets if want(f"stop-{role}") else ():
            res = launch(work / f"stop-{role}-{onset}", duration, [], _signal_node(role, signal.SIGSTOP), onset)
            record(f"stop-{role}", onset, 3, "ABORTED", "COMPLETE", res, STOPPED_S + DEATH_TARGET_S,
                   rf"node {role} is stopped")
    for step in (500, 12000) if want("nan") else ():
        res = launch(work / f"nan-state-{step}", duration, ["--node-param", f"inject_nan_state_at_step={step}"])
        record("nan-state", f"k={step}", 3, "ABORTED", "COMPLETE", res, 0.0, r"non-finite state")
        res = launch(work / f"nan-cmd-{step}", duration, ["--node-param", f"inject_nan_command_at_step={step}"])
        record("nan-command", f"k={step}", 3, "ABORTED", "COMPLETE", res, 0.0, r"non-finite deflection")

    def fsize() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (300_000, 300_000))

    if want("disk"):
        res = launch(work / "disk-full", duration, [], preexec=fsize)
        record("disk-full", "300 kB", 3, "TRUNCATED", "TRUNCATED", res, None, r"TRUNCATED|write failed|recording")
    for bad in ("outer.k_v0=-1", "inner.tau_s=0.001") if want("bad") else ():
        res = launch(work / f"bad-{bad}", duration, ["--set", bad])
        created = res["bag"] is not None
        rows.append({"fault": "bad-scenario", "onset_s": bad, "rc": res["rc"], "expected_rc": 2, "end": "REJECTED",
                     "bag": "NONE" if not created else "CREATED", "end_ok": res["rc"] == 2, "bag_ok": not created,
                     "stop_latency_s": None, "threshold_s": None, "reason": res["out"].strip()[-160:]})
        print(f"  bad-scenario     {bad:<20} rc {res['rc']} bag {'none' if not created else 'CREATED'}", flush=True)

    # message faults, through a proxy node (f18_sil/ros/faultproxy.py), in one process: lockstep is keyed on step
    # indices, so a duplicate, a delay below the timeout or a reordering must leave the run bit for bit unchanged,
    # and a dropped command must end it ABORTED, naming the step
    msg_faults = (("surface_cmd", "duplicate", None, "COMPLETED"), ("surface_cmd", "delay", "0.003", "COMPLETED"),
                  ("omega_v_cmd", "reorder", "thrust_rate_cmd", "COMPLETED"), ("surface_cmd", "drop", None, "ABORTED"),
                  ("omega_v_cmd", "drop", None, "ABORTED"), ("/clock", "freeze", None, "ABORTED"))
    msg_duration = 8.0
    for topic, fault, param, expect in msg_faults if want("message") else ():
        for onset in (2000,) if quick else (300, 6000):
            res = message_fault(work / f"msg-{topic}-{fault}-{onset}", topic, fault, onset, param, msg_duration)
            record_message(rows, f"message-{fault}", topic, onset, expect, res, msg_duration)

    # offline: a complete recorded bag, cut and mutated; then the hostile inputs (some of them on that bag)
    if not (want("truncated") or want("mutated") or want("input") or want("out") or want("dos")
            or want("disk-simulate")):
        return rows, notes
    base = launch(work / "base", 3.0, [])
    if want("input") or want("out") or want("dos") or want("disk-simulate"):
        rows += hostile_cases(work, base["bag"])
    from f18_sil.bag import BagError, read_bag, scan

    mcap = next(base["bag"].glob("*.mcap"))
    data = mcap.read_bytes()
    full = read_bag(base["bag"]).series
    for frac in (0.25, 0.5, 0.9, 0.999):
        p = work / f"cut-{frac}.mcap"
        p.write_bytes(data[:int(len(data) * frac)])
        s = scan(p)
        try:
            c = read_bag(p)
            n = len(c.series["t_s"])
            exact = bool((c.series["x"] == full["x"][:n]).all())
            detail = f"prefix of {n} steps, exact: {exact}"
        except BagError as exc:
            exact, detail = False, f"BagError {exc.kind}"
        rows.append({"fault": "truncated-bag", "onset_s": frac, "rc": None, "expected_rc": None, "end": "-",
                     "bag": s.kind, "end_ok": True, "bag_ok": s.kind == "TRUNCATED" and exact,
                     "stop_latency_s": None, "threshold_s": None, "reason": detail})
    rng = random.Random(5)
    counts = {"COMPLETE": 0, "TRUNCATED": 0, "CORRUPT": 0, "FOREIGN": 0}
    silent = 0
    n_mut = 40 if quick else 200
    for i in range(n_mut):
        b = bytearray(data)
        for _ in range(rng.randint(1, 8)):
            j = rng.randrange(8, len(b))
            b[j] ^= 1 << rng.randrange(8)
        p = work / "mut.mcap"
        p.write_bytes(bytes(b))
        s = scan(p)
        counts[s.kind] += 1
        try:
            c = read_bag(p)
            n = len(c.series["t_s"])
            if not ((c.series["x"] == full["x"][:n]).all() and (c.series["delta_rad"] == full["delta_rad"][:n]).all()):
                silent += 1
        except BagError:
            pass
    rows.append({"fault": "mutated-bag", "onset_s": f"{n_mut} files", "rc": None, "expected_rc": None, "end": "-",
                 "bag": ", ".join(f"{k} {v}" for k, v in counts.items()), "end_ok": True, "bag_ok": silent == 0,
                 "stop_latency_s": None, "threshold_s": None,
                 "reason": f"{silent} read as valid with changed values; every other file classified"})
    notes.append(f"work folder: {work}")
    return rows, notes


def soak(n: int) -> dict:
    """n consecutive short launches: processes left behind, this process's RSS and open files, /dev/shm entries."""
    work = Path(tempfile.mkdtemp(prefix="f18-soak-"))

    def snapshot() -> dict:
        shm = len(list(Path("/dev/shm").iterdir())) if Path("/dev/shm").exists() else 0
        procs = sum(1 for _, c in _children(1) if "f18-" in c and "fault_campaign" not in c)
        tmp_dirs = sum(1 for p in Path(tempfile.gettempdir()).glob("f18-*") if p.is_dir() and not p.name.startswith(
            ("f18-faults-", "f18-soak-")))
        return {"rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                "open_files": len(os.listdir("/proc/self/fd")), "dev_shm": shm, "f18_processes": procs,
                "tmp_f18_dirs": tmp_dirs}

    before = snapshot()
    series = []
    rcs = []
    for i in range(n):
        res = launch(work / f"s{i}", 2.0, [])
        rcs.append(res["rc"])
        series.append(snapshot())
    return {"launches": n, "exit_codes": sorted(set(rcs)), "before": before, "after": series[-1],
            "dev_shm_series": [s["dev_shm"] for s in series], "open_files_series": [s["open_files"] for s in series],
            "f18_processes_after": series[-1]["f18_processes"],
            "tmp_f18_dirs_left": series[-1]["tmp_f18_dirs"] - before["tmp_f18_dirs"]}


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f}"


def table(rows: list[dict]) -> str:
    head = ["fault", "onset", "exit (expected)", "end", "bag", "as expected", "bag as classified", "stop latency s",
            "threshold s", "reason"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        lat = f"{r['stop_latency_s']:.2f}" if r["stop_latency_s"] is not None else "-"
        exp = "-" if r["expected_rc"] is None else f"{r['rc']} ({r['expected_rc']})"
        lines.append("| " + " | ".join([r["fault"], str(r["onset_s"]), exp, str(r["end"]), str(r["bag"]),
                                        "yes" if r["end_ok"] else "NO", "yes" if r["bag_ok"] else "NO", lat,
                                        "-" if r["threshold_s"] is None else f"{r['threshold_s']:g}",
                                        r["reason"].replace("|", "/")]) + " |")
    return "\n".join(lines)


def render_campaign(out: dict) -> str:
    """The campaign's section of docs/RELIABILITY.md, from the JSON it wrote (docs/fault_campaign.json)."""
    summary, s, rows = out["summary"], out["soak"], out["rows"]
    text = ["## Latest campaign", "",
            f"`scripts/fault_campaign.py{' --quick' if out['quick'] else ''}` on {out['date']} ({out['machine']}), "
            f"{summary['wall_s']:.0f} s.", "",
            f"- cases: {summary['runs']}; end state as expected: {100 * summary['end_state_as_expected']:.0f}%; "
            f"bag as classified: {100 * summary['bag_as_classified']:.0f}%; tracebacks: {summary['tracebacks']}; "
            f"files touched outside the tool's own outputs: {summary['files_touched_outside_outputs']}",
            f"- a node's death or a signal to the launcher -> the plant and the controllers stopped (the stop "
            f"latency in the table): median {_fmt(summary['death_to_stopped_median_s'])} s, longest "
            f"{_fmt(summary['death_to_stopped_max_s'])} s (target {DEATH_TARGET_S:g} s); the bag closed as well: "
            f"longest {_fmt(summary['death_to_bag_closed_max_s'])} s (the recorder first takes what DDS had "
            f"delivered, at most 1 s); longest stop after any injection: {_fmt(summary['stop_latency_max_s'])} s",
            "", table(rows), ""]
    if s:
        text += [f"Soak: {s['launches']} consecutive launches, exit codes {s['exit_codes']}; f18 processes left "
                 f"after: {s['f18_processes_after']}; folders left in the temporary directory: "
                 f"{s['tmp_f18_dirs_left']}; /dev/shm entries before/after: {s['before']['dev_shm']}/"
                 f"{s['after']['dev_shm']} (series {s['dev_shm_series']}); open files of the campaign process "
                 f"{s['before']['open_files']}/{s['after']['open_files']}; its peak RSS "
                 f"{s['before']['rss_mb']:.0f}/{s['after']['rss_mb']:.0f} MB.", ""]
    return "\n".join(text)


def write_doc(out: dict) -> None:
    """docs/RELIABILITY.md's generated section (the design around it is written by hand)."""
    from docsection import replace_section

    replace_section(ROOT / "docs" / "RELIABILITY.md", "scripts/fault_campaign.py", render_campaign(out))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one onset per fault, fewer mutated files")
    ap.add_argument("--soak", type=int, default=20, help="consecutive launches of the soak (0: none)")
    ap.add_argument("--only", default="", help="comma-separated fault name prefixes (default: all)")
    ap.add_argument("--write-doc", action="store_true", help="write docs/fault_campaign.json and the campaign's "
                    "section of docs/RELIABILITY.md")
    ap.add_argument("--render", action="store_true", help="only render that section again from the JSON")
    args = ap.parse_args()
    if args.render:
        write_doc(json.loads((ROOT / "docs" / "fault_campaign.json").read_text()))
        print("wrote the generated section of docs/RELIABILITY.md")
        return 0
    t0 = time.monotonic()
    rows, notes = run_campaign(args.quick, args.only.split(",") if args.only else None)
    s = soak(args.soak) if args.soak else None
    live = [r for r in rows if r["expected_rc"] is not None]
    dead = [r for r in rows if r["fault"].startswith(("kill-", "signal-")) and r["stop_latency_s"]]
    deaths = [r["stop_latency_s"] for r in dead]
    closed = [r["bag_closed_s"] for r in dead if r.get("bag_closed_s")]
    summary = {
        "runs": len(rows), "end_state_as_expected": sum(r["end_ok"] for r in rows) / len(rows),
        "bag_as_classified": sum(r["bag_ok"] for r in rows) / len(rows),
        "tracebacks": sum(bool(r.get("traceback")) for r in rows),
        "files_touched_outside_outputs": sum(len(r.get("touched", [])) for r in rows),
        "stop_latency_max_s": max((r["stop_latency_s"] for r in live if r["stop_latency_s"]), default=None),
        "death_to_stopped_max_s": max(deaths, default=None),
        "death_to_stopped_median_s": sorted(deaths)[len(deaths) // 2] if deaths else None,
        "death_to_bag_closed_max_s": max(closed, default=None),
        "wall_s": time.monotonic() - t0}
    print(table(rows))
    print(json.dumps(summary, indent=1))
    if s:
        print(json.dumps(s, indent=1))
    if args.write_doc:
        out = {"date": time.strftime("%Y-%m-%d %H:%M"), "machine": f"{os.cpu_count()} cores", "quick": args.quick,
               "rows": rows, "summary": summary, "soak": s, "notes": notes}
        (ROOT / "docs" / "fault_campaign.json").write_text(json.dumps(out, indent=1))
        write_doc(out)
        print("wrote docs/RELIABILITY.md (its generated section) and docs/fault_campaign.json")
    ok = (summary["end_state_as_expected"] == 1.0 and summary["bag_as_classified"] == 1.0
          and summary["tracebacks"] == 0 and summary["files_touched_outside_outputs"] == 0)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
