"""Who sent a message: the publisher GIDs of a run, announced in its ready handshake, and subscriptions that pass on
only the messages of those publishers.

rclpy 7.1 (Jazzy) gives a subscription callback no publisher GID (its message info has the timestamps and sequence
numbers only, and the EventsExecutor refuses the two-argument callback), and no GID of a publisher of its own. Both
are in rcl and rmw, which rclpy has loaded: :func:`publisher_gid` asks rmw for a publisher's GID, and
:class:`GidReader` is a second rcl subscription on the same topic, never given to an executor, whose messages are
taken with their ``rmw_message_info_t`` (``rcl_take_serialized_message``). :class:`VerifiedSubscription` pairs it
with the node's ordinary raw subscription, which wakes the executor and carries the bytes: each message is passed on
only if the reader's copy of the same bytes came from a publisher announced for that topic
(:class:`Publishers`).

The announcement (on ``ready``, JSON): ``{"role": ROLE, "publishers": {FULL_TOPIC: GID}}``, GID as 32 hex digits.
A role is trusted only for the topics the graph's interface says it publishes (:data:`f18_sil.ros.interfaces.TOPICS`);
a topic has one publisher in a run, and a second GID announced for it is a conflict (the plant refuses to start).
"""

from __future__ import annotations

import collections
import ctypes
import functools
import os
import threading
import time
from collections.abc import Callable
from typing import Any

from f18_sil.ros import delivery
from f18_sil.ros import interfaces as itf

GID_BYTES = 16  # RMW_GID_STORAGE_SIZE in Jazzy
PENDING_MAX = 4096  # reader copies waiting for their raw twin (normally none or one)
COPY_WAIT_S = 0.05  # the longest wait for the reader's copy of a message the executor has
#: the pause between two looks for that copy: a wait that only polls would keep the reader's lock and the core from
#: the Fast DDS receive thread that delivers the copy (at SCHED_FIFO, a thread of the same priority never preempts it)
COPY_POLL_S = 50e-6


class _Allocator(ctypes.Structure):
    _fields_ = [("allocate", ctypes.c_void_p), ("deallocate", ctypes.c_void_p), ("reallocate", ctypes.c_void_p),
                ("zero_allocate", ctypes.c_void_p), ("state", ctypes.c_void_p)]


class _Uint8Array(ctypes.Structure):  # rcutils_uint8_array_t = rcl_serialized_message_t
    _fields_ = [("buffer", ctypes.POINTER(ctypes.c_uint8)), ("buffer_length", ctypes.c_size_t),
                ("buffer_capacity", ctypes.c_size_t), ("allocator", _Allocator)]


class _Gid(ctypes.Structure):  # rmw_gid_t
    _fields_ = [("implementation_identifier", ctypes.c_char_p), ("data", ctypes.c_uint8 * GID_BYTES)]


class _MessageInfo(ctypes.Structure):  # rmw_message_info_t
    _fields_ = [("source_timestamp", ctypes.c_int64), ("received_timestamp", ctypes.c_int64),
                ("publication_sequence_number", ctypes.c_uint64), ("reception_sequence_number", ctypes.c_uint64),
                ("publisher_gid", _Gid), ("from_intra_process", ctypes.c_bool)]


class _Libs:
    def __init__(self) -> None:
        import rclpy

        lib_dir = os.path.normpath(os.path.join(os.path.dirname(rclpy.__file__), "..", "..", ".."))

        def load(*names: str) -> ctypes.CDLL:
            for name in names:
                for path in (os.path.join(lib_dir, name), name):
                    try:
                        return ctypes.CDLL(path)
                    except OSError:
                        continue
            raise OSError(f"none of {names} can be loaded")

        self.rcl = load("librcl.so")
        self.rcutils = load("librcutils.so")
        impl = os.environ.get("RMW_IMPLEMENTATION", "") or "rmw_fastrtps_cpp"
        self.rmw = load("librmw_implementation.so", f"lib{impl}.so")
        self.rcutils.rcutils_get_default_allocator.restype = _Allocator
        self.rcutils.rcutils_uint8_array_init.argtypes = [ctypes.POINTER(_Uint8Array), ctypes.c_size_t,
                                                          ctypes.POINTER(_Allocator)]
        self.rcutils.rcutils_uint8_array_fini.argtypes = [ctypes.POINTER(_Uint8Array)]
        self.rcl.rcl_take_serialized_message.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Uint8Array),
                                                         ctypes.POINTER(_MessageInfo), ctypes.c_void_p]
        self.rcl.rcl_publisher_get_rmw_handle.restype = ctypes.c_void_p
        self.rcl.rcl_publisher_get_rmw_handle.argtypes = [ctypes.c_void_p]
        self.rmw.rmw_get_gid_for_publisher.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Gid)]


