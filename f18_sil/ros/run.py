"""The node processes: one per node (:func:`node_main`, :func:`recorder_main`; the console scripts ``f18-plant``,
``f18-reference``, ``f18-outer``, ``f18-inner``, ``f18-recorder`` start them through f18_sil.ros.entry), each
accepting ``--ros-args`` as ``ros2 run`` passes them; and the composed runner (every node in one process and one
executor, as a component container would).

Exit codes: 0 completed (or stopped by SIGINT after the run), 2 rejected input (a parameter refused at start-up),
3 aborted (a fault during the run), 1 internal error.
"""

from __future__ import annotations

import argparse
import gc
import os
import re
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Any

import rclpy
import yaml
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from f18_sil.core.errors import ScenarioError
from f18_sil.ros import delivery
from f18_sil.ros.stop import ABORT_ACK_S, STOP, abort_reason

EXIT_OK, EXIT_INTERNAL, EXIT_REJECTED, EXIT_ABORTED = 0, 1, 2, 3


def spin_until(executor: Any, done: Any, poll_s: float = 0.05, plant: Any = None) -> None:
    """Spin until ``done()`` is true or the context shuts down (SIGINT).

    Event-driven nodes (all but a real-time plant) spin for a poll period at a time, which dispatches every event
    of that period in C++ (``done()`` is looked at between periods); a ``spin_once`` per event cost a Python loop
    iteration per message. rclpy 7.1.6's EventsExecutor has no timeout on ``spin()``, so the period is the timeout
    of ``spin_until_future_complete`` on a future nobody completes. The real-time plant takes one event at a time,
    because it must step the plant between events when a step is due."""
    ctx = executor.context
    if plant is None or plant.rt_factor == 0.0:
        while not done() and ctx.ok():
            executor.spin_until_future_complete(Future(), timeout_sec=poll_s)
            between_spins()
        return
    while not done() and ctx.ok():
        executor.spin_once(timeout_sec=min(poll_s, plant.next_due_s()))
        between_spins()
        with delivery.LOCK:
            plant.rt_poll()  # real time: the steps that are due


def between_spins() -> None:
    """Listener delivery (f18_sil.ros.delivery): raise what a listener callback met, write out the backlogs, run the
    jobs that make DDS endpoints."""
    if delivery.listener():
        delivery.raise_fault()
        delivery.drain()
        delivery.run_jobs()


INTRA_BUDGET_S = 0.005  # the longest the intra-process queue is emptied before the executor's due events run


def spin_graph(executor: Any, intra: Any, done: Any, poll_s: float = 0.05, plant: Any = None) -> None:
    """:func:`spin_until` for a graph whose loop topics go within the process (``intra``, an
    :class:`f18_sil.ros.intra.IntraProcess`; None: :func:`spin_until` itself), a turn at a time
    (:func:`spin_graph_once`)."""
    if intra is None:
        spin_until(executor, done, poll_s, plant)
        return
    ctx = executor.context
    real_time = plant is not None and plant.rt_factor > 0.0
    while not done() and ctx.ok():
        spin_graph_once(executor, intra, min(poll_s, plant.next_due_s()) if real_time else poll_s)
        if real_time:
            plant.rt_poll()  # real time: the steps that are due


def spin_graph_once(executor: Any, intra: Any, timeout_s: float) -> None:
    """One turn of a graph with an intra-process queue: with messages queued, they are handed on for
    INTRA_BUDGET_S at the most (outside the executor), then the executor runs what is due by now (timers, DDS
    messages) without waiting; with none, the executor waits for events up to ``timeout_s``, and a message posted
    meanwhile (by a timer's or a DDS message's callback) ends the wait."""
    if intra.pending():
        intra.drain(INTRA_BUDGET_S)
        executor.spin_until_future_complete(Future(), timeout_sec=0.0)
        return
    wake = Future()
    intra.wait_with(wake)
    try:
        executor.spin_until_future_complete(wake, timeout_sec=timeout_s)
    finally:
        intra.stop_waiting()


ACK_POLL_S = 0.02  # how often the plant's last wait looks whether the recorder has left


