#!/usr/bin/env python3
"""Render the measured section of docs/PERFORMANCE.md from the JSON that scripts/bench.py writes:
python scripts/perf_doc.py [bench.json]. The reasoning around the section is written by hand."""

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
    L = ["## Measured", "",
         f"Measured by `scripts/bench.py`{' --quick' if b['quick'] else ''} on {b['date']} ({b['machine']}); every "
         "row of one table comes from the same run, so that the ratios hold on any machine. The targets are those of "
         "scripts/bench.py.",
         ""]
    for r in b["rows"]:
        L.append(f"### {r['stage']}")
        L.append("")
        L += [f"- {k}: {fmt(v)}" for k, v in r.items() if k != "stage"]
        L.append("")
    from docsection import replace_section

    replace_section(ROOT / "docs" / "PERFORMANCE.md", "scripts/perf_doc.py", "\n".join(L))
    print("wrote the measured section of docs/PERFORMANCE.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
