"""The README's ROS-user recipe, run exactly as written in a shell a ROS user would have.

The shell starts empty (``env -i`` with a system PATH, HOME and the session's ROS isolation:
domain, localhost discovery, log folder) and sources only the venv's ``bin/activate``, this
project's ROS installation; nothing of ``./dev``'s environment (``AMENT_PREFIX_PATH``,
``PYTHONSAFEPATH``, the venv on PATH) leaks in. In a temporary colcon workspace holding a copy
of the source tree it runs the recipe's ``colcon build`` and ``source install/setup.bash``;
the nodes then get the environment that leaves, and each ``ros2 run PKG EXE ARGS`` line of
the recipe runs as ``ros2 run`` would run it (``lib/PKG/EXE`` of the first prefix on
``AMENT_PREFIX_PATH``: there is no ros2 CLI here), in the recipe's order, the plant with a
short ``stop_after_steps``. The bag must hold every state the plant published.
"""
from __future__ import annotations

import ast
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from tether_hil.rig import ros_env
from tether_hil.rig.supervisor import stop_process
from tether_rig import messages

ROOT = Path(__file__).resolve().parents[2]
IGNORED = shutil.ignore_patterns('.venv', '.git', 'build', 'install', 'log', 'runs',
                                 '__pycache__', '*.egg-info', '.pytest_cache')
EXECUTABLES = ('plant', 'controller', 'recorder')
SYSTEM_PATH = '/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin'
BUILD_TIMEOUT_S = 300.0
STEPS = 40  # stop_after_steps of the plant
RUN_TIMEOUT_S = 120.0  # the plant's whole run: start-up, discovery and STEPS lockstep steps
STOP_GRACE_S = 15.0  # controller and recorder after SIGINT (the recorder finalises its bag)
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
ENV_MARK = '@@environment@@'


def recipe() -> list[str]:
    """The command lines of the README's "ROS users" bash block."""
    text = (ROOT / 'README.md').read_text()
    section = text.split('\n## ROS users\n', 1)[1]
    block = re.search(r'```bash\n(.*?)```', section, re.S)
    assert block, 'README: no bash block in "ROS users"'
    return [line for line in block.group(1).splitlines() if line.strip()]