def wait_for_readers(node: Any, budget_s: float) -> None:
    """The plant's end: let the readers (the recorder above all) acknowledge the last messages, within one budget
    for all (short after an abort, when a reader may be the node that died: a dead reader never acknowledges).
    A recorded run waits no longer than its recorder stays: the recorder leaves once it has every message or was
    stopped, and what the other readers have not acknowledged by then is only the acknowledgement (Fast DDS asks
    for one with its periodic heartbeat, every 100 ms in a launch (f18_sil.ros.launch.HEARTBEAT_PERIOD_NS), 3 s by
    Fast DDS's default; the sample itself went out at once)."""
    deadline = time.monotonic() + budget_s
    recorded = bool(node.get_parameter("wait_for_recorder").value)
    # every writer of the plant's, not only those of the loop: one whose last samples a lagging reader has not yet
    # had (lost at its shared-memory port and asked for again) takes them along when it goes
    pending = node.writers()
    while pending and time.monotonic() < deadline:
        pending = [p for p in pending if not p.wait_for_all_acked(
            rclpy.duration.Duration(seconds=min(ACK_POLL_S, max(0.0, deadline - time.monotonic()))))]
        if recorded and not any(i.node_name == "recorder" for i in
                                node.get_subscriptions_info_by_topic(node.pub_status.topic_name)):
            return


def ignore_stop_signals() -> None:
    """Teardown: a further SIGINT/SIGTERM (the launcher's stop) must not interrupt closing the node half-way."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


def init_keeping_context(argv: list[str]) -> None:
    """rclpy.init without rclpy's own SIGINT handler (which shuts the context down at once): SIGINT and SIGTERM
    set :data:`STOP` instead, so that a node can still publish its end state before it exits."""
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    STOP.install()


def freeze_heap() -> None:
    """Collect once, then move every object alive to the collector's permanent generation (``gc.freeze``), once the
    nodes are built, and turn the collector on (the process's entry, f18_sil.ros.entry, turns it off for the
    start-up). A full collection walks every tracked object: the modules of rclpy, numpy, scipy and numba make
    about 85,000 of them, and one full collection took 43-73 ms here, which in real time stalls the loop for
    dozens of deadlines (the composed process ran one during an 80 s lockstep run). After the freeze a collection
    walks only the objects made since."""
    gc.collect()
    gc.freeze()
    gc.enable()


#: The threads of Fast DDS (2.14 names them) that take the loop's messages off the transport and, with the
#: listener delivery (f18_sil.ros.delivery), run its callbacks: ``dds.shm.<port>`` and ``dds.udp.<port>``.
FASTDDS_RECEIVE_THREAD = re.compile(r"dds\.(shm|udp|tcp)\.\d+")


def fifo_threads(threads: dict[int, str], caller: int) -> set[int]:
    """Of a process's threads (id -> name), those :func:`raise_priority` moves to SCHED_FIFO: the calling thread
    (the executor's, and a real-time plant's pacing) and Fast DDS's receive threads. Fast DDS's other threads stay
    time-shared: its asynchronous writer (``dds.asyn.*``) retries a sample it could not deliver (a reader's
    shared-memory port full) and waits for a writer's lock in a loop without sleeping (FlowControllerImpl::run),
    so at SCHED_FIFO it keeps from the core the very threads it waits for (the writer's, the slow reader's);
    its event thread, the shared-memory watchdog and rclpy's threads need no priority. Where no thread has a
    Fast DDS name (another RMW), every thread is moved, as none can be told apart."""
    receive = {tid for tid, name in threads.items() if FASTDDS_RECEIVE_THREAD.fullmatch(name)}
    if not receive:
        return set(threads)
    return receive | ({caller} if caller in threads else set())


def _thread_names() -> dict[int, str]:
    names = {}
    for tid in os.listdir("/proc/self/task"):
        try:
            names[int(tid)] = Path(f"/proc/self/task/{tid}/comm").read_text().strip()
        except (OSError, ValueError):  # a thread that ended meanwhile
            continue
    return names


def raise_priority() -> int:
    """Move the loop's threads of this process (:func:`fifo_threads`) to SCHED_FIFO at the priority in
    ``F18_RT_PRIORITY`` (set by the launcher; 0 or unset: stay time-shared). Called once the nodes are built, so
    that imports and start-up never run at real-time priority (the kernel throttles a FIFO task that keeps the
    CPU). Returns the priority in force."""
    prio = int(os.environ.get("F18_RT_PRIORITY", "0") or 0)
    if not prio or not hasattr(os, "SCHED_FIFO"):
        return 0
    try:
        for tid in sorted(fifo_threads(_thread_names(), threading.get_native_id())):
            try:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(prio))
            except ProcessLookupError:  # ended meanwhile
                continue
    except (OSError, ValueError) as exc:
        print(f"real-time priority {prio} refused: {exc}; running time-shared", file=sys.stderr, flush=True)
        return 0
    return prio


def wants_help(argv: list[str]) -> bool:
    """``-h`` or ``--help`` among the node's own arguments (before ``--ros-args``)."""
    own = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    return "-h" in own or "--help" in own


