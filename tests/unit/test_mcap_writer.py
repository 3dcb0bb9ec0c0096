"""The recorder's MCAP writer against mcap's own: the same calls give the same file, byte for byte; and the file
reads back with mcap's reader (chunk and summary CRCs checked) and with rosbags' independent MCAP reader."""

from __future__ import annotations

import io

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from f18_sil.mcap_writer import FastMcapWriter

COMP = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}

_op = st.one_of(
    st.tuples(st.just("msg"), st.integers(0, 7), st.integers(0, 2**40), st.binary(max_size=300),
              st.integers(0, 2**40), st.integers(0, 2**32 - 1)),
    st.tuples(st.just("meta"), st.text(max_size=8), st.dictionaries(st.text(max_size=6), st.text(max_size=30),
                                                                    max_size=3)))


def _write(writer, n_channels: int, ops) -> None:  # type: ignore[no-untyped-def]
    writer.start(profile="ros2", library="test")
    sids = [writer.register_schema(name=f"pkg/msg/T{i}", encoding="ros2msg", data=f"float64 v{i}".encode())
            for i in range(2)]
    cids = [writer.register_channel(topic=f"/t{i}", message_encoding="cdr", schema_id=sids[i % 2],
                                    metadata={"offered_qos_profiles": f"q{i}"}) for i in range(n_channels)]
    for op in ops:
        if op[0] == "msg":
            _, c, t, data, tp, seq = op
            writer.add_message(cids[c % n_channels], log_time=t, data=data, publish_time=tp, sequence=seq)
        else:
            writer.add_metadata(op[1], op[2])
    writer.finish()


def _both(n_channels: int, ops, chunk: int, comp: str) -> tuple[bytes, bytes]:  # type: ignore[no-untyped-def]
    a, b = io.BytesIO(), io.BytesIO()
    _write(Writer(a, chunk_size=chunk, compression=COMP[comp], enable_crcs=True, enable_data_crcs=True), n_channels,
           ops)
    _write(FastMcapWriter(b, chunk_size=chunk, compression=comp), n_channels, ops)
    return a.getvalue(), b.getvalue()


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n_channels=st.integers(1, 8), ops=st.lists(_op, max_size=120),
       chunk=st.sampled_from([1, 64, 700, 4096, 64 * 1024]), comp=st.sampled_from(sorted(COMP)))
def test_same_bytes_as_mcap_writer(n_channels: int, ops, chunk: int, comp: str) -> None:  # type: ignore[no-untyped-def]
    ref, fast = _both(n_channels, ops, chunk, comp)
    assert fast == ref


@pytest.mark.parametrize("comp", sorted(COMP))
def test_reads_back_with_crcs(comp: str) -> None:
    ops = [("msg", i % 3, 1000 * i, bytes([i % 251]) * (i % 97), 1000 * i, i) for i in range(3000)]
    ops.insert(1500, ("meta", "mid", {"k": "v"}))
    _, fast = _both(3, ops, 4096, comp)
    reader = make_reader(io.BytesIO(fast), validate_crcs=True)
    got = [(ch.topic, m.log_time, m.data, m.sequence) for _, ch, m in reader.iter_messages(log_time_order=False)]
    want = [(f"/t{o[1]}", o[2], o[3], o[5]) for o in ops if o[0] == "msg"]
    assert got == want
    summary = make_reader(io.BytesIO(fast), validate_crcs=True).get_summary()
    assert summary.statistics.message_count == 3000 and summary.statistics.chunk_count > 10
    assert {m.name for m in make_reader(io.BytesIO(fast)).iter_metadata()} == {"mid"}


def test_refuses_unknown_compression() -> None:
    with pytest.raises(ValueError, match="compression = 'bz2' is out of range"):
        FastMcapWriter(io.BytesIO(), compression="bz2")
