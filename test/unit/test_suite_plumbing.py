"""The suite's own plumbing (test/conftest.py, pytest.ini): tiers by directory, the leak check.

Each case runs an inner pytest session on a scratch tree laid out like test/, with the suite's
conftest.py hooks and a copy of its pytest.ini.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

TEST_ROOT = Path(__file__).resolve().parents[1]
INNER_TIMEOUT_S = 120.0
LEAKING = '''
import subprocess


def test_passes_but_leaves_two_processes():
    subprocess.Popen(['sleep', '302'])
    # an orphan in a session of its own: the shell exits at once
    subprocess.run(['sh', '-c', 'setsid sleep 301 >/dev/null 2>&1 &'], check=True)
'''
CLEAN = '''
import subprocess


def test_waits_for_what_it_starts():
    assert subprocess.run(['sleep', '0.1']).returncode == 0
'''


INNER_CONFTEST = f'''
import importlib.util
import sys
from pathlib import Path

spec = importlib.util.spec_from_file_location('suite_conftest', {str(TEST_ROOT / 'conftest.py')!r})
suite = sys.modules['suite_conftest'] = importlib.util.module_from_spec(spec)
spec.loader.exec_module(suite)
suite.TEST_ROOT = Path(__file__).resolve().parent
suite.LEAK_WAIT_S = 1.0
suite.SLOW = frozenset({{'unit/test_paper.py::test_eom_structure'}})
pytest_configure = suite.pytest_configure
pytest_sessionstart = suite.pytest_sessionstart
pytest_collection_modifyitems = suite.pytest_collection_modifyitems
pytest_sessionfinish = suite.pytest_sessionfinish
'''


def inner_session(tree: Path, files: dict[str, str], *args: str,
                  target: str = '') -> subprocess.CompletedProcess:
    """pytest on ``tree`` (or on ``target`` in it, a node id): the suite's hooks (SLOW: one
    test), pytest.ini and ``files``."""
    (tree / 'conftest.py').write_text(INNER_CONFTEST)
    files = {'unit/test_paper.py': 'def test_eom_structure():\n    pass\n', **files}
    shutil.copy(TEST_ROOT.parent / 'pytest.ini', tree / 'pytest.ini')
    for name, text in files.items():
        (tree / name).parent.mkdir(parents=True, exist_ok=True)
        (tree / name).write_text(text)
    return subprocess.run([sys.executable, '-m', 'pytest', '-c', str(tree / 'pytest.ini'),
                           '--rootdir', str(tree), '-q', '-p', 'no:cacheprovider', *args,
                           str(tree / target)], capture_output=True, text=True,
                          timeout=INNER_TIMEOUT_S)


def running(pid: int) -> bool:
    try:
        return Path(f'/proc/{pid}/stat').read_text().split(') ')[1][0] != 'Z'
    except FileNotFoundError:
        return False


def test_a_process_left_running_fails_the_session_names_it_and_is_killed(tmp_path):
    done = inner_session(tmp_path, {'unit/test_leak.py': LEAKING})
    out = done.stdout + done.stderr
    assert '2 passed' in out and done.returncode == 1, out
    assert 'processes left behind' in out, out
    named = dict(re.findall(r'pid (\d+): (sleep 30[12])', out))
    assert sorted(named.values()) == ['sleep 301', 'sleep 302'], out
    assert not any(running(int(pid)) for pid in named), out


def test_a_session_that_waits_for_its_processes_passes(tmp_path):
    done = inner_session(tmp_path, {'unit/test_clean.py': CLEAN})
    out = done.stdout + done.stderr
    assert done.returncode == 0 and 'left behind' not in out, out


@pytest.mark.parametrize('expression, selected', [
    ('not ros and not slow', ['unit/test_a.py::test_core', 'replay/test_c.py::test_bag']),
    ('ros', ['ros/test_b.py::test_node']),
    ('slow', ['unit/test_paper.py::test_eom_structure']),
    ('unit', ['unit/test_a.py::test_core', 'unit/test_paper.py::test_eom_structure']),
])
def test_markers_come_from_the_directory_and_the_slow_list(tmp_path, expression, selected):
    files = {'unit/test_a.py': 'def test_core():\n    pass\n',
             'ros/test_b.py': 'def test_node():\n    pass\n',
             'replay/test_c.py': 'def test_bag():\n    pass\n'}
    done = inner_session(tmp_path, files, '--collect-only', '-m', expression)
    ids = sorted(os.path.relpath(tmp_path / line.split('::')[0], tmp_path) + '::'
                 + line.split('::', 1)[1] for line in done.stdout.splitlines()
                 if '::' in line)
    assert ids == sorted(selected), done.stdout + done.stderr


def test_an_unregistered_marker_is_refused(tmp_path):
    files = {'unit/test_typo.py': 'import pytest\n\n\n@pytest.mark.slwo\n'
                                  'def test_typo():\n    pass\n'}
    done = inner_session(tmp_path, files)
    assert done.returncode != 0 and "'slwo' not found in `markers`" in done.stdout, done.stdout


PAPER_TESTS = 'def test_eom_structure():\n    pass\n\n\ndef test_other():\n    pass\n'


def test_one_test_of_a_module_with_a_slow_one_can_be_run_by_its_node_id(tmp_path):
    """``./dev test test/unit/test_paper.py::test_other``: the SLOW entry beside it is not
    collected, and not stale."""
    done = inner_session(tmp_path, {'unit/test_paper.py': PAPER_TESTS},
                         target='unit/test_paper.py::test_other')
    assert done.returncode == 0 and '1 passed' in done.stdout, done.stdout + done.stderr


def test_a_slow_entry_naming_no_test_of_a_collected_module_is_an_error(tmp_path):
    done = inner_session(tmp_path, {'unit/test_paper.py': 'def test_renamed():\n    pass\n'})
    assert done.returncode != 0, done.stdout + done.stderr
    assert "SLOW names tests that do not exist: ['unit/test_paper.py::test_eom_structure']" \
        in done.stdout + done.stderr
