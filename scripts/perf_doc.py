#!/usr/bin/env python3
"""Render docs/PERFORMANCE.md from the JSON that scripts/bench.py writes: python scripts/perf_doc.py [bench.json]"""

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def fmt(v):  # type: ignore[no-untyped-def]
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, dict):
        return ", ".join(f"{k} {fmt(x)}" for k, x in v.items())
    return str(v)


def main() -> int:
    src = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "docs" / "bench.json"
    b = json.loads(src.read_text())
    L = ["# Performance", "",
         f"Measured by `scripts/bench.py`{' --quick' if b['quick'] else ''} on {b['date']} ({b['machine']}); every "
         "row of one table comes from the same run, so that the ratios hold on any machine. Targets are issue 4's.",
         ""]
    intro = ROOT / "docs" / "PERFORMANCE_notes.md"
    if intro.exists():
        L += intro.read_text().splitlines() + [""]
    for r in b["rows"]:
        L.append(f"## {r['stage']}")
        L.append("")
        L += [f"- {k}: {fmt(v)}" for k, v in r.items() if k != "stage"]
        L.append("")
    (ROOT / "docs" / "PERFORMANCE.md").write_text("\n".join(L) + "\n")
    print("wrote docs/PERFORMANCE.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
