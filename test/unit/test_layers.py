"""The layers (README "Layers"): each package imports only the ones below it, and only the
node modules, the message conversion, the node runtime, the recorder and its in-process
composition import rclpy."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LAYERS = ('tether_rig', 'tether_sim', 'tether_controller', 'tether_hil')  # bottom first
RCLPY_MODULES = {'tether_rig/messages.py', 'tether_rig/runtime.py', 'tether_sim/node.py',
                 'tether_controller/node.py', 'tether_hil/rig/recorder.py',
                 'tether_hil/rig/view_node.py', 'tether_hil/rig/inprocess.py'}


def imported(path: Path) -> set[str]:
    """Top-level package names ``path`` imports, at module level or inside functions."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {a.name.split('.')[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split('.')[0])
    return names


def sources(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob('*.py'))


@pytest.mark.parametrize('level, package', list(enumerate(LAYERS)))
def test_a_package_imports_only_the_layers_below_it(level, package):
    above = set(LAYERS[level + 1:])
    found = {str(p.relative_to(ROOT)): sorted(imported(p) & above) for p in sources(package)}
    assert {k: v for k, v in found.items() if v} == {}


def test_only_nodes_messages_runtime_and_recorder_import_rclpy():
    users = {str(p.relative_to(ROOT)) for package in LAYERS for p in sources(package)
             if 'rclpy' in imported(p)}
    assert users == RCLPY_MODULES
