"""colcon builds the package the way a ROS user would, and its executables start.

Builds a copy of the source tree in a temporary colcon workspace with the colcon from
PyPI, then checks through ament_index_python that ``tether_hil`` resolves, that the
launch file, config and ``lib/tether_hil/{plant,controller,recorder}`` are installed, and
that each executable starts a node and stops cleanly on SIGINT.
"""
import ast
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
IGNORED = shutil.ignore_patterns('.venv', '.git', 'build', 'install', 'log', 'runs',
                                 '__pycache__', '*.egg-info', '.pytest_cache')
EXECUTABLES = ('plant', 'controller', 'recorder')
START_S = 8.0  # a node must still be up after this long (derivation + discovery: ~1 s)


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    ws = tmp_path_factory.mktemp('colcon_ws')
    shutil.copytree(ROOT, ws / 'src' / 'tether_hil', ignore=IGNORED)
    colcon = Path(sys.executable).parent / 'colcon'
    done = subprocess.run([str(colcon), 'build', '--base-paths', 'src'], cwd=ws,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    return ws


def installed_env(ws: Path) -> dict:
    """What ``source install/setup.bash`` would set for this one package."""
    prefix = ws / 'install' / 'tether_hil'
    env = dict(os.environ)
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(
        [str(prefix)] + [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p])
    site = prefix / 'lib' / f'python{sys.version_info.major}.{sys.version_info.minor}' \
        / 'site-packages'
    env['PYTHONPATH'] = str(site)
    return env


def test_ament_index_resolves_the_installed_package(workspace):
    env = installed_env(workspace)
    code = ('from ament_index_python.packages import get_package_prefix, '
            'get_package_share_directory as share; import tether_sim, sys; '
            'print(get_package_prefix("tether_hil")); print(share("tether_hil")); '
            'print(tether_sim.__file__)')
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                         text=True, timeout=60, check=True).stdout.split()
    prefix = workspace / 'install' / 'tether_hil'
    assert Path(out[0]) == prefix
    share = Path(out[1])
    assert (share / 'package.xml').is_file()
    assert (share / 'config' / 'default.yaml').is_file()
    assert (share / 'launch' / 'tether_hil.launch.py').is_file()
    assert Path(out[2]).is_relative_to(prefix)  # the built copy, not the venv's


def test_launch_file_names_installed_executables(workspace):
    launch = workspace / 'install' / 'tether_hil' / 'share' / 'tether_hil' / 'launch' \
        / 'tether_hil.launch.py'
    tree = ast.parse(launch.read_text())
    named = {kw.value.value for node in ast.walk(tree) if isinstance(node, ast.Call)
             for kw in node.keywords if kw.arg == 'executable'}
    assert named == set(EXECUTABLES)
    lib = workspace / 'install' / 'tether_hil' / 'lib' / 'tether_hil'
    for exe in named:
        assert os.access(lib / exe, os.X_OK), exe
    declared = {node.args[0].value for node in ast.walk(tree) if isinstance(node, ast.Call)
                and getattr(node.func, 'id', '') == 'DeclareLaunchArgument'}
    assert declared == {'params_file', 'bag_path', 'overwrite', 'stop_after_steps'}


@pytest.mark.parametrize('exe', EXECUTABLES)
def test_installed_executable_starts_and_stops(workspace, tmp_path, exe):
    lib = workspace / 'install' / 'tether_hil' / 'lib' / 'tether_hil'
    config = workspace / 'install' / 'tether_hil' / 'share' / 'tether_hil' / 'config' \
        / 'default.yaml'
    args = [str(lib / exe), '--ros-args', '--params-file', str(config)]
    if exe == 'recorder':
        args += ['-p', f'bag_path:={tmp_path / "bag"}']
    log = tmp_path / f'{exe}.log'
    with log.open('w') as out:
        proc = subprocess.Popen(args, env=installed_env(workspace), stdout=out,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    try:
        time.sleep(START_S)
        assert proc.poll() is None, f'{exe} exited early:\n{log.read_text()}'
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=15) == 0, log.read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=15)
    assert f'tether_{exe}' in log.read_text()  # the node logged under its own name
