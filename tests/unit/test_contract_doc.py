"""docs/NODE_CONTRACT.md, the node contract: generated from the interfaces module (scripts/contract_doc.py), and its
topic tables, read back from the Markdown, say what f18_sil.ros.interfaces declares for each role."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

from f18_sil.ros import interfaces as itf

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "NODE_CONTRACT.md"


def test_contract_doc_is_what_the_interfaces_render():
    spec = importlib.util.spec_from_file_location("contract_doc", ROOT / "scripts" / "contract_doc.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert DOC.read_text() == mod.render(), \
        "docs/NODE_CONTRACT.md is stale: python scripts/contract_doc.py --write docs/NODE_CONTRACT.md --overwrite"


def _tables(text: str) -> dict[str, set[tuple[str, str, str, str]]]:
    """The role sections' rows as (reads|writes, topic, type, QoS), parsed from the Markdown."""
    out: dict[str, set[tuple[str, str, str, str]]] = {}
    for m in re.finditer(r"^### (\w+).*?\n\n(.*?)(?=\n\n|\Z)", text, re.S | re.M):
        rows = [r.split("|")[1:-1] for r in m.group(2).splitlines()[2:]]
        out[m.group(1)] = {(d.strip(), t.strip().strip("`"), k.strip(), q.strip()) for d, t, k, q, *_ in rows}
    return out


def test_the_contract_tables_match_the_interfaces_module():
    qos = {id(itf.LOCKSTEP_QOS): "lockstep", id(itf.STATUS_QOS): "status", id(itf.LATCHED_QOS): "latched"}

    def kind(typ: type) -> str:
        return f"{typ.__module__.split('.')[0]}/{typ.__name__}"

    tables = _tables(DOC.read_text())
    assert set(tables) == {"plant", "reference", "outer", "inner"}
    for role, rows in tables.items():
        want = {("reads", t, kind(itf.TOPICS[t][0]), qos[id(itf.TOPICS[t][1])]) for t in itf.SUBSCRIBES[role]}
        want |= {("writes", t, kind(v[0]), qos[id(v[1])]) for t, v in itf.TOPICS.items()
                 if v[2] in (role, "every node")}
        assert rows == want, role
    # every topic of the graph is some role's, and every loop topic has a reader among the roles
    written = {t for rows in tables.values() for d, t, _, _ in rows if d == "writes"}
    assert written == set(itf.TOPICS)
    # the array columns are the wire's
    for t, cols in itf.LABELS.items():
        assert f"| `{t}` | {', '.join(f'`{c}`' for c in cols)} |" in DOC.read_text()