@functools.lru_cache(maxsize=1)
def _libs() -> _Libs | str:
    try:
        return _Libs()
    except (OSError, AttributeError) as exc:
        return f"rcl/rmw not reachable through ctypes ({exc})"


def unavailable() -> str:
    """Why publisher identities cannot be checked here, or "" if they can."""
    libs = _libs()
    return libs if isinstance(libs, str) else ""


def gid_hex(data: Any) -> str:
    """A GID (bytes, a list of ints as in TopicEndpointInfo.endpoint_gid) as 32 hex digits."""
    return bytes(bytearray(data)[:GID_BYTES]).hex()


def publisher_gid(publisher: Any) -> str:
    """The GID of one of this process's publishers (an rclpy Publisher or our BlockingPublisher around one)."""
    libs = _libs()
    if isinstance(libs, str):
        raise OSError(libs)
    pub = getattr(publisher, "pub", publisher)
    gid = _Gid()
    with pub.handle:
        rmw_pub = libs.rcl.rcl_publisher_get_rmw_handle(pub.handle.pointer)
        if not rmw_pub or libs.rmw.rmw_get_gid_for_publisher(rmw_pub, ctypes.byref(gid)) != 0:
            raise OSError(f"rmw_get_gid_for_publisher failed for {pub.topic_name}")
    return gid_hex(gid.data)


def full_topic(node: Any, topic: str) -> str:
    return topic if topic.startswith("/") else f"{node.get_namespace().rstrip('/')}/{topic}"


class GidReader:
    """An rcl subscription of ``node`` on ``topic`` outside every executor: :meth:`take` returns what has arrived, as
    (publisher GID, serialized bytes)."""

    def __init__(self, node: Any, msg_type: type, topic: str, qos: Any) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        from rclpy.type_support import check_for_type_support

        libs = _libs()
        if isinstance(libs, str):
            raise OSError(libs)
        self._libs = libs
        check_for_type_support(msg_type)
        with node.handle:
            self.handle = _rclpy.Subscription(node.handle, msg_type, topic, qos.get_c_qos_profile())
        self._buf = _Uint8Array()
        alloc = libs.rcutils.rcutils_get_default_allocator()
        if libs.rcutils.rcutils_uint8_array_init(ctypes.byref(self._buf), 256, ctypes.byref(alloc)) != 0:
            raise OSError("rcutils_uint8_array_init failed")
        self._info = _MessageInfo()
        self._args = (self.handle.pointer, ctypes.byref(self._buf), ctypes.byref(self._info), None)
        self._take = libs.rcl.rcl_take_serialized_message
        self._gid_data = self._info.publisher_gid.data

    def get_publisher_count(self) -> int:
        return self.handle.get_publisher_count()

    def take(self) -> list[tuple[str, bytes]]:
        out = []
        while (got := self.take_one()) is not None:
            out.append(got)
        return out

    def take_one(self) -> tuple[str, bytes] | None:
        """The next message that has arrived, or None. (The subscription handle is not entered: it lives as long
        as this reader, which only its node's thread uses.)"""
        if self._take(*self._args) != 0:
            return None
        return bytes(self._gid_data).hex(), ctypes.string_at(self._buf.buffer, self._buf.buffer_length)

    def destroy(self) -> None:
        if self._args:
            self._args = ()
            self.handle.destroy_when_not_in_use()
            self._libs.rcutils.rcutils_uint8_array_fini(ctypes.byref(self._buf))


def announced_role(topic: str) -> str:
    """The role that may announce a publisher of ``topic`` (a full name): the publisher the interface names
    (a remapped name, e.g. ``state_raw`` behind a relay, is nobody's)."""
    best = ""
    for rel in itf.TOPICS:
        if (topic == rel or topic.endswith("/" + rel.lstrip("/"))) and len(rel) > len(best):
            best = rel
    return itf.TOPICS[best][2] if best else ""


