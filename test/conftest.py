"""Session-wide ROS isolation, test tiers, a leak check and node subprocesses for the suite.

``pytest_configure`` applies :func:`tether_hil.rig.ros_env.isolated_env` to ``os.environ``
before any test runs, so rclpy in this process and every node it starts discover only each
other: localhost, a ROS_DOMAIN_ID reserved for this session, logs in a temporary folder.

Tiers: every test gets the marker of its directory (``unit``, ``ros``, ``replay``) and the
tests in ``SLOW`` get ``slow`` (pytest.ini describes them). Leaks: the session puts a token
in ``SESSION_VAR`` of the environment every process it starts inherits; at the end, any
process still running with that token, or below this one, fails the session, named, and
is then killed. Signals: SIGINT and SIGTERM get the dispositions the tests rely on, even
when the suite runs as a background job (``stop_signal_dispositions``).
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path
from typing import Callable, Iterator, Optional

import pytest

from tether_hil.rig import ros_env
from tether_hil.rig.supervisor import Child, Supervisor, stop_process

STOP_GRACE_S = 5.0  # SIGINT, then SIGKILL after this long
PROGRAM_STOP_GRACE_S = 90.0  # a program stopping its own nodes (15 s each) and its bag

TEST_ROOT = Path(__file__).resolve().parent
TIERS = ('unit', 'ros', 'replay')  # directory under test/ = marker
# Tests that took 10 s or more on the 2 cores at load 1-3 (./dev test --durations=0), as
# 'path under test/::name' (name with its parameters, or without for all of them; the path
# alone for a whole module).
SLOW = frozenset({
    'unit/test_paper.py::test_eom_structure',
    'unit/test_engine.py::test_an_unreachable_scheduler_is_one_line_exit_2',
    'unit/test_engine_cluster.py',
    'unit/test_figures_readable.py::test_compare_shows_the_first_orbits_and_no_legend_on_data',
    'unit/test_figures_readable.py::test_roa_legends_stay_off_the_samples',
    'unit/test_figures_readable.py::test_campaign_dispersions_have_units_and_law_colours',
    'unit/test_cross_cpu.py',
    'unit/test_pump_bound.py::test_pump_meets_its_bound_on_a_generated_configuration',
    'unit/test_optimal_hold.py::test_the_viable_optimum_holds_the_target_inside_the_path_bounds',
    'unit/test_optimal_hold.py::test_the_reach_alone_ends_unviable_and_the_hold_does_not',
    'unit/test_optimal_hold.py::test_minimum_energy_with_a_hold_keeps_the_target_over_the_tail',
    'unit/test_mpc.py::test_mpc_reaches_the_box_near_its_own_bound_inside_the_constraints',
    'unit/test_mpc.py::test_mpc_replays_bit_for_bit_and_a_changed_command_fails',
    'ros/test_mpc_run.py',
    'ros/test_bench_quick.py',
    'ros/test_run_failures.py::test_the_run_stops_says_why_and_leaves_a_bag[stop controller]',
    'ros/test_run_failures.py::test_the_run_stops_says_why_and_leaves_a_bag[stop plant]',
    'ros/test_plant_realtime.py::test_controller_killed_and_restarted_mid_run',
    'ros/test_hil_run.py::test_two_lockstep_runs_record_identical_messages',
    'ros/test_hil_run.py::test_lockstep_run_equals_offline_simulation',
    'ros/test_hil_run.py::test_faulted_lockstep_run_equals_offline_simulation',
    'ros/test_loop.py::test_lockstep_loop_is_the_offline_simulation',
    'ros/test_view.py::test_run_with_view_records_markers_and_passes_bag_check',
    'ros/test_plant_rate.py::test_own_clock_realtime_run_passes_its_replay',
    'ros/test_inprocess.py::test_in_process_run_holds_every_state_and_command',
    'ros/test_external_controller.py',
    'ros/test_namespace.py::test_two_rigs_in_one_domain_each_record_only_their_own',
    'ros/test_parameter_changes.py::'
    'test_a_live_tuning_of_the_controller_is_recorded_and_passes_bag_check',
    'ros/test_parameter_changes.py::'
    'test_a_tiny_command_timeout_set_in_a_realtime_run_is_recorded_and_replayed',
    'ros/test_foreign_traffic.py',
})
SESSION_VAR = 'TETHER_HIL_TEST_SESSIONS'  # ':'-separated tokens of the enclosing sessions
SESSION_TOKEN = uuid.uuid4().hex
# Helpers the Python runtime starts for itself and ends with the interpreter.
RUNTIME_HELPERS = ('multiprocessing.resource_tracker', 'multiprocessing.forkserver')
LEAK_WAIT_S = 10.0  # a process stopping by itself (its parent stopped) may take this long


def pytest_configure(config: pytest.Config) -> None:
    ros_env.isolate_this_process()
    os.environ[SESSION_VAR] = ':'.join(
        [t for t in os.environ.get(SESSION_VAR, '').split(':') if t] + [SESSION_TOKEN])


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark each test with its directory's tier, and ``slow`` when listed in ``SLOW``; a
    ``SLOW`` entry that matches no test of a module collected whole is an error (renamed
    test), not one of a module named by node id (``path::test``), where it was left out."""
    modules, matched = set(), set()
    for item in items:
        try:
            rel = item.path.resolve().relative_to(TEST_ROOT)
        except ValueError:
            continue
        if rel.parts[0] in TIERS:
            item.add_marker(rel.parts[0])
        module = rel.as_posix()
        modules.add(module)
        keys = {module, f'{module}::{item.name}', f'{module}::{item.originalname}'} & SLOW
        if keys:
            item.add_marker('slow')
            matched |= keys
    narrowed = set()
    for arg in config.args:
        path, by_id, _ = arg.partition('::')
        if by_id:
            try:
                narrowed.add((config.invocation_params.dir / path).resolve()
                             .relative_to(TEST_ROOT).as_posix())
            except ValueError:
                continue
    stale = sorted(s for s in SLOW - matched if s.split('::')[0] in modules - narrowed)
    if stale:
        raise pytest.UsageError(f'test/conftest.py SLOW names tests that do not exist: {stale}')


