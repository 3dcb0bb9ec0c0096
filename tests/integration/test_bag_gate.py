"""Bags as untrusted input: classification (COMPLETE, TRUNCATED, CORRUPT, FOREIGN), the intact prefix of a truncated
bag, fuzzed files that must never make the reader raise anything but BagError, and a write that fails mid-run."""

from __future__ import annotations

import os
import random
import resource
import subprocess
import sys
from unittest import mock

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from f18_sil import bag as bagmod
from f18_sil.bag import BagError, read_bag, scan
from f18_sil.core import scenario as sc
from f18_sil.ros.launch import domain_lease, prepare_run
from f18_sil.ros.run import run_composed


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    """A short complete bag (1 s of the FC1 turn, composed graph) and what reading it gives."""
    scen = sc.load("paper-fc1-turn", ["duration_s=1"])
    setup = prepare_run(scen, tmp_path_factory.mktemp("gate"), run_id="gate")
    with domain_lease() as domain:
        state, reason, _ = run_composed(setup.manifest, setup.params_file, domain_id=domain)
    assert state == "COMPLETED", reason
    path = next(setup.bag_dir.glob("*.mcap"))
    return {"path": path, "bytes": path.read_bytes(), "contents": read_bag(setup.bag_dir)}


def test_a_clean_bag_is_complete(bag):
    s = scan(bag["path"])
    assert s.kind == "COMPLETE" and bag["contents"].kind == "COMPLETE"
    assert len(bag["contents"].series["t_s"]) == 1001


@pytest.mark.parametrize("keep", [0.3, 0.6, 0.9, 0.999])
def test_a_truncated_bag_gives_its_intact_prefix(bag, tmp_path, keep):
    data = bag["bytes"]
    p = tmp_path / "cut.mcap"
    p.write_bytes(data[:int(len(data) * keep)])
    s = scan(p)
    assert s.kind == "TRUNCATED" and "intact messages" in s.detail
    c = read_bag(p)
    assert c.kind == "TRUNCATED" and c.end_state == "TRUNCATED"
    n = len(c.series["t_s"])
    full = bag["contents"].series
    assert 0 < n < len(full["t_s"]) or keep > 0.99
    np.testing.assert_array_equal(c.series["x"], full["x"][:n])  # the prefix is exact, not approximately right


def test_foreign_files_are_named_foreign(tmp_path):
    p = tmp_path / "x.mcap"
    p.write_bytes(b"not an mcap file at all")
    assert scan(p).kind == "FOREIGN"
    from mcap.writer import Writer

    q = tmp_path / "other.mcap"
    with open(q, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="someone else")
        sid = w.register_schema(name="x", encoding="jsonschema", data=b"{}")
        cid = w.register_channel(topic="/other", message_encoding="json", schema_id=sid)
        w.add_message(cid, log_time=1, data=b"{}", publish_time=1)
        w.finish()
    s = scan(q)
    assert s.kind == "FOREIGN"
    with pytest.raises(BagError, match="FOREIGN"):
        read_bag(q)


def _mutate(data: bytes, seed: int, n_flips: int, cut: float) -> bytes:
    rng = random.Random(seed)
    b = bytearray(data[:max(8, int(len(data) * cut))])
    for _ in range(n_flips):
        i = rng.randrange(8, len(b))  # keep the magic: a file without it is FOREIGN, trivially
        b[i] ^= 1 << rng.randrange(8)
    return bytes(b)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**32 - 1), n_flips=st.integers(1, 8), cut=st.sampled_from([1.0, 1.0, 0.97, 0.5]))
@example(seed=1, n_flips=1, cut=1.0)  # the kept corpus: single flips in the data and summary sections,
@example(seed=7, n_flips=3, cut=1.0)  # several flips, and flips in a truncated file
@example(seed=12345, n_flips=8, cut=0.5)
def test_the_reader_gate_never_raises_anything_but_bag_error(bag, tmp_path, seed, n_flips, cut):
    p = tmp_path / f"m{seed}.mcap"
    p.write_bytes(_mutate(bag["bytes"], seed, n_flips, cut))
    s = scan(p)  # never raises on content
    assert s.kind in ("COMPLETE", "TRUNCATED", "CORRUPT", "FOREIGN")
    try:
        # half the examples read every channel with the nodes' codecs (a 1 s bag is below their threshold)
        with mock.patch.object(bagmod, "WIRE_MIN_MESSAGES", 1 if seed % 2 else bagmod.WIRE_MIN_MESSAGES):
            c = read_bag(p)
    except BagError as exc:
        assert exc.kind in ("CORRUPT", "FOREIGN")
        return
    # a complete file that was changed never reads COMPLETE; a prefix is the recorded content, never changed values
    assert c.kind == "TRUNCATED" or cut < 1.0
    assert c.scenario == bag["contents"].scenario
    full = bag["contents"].series
    n = len(c.series["t_s"])
    np.testing.assert_array_equal(c.series["x"], full["x"][:n])
    np.testing.assert_array_equal(c.series["delta_rad"], full["delta_rad"][:n])