class Publishers:
    """The publishers of this run: full topic -> GID, from the ready announcements; first come, then fixed. Once
    :meth:`freeze` is called (the run has started), an announcement changes nothing."""

    def __init__(self) -> None:
        self.gids: dict[str, str] = {}
        self.conflicts: list[str] = []
        self.frozen = False
        self.listeners: list[Callable[[], None]] = []

    def announce(self, body: dict[str, Any]) -> None:
        """One ready announcement (its JSON body). A conflict (a second GID for a topic) is kept in ``conflicts``."""
        role = str(body.get("role", ""))
        pubs = body.get("publishers")
        if self.frozen or not isinstance(pubs, dict):
            return
        grew = False
        for topic, gid in pubs.items():
            if not isinstance(topic, str) or not isinstance(gid, str) or announced_role(topic) != role:
                continue  # a role is trusted only for what it publishes (remapped topics are not loop topics)
            old = self.gids.get(topic)
            if old is None:
                self.gids[topic] = gid
                grew = True
            elif old != gid:
                why = f"{topic}: two publishers announced as {role} ({old} and {gid})"
                if why not in self.conflicts:
                    self.conflicts.append(why)
        if grew:
            for f in self.listeners:
                f()

    def known(self, topic: str) -> bool:
        return topic in self.gids

    def speaks_for(self, role: str, body: dict[str, Any]) -> bool:
        """Whether a ready ``body`` may come from the node whose publishers were announced for ``role``: each
        publisher it names on a topic of the role is the one announced there (the recorder's role has no such
        topic: any body of it passes)."""
        pubs = body.get("publishers")
        if not isinstance(pubs, dict):
            return False
        return all(self.gids.get(t) == g for t, g in pubs.items() if isinstance(t, str) and announced_role(t) == role)

    def verdict(self, topic: str, gid: str | None) -> str:
        """What a reader does with a message of ``topic`` from ``gid`` (None: its publisher unknown): "accept" (the
        announced publisher), "hold" (nobody announced for the topic yet and the run has not started: the
        announcement may still be on its way, ready being another topic) or "refuse"."""
        ok = self.gids.get(topic)
        if gid is not None and gid == ok:
            return "accept"
        if gid is not None and ok is None and not self.frozen:
            return "hold"
        return "refuse"

    def freeze(self) -> None:
        if not self.frozen:
            self.frozen = True
            for f in self.listeners:
                f()


