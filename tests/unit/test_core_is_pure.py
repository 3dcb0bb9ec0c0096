"""The core never imports ROS: every */core/*.py imports with rclpy and the message packages blocked."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_core_imports_without_ros():
    mods = sorted(".".join(p.relative_to(ROOT).with_suffix("").parts) for p in ROOT.glob("*/core/*.py")
                  if p.name != "__init__.py")
    assert len(mods) >= 10
    code = ("import sys\nfor m in ('rclpy','std_msgs','geometry_msgs','nav_msgs','sensor_msgs','rosgraph_msgs'):\n"
            "    sys.modules[m] = None\n" + "".join(f"import {m}\n" for m in mods))
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
