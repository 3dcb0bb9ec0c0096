#!/usr/bin/env python3
"""The Python launcher script: ``python scripts/launch.py SCENARIO [--set k=v ...] [--composed] [--bag-dir DIR]``.

Starts each node as its own process the way ``ros2 run`` would (console scripts ``f18-plant``, ``f18-reference``,
``f18-outer``, ``f18-inner``, ``f18-recorder`` with ``--ros-args``), runs the scenario to its end, records it to
``bags/<run-id>/``, prints the metrics beside the paper's. Same as ``f18-sil launch``; see f18_sil/ros/launch.py.
"""

import sys

from f18_sil.cli import main

if __name__ == "__main__":
    sys.exit(main(["launch", *sys.argv[1:]]))
