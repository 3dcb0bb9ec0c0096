"""``python -m f18_sil.ros.composed MANIFEST PARAMS``: every node in one process (what ``--composed`` starts)."""

from __future__ import annotations

import sys
from pathlib import Path

import yaml


def main(argv: list[str] | None = None) -> int:
    from f18_sil.core.errors import ScenarioError
    from f18_sil.ros.run import EXIT_ABORTED, EXIT_OK, EXIT_REJECTED, run_composed

    from f18_sil.core.safe_io import read_text_capped
    from f18_sil.ros.run import STOP

    STOP.install()  # SIGINT/SIGTERM end the run ABORTED, on the record (f18_sil.ros.run.run_composed)
    argv = sys.argv[1:] if argv is None else argv
    try:
        manifest = yaml.safe_load(read_text_capped(argv[0], "manifest", 1 << 24, ScenarioError))
        rt = float(argv[2]) if len(argv) > 2 else 0.0
        state, reason, _ = run_composed(manifest, Path(argv[1]), real_time_factor=rt)
    except ScenarioError as exc:
        print(f"f18-sil composed: parameter refused: {exc}", file=sys.stderr)
        return EXIT_REJECTED
    except KeyboardInterrupt:
        return EXIT_ABORTED
    print(f"{state}: {reason}")
    from f18_sil.ros.run import _report_rss

    _report_rss("composed")
    return EXIT_OK if state == "COMPLETED" else EXIT_ABORTED


if __name__ == "__main__":
    sys.exit(main())