def node_help(role: str) -> str:
    """What ``f18-<role> --help`` prints: what the node does, its topics, its parameters, its exit codes."""
    from f18_sil.ros import interfaces as itf
    from f18_sil.ros.rosparams import LEAVES, NODE_PARAMS, NODE_SECTIONS, _wanted

    cls = _nodes().NODE_CLASSES.get(role)
    what = (cls.__doc__ or "").strip().splitlines()[0] if cls is not None else "records every topic into an MCAP bag"
    prog = f"f18-{role}"

    def topic_line(t: str) -> str:
        typ, qos, _, rate, meaning = itf.TOPICS[t]
        kind = f"{typ.__module__.split('.')[0]}/{typ.__name__}"
        return f"  {t:<16} {kind:<28} {rate:<6} {meaning}"

    pubs = [t for t, v in itf.TOPICS.items() if v[2] == role or (v[2] == "every node" and role != "plant")]
    keys = [n for n in LEAVES if _wanted(n, NODE_SECTIONS[role])]
    own = [f"  {n} [{lo:g}, {hi:g}], default {d}: {meaning}" for n, (_, lo, hi, d, roles, meaning)
           in NODE_PARAMS.items() if role in roles]
    started = ("Normally started by `f18-sil launch`, which writes its parameters file from a scenario; started "
               "alone, it takes\nthe scenario defaults and waits for the rest of the graph."
               if role in _nodes().NODE_CLASSES else
               "Started by `f18-sil launch`, with the run manifest it writes; it stops when the run has ended and "
               "every\nexpected message is in.")
    lines = [f"usage: {prog} [-h] [--ros-args [-r __ns:=/f18] [-p NAME:=VALUE ...] [--params-file FILE]]", "",
             f"The {role} node of f18-sil: {what}", started,
             "Topics are relative to the namespace (/f18 from the launcher), in SI units (REP 103), in the frames "
             "map_ned\nand base_link_frd.", "",
             "publishes:" if pubs else "publishes: nothing but the bag", *(topic_line(t) for t in pubs), "",
             "subscribes:", *(topic_line(t) for t in itf.SUBSCRIBES[role]), "",
             f"ROS parameters (read-only, each with its range in its descriptor): the {len(keys)} scenario keys of "
             f"{', '.join(NODE_SECTIONS[role])}", "  (dotted names, e.g. " + ", ".join(keys[-3:])
             + "; docs/SCENARIOS.md describes every key)"]
    if role in _nodes().NODE_CLASSES:
        lines.append("  engine: fast (the laws compiled) or reference (as written, in Python), default fast")
    if role == "plant":
        lines += ["  wait_for_recorder: start only once the recorder is ready, default true",
                  "  real_time_factor: 0 (lockstep) or (0, 100] sim s per wall s, default 0"]
    lines += own
    lines += ["", "exit codes: 0 completed (or a controller stopped by SIGINT/SIGTERM), 1 internal error, "
              "2 a parameter refused, 3 the run aborted"]
    return "\n".join(lines)


