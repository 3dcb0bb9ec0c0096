"""Bags as untrusted input: classification (COMPLETE, TRUNCATED, CORRUPT, FOREIGN), the intact prefix of a truncated
bag, fuzzed files that must never make the reader raise anything but BagError, and a write that fails mid-run."""

from __future__ import annotations

import random
import resource
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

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
        c = read_bag(p)
    except BagError as exc:
        assert exc.kind in ("CORRUPT", "FOREIGN")
        return
    # whatever reads as complete or as a prefix is the recorded content, never silently changed values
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
    from f18_sil.core.fast import warm_up

    warm_up(sc.load("paper-fc1-turn").config)  # the compiled-code cache is written here, not under the limit

    r = subprocess.run([sys.executable, "-m", "f18_sil.cli", "launch", "paper-fc1-turn", "--composed", "--no-plots",
                        "--set", "duration_s=4", "--bag-dir", str(tmp_path)], capture_output=True, text=True,
                       timeout=300, preexec_fn=limit)
    assert r.returncode == 3, r.stdout + r.stderr
    bag_dir = next(p for p in tmp_path.iterdir() if p.is_dir())
    s = scan(bag_dir)
    assert s.kind == "TRUNCATED"
    assert not (bag_dir / "metadata.yaml").exists()  # rosbag2's "closed cleanly" file is not written either
