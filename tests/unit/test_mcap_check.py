"""f18_sil.mcap_check reads a message index record itself (one per channel and chunk, their pairs unused): it
accepts exactly the bodies mcap's own reader parses to the last byte, and refuses the rest as corrupt."""

from __future__ import annotations

import io
import struct

from hypothesis import given, settings
from hypothesis import strategies as st
from mcap import records as R
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode

from f18_sil import mcap_check


def _mcap_accepts(body: bytes) -> bool:
    stream = ReadDataStream(io.BytesIO(body))
    try:
        R.MessageIndex.read(stream)
    except Exception:  # noqa: BLE001 - any failure of mcap's reader
        return False
    return stream.count == len(body)


def _ours_accepts(body: bytes) -> bool:
    try:
        mcap_check._parse(Opcode.MESSAGE_INDEX, body, "here")
    except mcap_check.Stop as stop:
        assert stop.kind == "corrupt" and str(stop).startswith("here: a MESSAGE_INDEX record")
        return False
    return True


def _index(channel: int, pairs: list[tuple[int, int]], declared: int | None = None, extra: bytes = b"") -> bytes:
    data = b"".join(struct.pack("<QQ", t, o) for t, o in pairs)
    return struct.pack("<HI", channel, len(data) if declared is None else declared) + data + extra


@settings(max_examples=300, deadline=None)
@given(channel=st.integers(0, 65535), pairs=st.lists(st.tuples(st.integers(0, 2**64 - 1), st.integers(0, 2**64 - 1)),
                                                     max_size=8),
       shift=st.integers(-20, 20), extra=st.binary(max_size=9), cut=st.integers(0, 200))
def test_a_message_index_is_accepted_exactly_when_mcaps_reader_parses_all_of_it(channel, pairs, shift, extra, cut):
    for body in (_index(channel, pairs), _index(channel, pairs, max(0, len(pairs) * 16 + shift)),
                 _index(channel, pairs, extra=extra), _index(channel, pairs)[:cut]):
        assert _ours_accepts(body) == _mcap_accepts(body), body.hex()


def test_the_writers_message_index_is_accepted():
    body = _index(3, [(10, 0), (20, 57)])
    assert _ours_accepts(body) and mcap_check._parse(Opcode.MESSAGE_INDEX, body, "here") == 3