def node_main(role: str, argv: list[str] | None = None) -> int:
    """One node's process, as ``ros2 run`` starts it (a controller node: :func:`group_main` of that one role)."""
    argv = sys.argv if argv is None else argv
    if wants_help(argv):
        print(node_help(role))
        return EXIT_OK
    if role != "plant":
        return group_main([role], argv)
    init_keeping_context(argv)
    delivery.use_listener(delivery.requested())
    node = None
    rc = EXIT_OK
    try:
        node = _nodes().PlantNode()
        executor = EventsExecutor()
        executor.add_node(node)
        freeze_heap()
        raise_priority()
        node.start_inputs()
        spin_until(executor, lambda: node.end_state is not None or bool(STOP), plant=node)
        with delivery.LOCK:
            if node.end_state is None:  # asked to stop mid-run
                node.finish_stopped()
        between_spins()
        wait_for_readers(node, 5.0 if node.end_state == "COMPLETED" else ABORT_ACK_S)
        rc = EXIT_OK if node.end_state == "COMPLETED" else EXIT_ABORTED
    except ScenarioError as exc:
        print(f"f18_{role}: parameter refused: {exc}", file=sys.stderr)
        rc = EXIT_REJECTED
    except (KeyboardInterrupt, ExternalShutdownException):
        rc = EXIT_OK
        if node is not None and node.end_state is None:  # stopped mid-run: say so, on the record
            rc = EXIT_ABORTED
            try:
                with delivery.LOCK:
                    node.finish_stopped()
                node.pub_status.wait_for_all_acked(rclpy.duration.Duration(seconds=ABORT_ACK_S))
            except Exception:  # noqa: BLE001 - the context may be gone already; the recorder marks the bag then
                pass
    except Exception:  # noqa: BLE001 - a crash is an internal error with its traceback, never a silent exit
        traceback.print_exc()
        rc = EXIT_INTERNAL
    finally:
        ignore_stop_signals()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        _report_rss(role)
    return rc


def group_main(roles: list[str], argv: list[str]) -> int:
    """Controller nodes in one process and one EventsExecutor: one (a node's own process) or several (``--group``:
    the same nodes, with the same ``--ros-args`` each, as a component container holds them; a message between two
    of them, omega_v_cmd from the outer node to the inner one, is delivered in the process without waking another
    one). They spin until SIGINT/SIGTERM."""
    init_keeping_context(argv)
    # several nodes in one process hand messages to each other within it: the executor's delivery for them
    delivery.use_listener(len(roles) == 1 and delivery.requested())
    nodes: list[Any] = []
    rc = EXIT_OK
    name = "+".join(roles)
    try:
        executor = EventsExecutor()
        for role in roles:
            nodes.append(_nodes().NODE_CLASSES[role]())
            executor.add_node(nodes[-1])
        freeze_heap()
        raise_priority()
        for n in nodes:
            n.start_inputs()
        spin_until(executor, lambda: bool(STOP))
    except ScenarioError as exc:
        print(f"f18_{name}: parameter refused: {exc}", file=sys.stderr)
        rc = EXIT_REJECTED
    except (KeyboardInterrupt, ExternalShutdownException):
        rc = EXIT_OK
    except Exception:  # noqa: BLE001 - a crash is an internal error with its traceback, never a silent exit
        traceback.print_exc()
        rc = EXIT_INTERNAL
    finally:
        ignore_stop_signals()
        for n in nodes:  # every listener stopped before any node's readers go (identity.ListenerSubscription)
            n.stop_inputs()
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()
        _report_rss(name)
    return rc


def _report_rss(role: str) -> None:
    """One line for scripts/bench.py: this process's peak resident set size."""
    import resource

    print(f"f18_{role}: peak_rss_kb={resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}", flush=True)


def _nodes() -> Any:
    """The node classes (f18_sil.ros.nodes), imported where a node is built: the recorder's process does without
    them and the core they bring (numpy's laws, the scenario's configuration), a fifth of its start-up."""
    from f18_sil.ros import nodes

    return nodes


RECORDER_DRAIN_QUIET_S = 0.1  # after a stop request: close once nothing has arrived for this long
RECORDER_DRAIN_MAX_S = 1.0  # ... or after this long at the most