class VerifiedSubscription:
    """A raw subscription whose messages reach ``callback`` only if their publisher is the one announced for the
    topic (:class:`Publishers`). A message from a publisher not (yet) announced is held until the run starts, then
    refused; a refused message is counted (``refused``, by GID) and reported through ``on_refused``.

    Without rcl through ctypes (:func:`unavailable`), every message is passed on and ``checked`` is False."""

    def __init__(self, node: Any, msg_type: type, topic: str, callback: Callable[[bytes], None], qos: Any,
                 publishers: Publishers, on_refused: Callable[[str, str, int], None] | None = None) -> None:
        self.topic = full_topic(node, topic)
        self.callback = callback
        self.publishers = publishers
        self.on_refused = on_refused
        self.refused: collections.Counter[str] = collections.Counter()
        self.reader: GidReader | None = None
        self.checked = not unavailable()
        self._pending: collections.deque[tuple[str, bytes]] = collections.deque()
        self._held: list[tuple[str | None, bytes]] = []
        self._connect(node, msg_type, topic, qos)
        publishers.listeners.append(self._release)

    def _connect(self, node: Any, msg_type: type, topic: str, qos: Any) -> None:
        """The DDS readers: checked, the GID reader and a raw subscription that wakes the executor (a copy not in
        yet is waited for); unchecked, the raw subscription alone."""
        if self.checked:
            self.reader = GidReader(node, msg_type, topic, qos)
        self.sub = node.create_subscription(msg_type, topic, self._on_raw if self.checked else self.callback, qos,
                                            raw=True)

    @property
    def dds_readers(self) -> int:
        """How many DDS readers this input has (its node's matching report counts them)."""
        return 2 if self.checked else 1

    def get_publisher_count(self) -> int:
        return self.sub.get_publisher_count()

    def _gid_of(self, raw: bytes) -> str | None:
        """The GID of the reader's copy of ``raw``: the copies come in each publisher's order, but two publishers'
        messages may interleave differently in the two subscriptions, so the copy is looked for, not popped. The
        two subscriptions are fed one after the other: a copy not there yet is waited for, briefly."""
        assert self.reader is not None
        pending = self._pending
        for i, (gid, data) in enumerate(pending):
            if data == raw:
                del pending[i]
                return gid
        take_one = self.reader.take_one
        t_end = None
        while True:
            got = take_one()
            if got is not None:
                if got[1] == raw:
                    return got[0]
                pending.append(got)
                if len(pending) > PENDING_MAX:
                    pending.popleft()
                continue
            now = time.monotonic()
            t_end = t_end or now + COPY_WAIT_S
            if now > t_end:
                return None
            time.sleep(COPY_POLL_S)

    def _on_raw(self, raw: bytes) -> None:
        self._decide(self._gid_of(raw), raw)

    def _decide(self, gid: str | None, raw: bytes) -> None:
        v = self.publishers.verdict(self.topic, gid)
        if v == "accept":
            self.callback(raw)
        elif v == "hold":
            self._held.append((gid, raw))
        else:
            self.refused[gid or "unknown"] += 1
            if self.on_refused is not None:
                self.on_refused(self.topic, gid or "unknown", self.refused[gid or "unknown"])

    def _release(self) -> None:
        held, self._held = self._held, []
        for gid, raw in held:
            self._decide(gid, raw)

    def destroy(self) -> None:
        if self.reader is not None:
            self.reader.destroy()
            self.reader = None


_ON_NEW_MESSAGE = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_size_t)  # rcl_event_callback_t
_KEPT_THREADS: set[int] = set()  # the threads whose Python thread state is kept (keep_thread_state)


def keep_thread_state() -> None:
    """In a ctypes callback from a thread Python did not start (a Fast DDS thread): keep the thread's Python state
    for the thread's life. ctypes makes one for each call and drops it at the return; one more PyGILState_Ensure,
    never released, keeps it (the bare round trip between two processes 181-205 us -> 115-148 us:
    docs/PERFORMANCE.md)."""
    tid = threading.get_ident()
    if tid not in _KEPT_THREADS:
        _KEPT_THREADS.add(tid)
        ctypes.pythonapi.PyGILState_Ensure()


class ListenerSubscription(VerifiedSubscription):
    """A :class:`VerifiedSubscription` of one DDS reader, for listener delivery (f18_sil.ros.delivery): the
    reader's on-new-message callback, which Fast DDS runs in the thread that received the message, takes each
    message with its publisher's GID and decides on it there, under :data:`f18_sil.ros.delivery.LOCK`. No
    executor sees it. Messages wait in the reader until :meth:`start` (the node fully built)."""

    dds_readers = 1

    def _connect(self, node: Any, msg_type: type, topic: str, qos: Any) -> None:
        libs = _libs()
        if isinstance(libs, str):
            raise OSError(libs)
        self.sub = None
        self.reader = GidReader(node, msg_type, topic, qos)
        self._set = libs.rcl.rcl_subscription_set_on_new_message_callback
        self._set.argtypes = [ctypes.c_void_p, _ON_NEW_MESSAGE, ctypes.c_void_p]
        self._on_new = _ON_NEW_MESSAGE(self._on_new_message)  # kept: rmw holds only its address
        self._count = libs.rcl.rcl_subscription_get_publisher_count
        self._count.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_size_t)]
        self._started = False

    def get_publisher_count(self) -> int:
        """Through ctypes, which lets go of the GIL: rclpy's call holds it, and while a receive thread waits for the
        GIL in this reader's callback it holds the reader's lock that the count takes."""
        if self.reader is None:
            return 0
        count = ctypes.c_size_t(0)
        if self._count(self.reader.handle.pointer, ctypes.byref(count)) != 0:
            return 0
        return int(count.value)

    def start(self) -> None:
        """Hand the reader's messages to the callback from now on (those waiting already, at once)."""
        if self.reader is not None and not self._started:
            self._started = True
            if self._set(self.reader.handle.pointer, self._on_new, None) != 0:
                raise OSError(f"rcl_subscription_set_on_new_message_callback failed for {self.topic}")
            delivery.listening(self, True)

    def _on_new_message(self, _user_data: Any, _count: int) -> None:
        if delivery.faulted():
            return
        keep_thread_state()
        try:
            with delivery.LOCK:
                reader = self.reader
                while reader is not None and (got := reader.take_one()) is not None:
                    self._decide(*got)
        except BaseException as exc:  # noqa: BLE001 - raised again by the main loop (delivery.raise_fault)
            delivery.fault(exc)

    def stop(self) -> None:
        """No callback from now on (rmw waits for one that runs; ctypes lets go of the GIL meanwhile). Called
        outside every callback: one waiting for the lock would hold rmw's lock that this waits for."""
        if self.reader is not None and self._started:
            self._started = False
            self._set(self.reader.handle.pointer, _ON_NEW_MESSAGE(), None)
            delivery.listening(self, False)

    def destroy(self) -> None:
        """:meth:`stop`, then the reader. Every listener of the process must be stopped before any reader is
        destroyed (F18Node.destroy_node): rclpy destroys it holding the GIL, and deleting a DDS reader waits for
        the participant's lock, which a receive thread holds while its callback waits for the GIL."""
        if self.reader is not None:
            self.stop()
            self.reader.destroy()
            self.reader = None


