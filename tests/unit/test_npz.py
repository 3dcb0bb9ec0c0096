"""f18_sil.npz against numpy's own writer: np.load must read back the same arrays, and zipfile must find every
member's CRC and sizes right, whatever the shapes, dtypes and memory layouts; a failed write must raise."""

import io
import zipfile
import zlib
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from f18_sil import npz


def _arrays() -> dict:
    rng = np.random.default_rng(7)
    big = rng.standard_normal((3 * npz.PIECE_BYTES // 8 + 123, 2))  # several pieces and a partial last one
    return {
        "t_s": np.linspace(0.0, 80.0, 80_001),
        "x": big,
        "x_strided": big[::3, 1],  # not contiguous: written in C order
        "x_fortran": np.asfortranarray(rng.standard_normal((257, 31))),
        "counts": np.arange(-5, 1000, dtype=np.int32),
        "flags": rng.integers(0, 2, 5000).astype(bool),
        "empty": np.zeros((0, 3)),
        "scalar": np.float64(3.25),
        "constant": np.full(2 * npz.PIECE_BYTES // 8, 1.5),  # compresses to almost nothing
    }


def _assert_same(path, arrays) -> None:
    with np.load(path, allow_pickle=False) as got:
        assert sorted(got.files) == sorted(arrays)
        for name, a in arrays.items():
            a = np.asanyarray(a)
            assert got[name].dtype == a.dtype and got[name].shape == a.shape, name
            np.testing.assert_array_equal(got[name], a, err_msg=name)


def test_reads_back_as_numpys_own_npz(tmp_path):
    arrays = _arrays()
    npz.write(tmp_path / "ours.npz", arrays)
    np.savez_compressed(tmp_path / "numpy.npz", **arrays)
    _assert_same(tmp_path / "ours.npz", arrays)
    _assert_same(tmp_path / "numpy.npz", arrays)  # the reference reads back the same, by the same check
    with zipfile.ZipFile(tmp_path / "ours.npz") as zf:
        assert zf.testzip() is None  # every member's CRC-32 and size as its headers say
        assert sorted(i.filename for i in zf.infolist()) == sorted(f"{n}.npy" for n in arrays)
        ours = zf.infolist()
        single = 0
        for info in ours:  # each member holds numpy's .npy bytes of that array in C order, header and data
            assert info.compress_type == zipfile.ZIP_DEFLATED
            ref = io.BytesIO()
            np.lib.format.write_array(ref, np.array(arrays[info.filename[:-4]], order="C"), allow_pickle=False)
            assert zf.read(info) == ref.getvalue(), info.filename
            single += len(zlib.compress(ref.getvalue(), npz.LEVEL))
    # deflated in pieces: at most 1% larger than one level-1 stream of the same bytes
    assert sum(i.compress_size for i in ours) <= 1.01 * single


def test_one_pool_for_several_files_and_a_single_worker(tmp_path):
    arrays = _arrays()
    with ThreadPoolExecutor(max_workers=1) as pool:
        npz.write(tmp_path / "a.npz", arrays, pool=pool)
        npz.write(tmp_path / "b.npz", {"only": arrays["x"]}, pool=pool)
    _assert_same(tmp_path / "a.npz", arrays)
    _assert_same(tmp_path / "b.npz", {"only": arrays["x"]})


def test_background_write_then_result(tmp_path):
    arrays = _arrays()
    pending = npz.start(tmp_path / "bg.npz", arrays)
    pending.result()
    _assert_same(tmp_path / "bg.npz", arrays)


def test_background_failure_is_raised_by_result(tmp_path):
    pending = npz.start(tmp_path / "no-such-folder" / "bg.npz", _arrays())
    with pytest.raises(FileNotFoundError):
        pending.result()
    assert not (tmp_path / "no-such-folder").exists()


def test_an_object_array_is_refused_before_anything_is_written(tmp_path):
    with pytest.raises(ValueError, match="obj: an object array"):
        npz.write(tmp_path / "o.npz", {"fine": np.arange(3), "obj": np.array([{"a": 1}], dtype=object)})
    assert not (tmp_path / "o.npz").exists()


def test_the_zip64_path_reads_back_the_same(tmp_path, monkeypatch):
    # an archive that may pass the 32-bit limits goes through zipfile's zip64 writer: force it on a small one
    monkeypatch.setattr(npz, "ZIP32_MAX", 1000)
    arrays = _arrays()
    npz.write(tmp_path / "z64.npz", arrays)
    _assert_same(tmp_path / "z64.npz", arrays)
    with zipfile.ZipFile(tmp_path / "z64.npz") as zf:
        assert zf.testzip() is None