def recorder_main(argv: list[str] | None = None) -> int:
    """``f18-recorder --manifest RUN.yaml [--ros-args ...]``: records until the run ends, then closes the bag."""
    from rclpy.utilities import remove_ros_args

    from f18_sil.ros.recorder import RecorderNode

    argv = sys.argv if argv is None else argv
    ap = argparse.ArgumentParser(prog="f18-recorder", description=node_help("recorder").split("\n\n", 1)[1],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--manifest", required=True, help="the run manifest the launcher writes (RUN.yaml): the bag "
                    "folder, the run id, the expected message counts")
    args = ap.parse_args(remove_ros_args(argv)[1:])
    from f18_sil.core.errors import F18SilError
    from f18_sil.core.safe_io import read_text_capped

    try:
        man = yaml.safe_load(read_text_capped(args.manifest, "--manifest", 1 << 24))
    except (F18SilError, yaml.YAMLError) as exc:
        print(f"f18-recorder: {exc}", file=sys.stderr)
        return EXIT_REJECTED
    # a stop request does not end the recording at once: what DDS has delivered but the recorder not yet taken
    # (the plant's last steps and its ABORTED status) is drained first, briefly
    init_keeping_context(argv)
    node = None
    rc = EXIT_OK
    try:
        try:
            node = RecorderNode(Path(man["bag_dir"]), man["run_id"], man, int(man["dt_ns"]), man["expected_counts"],
                                compression=man.get("compression", "none"))
        except OSError as exc:  # no room, no permission: refused before anything is recorded
            print(f"f18-recorder: cannot record: {exc}", file=sys.stderr)
            return EXIT_REJECTED
        executor = EventsExecutor()
        executor.add_node(node)
        freeze_heap()
        rec = node

        def done() -> bool:
            if rec.complete():
                return True
            if STOP.t is None:
                return False
            now = time.monotonic()
            return now - rec.last_arrival > RECORDER_DRAIN_QUIET_S or now - STOP.t > RECORDER_DRAIN_MAX_S

        spin_until(executor, done, poll_s=0.02)
        if STOP and rec.end_state is None:
            rec.end_state, rec.end_reason = "ABORTED", abort_reason("the recorder was stopped before the run ended")
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: BLE001
        traceback.print_exc()
        rc = EXIT_INTERNAL
    finally:
        ignore_stop_signals()
        if node is not None:
            node.close()  # in finally: a SIGINT still leaves a closed, marked bag
            rc = rc or (EXIT_OK if node.final_state == "COMPLETED" else EXIT_ABORTED)
            node.destroy_node()
        rclpy.try_shutdown()
        _report_rss("recorder")
    return rc


def close_graph(nodes: dict[str, Any], executor: Any) -> None:
    """Tear down an in-process graph: the recorder's bag first (closed and marked whatever ended the run), then
    every node, then the executor."""
    if "recorder" in nodes:
        nodes["recorder"].close()
    for n in nodes.values():
        n.destroy_node()
    executor.shutdown()


def graph_nodes(manifest: dict[str, Any], cli_args: list[str], context: Any, executor: Any, nodes: dict[str, Any],
                record: bool = True, namespace: str = "/f18", plant_overrides: list[Any] | None = None,
                intra: Any = None) -> None:
    """Every node of a run in ``context`` (the recorder too, with ``record``), added to ``executor`` and to ``nodes``
    by role as each is built (so that a caller's teardown, :func:`close_graph`, finds every node built before a
    failure). The controllers and the recorder run on sim time; ``plant_overrides``: the plant's parameters;
    ``intra``: the loop topics delivered within the process (:class:`f18_sil.ros.intra.IntraProcess`; spin with
    :func:`spin_graph`), or None: over DDS."""
    from rclpy.parameter import Parameter

    from f18_sil.ros.recorder import RecorderNode

    sim = [Parameter("use_sim_time", Parameter.Type.BOOL, True)]
    for role in ("reference", "outer", "inner"):
        nodes[role] = _nodes().NODE_CLASSES[role](context=context, cli_args=cli_args, parameter_overrides=sim,
                                                  intra=intra)
    nodes["plant"] = _nodes().PlantNode(context=context, cli_args=cli_args, parameter_overrides=plant_overrides or [],
                                        intra=intra)
    if record:
        nodes["recorder"] = RecorderNode(Path(manifest["bag_dir"]), manifest["run_id"], manifest,
                                         int(manifest["dt_ns"]), manifest["expected_counts"], namespace=namespace,
                                         context=context, compression=manifest.get("compression", "none"),
                                         parameter_overrides=sim, intra=intra)
    for n in nodes.values():
        executor.add_node(n)


