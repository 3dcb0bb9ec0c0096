"""Hostile input and output paths: the tool never deletes or overwrites what it did not write, reads only regular
files of bounded size, and answers every bad input with exit 2 (or 3 for an aborted run) and one message.

Every path here lies inside a temporary folder the test made; nothing outside it is ever named."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from f18_sil.cli import main
from f18_sil.core.errors import F18SilError
from f18_sil.core.safe_io import MARKER, OutputDir, OutputError, read_capped

TINY = ["--set", "duration_s=0.02", "--no-plots", "--engine", "reference"]


def _snapshot(root: Path) -> dict[str, bytes | None]:
    """Every entry below ``root``: file contents, None for folders (symlinks are not followed)."""
    out: dict[str, bytes | None] = {}
    for dirpath, dnames, fnames in os.walk(root, followlinks=False):
        for d in dnames:
            out[os.path.relpath(os.path.join(dirpath, d), root)] = None
        for f in fnames:
            p = os.path.join(dirpath, f)
            rel = os.path.relpath(p, root)
            out[rel] = os.readlink(p).encode() if os.path.islink(p) else (
                Path(p).read_bytes() if os.path.isfile(p) else b"<special>")
    return out


@pytest.fixture
def user_tree(tmp_path):
    """A folder of a user's own files (the tool must never touch them) beside a scratch area."""
    home = tmp_path / "home"
    (home / "docs").mkdir(parents=True)
    (home / "docs" / "thesis.tex").write_text("years of work")
    (home / "notes.txt").write_text("keep me")
    (home / "a_file").write_text("a file, not a folder")
    (home / "loop").symlink_to(home / "loop")  # a symlink loop
    os.mkfifo(home / "fifo")
    return home


def test_out_refuses_a_non_empty_folder_that_is_not_ours(user_tree, capsys):
    before = _snapshot(user_tree)
    for out in (user_tree, user_tree / "docs", user_tree / "a_file", user_tree / "loop", user_tree / "fifo",
                user_tree / "a_file" / "inside", user_tree / ("x" * 300)):
        assert main(["simulate", "paper-fc1-turn", *TINY, "--out", str(out)]) == 2
        assert main(["simulate", "paper-fc1-turn", *TINY, "--out", str(out), "--overwrite"]) == 2
        err = capsys.readouterr().err
        assert "--out" in err and "Traceback" not in err
    assert _snapshot(user_tree) == before  # nothing touched, nothing created


def test_out_relative_dot_and_empty_are_refused(user_tree, monkeypatch, capsys):
    monkeypatch.chdir(user_tree)
    before = _snapshot(user_tree)
    assert main(["simulate", "paper-fc1-turn", *TINY, "--out", "."]) == 2
    assert main(["simulate", "paper-fc1-turn", *TINY, "--out", ".", "--overwrite"]) == 2
    assert main(["simulate", "paper-fc1-turn", *TINY, "--out", ""]) == 2
    assert "--out is empty" in capsys.readouterr().err
    assert _snapshot(user_tree) == before


def test_a_previous_result_is_replaced_only_with_overwrite_and_only_its_own_files(tmp_path):
    out = tmp_path / "run"
    assert main(["simulate", "paper-fc1-turn", *TINY, "--out", str(out)]) == 0
    marker = json.loads((out / MARKER).read_text())
    assert sorted(marker["files"]) == sorted(p.name for p in out.iterdir() if p.name != MARKER)
    first = _snapshot(out)
    assert main(["simulate", "paper-fc1-turn", *TINY, "--out", str(out)]) == 2  # no --overwrite: untouched
    assert _snapshot(out) == first
    assert main(["simulate", "paper-fc1-turn", "--set", "duration_s=0.04", "--no-plots", "--engine", "reference",
                 "--out", str(out), "--overwrite"]) == 0
    assert json.loads((out / "metrics.json").read_text())["t_final_s"] == pytest.approx(0.04)
    # a file the tool did not write makes the folder someone else's again
    (out / "mine.txt").write_text("a user's file")
    before = _snapshot(out)
    assert main(["simulate", "paper-fc1-turn", *TINY, "--out", str(out), "--overwrite"]) == 2
    assert _snapshot(out) == before
    # no temporary sibling is left behind by any of these
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_an_empty_folder_is_written_into_and_a_forged_marker_does_not_help(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["simulate", "paper-fc1-turn", *TINY, "--out", str(empty)]) == 0
    assert (empty / "metrics.json").is_file()
    forged = tmp_path / "forged"
    forged.mkdir()
    (forged / "precious.dat").write_text("data")
    (forged / MARKER).write_text(json.dumps({"tool": "f18-sil", "kind": "x", "files": ["metrics.json"]}))
    assert main(["simulate", "paper-fc1-turn", *TINY, "--out", str(forged), "--overwrite"]) == 2
    assert (forged / "precious.dat").read_text() == "data"


