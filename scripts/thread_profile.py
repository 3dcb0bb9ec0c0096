#!/usr/bin/env python3
"""Where the threads of an ``f18-sil launch`` wake up and spend their CPU while its loop runs: for every process of
the launch and every kind of thread in it (the node's own thread, which runs the executor and the Python; Fast DDS's
receive threads; its timed-event thread), the voluntary context switches a second (the thread went to sleep and was
woken: a message, a timer), the involuntary ones (it was preempted), and its CPU, from ``/proc/PID/task/TID``
sampled twice while the loop runs, and the same per inner step of the loop.

A lockstep run between processes pays for each message with the wake-ups of the threads it passes through; this
shows which. ``--fastdds-nack-suppression-ms MS`` runs the launch with its Fast DDS profile
(f18_sil.ros.launch.FASTDDS_PROFILE) but another ``nackSupressionDuration`` for the writers (0, Fast DDS's own:
every sample to a reliable reader starts a timer that wakes the participant's event thread);
``--delivery executor`` has the nodes hand their loop inputs to rclpy's executor (f18_sil.ros.delivery). ``--write``
puts two tables into docs/PERFORMANCE.md: the launch as it was before both (executor, 0 ms) and as it is.

Usage: python scripts/thread_profile.py [SCENARIO] [--after S] [--window S] [--fastdds-nack-suppression-ms MS]
       [--delivery {listener,executor}] [--write] [-- LAUNCH ARGS ...]
e.g.   python scripts/thread_profile.py -- --group outer,inner
"""

from __future__ import annotations

import argparse
import collections
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: thread name prefix (Fast DDS 2.14 names its threads) -> what the thread does
KINDS = (("dds.ev.", "Fast DDS timed events"), ("dds.shm.", "Fast DDS shared-memory receive"),
         ("dds.udp.", "Fast DDS UDP receive"), ("dds.fc.", "Fast DDS flow controller"),
         ("dds.", "Fast DDS, other"))


def descendants(root: int) -> list[int]:
    """The processes below ``root`` (by their parent pid in /proc)."""
    children: dict[int, list[int]] = collections.defaultdict(list)
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    stat = f.read()
            except OSError:
                continue
            children[int(stat[stat.rindex(")") + 2:].split()[1])].append(int(entry))
    out, todo = [], [root]
    while todo:
        pid = todo.pop()
        out.append(pid)
        todo.extend(children.get(pid, ()))
    return out


def role_of(pid: int) -> str | None:
    """The node role a process of the launch runs (its console script, or the entry module's process kind), or
    None for a process that is not one of ours."""
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            argv = f.read().split(b"\0")
    except OSError:
        return None
    for arg in argv:
        name = os.path.basename(arg.decode(errors="replace"))
        if name.startswith("f18-") and name != "f18-sil":
            return name[4:]
    if b"f18_sil.ros.entry" in argv:  # composed or a group: python -m f18_sil.ros.entry WHAT ...
        i = argv.index(b"f18_sil.ros.entry")
        return argv[i + 1].decode() + (f" {argv[i + 2].decode()}" if argv[i + 1] == b"group" else "")
    return None


def kind_of(thread_name: str, main: bool) -> str:
    for prefix, kind in KINDS:
        if thread_name.startswith(prefix):
            return kind
    return "main thread (the executor, the Python)" if main else "other threads (rclpy's, Python's)"


def snapshot(root: int) -> dict[tuple[str, int], tuple[str, int, int, int]]:
    """(role, tid) -> (kind, voluntary switches, involuntary switches, CPU ticks) of every thread of the launch
    whose process is ``root``, the launcher."""
    out = {}
    for pid in descendants(root):
        role = "launcher" if pid == root else role_of(pid)
        if role is None:
            continue
        try:
            tids = os.listdir(f"/proc/{pid}/task")
        except OSError:
            continue
        for tid in tids:
            try:
                with open(f"/proc/{pid}/task/{tid}/status") as f:
                    status = f.read()
                with open(f"/proc/{pid}/task/{tid}/stat") as f:
                    stat = f.read()
            except OSError:
                continue
            fields = stat[stat.rindex(")") + 2:].split()
            name = re.search(r"^Name:\s*(.*)$", status, re.M).group(1)
            vol = int(re.search(r"^voluntary_ctxt_switches:\s*(\d+)", status, re.M).group(1))
            invol = int(re.search(r"^nonvoluntary_ctxt_switches:\s*(\d+)", status, re.M).group(1))
            out[(role, int(tid))] = (kind_of(name, int(tid) == pid), vol, invol, int(fields[11]) + int(fields[12]))
    return out


def progress(bag_root: Path) -> int | None:
    """The plant step the run has reached (its progress file), or None before there is one."""
    for p in bag_root.glob("*/.launch/progress"):
        try:
            return int(p.read_text().split()[0])
        except (OSError, ValueError, IndexError):
            return None
    return None


