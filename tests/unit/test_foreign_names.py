"""A foreign publisher on a loop topic is named by its node (f18_sil.ros.nodes.plant): the graph can report an endpoint
before its participant's node names arrive (rmw_dds_common's _NODE_NAME_UNKNOWN_); the plant then names it once they
do, at a later scan or in its last look before the run's end is reported, and never renames one it named."""

from __future__ import annotations

from types import SimpleNamespace

from f18_sil.ros.nodes import plant as plant_mod
from f18_sil.ros.nodes.plant import UNNAMED, PlantNode, _node_of

TOPIC = "/f18/surface_cmd"
GID = "010f78fd2843607800001d0000001303"


def _info(name: str, namespace: str, gid: str = GID) -> SimpleNamespace:
    return SimpleNamespace(node_name=name, node_namespace=namespace, endpoint_gid=gid)


UNKNOWN = _info("_NODE_NAME_UNKNOWN_", "_NODE_NAMESPACE_UNKNOWN_")


class FakeLogger:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def warning(self, line: str) -> None:
        self.lines.append(line)


class FakePlant:
    """What _name_foreign and _rename_foreign read of a plant: its foreign table, its logger, the graph."""

    _name_foreign = PlantNode._name_foreign
    _rename_foreign = PlantNode._rename_foreign

    def __init__(self, graph: dict[str, list[SimpleNamespace]]) -> None:
        self.foreign = {GID: {"topic": TOPIC, "node": UNNAMED, "messages": 3}}
        self.graph, self.log = graph, FakeLogger()

    def get_logger(self) -> FakeLogger:
        return self.log

    def get_publishers_info_by_topic(self, topic: str) -> list[SimpleNamespace]:
        return self.graph.get(topic, [])


def test_node_of_names_a_known_node_and_none_an_unknown_one():
    assert _node_of(_info("inner", "/f18")) == "/f18/inner"
    assert _node_of(_info("rogue", "/")) == "/rogue"
    assert _node_of(UNKNOWN) is None
    assert _node_of(_info("_NODE_NAME_UNKNOWN_", "/f18")) is None


def test_an_unnamed_publisher_is_named_once_its_node_is_known(monkeypatch):
    monkeypatch.setattr(plant_mod.identity, "gid_hex", lambda g: g)
    p = FakePlant({TOPIC: [UNKNOWN]})
    p._rename_foreign()
    assert p.foreign[GID]["node"] == UNNAMED and p.log.lines == []  # still unknown: left unnamed, nothing logged
    p.graph[TOPIC] = [_info("inner", "/f18")]
    p._rename_foreign()
    assert p.foreign[GID] == {"topic": TOPIC, "node": "/f18/inner", "messages": 3}
    assert len(p.log.lines) == 1 and "/f18/inner" in p.log.lines[0] and GID in p.log.lines[0]
    p.graph[TOPIC] = [_info("other", "/x")]  # a name once given stays
    p._rename_foreign()
    assert p.foreign[GID]["node"] == "/f18/inner" and len(p.log.lines) == 1


def test_the_last_look_reads_only_the_topics_of_unnamed_publishers(monkeypatch):
    monkeypatch.setattr(plant_mod.identity, "gid_hex", lambda g: g)
    p = FakePlant({})
    p.foreign["aa"] = {"topic": "/f18/state", "node": "/f18/inner", "messages": 1}
    asked: list[str] = []
    p.get_publishers_info_by_topic = lambda topic: asked.append(topic) or [_info("inner", "/f18")]
    p._rename_foreign()
    assert asked == [TOPIC] and p.foreign[GID]["node"] == "/f18/inner"