def test_cli_exit_codes_by_kind(bag, tmp_path):
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(bag["bytes"][: len(bag["bytes"]) // 2])
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x89MCAP0\r\n" + bytes(range(256)) * 8)
    cmd = [sys.executable, "-m", "f18_sil.cli", "metrics"]
    ok = subprocess.run(cmd + [str(bag["path"])], capture_output=True, text=True, timeout=60)
    tr = subprocess.run(cmd + [str(cut)], capture_output=True, text=True, timeout=60)
    bad = subprocess.run(cmd + [str(junk)], capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0, ok.stderr
    assert tr.returncode == 3 and "TRUNCATED" in tr.stderr
    assert bad.returncode == 2 and "CORRUPT" in bad.stderr and "Traceback" not in bad.stderr


def test_a_write_that_fails_mid_run_stops_the_run_and_leaves_a_truncated_bag(tmp_path):
    """RLIMIT_FSIZE of 200 kB on the composed run (the bag of 4 s needs about 2 MB): the recorder's write fails,
    the run is stopped ABORTED (exit 3), and the bag is classified TRUNCATED: it never claims to be complete."""
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))

    from f18_sil.core import scenario as sc
    from f18_sil.core.closed_loop import warm_up

    warm_up(sc.load("paper-fc1-turn").config)  # the compiled-code cache is written here, not under the limit

    r = subprocess.run([sys.executable, "-m", "f18_sil.cli", "launch", "paper-fc1-turn", "--composed", "--no-plots",
                        "--set", "duration_s=4", "--bag-dir", str(tmp_path)], capture_output=True, text=True,
                       timeout=300, preexec_fn=limit)
    assert r.returncode == 3, r.stdout + r.stderr
    bag_dir = next(p for p in tmp_path.iterdir() if p.is_dir())
    s = scan(bag_dir)
    assert s.kind == "TRUNCATED"
    assert not (bag_dir / "metadata.yaml").exists()  # rosbag2's "closed cleanly" file is not written either


# --- integrity: every byte of a complete bag is covered by a checked CRC or digest ----------------------------
def _rewrite(s, path, compression: str = "none", run_changes: dict | None = None, topic_changes: dict | None = None,
             tail: bytes = b"") -> None:
    """A bag written again by the recorder's writer from a scan (CRCs and digests valid), with changes."""
    from f18_sil.bag import END_RECORD, LOOP_STATS_RECORD, RUN_RECORD, sealed
    from f18_sil.mcap_writer import FastMcapWriter

    with open(path, "wb") as f:
        w = FastMcapWriter(f, chunk_size=64 * 1024, compression=compression)
        w.start(profile="ros2", library="test")
        w.add_metadata(RUN_RECORD, sealed({**s.metadata[RUN_RECORD], **(run_changes or {})}))
        sids = {i: w.register_schema(sc_.name, sc_.encoding, sc_.data) for i, sc_ in s.schemas.items()}
        cids = {i: w.register_channel((topic_changes or {}).get(c.topic, c.topic), c.message_encoding,
                                      sids[c.schema_id], c.metadata) for i, c in s.channels.items()}
        for m in s.messages:
            w.add_message(cids[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)
        w.add_metadata(END_RECORD, sealed(s.metadata[END_RECORD]))
        w.add_metadata(LOOP_STATS_RECORD, sealed(s.metadata[LOOP_STATS_RECORD]))
        w.finish()
        f.write(tail)


def _read_both_ways(path):
    """read_bag with every channel through the nodes' codecs, and with none (mcap_ros2 alone); and how many
    messages the codecs read."""
    read = [0]
    real_batch, real = bagmod._decoded_by_channel, bagmod.decoded_messages

    def counting_batch(s, codecs, learnt):  # a channel's messages read at once (taken whole, or one by one below)
        out = real_batch(s, codecs, learnt)
        read[0] += sum(r is not None for reads in out.values() for r in reads)
        return out

    def counting(s, codecs=None, batch=None, learnt=None, skip=frozenset()):
        for item in real(s, codecs, batch, learnt, skip):
            read[0] += item[3] is not None and item[0].id not in (batch or {})  # not counted twice
            yield item
    with mock.patch.object(bagmod, "WIRE_MIN_MESSAGES", 1), mock.patch.object(bagmod, "decoded_messages", counting), \
            mock.patch.object(bagmod, "_decoded_by_channel", counting_batch):
        fast = read_bag(path)
    with mock.patch.object(bagmod, "_wire_codecs", lambda s, ns: {}):
        plain = read_bag(path)
    return fast, plain, read[0]


def test_the_nodes_codecs_read_what_mcap_ros2_reads(bag, tmp_path):
    """The long channels of a bag are read with the nodes' codecs (f18_sil.ros.wire) when rclpy is there: the same
    contents as mcap_ros2's, on the bag as recorded and on one whose state blocks were altered (valid CRCs): one in
    a padding byte of a surface command (the codec still reads it), a label of a state block (the codec refuses
    it, mcap_ros2 decodes it)."""
    from f18_sil.ros.wire import BlockWire, SurfaceWire

    fast, plain, n_read = _read_both_ways(bag["path"])
    s = scan(bag["path"])
    assert n_read >= 0.95 * len(s.messages)  # all but the few String and Path messages
    for k in plain.series:
        np.testing.assert_array_equal(fast.series[k], plain.series[k], err_msg=k)
    assert (fast.counts, fast.topics, fast.end_state) == (plain.counts, plain.topics, plain.end_state)

    of = {t: [m for m in s.messages if s.channels[m.channel_id].topic == f"/f18/{t}"] for t in ("state", "surface_cmd")}
    block, surface = BlockWire("state"), SurfaceWire()
    assert block.decode(of["state"][20].data) is None  # not learnt yet: blocks of 2 rows are learnt from the bag
    block.learn(2)
    slots = [(4, 12)] + [(o, o + 8) for o in surface.offsets]
    pad = next(i for i in range(4, surface.end) if not any(a <= i < b for a, b in surface.fixed + slots))
    cmd, state = of["surface_cmd"][10], of["state"][20]
    cmd.data = cmd.data[:pad] + b"\x5a" + cmd.data[pad + 1:]
    label = state.data.index(b"x_m")
    state.data = state.data[:label] + b"X" + state.data[label + 1:]
    assert surface.decode(cmd.data) is not None and block.decode(state.data) is None
    p = tmp_path / "altered.mcap"
    _rewrite(s, p)
    fast, plain, _ = _read_both_ways(p)
    for k in plain.series:
        np.testing.assert_array_equal(fast.series[k], plain.series[k], err_msg=k)
    # the relabelled block reads as a bag of the days before SI (its rows unscaled): the two ways agree on it too
    assert not np.array_equal(plain.series["x"], bag["contents"].series["x"])


def test_a_flipped_bit_anywhere_never_reads_complete(bag, tmp_path):
    data = bag["bytes"]
    rng = random.Random(3)
    # spread over the whole file, and densely over the run manifest (the scenario that ran)
    start = data.index(b"scenario_yaml")
    positions = sorted({rng.randrange(8, len(data)) for _ in range(150)}
                       | {rng.randrange(start, start + 3000) for _ in range(150)}
                       | {len(data) - i for i in range(1, 60)})
    p = tmp_path / "flip.mcap"
    seen = {}
    for i in positions:
        b = bytearray(data)
        b[i] ^= 1 << rng.randrange(8)
        p.write_bytes(bytes(b))
        s = scan(p)
        seen[s.kind] = seen.get(s.kind, 0) + 1
        assert s.kind != "COMPLETE", f"a flip at byte {i} of {len(data)} read COMPLETE"
        try:
            c = read_bag(p)
        except BagError:
            continue
        assert c.kind == "TRUNCATED"  # a prefix: the recorded content, never a changed one
        assert c.scenario == bag["contents"].scenario
        n = len(c.series["t_s"])
        np.testing.assert_array_equal(c.series["x"], bag["contents"].series["x"][:n])
    assert seen.get("CORRUPT", 0) > 0.9 * len(positions), seen


@pytest.mark.parametrize("cut", range(1, 9))
def test_a_bag_cut_by_a_few_bytes_is_truncated(bag, tmp_path, cut):
    p = tmp_path / "cut.mcap"
    p.write_bytes(bag["bytes"][:-cut])
    assert scan(p).kind == "TRUNCATED"


def test_bytes_after_the_end_and_zeros_after_the_magic_are_corrupt_and_cheap(bag, tmp_path):
    p = tmp_path / "tail.mcap"
    p.write_bytes(bag["bytes"] + bytes(1 << 20))
    s = scan(p)
    assert s.kind == "CORRUPT" and "after the end magic" in s.detail
    z = tmp_path / "zeros.mcap"
    with open(z, "wb") as f:
        f.write(b"\x89MCAP0\r\n")
        f.truncate(3 * 2**30)  # sparse: 3 GiB of zeros after the magic
    s = scan(z)
    assert s.kind == "FOREIGN" or s.kind == "CORRUPT"
    assert s.bytes_read <= 8, s.bytes_read  # the reading stopped at the first (invalid) record


def test_crafted_content_with_valid_crcs_is_refused(bag, tmp_path):
    s = scan(bag["path"])
    ok = tmp_path / "ok.mcap"
    _rewrite(s, ok)
    assert scan(ok).kind == "COMPLETE"
    np.testing.assert_array_equal(read_bag(ok).series["x"], bag["contents"].series["x"])
    for name, kw, why in (("dt", {"run_changes": {"dt_ns": "-5"}}, "dt_ns"),
                          ("dt2", {"run_changes": {"dt_ns": "2000000"}}, "dt_ns"),
                          ("scen", {"run_changes": {"scenario_yaml": "outer: {k_v0: -1}"}}, "k_v0"),
                          ("nested", {"run_changes": {"scenario_yaml": "a:" + " [" * 3000}}, "nested"),
                          ("params", {"run_changes": {"params_json": '{"mass_slug": 1}'}}, "lacks"),
                          ("topic", {"topic_changes": {"/f18/surface_cmd": "/f18/surface_cmd2"}}, "not a topic")):
        p = tmp_path / f"{name}.mcap"
        _rewrite(s, p, **kw)
        with pytest.raises(BagError, match=why):
            read_bag(p)
    # replay refuses a crafted topic or type before it creates any publisher
    for name, kw in (("topic", {"topic_changes": {"/f18/surface_cmd": "/f18/bad topic!"}}), ("type", {})):
        p = tmp_path / f"replay-{name}.mcap"
        if name == "type":
            s2 = scan(bag["path"])
            for sc_ in s2.schemas.values():
                if sc_.name == "sensor_msgs/msg/JointState":
                    sc_.name = "os/msg/System"
            _rewrite(s2, p)
        else:
            _rewrite(s, p, **kw)
        r = subprocess.run([sys.executable, "-m", "f18_sil.cli", "replay", str(p), "--rate", "0"],
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and "CORRUPT" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_a_renamed_channel_in_the_summary_is_corrupt(bag, tmp_path):
    data = bag["bytes"]
    i = data.rindex(b"/f18/surface_cmd")  # the summary repeats every channel: its copy is the last occurrence
    b = bytearray(data)
    b[i + 5:i + 12] = b"surfacX"
    p = tmp_path / "renamed.mcap"
    p.write_bytes(bytes(b))
    assert scan(p).kind == "CORRUPT"


def test_zstd_bag_flips_are_classified_without_a_traceback(bag, tmp_path):
    s = scan(bag["path"])
    z = tmp_path / "z.mcap"
    _rewrite(s, z, compression="zstd")
    assert scan(z).kind == "COMPLETE"
    data = z.read_bytes()
    rng = random.Random(11)
    for _ in range(120):
        b = bytearray(data)
        b[rng.randrange(8, len(b))] ^= 1 << rng.randrange(8)
        p = tmp_path / "zf.mcap"
        p.write_bytes(bytes(b))
        assert scan(p).kind in ("CORRUPT", "TRUNCATED")
        try:
            read_bag(p)
        except BagError:
            pass


def test_reading_a_bag_opens_no_other_file(bag, tmp_path):
    """The recorded scenario names a params.file; the reader takes the recorded table and never opens the path
    (a FIFO here: opening it would hang)."""
    fifo = tmp_path / "params.fifo"
    os.mkfifo(fifo)
    s = scan(bag["path"])
    doc = yaml.safe_load(s.metadata["f18_sil.run"]["scenario_yaml"])
    doc["params"]["file"] = str(fifo)
    p = tmp_path / "named.mcap"
    _rewrite(s, p, run_changes={"scenario_yaml": yaml.safe_dump(doc)})
    c = read_bag(p)
    np.testing.assert_array_equal(c.series["x"], bag["contents"].series["x"])


def test_special_files_named_like_bags_are_refused_at_once(tmp_path):
    folder = tmp_path / "bagdir"
    folder.mkdir()
    (folder / "a.mcap").mkdir()  # a folder named a.mcap
    (folder / "b.mcap").symlink_to(folder / "b.mcap")  # a looping symlink
    os.mkfifo(folder / "c.mcap")  # a FIFO: must not hang the reader
    for target in (folder, folder / "a.mcap", folder / "b.mcap", folder / "c.mcap", tmp_path / "missing"):
        with pytest.raises(BagError):
            read_bag(target)
    cmd = [sys.executable, "-m", "f18_sil.cli", "metrics", str(folder / "c.mcap")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_readers_warmed_ahead_share_the_stamped_codecs_and_read_the_same(bag):
    """``warm_readers`` (the launcher calls it while its run goes on) builds each stamped topic's codec once; a read
    after it uses those very codecs, a block topic a new one (it learns from the bag), and reads what it read."""
    from f18_sil.ros import wire

    bagmod.warm_readers()
    assert set(bagmod._STAMPED_CODECS) == set(wire.STAMPED_TOPICS)
    s = scan(bag["path"])
    with mock.patch.object(bagmod, "WIRE_MIN_MESSAGES", 1):
        codecs = bagmod._wire_codecs(s, "/f18")
        again = bagmod._wire_codecs(s, "/f18")
        contents = read_bag(bag["path"])
    by_topic = {s.channels[i].topic: c for i, c in codecs.items()}
    assert by_topic["/f18/surface_cmd"] is bagmod._STAMPED_CODECS["surface_cmd"]
    assert {s.channels[i].topic: c for i, c in again.items()}["/f18/surface_cmd"] is by_topic["/f18/surface_cmd"]
    assert {s.channels[i].topic: c for i, c in again.items()}["/f18/state"] is not by_topic["/f18/state"]
    for k in bag["contents"].series:
        np.testing.assert_array_equal(contents.series[k], bag["contents"].series[k], err_msg=k)


def test_the_launcher_warms_the_codecs_only_for_a_bag_they_will_read():
    """``wants_codecs`` says what ``_wire_codecs`` does in a process without rclpy: no codecs for a short run's
    bag (mcap_ros2 reads it; building them would cost more), codecs for an 80 s run's."""
    from f18_sil.core.schedule import Schedule

    short, long_ = Schedule(1e-3, 2, 20, 0, 100).expected_counts(), Schedule(1e-3, 2, 20, 0, 80_000).expected_counts()
    assert not bagmod.wants_codecs(short) and bagmod.wants_codecs(long_)
    assert max(short.values()) < bagmod.WIRE_MIN_MESSAGES <= max(long_.values())


def _strict_view(r):
    """What a strict read found, as plain values (to compare two readings of the same bytes)."""
    return {"stop": None if r.stop is None else (r.stop.kind, str(r.stop)), "bytes_valid": r.bytes_valid,
            "size": r.size, "data_crc": r.data_crc, "summary_crc": r.summary_crc, "footer": r.footer is not None,
            "header": None if r.header is None else (r.header.profile, r.header.library),
            "schemas": {i: (s.name, s.data) for i, s in r.schemas.items()},
            "channels": {i: (c.topic, c.schema_id) for i, c in r.channels.items()},
            "summary_channels": sorted(r.summary_channels), "metadata": r.metadata,
            "messages": [(m.channel_id, m.sequence, m.log_time, m.publish_time, bytes(m.data)) for m in r.messages]}


def _grown(data: bytes, path, seed: int):
    """``data`` appended to ``path`` in random pieces (some of one byte, some cutting records), a StrictReader
    reading on after each as a follower would; its final reading."""
    from f18_sil.mcap_check import StrictReader

    rng = random.Random(seed)
    reader, done = StrictReader(), False
    with open(path, "wb") as w, open(path, "rb") as f:
        pos = 0
        while pos < len(data):
            n = rng.choice([1, 7, 9, 100, 4096, 65536, 200_000])
            w.write(data[pos:pos + n])
            w.flush()
            pos += n
            done = reader.read(f, os.fstat(f.fileno()).st_size, final=False)
            assert not done or reader.out.stop is not None  # never done before the end, but for damage
        reader.read(f, os.fstat(f.fileno()).st_size, final=True)
    return reader.out


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("variant", ["complete", "truncated", "corrupt"])
def test_a_bag_read_as_it_grows_is_read_as_one_reading_of_the_whole_file(bag, tmp_path, seed, variant):
    """f18_sil.mcap_check.StrictReader, following a file as it is written (in random pieces), ends with what
    read_strict finds in the whole file: every message, channel and metadata record, the same CRCs checked, the same
    stop where the file is cut short or damaged."""
    from f18_sil.mcap_check import read_strict

    data = bag["bytes"]
    if variant == "truncated":
        data = data[:int(len(data) * (0.35 + 0.15 * seed))]
    elif variant == "corrupt":
        data = _mutate(data, seed, 1, 1.0)
    (tmp_path / "whole.mcap").write_bytes(data)
    with open(tmp_path / "whole.mcap", "rb") as f:
        once = read_strict(f, len(data))
    assert (once.stop is None) == (variant == "complete")  # each variant is what it says: the test can fail
    assert _strict_view(_grown(data, tmp_path / "grown.mcap", seed)) == _strict_view(once)


def _scan_view(s):
    return (s.path, s.kind, s.detail, s.bytes_read, s.file_bytes, s.metadata, sorted(s.channels),
            [(m.channel_id, m.log_time, bytes(m.data)) for m in s.messages])


def test_a_follower_reads_a_bag_as_it_is_written_and_gives_the_scan_of_the_closed_file(bag, tmp_path):
    """f18_sil.bag.BagFollower in its thread while the bag is written in pieces: its scan once the file is
    closed is scan's of that file, and read_bag through it gives the same contents; a bag replaced under it
    (another inode) is read afresh instead."""
    import time

    data = bag["bytes"]
    folder = tmp_path / "run"
    folder.mkdir()
    follower = bagmod.BagFollower(folder, poll_s=0.005).start()
    time.sleep(0.05)  # the folder has no bag yet: the follower waits for it
    path = folder / "run_0.mcap"
    with open(path, "wb") as w:
        for i in range(0, len(data), 50_000):
            w.write(data[i:i + 50_000])
            w.flush()
            time.sleep(0.01)
    assert follower.reader.pos > len(data) // 2  # it did read as the file grew: the test can fail
    assert _scan_view(follower.scan()) == _scan_view(scan(path))

    follower = bagmod.BagFollower(folder, poll_s=0.005).start()
    time.sleep(0.1)
    assert follower.path == path
    c = read_bag(folder, follower=follower)
    np.testing.assert_array_equal(c.series["x"], bag["contents"].series["x"])
    assert bagmod.bag_metrics(c) == bagmod.bag_metrics(bag["contents"])

    follower = bagmod.BagFollower(folder, poll_s=0.005).start()
    time.sleep(0.1)
    (folder / "new.mcap").write_bytes(data)
    os.replace(folder / "new.mcap", path)  # the same name, another file
    assert follower.scan() is None


def test_a_lockstep_launch_follows_its_bag_from_the_report_thread_and_the_report_finishes_that_reading(bag, tmp_path):
    """f18_sil.ros.launch: the thread that prepares the report (_import_meanwhile) goes on to follow the run's bag;
    the report (_join_imports) stops it and gets the follower, whose reading read_bag finishes."""
    import time

    from f18_sil.ros import launch

    folder = tmp_path / "run"
    folder.mkdir()
    launch._import_meanwhile(False, {}, None, folder)
    data = bag["bytes"]
    with open(folder / "run_0.mcap", "wb") as w:
        w.write(data[:len(data) // 2])
        w.flush()
        deadline = time.monotonic() + 60
        while not launch._FOLLOWERS or launch._FOLLOWERS[0].reader.pos < len(data) // 4:
            assert time.monotonic() < deadline, "the report thread never followed the bag"
            time.sleep(0.05)
        w.write(data[len(data) // 2:])
    follower = launch._join_imports()
    assert follower is not None and follower.path == folder / "run_0.mcap"
    assert not launch._IMPORTING and not launch._FOLLOWERS
    c = read_bag(folder, follower=follower)
    assert bagmod.bag_metrics(c) == bagmod.bag_metrics(bag["contents"])
