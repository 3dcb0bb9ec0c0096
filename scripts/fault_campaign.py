#!/usr/bin/env python3
"""Fault campaign (issue 5): inject each fault at several onsets into real launches, check the end state and the bag.

Faults, all through ``f18-sil launch`` (one process per node) unless noted:
  kill-<role>     SIGKILL of a node process mid-run
  stop-<role>     SIGSTOP of a node process mid-run (a hang)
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
STALL_S = 15.0  # the recorder's stall threshold (RecorderNode.STALL_S)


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
        latency = (res["t_end"] - res["t_fault"]) if res.get("t_fault") else None
        reason = re.findall(r": (COMPLETED|ABORTED|TRUNCATED) \((.*?)\); ", res["out"])
        text = reason[-1][1] if reason else res["out"].strip().splitlines()[-1:] and res["out"].strip()[-300:]
        ok_end = res["rc"] == expect_rc and (expect_end in (end, "*")) and re.search(reason_re, res["out"]) is not None
        rows.append({"fault": fault, "onset_s": onset, "rc": res["rc"], "expected_rc": expect_rc, "end": end,
                     "bag": kind, "end_ok": bool(ok_end), "bag_ok": kind == expect_kind,
                     "stop_latency_s": latency, "threshold_s": threshold, "reason": str(text)[:160]})
        print(f"  {fault:<16} onset {onset!s:<4} rc {res['rc']} end {end:<10} bag {kind:<9} "
              f"{'ok' if ok_end and kind == expect_kind else 'UNEXPECTED'}"
              + (f"  stop {latency:.2f} s" if latency else ""), flush=True)

    for role in ("inner", "outer", "reference"):
        for onset in onsets if want(f"kill-{role}") else ():
            res = launch(work / f"kill-{role}-{onset}", duration, [], _signal_node(role, signal.SIGKILL), onset)
            record(f"kill-{role}", onset, 3, "ABORTED", "COMPLETE", res, TIMEOUT_S, r"ABORTED")
    for onset in onsets if want("kill-plant") else ():
        res = launch(work / f"kill-plant-{onset}", duration, [], _signal_node("plant", signal.SIGKILL), onset)
        record("kill-plant", onset, 3, "ABORTED", "COMPLETE", res, None, r"ABORTED")
    for onset in onsets if want("kill-recorder") else ():
        res = launch(work / f"kill-recorder-{onset}", duration, [], _signal_node("recorder", signal.SIGKILL), onset)
        record("kill-recorder", onset, 3, "TRUNCATED", "TRUNCATED", res, None, r"TRUNCATED")
        stopped = re.findall(r"interrupted at step (\d+)", res["out"])
        rows[-1]["reason"] += "; " + _lost_bound(res["bag"]) + (
            f"; the plant was stopped at step {stopped[-1]}" if stopped else "")
    for role, threshold in (("inner", TIMEOUT_S), ("plant", STALL_S)):
        for onset in onsets if want(f"stop-{role}") else ():
            res = launch(work / f"stop-{role}-{onset}", duration, [], _signal_node(role, signal.SIGSTOP), onset)
            record(f"stop-{role}", onset, 3, "ABORTED", "COMPLETE", res, threshold, r"ABORTED")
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

    # offline: a complete recorded bag, cut and mutated
    if not (want("truncated") or want("mutated")):
        return rows, notes
    base = launch(work / "base", 3.0, [])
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
        return {"rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                "open_files": len(os.listdir("/proc/self/fd")), "dev_shm": shm, "f18_processes": procs}

    before = snapshot()
    series = []
    rcs = []
    for i in range(n):
        res = launch(work / f"s{i}", 2.0, [])
        rcs.append(res["rc"])
        series.append(snapshot())
    return {"launches": n, "exit_codes": sorted(set(rcs)), "before": before, "after": series[-1],
            "dev_shm_series": [s["dev_shm"] for s in series], "open_files_series": [s["open_files"] for s in series],
            "f18_processes_after": series[-1]["f18_processes"]}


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


def assemble_doc() -> None:
    """docs/RELIABILITY.md = docs/RELIABILITY_notes.md (the design, by hand) + the latest campaign (generated)."""
    notes = (ROOT / "docs" / "RELIABILITY_notes.md").read_text()
    camp = (ROOT / "docs" / "RELIABILITY_campaign.md").read_text()
    (ROOT / "docs" / "RELIABILITY.md").write_text(notes.rstrip() + "\n\n" + camp)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one onset per fault, fewer mutated files")
    ap.add_argument("--soak", type=int, default=20, help="consecutive launches of the soak (0: none)")
    ap.add_argument("--only", default="", help="comma-separated fault name prefixes (default: all)")
    ap.add_argument("--write-doc", action="store_true", help="write docs/RELIABILITY_campaign.md and the JSON")
    args = ap.parse_args()
    t0 = time.monotonic()
    rows, notes = run_campaign(args.quick, args.only.split(",") if args.only else None)
    s = soak(args.soak) if args.soak else None
    live = [r for r in rows if r["expected_rc"] is not None]
    summary = {
        "runs": len(rows), "end_state_as_expected": sum(r["end_ok"] for r in rows) / len(rows),
        "bag_as_classified": sum(r["bag_ok"] for r in rows) / len(rows),
        "stop_latency_max_s": max((r["stop_latency_s"] for r in live if r["stop_latency_s"]), default=None),
        "wall_s": time.monotonic() - t0}
    print(table(rows))
    print(json.dumps(summary, indent=1))
    if s:
        print(json.dumps(s, indent=1))
    if args.write_doc:
        out = {"date": time.strftime("%Y-%m-%d %H:%M"), "machine": f"{os.cpu_count()} cores", "quick": args.quick,
               "rows": rows, "summary": summary, "soak": s, "notes": notes}
        (ROOT / "docs" / "fault_campaign.json").write_text(json.dumps(out, indent=1))
        text = ["## Latest campaign", "",
                f"`scripts/fault_campaign.py{' --quick' if args.quick else ''}` on {out['date']} "
                f"({out['machine']}), {summary['wall_s']:.0f} s.", "",
                f"- runs: {summary['runs']}; end state as expected: {100 * summary['end_state_as_expected']:.0f}%; "
                f"bag as classified: {100 * summary['bag_as_classified']:.0f}%; longest stop after an injection: "
                f"{summary['stop_latency_max_s'] and round(summary['stop_latency_max_s'], 2)} s", ""]
        text += [table(rows), ""]
        if s:
            text += [f"Soak: {s['launches']} consecutive launches, exit codes {s['exit_codes']}; f18 processes left "
                     f"after: {s['f18_processes_after']}; /dev/shm entries before/after: {s['before']['dev_shm']}/"
                     f"{s['after']['dev_shm']} (series {s['dev_shm_series']}); open files of the campaign process "
                     f"{s['before']['open_files']}/{s['after']['open_files']}; its peak RSS "
                     f"{s['before']['rss_mb']:.0f}/{s['after']['rss_mb']:.0f} MB.", ""]
        (ROOT / "docs" / "RELIABILITY_campaign.md").write_text("\n".join(text) + "\n")
        assemble_doc()
        print("wrote docs/RELIABILITY.md, docs/RELIABILITY_campaign.md, docs/fault_campaign.json")
    ok = summary["end_state_as_expected"] == 1.0 and summary["bag_as_classified"] == 1.0
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