def table(a: dict, b: dict, seconds: float, inner_steps: float) -> str:
    """The markdown table of two snapshots ``seconds`` apart, over which the loop took ``inner_steps``: by process
    and kind of thread, the busiest first (kinds with under 20 wake-ups a second and under 1% CPU left out)."""
    tick = os.sysconf("SC_CLK_TCK")
    rows: dict[tuple[str, str], list[float]] = collections.defaultdict(lambda: [0.0, 0.0, 0.0, 0])
    for key, (kind, vol, invol, cpu) in b.items():
        if key in a:  # a thread that began or ended within the window is left out
            _, vol0, invol0, cpu0 = a[key]
            r = rows[(key[0], kind)]
            r[0] += (vol - vol0) / seconds
            r[1] += (invol - invol0) / seconds
            r[2] += 100.0 * (cpu - cpu0) / tick / seconds
            r[3] += 1
    per_step = seconds / inner_steps
    lines = ["| process | threads | wake-ups /s | preempted /s | CPU % | wake-ups per inner step |",
             "|---|---|---|---|---|---|"]
    for (role, kind), (vol, invol, cpu, n) in sorted(rows.items(), key=lambda kv: -kv[1][0]):
        if vol >= 20 or cpu >= 1:
            lines.append(f"| {role} | {kind} ({n}) | {vol:,.0f} | {invol:,.0f} | {cpu:.0f} | {vol * per_step:.2f} |")
    vol, invol, cpu = (sum(r[i] for r in rows.values()) for i in range(3))
    lines.append(f"| **all** | | {vol:,.0f} | {invol:,.0f} | {cpu:.0f} | {vol * per_step:.1f} |")
    return "\n".join(lines)


def profile(scenario: str, extra: list[str], after_s: float, window_s: float, nack_ms: float | None,
            delivery: str | None) -> str:
    """One launch and its table (markdown, with a line saying what ran)."""
    sys.path.insert(0, str(ROOT))
    from f18_sil.ros.delivery import ENV
    from f18_sil.ros.launch import PROFILE_VARS, fastdds_profile

    with tempfile.TemporaryDirectory(prefix="f18-threads-") as tmp:
        env = dict(os.environ)
        if nack_ms is not None:
            profile_xml = Path(tmp) / "fastdds.xml"
            profile_xml.write_text(fastdds_profile(int(nack_ms * 1e6)))
            env.update({v: str(profile_xml) for v in PROFILE_VARS})
        if delivery is not None:
            env[ENV] = delivery
        bags = Path(tmp) / "bags"
        cmd = [sys.executable, "-m", "f18_sil.cli", "launch", scenario, "--bag-dir", str(bags), "--no-plots",
               "--quiet", *extra]
        proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            time.sleep(after_s)
            k0, a, t0 = progress(bags), snapshot(proc.pid), time.monotonic()
            time.sleep(window_s)
            k1, b, t1 = progress(bags), snapshot(proc.pid), time.monotonic()
            out, _ = proc.communicate()
        finally:  # interrupted: the launch stops (SIGINT, as a user's Ctrl-C) before its folder goes
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                proc.communicate(timeout=60)
    if proc.returncode != 0 or k0 is None or k1 is None or k1 <= k0:
        raise RuntimeError(f"{out[-2000:]}\nthe launch failed, or its loop did not run in the window (try a longer "
                           "run or an earlier --after)")
    inner_steps = (k1 - k0) / 2  # two plant steps an inner step
    loop = next((line.strip() for line in out.splitlines() if line.startswith("loop timing")), "")
    what = " ".join(["f18-sil launch", scenario, *extra])
    what += (f", loop inputs taken in the {'executor' if delivery == 'executor' else 'receive threads'}, the "
             f"writers' nackSupressionDuration {5.0 if nack_ms is None else nack_ms:g} ms")
    return (f"{what}: a window of {t1 - t0:.1f} s, {inner_steps:,.0f} inner steps ({inner_steps / (t1 - t0):,.0f}/s); "
            f"{loop}\n\n{table(a, b, t1 - t0, inner_steps)}")


def main() -> int:
    argv = sys.argv[1:]
    extra = argv[argv.index("--") + 1:] if "--" in argv else []
    argv = argv[:argv.index("--")] if "--" in argv else argv
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", nargs="?", default="paper-fc1-turn")
    ap.add_argument("--after", type=float, default=8.0, help="seconds after the start when the window opens "
                    "(past the start-up; default 8)")
    ap.add_argument("--window", type=float, default=5.0, help="the window's length [s] (default 5)")
    ap.add_argument("--fastdds-nack-suppression-ms", type=float, default=None, metavar="MS",
                    help="the writers' nackSupressionDuration in the launch's Fast DDS profile (default: the "
                         "launch's, 5; 0 is Fast DDS's own)")
    ap.add_argument("--delivery", choices=("listener", "executor"), default=None,
                    help="where the nodes take their loop inputs (default: the launch's, listener)")
    ap.add_argument("--write", action="store_true",
                    help="put the tables into docs/PERFORMANCE.md: the launch with the executor's delivery and "
                         "Fast DDS's 0 ms, and as it is")
    args = ap.parse_args(argv)
    for name, value, lo, hi in (("--after", args.after, 1.0, 600.0), ("--window", args.window, 0.5, 600.0),
                                ("--fastdds-nack-suppression-ms", args.fastdds_nack_suppression_ms, 0.0, 999.0)):
        if value is not None and not lo <= value <= hi:
            print(f"thread_profile: {name} = {value} is out of range; allowed: {lo:g} to {hi:g}", file=sys.stderr)
            return 2
    runs = [(0.0, "executor"), (None, None)] if args.write else [(args.fastdds_nack_suppression_ms, args.delivery)]
    try:
        tables = [profile(args.scenario, extra, args.after, args.window, ms, how) for ms, how in runs]
    except RuntimeError as exc:
        print(f"thread_profile: {exc}", file=sys.stderr)
        return 1
    text = "\n\n".join(tables)
    if args.write:
        sys.path.insert(0, str(ROOT / "scripts"))
        from docsection import replace_section

        replace_section(ROOT / "docs" / "PERFORMANCE.md", "scripts/thread_profile.py",
                        f"`python scripts/thread_profile.py --write` on {os.cpu_count()} cores, "
                        f"{time.strftime('%Y-%m-%d %H:%M', time.gmtime())} UTC; the count of threads of each kind "
                        f"in parentheses.\n\n{text}")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
