"""The layers (README "Layers"): each package imports only the ones below it, each room of
``tether_hil`` only the rooms below it; only the ROS layer imports rclpy; the bag library
and the offline loop load no heavy dependency; no import cycle; no module over 600 lines."""
from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LAYERS = ('tether_rig', 'tether_sim', 'tether_controller', 'tether_hil')  # bottom first
# tether_hil's rooms, bottom first; its own modules: __init__ (the version) under all, cli
# over all
ROOMS = ('bag', 'offline', 'analysis', 'present', 'rig', 'commands')
OWN_MODULES = {'__init__.py', 'cli.py'}
MAX_OWN_MODULES = 5
RCLPY_MODULES = {'tether_rig/messages.py', 'tether_rig/runtime.py', 'tether_sim/node.py',
                 'tether_controller/node.py', 'tether_hil/rig/recorder.py',
                 'tether_hil/rig/view_node.py', 'tether_hil/rig/inprocess.py'}
HEAVY = ('rclpy', 'matplotlib', 'casadi', 'dask', 'distributed', 'pyarrow', 'foxglove')
LIGHT_IMPORTS = ('tether_hil.bag', 'tether_hil.offline.loop', 'tether_hil.offline.metrics',
                 'tether_hil.offline.batch', 'tether_hil.offline.engine',
                 'tether_hil.analysis.replay', 'tether_hil.commands.law')
MAX_LINES = 600
SOURCE_DIRS = LAYERS + ('test', 'bench', 'launch', 'examples')


def imports(path: Path, level: int = 0) -> set[str]:
    """Dotted names ``path`` imports (``from a.b import c``: a.b and a.b.c), at module level
    or inside functions; ``level`` > 0 keeps only the first ``level`` parts."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
            names |= {f'{node.module}.{a.name}' for a in node.names}
    return {'.'.join(n.split('.')[:level]) for n in names} if level else names


def sources(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob('*.py'))


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def room_of(path: Path) -> int:
    """The level of ``path``'s room in tether_hil: -1 for __init__, len(ROOMS) for cli."""
    rel = path.relative_to(ROOT / 'tether_hil').parts
    if len(rel) == 1:
        return -1 if rel[0] == '__init__.py' else len(ROOMS)
    return ROOMS.index(rel[0])


@pytest.mark.parametrize('level, package', list(enumerate(LAYERS)))
def test_a_package_imports_only_the_layers_below_it(level, package):
    above = set(LAYERS[level + 1:])
    found = {str(p.relative_to(ROOT)): sorted(imports(p, 1) & above) for p in sources(package)}
    assert {k: v for k, v in found.items() if v} == {}


def test_tether_hil_holds_its_rooms_and_few_modules_of_its_own():
    own = {p.name for p in (ROOT / 'tether_hil').glob('*.py')}
    rooms = {p.name for p in (ROOT / 'tether_hil').iterdir()
             if p.is_dir() and (p / '__init__.py').exists()}
    assert own == OWN_MODULES and len(own) <= MAX_OWN_MODULES
    assert rooms == set(ROOMS)


@pytest.mark.parametrize('room', ROOMS)
def test_a_room_of_tether_hil_imports_only_the_rooms_below_it(room):
    level = ROOMS.index(room)
    found = {}
    for p in sources(f'tether_hil/{room}'):
        used = {n.split('.')[1] for n in imports(p, 2) if n.startswith('tether_hil.')}
        above = sorted(r for r in used if r in ROOMS[level + 1:] or r == 'cli')
        if above:
            found[str(p.relative_to(ROOT))] = above
    assert found == {}


def test_verbs_call_the_library_never_each_other():
    found = {str(p.relative_to(ROOT)): sorted(
                 n for n in imports(p, 3) if n.startswith('tether_hil.commands.')
                 and n != 'tether_hil.commands.common')
             for p in sources('tether_hil/commands')}
    assert {k: v for k, v in found.items() if v} == {}


def test_only_the_ros_layer_imports_rclpy():
    users = {str(p.relative_to(ROOT)) for package in LAYERS for p in sources(package)
             if 'rclpy' in imports(p, 1)}
    assert users == RCLPY_MODULES
    assert {u for u in users if u.startswith('tether_hil/')} == \
        {u for u in users if u.startswith('tether_hil/rig/')}


@pytest.mark.parametrize('module', LIGHT_IMPORTS)
def test_importing_the_core_loads_no_heavy_dependency(module):
    code = (f'import sys, json, {module}; loaded = {{m.split(".")[0] for m in sys.modules}}; '
            f'print(json.dumps(sorted(loaded & {set(HEAVY)!r})))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True, timeout=120)
    assert json.loads(out.stdout) == []


def project_graph() -> dict[str, set[str]]:
    """Module -> the project's modules it imports at module level (a cycle there fails at
    import time or depends on the import order)."""
    modules = {module_name(p): p for package in LAYERS for p in sources(package)}
    graph = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(), str(path))
        targets = set()
        for node in tree.body:
            if isinstance(node, ast.Import):
                targets |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                # from a.b import c: module a.b.c if there is one, else a name of a.b
                subs = {f'{node.module}.{a.name}' for a in node.names} & modules.keys()
                names = len(subs) < len(node.names)
                targets |= subs | ({node.module} if names else set())
        graph[name] = {t for t in targets if t in modules and t != name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_there_is_no_import_cycle():
    assert cycles(project_graph()) == []


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({'a': {'b'}, 'b': {'c'}, 'c': {'a'}, 'd': {'a'}}) == [['a', 'b', 'c']]


def test_no_module_is_over_600_lines():
    long = {str(p.relative_to(ROOT)): n for d in SOURCE_DIRS for p in sorted(
            (ROOT / d).rglob('*.py')) if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert long == {}


@pytest.mark.parametrize('room', ROOMS)
def test_a_public_face_hides_no_module(room):
    """``from room.x import x`` in a face would make ``import room.x as m`` give the name."""
    import importlib

    face = importlib.import_module(f'tether_hil.{room}')
    modules = {p.stem for p in (ROOT / 'tether_hil' / room).glob('*.py')} | \
        {p.name for p in (ROOT / 'tether_hil' / room).iterdir() if p.is_dir()}
    assert set(getattr(face, '__all__', ())) & modules == set()


def test_the_examples_import_nothing_of_this_project():
    """An example stands for a team's own code: it may use ROS and the standard library,
    never the rig's modules (what it needs is in docs/contract.md)."""
    examples = sorted((ROOT / 'examples').rglob('*.py'))
    assert examples
    own = set(LAYERS)
    for path in examples:
        used = imports(path, level=1)
        assert not used & own, f'{path.name} imports {sorted(used & own)}'
        assert used <= {'rclpy', 'sensor_msgs'} | set(sys.stdlib_module_names), \
            f'{path.name}: {sorted(used - set(sys.stdlib_module_names))}'
