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


#: the layers, bottom up: a package may import only the packages listed for it (and itself)
ALLOWED = {"f18_sim": set(), "f18_refgen": {"f18_sim"}, "f18_inner_ctrl": {"f18_sim"},
           "f18_outer_ctrl": {"f18_sim", "f18_refgen"},
           "f18_sil": {"f18_sim", "f18_refgen", "f18_inner_ctrl", "f18_outer_ctrl"}}
NUMBA_MODULES = {"f18_sil/core/compiled.py", "f18_sil/core/aot.py"}  # the just-in-time engine, the AOT build


def _imports(path: Path) -> set[str]:
    import ast

    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            out.add(node.module)
    return out


def test_the_layers_have_no_upward_import_and_numba_is_in_one_module():
    """The model and controller packages never import the application (f18_sil), nor each other beyond the
    layers above; errors and parameters come from the bottom layer, f18_sim. Read from every file's import
    statements (also those inside functions)."""
    seen = 0
    for pkg, allowed in ALLOWED.items():
        for path in (ROOT / pkg).rglob("*.py"):
            rel = path.relative_to(ROOT).as_posix()
            for mod in _imports(path):
                top = mod.split(".")[0]
                if top in ALLOWED and top != pkg:
                    assert top in allowed, f"{rel} imports {mod}: {pkg} may import only {sorted(allowed)}"
                if top == "numba":
                    assert rel in NUMBA_MODULES, f"{rel} imports numba"
            seen += 1
    assert seen >= 40
