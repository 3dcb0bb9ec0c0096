"""``python -m f18_sil.ros.group ROLES --ros-args ...``: the controller nodes ROLES (comma-separated) in one process
(what ``f18-sil launch --group ROLES`` starts)."""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    from f18_sil.ros.launch import parse_group
    from f18_sil.ros.run import EXIT_REJECTED, group_main
    from f18_sil.core.errors import ScenarioError

    argv = sys.argv if argv is None else argv
    try:
        roles = parse_group(argv[1] if len(argv) > 1 else "")
        if not roles:
            raise ScenarioError("no roles given; usage: python -m f18_sil.ros.group ROLE,ROLE[,ROLE] --ros-args ...")
    except ScenarioError as exc:
        print(f"f18-group: {exc}", file=sys.stderr)
        return EXIT_REJECTED
    return group_main(list(roles), [argv[0]] + argv[2:])


if __name__ == "__main__":
    sys.exit(main())
