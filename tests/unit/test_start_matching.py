"""The start without a settle time (f18_sil.ros.identity.unmatched): the plant starts at once only when every reader
that the run's ready messages report is known to, and matched by, the writer of its topic; anything missing or
reported by a node that does not speak for the topic's role keeps the settle time."""

from __future__ import annotations

import copy

from f18_sil.ros.identity import Publishers, unmatched

NS = "/f18"
G = {  # GIDs: participant prefix (24 hex digits) + entity
    "plant": "aa" * 12, "inner": "bb" * 12, "outer": "cc" * 12, "recorder": "dd" * 12, "rogue": "ee" * 12,
}


def gid(role: str, entity: int) -> str:
    return G[role] + f"{entity:08x}"


ROLES = {"inner", "outer", "recorder"}


def bodies() -> tuple[dict, dict]:
    """A run where everything has matched: (ready bodies by role, the plant's own writers)."""
    state_readers = [gid("inner", 1), gid("inner", 2)]
    b = {
        "inner": {"role": "inner", "publishers": {f"{NS}/surface_cmd": gid("inner", 9)}, "readers_complete": True,
                  "readers": {f"{NS}/state": state_readers},
                  "writers": {f"{NS}/surface_cmd": {"matched": 3, "known": [gid("plant", 1), gid("plant", 2),
                                                                            gid("recorder", 2)]}}},
        "outer": {"role": "outer", "publishers": {f"{NS}/omega_v_cmd": gid("outer", 9)}, "readers_complete": True,
                  "readers": {f"{NS}/outer_state": [gid("outer", 1)]},
                  "writers": {f"{NS}/omega_v_cmd": {"matched": 1, "known": [gid("recorder", 3)]}}},
        "recorder": {"role": "recorder", "publishers": {f"{NS}/ready": gid("recorder", 9)}, "readers_complete": True,
                     "readers": {f"{NS}/state": [gid("recorder", 1)], f"{NS}/surface_cmd": [gid("recorder", 2)],
                                 f"{NS}/omega_v_cmd": [gid("recorder", 3)]}},
    }
    b["plant_readers"] = {f"{NS}/surface_cmd": [gid("plant", 1), gid("plant", 2)]}
    own = {f"{NS}/state": {"matched": 3, "known": sorted(state_readers + [gid("recorder", 1)])},
           f"{NS}/outer_state": {"matched": 1, "known": [gid("outer", 1)]}}
    return b, own


def check(b: dict, own: dict) -> str:
    b = dict(b)
    plant_readers = b.pop("plant_readers")
    b["plant"] = {"role": "plant", "readers_complete": True, "readers": plant_readers}
    return unmatched(b, ROLES | {"plant"}, own)


def test_a_run_whose_every_reader_is_matched_starts_at_once():
    assert check(*bodies()) == ""


def test_a_reader_its_writer_does_not_know_keeps_the_settle():
    b, own = bodies()
    own[f"{NS}/state"]["known"].remove(gid("recorder", 1))  # the plant's graph has not seen the recorder's reader
    own[f"{NS}/state"]["matched"] = 2
    why = check(b, own)
    assert f"{NS}/state" in why and gid("recorder", 1) in why


def test_fewer_matched_than_known_keeps_the_settle():
    b, own = bodies()
    b["inner"]["writers"][f"{NS}/surface_cmd"]["matched"] = 2
    assert "has matched 2 of the 3" in check(b, own)


def test_a_role_whose_readers_are_not_all_on_its_graph_keeps_the_settle():
    b, own = bodies()
    b["recorder"]["readers_complete"] = False
    assert check(b, own) == "recorder reported no readers"
    b, own = bodies()
    del b["outer"]["readers"]  # a node of another version, or a user's node: no report at all
    assert check(b, own) == "outer reported no readers"


def test_a_topic_whose_writer_reported_nothing_keeps_the_settle():
    b, own = bodies()
    del b["outer"]["writers"]
    assert check(b, own) == f"no report of the writer of {NS}/omega_v_cmd"


def test_a_writer_report_counts_only_from_the_role_that_publishes_the_topic():
    b, own = bodies()
    good = b["inner"]["writers"].pop(f"{NS}/surface_cmd")
    b["outer"]["writers"][f"{NS}/surface_cmd"] = copy.deepcopy(good)  # outer does not publish surface_cmd
    assert check(b, own) == f"no report of the writer of {NS}/surface_cmd"


def test_the_plants_own_writers_are_taken_as_it_sees_them_now():
    b, own = bodies()
    b["inner"]["writers"][f"{NS}/state"] = {"matched": 0, "known": []}  # not the inner's topic: ignored
    assert check(b, own) == ""
    own[f"{NS}/state"]["matched"] = 0
    assert "has matched 0 of the 3" in check(b, own)


def test_speaks_for_accepts_only_the_announced_publishers_of_the_role():
    p = Publishers()
    p.announce({"role": "inner", "publishers": {f"{NS}/surface_cmd": gid("inner", 9)}})
    assert p.speaks_for("inner", {"role": "inner", "publishers": {f"{NS}/surface_cmd": gid("inner", 9)}})
    assert not p.speaks_for("inner", {"role": "inner", "publishers": {f"{NS}/surface_cmd": gid("rogue", 9)}})
    assert not p.speaks_for("inner", {"role": "inner"})  # no publishers named at all
    # the recorder's role publishes no loop topic: its ready passes on what it names (its ready publisher)
    assert p.speaks_for("recorder", {"role": "recorder", "publishers": {f"{NS}/ready": gid("recorder", 9)}})


def test_only_a_run_whose_every_role_reports_waits_for_its_writers_instead_of_the_settle():
    from f18_sil.ros.identity import all_report

    b, _ = bodies()
    b.pop("plant_readers")
    b["plant"] = {"role": "plant", "readers": {}, "readers_complete": True, "writers": {}}
    for body in b.values():
        body.setdefault("writers", {})
    assert all_report(b, ROLES | {"plant"})
    b["outer"].pop("writers")  # a node that reports nothing (a user's): the settle time, not a wait
    assert not all_report(b, ROLES | {"plant"})
    assert not all_report({}, {"inner"})