def pytest_sessionstart(session: pytest.Session) -> None:
    missing = sorted(s for s in SLOW if not (TEST_ROOT / s.split('::')[0]).is_file())
    if missing:
        raise pytest.UsageError(f'test/conftest.py SLOW names missing test files: {missing}')


def _processes() -> dict[int, tuple[int, str, bool]]:
    """pid -> (ppid, command line, started by this session) of every readable process."""
    out = {}
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / 'stat').read_text()
            cmdline = (entry / 'cmdline').read_bytes()
            environ = (entry / 'environ').read_bytes()
        except OSError:  # gone meanwhile, or not ours to read
            continue
        fields = stat[stat.rindex(')') + 2:].split()
        if fields[0] == 'Z' or not cmdline:  # a zombie, or a kernel thread
            continue
        ours = any(var.startswith(f'{SESSION_VAR}='.encode())
                   and SESSION_TOKEN in var.decode(errors='replace').split('=', 1)[1].split(':')
                   for var in environ.split(b'\0'))
        out[int(entry.name)] = (int(fields[1]), cmdline.replace(b'\0', b' ').decode(
            errors='replace').strip(), ours)
    return out


def left_running() -> dict[int, str]:
    """pid -> command line of each process the session started that still runs: those
    carrying the session's token and this process's descendants (runtime helpers aside)."""
    procs = _processes()
    me = os.getpid()

    def below_me(pid: int) -> bool:
        seen = set()
        while pid > 1 and pid not in seen:
            seen.add(pid)
            pid = procs[pid][0] if pid in procs else 0
            if pid == me:
                return True
        return False

    return {pid: args for pid, (_, args, ours) in procs.items()
            if pid != me and (ours or below_me(pid))
            and not any(helper in args for helper in RUNTIME_HELPERS)}


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    """Fail the session, naming them, if processes it started are still running."""
    deadline = time.monotonic() + LEAK_WAIT_S
    leaked = left_running()
    while leaked and time.monotonic() < deadline:
        time.sleep(0.2)
        leaked = left_running()
    if not leaked:
        return
    reporter = session.config.pluginmanager.get_plugin('terminalreporter')
    lines = [f'{len(leaked)} process(es) started by this test session still running '
             f'{LEAK_WAIT_S:g} s after the last test (killed now):'] + [
        f'  pid {pid}: {args}' for pid, args in sorted(leaked.items())]
    if reporter is not None:
        reporter.write_sep('=', 'processes left behind', red=True, bold=True)
        for line in lines:
            reporter.write_line(line, red=True)
    else:
        print('\n'.join(lines), file=sys.stderr)
    for pid in leaked:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    session.exitstatus = pytest.ExitCode.TESTS_FAILED