def run_composed(manifest: dict[str, Any], params_file: Path, namespace: str = "/f18",
                 wait_for_recorder: bool = True, record: bool = True, extra_args: list[str] | None = None,
                 context: Any = None, domain_id: int | None = None, real_time_factor: float = 0.0,
                 intra_process: bool = True) -> tuple[str, str, dict[str, Any]]:
    """Every node in one process, one EventsExecutor; the loop topics delivered within the process
    (:mod:`f18_sil.ros.intra`), or with ``intra_process=False`` over DDS as between processes. Returns (end_state,
    reason, the nodes by role)."""
    from f18_sil.ros.intra import IntraProcess

    args = ["f18-composed", "--ros-args", "-r", f"__ns:={namespace}", "--params-file", str(params_file)]
    args += extra_args or []
    own_context = context is None
    if own_context:
        context = rclpy.Context()
        # arguments go to each node (cli_args); no rclpy signal handler: SIGINT and SIGTERM set STOP, so that
        # the plant still says ABORTED on the record
        rclpy.init(context=context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
    nodes: dict[str, Any] = {}
    executor = EventsExecutor(context=context)
    intra = IntraProcess() if intra_process else None
    try:
        from rclpy.parameter import Parameter

        graph_nodes(manifest, args[1:], context, executor, nodes, record, namespace, [
            Parameter("wait_for_recorder", Parameter.Type.BOOL, bool(record and wait_for_recorder)),
            Parameter("real_time_factor", Parameter.Type.DOUBLE, float(real_time_factor))], intra=intra)
        freeze_heap()
        raise_priority()
        plant = nodes["plant"]
        rec = nodes.get("recorder")
        spin_graph(executor, intra, lambda: (plant.end_state is not None and (rec is None or rec.complete()))
                   or (rec is not None and rec.failed is not None) or bool(STOP), plant=plant)
        if STOP and plant.end_state is None:  # SIGINT/SIGTERM (f18_sil.ros.run composed): ABORTED, on the record
            plant.finish_stopped()
            t_end = time.monotonic() + RECORDER_DRAIN_MAX_S
            spin_graph(executor, intra, lambda: rec is None or rec.complete() or time.monotonic() >= t_end,
                       poll_s=0.02)
        if rec is not None and rec.failed is not None:  # a run that cannot be recorded is stopped
            return "ABORTED", f"recording failed: {rec.failed}", nodes
        return plant.end_state or "ABORTED", plant.end_reason, nodes
    finally:
        close_graph(nodes, executor)
        if own_context:
            rclpy.try_shutdown(context=context)


def composed_main(argv: list[str]) -> int:
    """``python -m f18_sil.ros.entry composed MANIFEST PARAMS [REAL_TIME_FACTOR [intra|dds]]``: every node in one
    process (what ``f18-sil launch --composed`` starts), the loop topics within the process (intra, the default) or
    over DDS. SIGINT/SIGTERM end the run ABORTED, on the record."""
    from f18_sil.core.safe_io import read_text_capped

    STOP.install()
    try:
        manifest = yaml.safe_load(read_text_capped(argv[0], "manifest", 1 << 24, ScenarioError))
        rt = float(argv[2]) if len(argv) > 2 else 0.0
        transport = argv[3] if len(argv) > 3 else "intra"
        if transport not in ("intra", "dds"):
            raise ScenarioError(f"transport = {transport!r} is out of range; allowed: intra, dds")
        state, reason, _ = run_composed(manifest, Path(argv[1]), real_time_factor=rt,
                                        intra_process=transport == "intra")
    except ScenarioError as exc:
        print(f"f18-sil composed: parameter refused: {exc}", file=sys.stderr)
        return EXIT_REJECTED
    except KeyboardInterrupt:
        return EXIT_ABORTED
    print(f"{state}: {reason}")
    _report_rss("composed")
    return EXIT_OK if state == "COMPLETED" else EXIT_ABORTED


def group_cli(argv: list[str]) -> int:
    """``python -m f18_sil.ros.entry group ROLES --ros-args ...``: the controller nodes ROLES (comma-separated) in one
    process (what ``f18-sil launch --group ROLES`` starts)."""
    from f18_sil.ros.launch import parse_group

    try:
        roles = parse_group(argv[0] if argv else "")
        if not roles:
            raise ScenarioError("no roles given; usage: python -m f18_sil.ros.entry group ROLE,ROLE[,ROLE] --ros-args")
    except ScenarioError as exc:
        print(f"f18-group: {exc}", file=sys.stderr)
        return EXIT_REJECTED
    return group_main(list(roles), ["f18-group"] + argv[1:])


#: ``python -m f18_sil.ros.entry WHAT ...``: the processes the launcher starts besides the node scripts
PROCESSES = {"composed": composed_main, "group": group_cli}