def test_output_dir_leaves_nothing_when_the_block_fails(tmp_path):
    target = tmp_path / "out"
    with pytest.raises(RuntimeError):
        with OutputDir(str(target), "--out") as tmp:
            (tmp / "half.txt").write_text("half")
            raise RuntimeError("the run failed")
    assert list(tmp_path.iterdir()) == []


def test_reads_are_regular_files_of_bounded_size(tmp_path, user_tree):
    big = tmp_path / "big.json"
    with open(big, "wb") as f:
        f.truncate(5 * 2**30)  # sparse: 5 GiB of zeros that cost no disk
    for path, why in ((big, "bytes"), (user_tree / "fifo", "not a regular file"),
                      (user_tree / "loop", "cannot be opened"), (user_tree / "docs", "not a regular file"),
                      (tmp_path / "missing", "cannot be opened")):
        with pytest.raises(F18SilError, match=why):
            read_capped(path, "params.file", 4 << 20)
    # the same through the CLI: one message, exit 2, no run
    for path in (big, user_tree / "fifo", user_tree / "loop"):
        assert main(["simulate", "paper-fc1-turn", *TINY, "--set", f"params.file={path}",
                     "--out", str(tmp_path / "o")]) == 2
        assert main(["simulate", str(path), *TINY, "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("text", [
    b"\xff\xfe\x00binary", "name: caf\xe9".encode("latin-1"), b"", b"[]", b"false", b"0", b"'just a string'",
    b"duration_s: 1" + b"0" * 400, b"outer: {k_v0: null}", b"outer: null", b"a:" + b" [" * 5000,
    b"maneuver: {type: piecewise, segments: [{t_start_s: 0, V_ft_s: abc}]}",
    b"maneuver: {type: piecewise, segments: [7]}", b"maneuver: {type: piecewise, segments: []}",
    b"maneuver: {type: piecewise, segments: [{t_start_s: 0, dV_ft_s: -5000}]}",
    b"uncertainty: {coefficients: [{a: 1}]}", b"name: ../../etc", b"name: " + b"n" * 300,
    b"!!python/object:os.system {}",
    b"duration_s: .nan", b"duration_s: 2026-12-16", b"rates: {command_delay_steps: 1e400}",
])
def test_bad_scenario_files_exit_2_with_one_line(tmp_path, capsys, text):
    p = tmp_path / "s.yaml"
    p.write_bytes(text)
    assert main(["simulate", str(p), "--no-plots", "--engine", "reference", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv", [
    ["--set", "outer.k_v0="], ["--set", "outer.k_v0=null"], ["--set", "outer.k_v0=~"], ["--set", "name=a/b"],
    ["--set", "outer.k_v0.x=1"], ["--set", "duration_s=" + "9" * 400], ["--set", "outer.k_v0=[1, 2]"],
    ["--set", "params.file=missing.json"],
])
def test_bad_set_values_exit_2(tmp_path, capsys, argv):
    assert main(["simulate", "paper-fc1-turn", *argv, "--no-plots", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.strip()
    assert not (tmp_path / "o").exists()


def test_bad_params_files_exit_2(tmp_path, capsys):
    shared = json.loads((Path(__file__).parents[2] / "f18_sim" / "data" / "f18_params.json").read_text())
    del shared["FC1"]["trim"]
    (tmp_path / "p1.json").write_text(json.dumps(shared))
    (tmp_path / "p2.json").write_text(json.dumps({"FC1": {"mass_slug": 10 ** 400}}))
    (tmp_path / "p3.json").write_text("[" * 100000)
    for p in ("p1.json", "p2.json", "p3.json"):
        assert main(["simulate", "paper-fc1-turn", "--set", f"params.file={tmp_path / p}", "--no-plots",
                     "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert "params.file" in err and "Traceback" not in err, err
    assert not (tmp_path / "o").exists()


def test_campaign_and_launch_refuse_bad_values_before_anything_starts(tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["campaign", "paper-fc1-turn", "--runs", "2", "--seed", "-1", "--out", str(out)]) == 2
    assert "campaign.seed" in capsys.readouterr().err
    bags = tmp_path / "bags"
    for extra in (["--node-param", "inject_nan_state_at_step=1e30"],
                  ["--node-param", "inject_nan_state_at_step=" + "9" * 40], ["--node-param", "lockstep_timeout_s=nan"],
                  ["--node-param", "max_held_steps=-5"], ["--node-param", "nonsense"], ["--real-time", "nan"],
                  ["--real-time", "-1"], ["--timeout", "inf"], ["--bag-dir", str(tmp_path / "f")],
                  ["--set", "name=" + "n" * 300]):
        (tmp_path / "f").write_text("a file")
        args = ["launch", "paper-fc1-turn", "--set", "duration_s=0.1", "--bag-dir", str(bags), *extra]
        assert main(args) == 2, extra
        err = capsys.readouterr().err
        assert "Traceback" not in err and err.strip(), extra
    assert not out.exists() and not bags.exists()


def test_a_closed_pipe_is_not_a_traceback(tmp_path):
    import subprocess
    import sys

    cmd = (f"{sys.executable} -m f18_sil.cli simulate paper-fc1-turn --set duration_s=0.02 --no-plots "
           f"--engine reference --out {tmp_path / 'o'} | head -c 10")
    r = subprocess.run(["bash", "-o", "pipefail", "-c", cmd], capture_output=True, text=True, timeout=120)
    assert "Traceback" not in r.stderr and "BrokenPipe" not in r.stderr, r.stderr


# --- property-based: random documents, overrides, node parameters, output paths and bag bytes -----------------
_KEYS = ["name", "duration_s", "mode", "flight_condition", "params", "maneuver", "reference", "rates", "outer",
         "inner", "actuators", "uncertainty", "preset", "file", "k_v0", "type", "segments", "plant_hz", "limits",
         "factor", "coefficients", "command_delay_steps", "eps", "mach", "altitude_ft", "dV_ft_s", "x"]
_scalar = (st.none() | st.booleans() | st.integers(-10**30, 10**30) | st.floats(allow_nan=True)
           | st.text(max_size=12) | st.sampled_from([0.5, 3.0, 1000.0, "turn", "FC1", "multirate", "continuous"]))
_value = st.recursive(_scalar, lambda c: st.lists(c, max_size=4) | st.dictionaries(st.sampled_from(_KEYS), c,
                                                                                    max_size=4), max_leaves=12)
_doc = st.dictionaries(st.sampled_from(_KEYS), _value, max_size=6)
_set = st.tuples(st.sampled_from(["duration_s", "outer.k_v0", "inner.mu1", "rates.inner_hz", "name", "mode",
                                  "maneuver.segments", "uncertainty.coefficients", "params.m_alpha", "outer",
                                  "nope.key", "actuators.limits", "rates.command_delay_steps"]),
                 st.text(max_size=10) | st.sampled_from(["", "null", "[1]", "{a: 1}", "1e400", "-0", "0.01"]))
_path_part = st.sampled_from(["a", "b", ".", "", "run", "a_file", "loop", "fifo", "docs", "x" * 260, "new"])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                 HealthCheck.too_slow])
@given(doc=_doc, raw=st.booleans(), junk=st.binary(max_size=64), sets=st.lists(_set, max_size=3),
       parts=st.lists(_path_part, min_size=1, max_size=3), overwrite=st.booleans())
@example(doc={"reference": {}}, raw=False, junk=b"", sets=[], parts=["b", "docs"], overwrite=False)  # a new parent
def test_cli_answers_any_input_with_0_2_or_3_and_never_a_traceback(user_tree, tmp_path, capsys, doc, raw, junk,
                                                                    sets, parts, overwrite):
    before = _snapshot(user_tree)
    scen = tmp_path / "scenario.yaml"
    scen.write_bytes(junk if raw else yaml.safe_dump(doc).encode())
    out = user_tree.joinpath(*parts)  # inside the test's own folder only
    argv = ["simulate", str(scen), "--out", str(out), "--no-plots", "--engine", "reference"]
    for k, v in sets:
        argv += ["--set", f"{k}={v}"]
    argv += ["--set", "duration_s=0.02"] + (["--overwrite"] if overwrite else [])
    code = main(argv)
    cap = capsys.readouterr()
    assert code in (0, 2, 3), cap.err
    assert "Traceback" not in cap.err + cap.out
    after = _snapshot(user_tree)
    assert {k: v for k, v in after.items() if k in before} == before  # the user's files are untouched
    out_parts = out.relative_to(user_tree).parts  # pathlib drops "." and "": the path as the tool sees it
    depth = len(out_parts)
    for k in set(after) - set(before):  # anything new is a result of ours, in a folder with our marker
        parts = Path(k).parts
        if len(parts) < depth and parts == out_parts[:len(parts)] and after[k] is None:
            continue  # a missing folder on the way to --out, which the tool makes to hold the result
        top = user_tree.joinpath(*parts[:depth])
        assert (top / MARKER).is_file(), k
    # and clean up our own result (its files, its marker, the folders it created), so that the next example sees
    # the same user tree
    if code in (0, 3) and out.is_dir() and (out / MARKER).is_file():
        from f18_sil.core.safe_io import _read_marker, _remove_listed

        _remove_listed(out, _read_marker(out)["files"])  # its files, its marker, then the folder if empty
        parent = out.parent
        while parent != user_tree and not any(parent.iterdir()):
            parent.rmdir()
            parent = parent.parent
    assert _snapshot(user_tree) == before


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=st.sampled_from(["inject_nan_state_at_step", "lockstep_timeout_s", "max_held_steps", "start_timeout_s",
                             "x", ""]),
       value=st.text(max_size=12) | st.sampled_from(["1e30", "nan", "-inf", "9" * 30, "-1", "0", "2.5"]),
       rt=st.sampled_from([None, "nan", "0", "-2", "1e9", "1"]))
def test_launch_arguments_are_checked_without_a_traceback(tmp_path, capsys, name, value, rt):
    # --domain-id 0 is refused last: a valid combination still starts nothing
    argv = ["launch", "paper-fc1-turn", "--set", "duration_s=0.1", "--bag-dir", str(tmp_path / "bags"),
            "--node-param", f"{name}={value}", "--domain-id", "0"] + (["--real-time", rt] if rt else [])
    code = main(argv)
    cap = capsys.readouterr()
    assert code == 2 and "Traceback" not in cap.err and cap.err.strip()
    assert not (tmp_path / "bags").exists()


def test_output_error_names_the_field():
    with pytest.raises(OutputError, match="--out is empty"):
        OutputDir("", "--out")


def test_output_files_in_a_shared_folder_follow_the_same_rule(tmp_path):
    from f18_sil.core.safe_io import OutputFiles

    user = tmp_path / "user"
    user.mkdir()
    (user / "RESULTS.md").write_text("a user's own notes")
    with pytest.raises(OutputError, match="holds no result of f18-sil"):
        OutputFiles(str(user), "--out").check(["new.md"])
    study = tmp_path / "study"
    out = OutputFiles(str(study), "--out")
    out.write_text("RESULTS.md", "first")
    out.write_text("figures/a.png", "png")
    with pytest.raises(OutputError, match="--overwrite"):
        OutputFiles(str(study), "--out").check(["RESULTS.md"])
    (study / "mine.md").write_text("the user's")
    with pytest.raises(OutputError, match="not written by f18-sil"):
        OutputFiles(str(study), "--out", overwrite=True).check(["mine.md"])
    again = OutputFiles(str(study), "--out", overwrite=True)
    again.write_text("RESULTS.md", "second")
    assert (study / "RESULTS.md").read_text() == "second" and (study / "mine.md").read_text() == "the user's"
    assert (user / "RESULTS.md").read_text() == "a user's own notes"