def pytest_report_header(config: pytest.Config) -> list[str]:
    import tether_sim
    return [f'tether_sim from {Path(tether_sim.__file__).parent}',
            f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]} '
            f'ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"]} '
            f'ROS_LOG_DIR={os.environ["ROS_LOG_DIR"]}']


@pytest.fixture(scope='session', autouse=True)
def stop_signal_dispositions() -> Iterator[None]:
    """SIGINT as Python's ``default_int_handler`` and SIGTERM at its default action in this
    process, whatever the suite inherited (a shell starts a background job, ``./dev test &``
    or ``nohup``, with SIGINT ignored): the tests signal this process and its children and
    rely on both. The inherited dispositions come back at the end."""
    previous = {signal.SIGINT: signal.signal(signal.SIGINT, signal.default_int_handler),
                signal.SIGTERM: signal.signal(signal.SIGTERM, signal.SIG_DFL)}
    yield
    for signum, handler in previous.items():
        signal.signal(signum, handler)


@pytest.fixture
def run_program() -> Callable[..., subprocess.CompletedProcess]:
    """``run_program(args, timeout)``: run a program to its end, output captured.

    On a timeout, Ctrl-C or a test failure meanwhile it gets SIGINT first, so a program
    that starts node processes of its own (``tether-hil run``, the benchmarks) stops them,
    and SIGKILL only after ``PROGRAM_STOP_GRACE_S``.
    """
    def run(args: list[str], timeout: float) -> subprocess.CompletedProcess:
        popen = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True)
        try:
            out, err = popen.communicate(timeout=timeout)
        except BaseException:
            stop_process(popen, PROGRAM_STOP_GRACE_S)
            raise
        return subprocess.CompletedProcess(args, popen.returncode, out, err)
    return run


@pytest.fixture
def start_node(tmp_path: Path) -> Iterator:
    """``start_node('plant', params_file, *ros_args)`` runs a console script of the package.

    The script is looked up next to ``sys.executable`` (``pip install .`` puts it in the
    venv's bin/). It runs under a :class:`tether_hil.rig.supervisor.Supervisor` (its own
    session, log in ``tmp_path``, it follows this process), which stops every process
    started here, and only those, at teardown (SIGINT, SIGKILL after ``STOP_GRACE_S``).
    """
    with Supervisor(tmp_path / 'logs', grace_s=STOP_GRACE_S) as supervisor:
        def start(executable: str, params_file: Optional[Path] = None,
                  *ros_args: str) -> Child:
            program = Path(sys.executable).parent / executable
            if not program.exists():
                pytest.fail(f'{program} not found: the package is not installed in this '
                            'environment; run the tests with ./dev test')
            args = [str(program), '--ros-args']
            if params_file is not None:
                args += ['--params-file', str(params_file)]
            return supervisor.start(executable, args + list(ros_args), node=True)

        yield start