def stop_all(subs: list[Any]) -> None:
    """Stop every :class:`ListenerSubscription` among ``subs`` (the others have no callback of their own)."""
    for s in subs:
        if isinstance(s, ListenerSubscription):
            s.stop()


def destroy_all(subs: list[Any]) -> None:
    """Destroy subscriptions of this module (and intra-process ones): every :class:`ListenerSubscription` stopped
    first, then each destroyed (:meth:`ListenerSubscription.destroy` says why the order matters)."""
    stop_all(subs)
    for s in subs:
        s.destroy()


def announcement(role: str, node: Any, publishers: list[Any], matching: dict[str, Any] | None = None) -> dict[str, Any]:
    """The body of a ready message: the role, and the GID of each of its publishers by full topic name; with
    ``matching`` (:func:`endpoint_matching`), what its endpoints have matched."""
    body: dict[str, Any] = {"role": role}
    if not unavailable():
        body["publishers"] = {full_topic(node, getattr(p, "pub", p).topic_name): publisher_gid(p) for p in publishers}
        if matching is not None:
            body.update(matching)
    return body


# -- the start without a settle time ---------------------------------------------------------------------------
# Discovery matches the two ends of a topic separately: a reader that has matched its writer (and says ready) may
# not be known to the writer yet, and a VOLATILE writer sends its first samples past a reader it has not matched.
# The plant used to wait a settle time (0.3 s) once everybody said ready. With the matching reports below it
# starts as soon as every writer of the run has matched every reader of the run, each named by its GID: each node
# reports its readers (its own participant's, as its graph shows them) and, for each of its writers, how many
# readers it has matched and which ones its graph knows. A writer whose graph knows every reader of the run, and
# has matched at least as many readers as it knows, has matched them all. Without a report from every role (a
# node of another version, a user's node), the settle time stays.

def as_seen(qos: Any) -> Any:
    """A profile without deadline, lifespan or lease (the loop's) as the graph reports an endpoint of it: infinite
    durations named so, liveliness automatic."""
    from rclpy.duration import Infinite
    from rclpy.qos import LivelinessPolicy, QoSProfile

    return QoSProfile(history=qos.history, depth=qos.depth, reliability=qos.reliability, durability=qos.durability,
                      deadline=Infinite, lifespan=Infinite, liveliness=LivelinessPolicy.AUTOMATIC,
                      liveliness_lease_duration=Infinite)


_LOCKSTEP_AS_SEEN = as_seen(itf.LOCKSTEP_QOS)


def participant_of(gid: str) -> str:
    """The participant part of an endpoint GID (its GUID prefix: the first 12 of the 16 bytes)."""
    return gid[:24]


