"""``tether-hil view``: the page of a committed bag, its data, and the server answering."""
import json
import math
import os
import select
import signal
import subprocess
import sys
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from tether_hil.analysis.replay.record import load_run
from tether_hil.cli import main
from tether_hil.present.scene import M_PER_KM, subsatellite_position
from tether_hil.present.web import MAX_POINTS, ViewServer, page_data, page_html, sample_indices

BAG = Path(__file__).resolve().parents[2] / 'bags' / 'centre_manifold'
SERVE_TIMEOUT_S = 60.0


@pytest.fixture(scope='module')
def data():
    return page_data(BAG)


def test_sample_indices_keep_the_ends_and_the_limit():
    assert sample_indices(5, 10).tolist() == [0, 1, 2, 3, 4]
    picked = sample_indices(10_001, 100)
    assert len(picked) == 100 and picked[0] == 0 and picked[-1] == 10_000
    assert np.all(np.diff(picked) > 0)


def test_page_data_is_the_bag_seen_by_the_view(data):
    run = load_run(BAG)
    assert data['steps'] == len(run.truth)
    assert data['law'] == 'centre_manifold' and data['equilibrium'] == 'outward'
    n = len(data['orbits'])
    assert n == min(MAX_POINTS, data['steps'])
    assert all(len(data[k]) == n for k in ('phi_deg', 'theta_offset_deg', 'length_error_m',
                                           'tension_n', 'subsatellite_km'))
    assert data['orbits'][0] == 0.0 and data['orbits'][-1] == pytest.approx(5.0, rel=1e-3)
    assert data['phi_deg'][0] == pytest.approx(math.degrees(run.truth[0][0]))
    np.testing.assert_allclose(data['subsatellite_km'][-1],
                               subsatellite_position(run.truth[-1]) / M_PER_KM, atol=1e-6)
    assert data['length_error_m'][-1] == pytest.approx(run.truth[-1][4] - 20_000.0)
    tension = [t for t in data['tension_n'] if t is not None]
    assert data['tension_n'][0] is None and len(tension) == n - 1
    assert data['tension_min_n'] <= min(tension) <= max(tension) <= data['tension_max_n']


def test_the_page_inlines_the_data_and_needs_no_network(data):
    page = page_html(data)
    start = page.index('const DATA = ') + len('const DATA = ')
    inlined = json.JSONDecoder().raw_decode(page[start:])[0]
    assert inlined == data
    assert 'http://' not in page and 'https://' not in page  # no CDN: a closed network


def get(url: str) -> tuple[int, str, bytes]:
    try:
        with urllib.request.urlopen(url, timeout=10) as r:
            return r.status, r.headers['Content-Type'], r.read()
    except urllib.error.HTTPError as err:
        return err.code, err.headers['Content-Type'], err.read()


def test_the_server_answers_with_the_page_and_the_data(data):
    with ViewServer(data, port=0) as server:
        status, kind, body = get(server.url)
        assert status == 200 and kind.startswith('text/html')
        assert body.decode() == page_html(data)
        status, kind, body = get(server.url + 'data.json')
        assert status == 200 and kind == 'application/json'
        assert json.loads(body) == data
        assert get(server.url + 'nothing')[0] == 404


def test_the_view_verb_serves_until_interrupted():
    popen = subprocess.Popen([sys.executable, '-m', 'tether_hil.cli', 'view', str(BAG),
                              '--port', '0'], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, env=os.environ | {'PYTHONUNBUFFERED': '1'})
    try:
        ready, _, _ = select.select([popen.stdout], [], [], SERVE_TIMEOUT_S)
        assert ready, f'no URL from tether-hil view in {SERVE_TIMEOUT_S:g} s'
        line = popen.stdout.readline()  # the verb prints its URL once it serves
        assert 'serving' in line, line
        url = line.split(' on ', 1)[1].split()[0]
        status, _, body = get(url + 'data.json')
        assert status == 200 and json.loads(body)['steps'] > 0
        popen.send_signal(signal.SIGINT)
        assert popen.wait(timeout=SERVE_TIMEOUT_S) == 0
    finally:
        if popen.poll() is None:
            popen.kill()
            popen.wait()
        popen.stdout.close()
        popen.stderr.close()


def test_view_writes_the_page_or_refuses_a_folder_that_is_no_bag(tmp_path, capsys):
    out = tmp_path / 'page.html'
    assert main(['view', str(BAG), '-o', str(out)]) == 0
    assert 'const DATA = {' in out.read_text()
    assert main(['view', str(tmp_path), '-o', str(tmp_path / 'x.html')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('tether-hil: error:') and str(tmp_path) in err[0]
    assert not (tmp_path / 'x.html').exists()
