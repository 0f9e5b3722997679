"""Nothing hangs (issue 24): a --scheduler that is a silent listener or an HTTP server, a FIFO
as the params file or the campaign file, an oversized or deeply nested campaign file, and a
publisher that keeps the run's final drain busy. Each is refused (or ends) within a bound
that holds on a loaded machine, in one line."""
from __future__ import annotations

import contextlib
import http.server
import os
import socket
import threading
import time
from pathlib import Path

import pytest
import yaml

from tether_hil.cli import main
from tether_hil.offline.engine import Engine, EngineSettings
from tether_hil.rig import run
from tether_rig.errors import ConfigError
from tether_rig.params import MAX_FILE_BYTES, check_params_file, read_params_file

ROOT = Path(__file__).resolve().parents[2]
PROMISED_S = 10.0  # README: a scheduler that does not answer is one line within 10 s


@contextlib.contextmanager
def silent_listener():
    """A TCP listener that accepts every connection and never sends a byte."""
    server = socket.create_server(('127.0.0.1', 0))
    held, stop = [], threading.Event()

    def accept() -> None:
        server.settimeout(0.1)
        while not stop.is_set():
            try:
                held.append(server.accept()[0])
            except OSError:
                continue
    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    try:
        yield f'tcp://127.0.0.1:{server.getsockname()[1]}'
    finally:
        stop.set()
        thread.join(5)
        for conn in held:
            conn.close()
        server.close()


@contextlib.contextmanager
def http_server():
    server = http.server.ThreadingHTTPServer(('127.0.0.1', 0),
                                             http.server.SimpleHTTPRequestHandler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f'tcp://127.0.0.1:{server.server_address[1]}'
    finally:
        server.shutdown()
        server.server_close()


@pytest.mark.parametrize('server', [silent_listener, http_server],
                         ids=['silent listener', 'HTTP server'])
def test_a_scheduler_that_is_no_dask_scheduler_is_one_line_within_10_s(server):
    with server() as address:
        start = time.monotonic()
        with pytest.raises(ConfigError) as err:
            with Engine(EngineSettings(scheduler=address)):
                pass
        elapsed = time.monotonic() - start
    assert elapsed < PROMISED_S, elapsed
    text = str(err.value)
    assert text.startswith(f'scheduler {address}: no dask scheduler answered within ') \
        and '\n' not in text, text


@pytest.fixture
def fifo(tmp_path) -> Path:
    path = tmp_path / 'fifo.yaml'
    os.mkfifo(path)
    return path


def test_a_fifo_as_the_params_file_is_refused_at_once(fifo, capsys):
    start = time.monotonic()
    for read in (read_params_file, check_params_file):  # the tools' and the nodes' reader
        with pytest.raises(ConfigError, match=f"params file '{fifo}': not a regular file "
                                              r'\(a FIFO\)'):
            read(fifo)
    assert main(['simulate', '--params-file', str(fifo), '--orbits', '0.1']) == 2
    assert 'not a regular file (a FIFO)' in capsys.readouterr().err
    assert time.monotonic() - start < 5.0


def test_a_fifo_as_the_campaign_file_is_refused_at_once(fifo, tmp_path, capsys):
    start = time.monotonic()
    assert main(['campaign', str(fifo), '-o', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert err.splitlines() == [f"tether-hil: error: campaign file '{fifo}': not a regular "
                                'file (a FIFO); give a YAML file'], err
    assert time.monotonic() - start < 5.0


def base_campaign(tmp_path: Path) -> dict:
    return {'params_file': str(ROOT / 'config' / 'default.yaml'), 'samples': 2,
            'horizon_orbits': 1.0,
            'dispersions': {'subsatellite_mass': {'distribution': 'normal',
                                                  'relative': 0.05}}}


def test_a_12_mb_campaign_file_is_refused_unread(tmp_path, capsys):
    path = tmp_path / 'big.yaml'
    text = yaml.safe_dump(base_campaign(tmp_path))
    path.write_text(text + '#' + 'x' * (12 * 10 ** 6) + '\n')
    assert main(['campaign', str(path), '-o', str(tmp_path / 'out')]) == 2
    assert capsys.readouterr().err.splitlines() == [
        f"tether-hil: error: campaign file '{path}': larger than {MAX_FILE_BYTES} bytes, the "
        'bound the tools read (a campaign file is a few kB)']
    assert not (tmp_path / 'out').exists()


def test_a_deeply_nested_campaign_file_is_refused_by_name_exit_2(tmp_path, capsys):
    path = tmp_path / 'deep.yaml'
    path.write_text(yaml.safe_dump(base_campaign(tmp_path)) + 'target: '
                    + '[' * 50_000 + ']' * 50_000 + '\n')
    assert main(['campaign', str(path), '-o', str(tmp_path / 'out')]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        f"tether-hil: error: campaign file '{path}': nested deeper than 16 levels"), lines


# --- the run's final drain ------------------------------------------------------------------

class Steps:
    """A RecordedProgress stand-in: the last recorded state, advanced by ``advance``."""

    def __init__(self) -> None:
        self.step = 0
        self.advancing = False

    def poll(self) -> int:
        if self.advancing:
            self.step += 1
        return self.step


@contextlib.contextmanager
def growing(path: Path, seconds: float):
    """Append to ``path`` every 50 ms for ``seconds`` (a publisher that keeps publishing)."""
    stop = threading.Event()

    def grow() -> None:
        end = time.monotonic() + seconds
        while not stop.is_set() and time.monotonic() < end:
            with open(path, 'ab') as f:
                f.write(b'x' * 100)
            time.sleep(0.05)
    thread = threading.Thread(target=grow, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join(5)


def test_a_publisher_that_keeps_publishing_cannot_hold_the_drain(tmp_path):
    (tmp_path / 'b_0.mcap').write_bytes(b'')
    with growing(tmp_path / 'b_0.mcap', seconds=120.0):
        start = time.monotonic()
        late = run.drain(tmp_path, Steps())
        elapsed = time.monotonic() - start
    assert run.DRAIN_STATES_S <= elapsed < run.DRAIN_STATES_S + 5.0, elapsed
    assert late is not None and 'still growing' in late and 'without a new state' in late


def test_the_drain_waits_for_a_recorder_catching_up_on_states(tmp_path):
    (tmp_path / 'b_0.mcap').write_bytes(b'')
    steps = Steps()
    steps.advancing = True  # the recorder writes the loop's states: not a rogue
    with growing(tmp_path / 'b_0.mcap', seconds=run.DRAIN_STATES_S + 2.0):
        start = time.monotonic()
        late = run.drain(tmp_path, steps)
        elapsed = time.monotonic() - start
    assert late is None
    assert elapsed >= run.DRAIN_STATES_S + 2.0