def clean_shell(script: str, cwd: Path, timeout: float) -> subprocess.CompletedProcess:
    """``script`` in bash started with ``env -i``, after sourcing the venv's activate."""
    env = {'PATH': SYSTEM_PATH, 'HOME': os.environ.get('HOME', '/tmp')}
    env.update({k: v for k, v in ros_env.isolated_env().items()
                if k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOG_DIR')})
    activate = Path(sys.prefix) / 'bin' / 'activate'
    args = ['env', '-i'] + [f'{k}={v}' for k, v in env.items()] + [
        'bash', '--noprofile', '--norc', '-c', f'source {shlex.quote(str(activate))}\n{script}']
    return subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


@pytest.fixture(scope='module')
def workspace(tmp_path_factory) -> tuple[Path, dict[str, str]]:
    """A colcon workspace built by the recipe, and the environment its setup.bash leaves."""
    ws = tmp_path_factory.mktemp('colcon_ws')
    shutil.copytree(ROOT, ws / 'src' / 'tether_hil', ignore=IGNORED)
    shell_lines = [line for line in recipe() if not line.startswith('ros2 ')]
    assert [line.split()[0] for line in shell_lines] == ['export', 'colcon', 'source'], \
        shell_lines
    script = 'set -e\n' + '\n'.join(shell_lines) + f'\nprintf %s {ENV_MARK}\nenv -0'
    done = clean_shell(script, ws, BUILD_TIMEOUT_S)
    assert done.returncode == 0 and ENV_MARK in done.stdout, done.stdout + done.stderr
    variables = done.stdout.split(ENV_MARK, 1)[1].split('\0')
    return ws, dict(item.split('=', 1) for item in variables if item)


def test_the_recipe_indexes_the_workspace_then_the_venv(workspace):
    """The venv's activate alone indexes nothing ("AMENT_PREFIX_PATH is not set" from every
    ros2 verb); after the recipe the workspace comes first, then the ROS wheels' venv."""
    ws, env = workspace
    assert env['AMENT_PREFIX_PATH'].split(os.pathsep) == [str(ws / 'install' / 'tether_hil'),
                                                          sys.prefix]
    assert 'PYTHONSAFEPATH' not in env and env['VIRTUAL_ENV'] == sys.prefix


def test_the_recipe_gives_a_complete_ros_shell(workspace):
    """What ``ros2 pkg list`` and ``ros2 interface show sensor_msgs/msg/JointState`` look up:
    the ROS packages of the wheels and this one, in the shell the recipe leaves."""
    ws, env = workspace
    code = ('from ament_index_python.packages import get_package_share_directory as g; '
            'print(g("sensor_msgs")); print(g("tether_hil"))')
    done = subprocess.run(['python', '-c', code], env=env, cwd=ws, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    sensor_msgs, tether_hil = (Path(line) for line in done.stdout.split())
    assert (sensor_msgs / 'msg' / 'JointState.msg').is_file()
    assert tether_hil == ws / 'install' / 'tether_hil' / 'share' / 'tether_hil'


def test_ament_index_resolves_the_installed_package(workspace):
    ws, env = workspace
    code = ('from ament_index_python.packages import get_package_prefix, '
            'get_package_share_directory as share; import tether_sim, sys; '
            'print(get_package_prefix("tether_hil")); print(share("tether_hil")); '
            'print(tether_sim.__file__)')
    out = subprocess.run(['python', '-c', code], env=env, cwd=ws, capture_output=True,
                         text=True, timeout=60, check=True).stdout.split()
    prefix = ws / 'install' / 'tether_hil'
    assert Path(out[0]) == prefix
    share = Path(out[1])
    assert (share / 'package.xml').is_file()
    assert (share / 'config' / 'default.yaml').is_file()
    assert (share / 'launch' / 'tether_hil.launch.py').is_file()
    assert Path(out[2]).is_relative_to(prefix)  # the built copy, not the venv's


def test_launch_file_names_installed_executables(workspace):
    ws, _ = workspace
    launch = ws / 'install' / 'tether_hil' / 'share' / 'tether_hil' / 'launch' \
        / 'tether_hil.launch.py'
    tree = ast.parse(launch.read_text())
    named = {kw.value.value for node in ast.walk(tree) if isinstance(node, ast.Call)
             for kw in node.keywords if kw.arg == 'executable'}
    assert named == set(EXECUTABLES) | {'view'}  # the view node with view:=true
    lib = ws / 'install' / 'tether_hil' / 'lib' / 'tether_hil'
    for exe in named:
        assert os.access(lib / exe, os.X_OK), exe
    declared = {node.args[0].value for node in ast.walk(tree) if isinstance(node, ast.Call)
                and getattr(node.func, 'id', '') == 'DeclareLaunchArgument'}
    assert declared == {'params_file', 'bag_path', 'overwrite', 'stop_after_steps', 'view',
                        'controller', 'pairing_token', 'namespace',
                        'freeze_parameters'}


def ros2_run(line: str, env: dict[str, str]) -> list[str]:
    """The argv ``ros2 run`` would execute for a recipe line ``ros2 run PKG EXE ARGS``."""
    words = shlex.split(line)
    assert words[:2] == ['ros2', 'run'] and len(words) >= 4, line
    package, executable = words[2], words[3]
    for prefix in env['AMENT_PREFIX_PATH'].split(os.pathsep):
        program = Path(prefix) / 'lib' / package / executable
        if os.access(program, os.X_OK):
            return [str(program)] + words[4:]
    pytest.fail(f'ros2 run: no executable {executable} of {package} on AMENT_PREFIX_PATH '
                f'{env["AMENT_PREFIX_PATH"]}')


def test_the_recipe_records_every_state(workspace):
    ws, env = workspace
    lines = [line for line in recipe() if line.startswith('ros2 run ')]
    names = [shlex.split(line)[3] for line in lines]
    assert sorted(names) == sorted(EXECUTABLES) and names[-1] == 'plant', names
    bag_path = ws / re.search(r'bag_path:=(\S+)', lines[names.index('recorder')]).group(1)
    started: dict[str, subprocess.Popen] = {}
    try:
        for name, line in zip(names, lines):
            args = ros2_run(line, env)
            if name == 'plant':
                args += ['-p', f'stop_after_steps:={STEPS}']
            with (ws / f'{name}.log').open('w') as out:
                started[name] = subprocess.Popen(args, cwd=ws, env=env, stdout=out,
                                                 stderr=subprocess.STDOUT,
                                                 stdin=subprocess.DEVNULL)
        try:
            plant_rc = started['plant'].wait(timeout=RUN_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            pytest.fail(f'the plant did not stop after {STEPS} steps within {RUN_TIMEOUT_S} s:'
                        f'\n{logs(ws, names)}')
        codes = {name: stop_process(popen, STOP_GRACE_S)
                 for name, popen in started.items() if name != 'plant'}
    finally:
        for popen in started.values():
            stop_process(popen, STOP_GRACE_S)
    assert (plant_rc, codes) == (0, {'controller': 0, 'recorder': 0}), logs(ws, names)
    for name in names:
        assert f'tether_{name}' in (ws / f'{name}.log').read_text()  # its own node name

    period_ns = 5 * messages.NS_PER_S  # control_period of config/default.yaml
    with Reader(bag_path) as reader:
        conns = [c for c in reader.connections if c.topic == '/' + messages.STATE_TOPIC]
        stamps = {messages.NS_PER_S * m.header.stamp.sec + m.header.stamp.nanosec
                  for m in (TYPESTORE.deserialize_cdr(raw, conns[0].msgtype)
                            for _, _, raw in reader.messages(connections=conns))}
        commands = sum(c.msgcount for c in reader.connections
                       if c.topic == '/' + messages.COMMAND_TOPIC)
    assert stamps == {k * period_ns for k in range(STEPS + 1)}, logs(ws, names)
    assert commands >= STEPS


def logs(ws: Path, names: list[str]) -> str:
    return '\n'.join(f'--- {name}:\n{(ws / f"{name}.log").read_text(errors="replace")}'
                     for name in names)