def endpoint_matching(node: Any, participant: str, reads: dict[str, int], writers: list[Any]) -> dict[str, Any]:
    """What a node's endpoints have matched, for its ready message. ``reads``: full topic -> the number of DDS
    readers the node made on it; ``writers``: its VOLATILE publishers (the loop's). ``readers``: full topic -> the
    GIDs of the readers of the node's participant on it, and ``readers_complete`` once the graph shows at least the
    node's own on every topic; ``writers``: full topic -> {"matched": readers matched, "known": the GIDs of the
    QoS-compatible readers the node's graph knows}."""
    from rclpy.qos import QoSCompatibility, qos_check_compatible

    readers, complete = {}, True
    for topic, n in reads.items():
        # a reader of ours that the loop's writer cannot match (rclpy's /clock reader, say, were it incompatible)
        # is not waited for
        gids = sorted(g for i in node.get_subscriptions_info_by_topic(topic)
                      if participant_of(g := gid_hex(i.endpoint_gid)) == participant
                      and qos_check_compatible(_LOCKSTEP_AS_SEEN, i.qos_profile)[0] != QoSCompatibility.ERROR)
        readers[topic] = gids
        complete = complete and len(gids) >= n
    out: dict[str, Any] = {"readers": readers, "readers_complete": complete, "writers": {}}
    for p in writers:
        pub = getattr(p, "pub", p)
        out["writers"][full_topic(node, pub.topic_name)] = {"matched": pub.get_subscription_count(),
                                                            "known": sorted(compatible_readers(node, pub))}
    return out


def compatible_readers(node: Any, pub: Any) -> list[str]:
    """The GIDs of the readers on ``pub``'s topic that the node's graph knows and that ``pub`` can match: of its
    type, with a QoS compatible with ``pub``'s as the graph reports it (:func:`as_seen`: rclpy's own profile of a
    publisher says "default" for an infinite deadline and lease where the graph says "infinite", and
    qos_check_compatible calls that pair incompatible)."""
    from rclpy.qos import QoSCompatibility, qos_check_compatible

    pub = getattr(pub, "pub", pub)
    offered, typ = as_seen(pub.qos_profile), itf.type_name(pub.msg_type)
    return [gid_hex(i.endpoint_gid) for i in node.get_subscriptions_info_by_topic(pub.topic_name)
            if i.topic_type == typ and qos_check_compatible(offered, i.qos_profile)[0] != QoSCompatibility.ERROR]


def all_report(bodies: dict[str, dict[str, Any]], roles: set[str]) -> bool:
    """Whether the ready ``bodies`` of every one of ``roles`` carry a matching report (:func:`endpoint_matching`):
    then a reader not matched yet will be, and is waited for; a body without one (a node of another version, a
    user's) leaves the settle time."""
    return all(isinstance((bodies.get(r) or {}).get("readers"), dict)
               and isinstance((bodies.get(r) or {}).get("writers"), dict) for r in roles)


def unmatched(bodies: dict[str, dict[str, Any]], roles: set[str], own: dict[str, Any]) -> str:
    """What keeps the run from starting at once: "" when every reader the ready ``bodies`` of ``roles`` report is
    matched by the writer of its topic (``own``: the plant's writers, as :func:`endpoint_matching` reports them,
    the other roles' from their bodies), else the first reader or report missing."""
    expected: dict[str, set[str]] = {}
    writers: dict[str, Any] = {}
    for role in sorted(roles):
        body = bodies.get(role) or {}
        readers = body.get("readers")
        if not body.get("readers_complete") or not isinstance(readers, dict):
            return f"{role} reported no readers"
        for topic, gids in readers.items():
            expected.setdefault(str(topic), set()).update(str(g) for g in gids if isinstance(g, str))
        reported = body.get("writers")
        if isinstance(reported, dict):
            writers.update({t: w for t, w in reported.items() if announced_role(t) == role})
    writers.update(own)
    for topic, gids in sorted(expected.items()):
        w = writers.get(topic)
        if not isinstance(w, dict) or not isinstance(w.get("known"), list) or not isinstance(w.get("matched"), int):
            return f"no report of the writer of {topic}"
        known = set(w["known"])
        if not gids <= known:
            return f"the writer of {topic} does not know {sorted(gids - known)[0]} yet"
        if w["matched"] < len(known):
            return f"the writer of {topic} has matched {w['matched']} of the {len(known)} readers it knows"
    return ""
