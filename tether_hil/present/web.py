"""``tether-hil view BAG``: a bag as one self-contained web page, served on this machine.

The page (plain JavaScript and canvas, no external script: it opens on a closed network)
shows the 3-D scene of :mod:`tether_hil.present.scene` (main satellite, tether, subsatellite and
its trail in the orbital frame, km; drag to turn it, the slider or Play to move in time) and
four plots against orbits: phi, theta - theta_eq, l - l* and the tension magnitude -T
applied, with the band's limits. The data (:func:`page_data`: the bag's true states, at
most ``MAX_POINTS`` of them, evenly spaced) is inlined in the page and also served as
``/data.json``.
"""
from __future__ import annotations

import json
import math
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any, Optional

import numpy as np

from tether_hil.present.scene import M_PER_KM, subsatellite_position
from tether_hil.present.view import view_signals
from tether_rig.errors import ConfigError

MAX_POINTS = 2000  # samples of the run on the page: enough for a plot, small for a page
PAGE_PATHS = ('/', '/index.html')
DATA_PATH = '/data.json'
_DATA_MARK = '/*__TETHER_HIL_DATA__*/null'


def sample_indices(count: int, limit: int = MAX_POINTS) -> np.ndarray:
    """At most ``limit`` indices into ``count`` samples, evenly spaced, first and last kept."""
    if count <= limit:
        return np.arange(count)
    return np.unique(np.round(np.linspace(0, count - 1, limit)).astype(int))


def page_data(directory: Path) -> dict[str, Any]:
    """What the page shows of the bag at ``directory`` (JSON-able; a missing value: None)."""
    from tether_hil.analysis.replay.record import configs, run_from_bag
    from tether_hil.bag import read_bag

    run = run_from_bag(read_bag(directory))
    if not len(run.state_stamps_ns):
        raise ConfigError(f'{directory}: the bag holds no states')
    plant, law = configs(run)
    system, limits = plant.system, plant.limits
    truth = run.truth
    picked = sample_indices(len(truth))
    rows = [view_signals(truth[k], run.applied[k], system, limits) for k in picked]
    columns = list(zip(*rows))

    def finite(values) -> list[Optional[float]]:
        return [float(v) if math.isfinite(v) else None for v in values]

    tension = finite(columns[3])
    if picked[0] == 0:
        tension[0] = None  # the first state: no tension held yet
    elapsed_s = (run.state_stamps_ns[picked] - run.state_stamps_ns[0]) / 1e9
    return {
        'bag': str(directory),
        'law': law.config.law,
        'equilibrium': system.equilibrium,
        'steps': int(len(truth)),
        'nominal_length_km': system.nominal_length / M_PER_KM,
        'tension_min_n': limits.tension_min,
        'tension_max_n': limits.tension_max,
        'orbits': finite(elapsed_s / system.orbit_period),
        'phi_deg': finite(np.degrees(columns[0])),
        'theta_offset_deg': finite(np.degrees(columns[1])),
        'length_error_m': finite(columns[2]),
        'tension_n': tension,
        'subsatellite_km': [[round(float(c), 6) for c in subsatellite_position(truth[k])
                             / M_PER_KM] for k in picked],
    }


def page_html(data: dict[str, Any]) -> str:
    """The page with ``data`` inlined."""
    text = json.dumps(data, allow_nan=False).replace('</', '<\\/')
    return PAGE.replace(_DATA_MARK, text)


class ViewServer:
    """An HTTP server of one bag's page on ``host:port`` (0: a free port), in a thread."""

    def __init__(self, data: dict[str, Any], host: str = '127.0.0.1', port: int = 0) -> None:
        page = page_html(data).encode()
        body = json.dumps(data, allow_nan=False).encode()

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:  # noqa: N802 (the http.server name)
                path = self.path.split('?', 1)[0]
                if path in PAGE_PATHS:
                    self._send(200, 'text/html; charset=utf-8', page)
                elif path == DATA_PATH:
                    self._send(200, 'application/json', body)
                else:
                    self._send(404, 'text/plain; charset=utf-8', b'not found\n')

            def _send(self, code: int, kind: str, content: bytes) -> None:
                self.send_response(code)
                self.send_header('Content-Type', kind)
                self.send_header('Content-Length', str(len(content)))
                self.send_header('Cache-Control', 'no-store')
                self.end_headers()
                self.wfile.write(content)

            def log_message(self, format: str, *args: Any) -> None:
                pass  # no line per request on the terminal

        try:
            self._server = ThreadingHTTPServer((host, port), Handler)
        except OSError as err:
            raise ConfigError(f'--host {host} --port {port}: cannot serve there '
                              f'({err.strerror or err})') from None
        self._thread = threading.Thread(target=self._server.serve_forever,
                                        name='tether-hil view', daemon=True)

    @property
    def url(self) -> str:
        host, port = self._server.server_address[:2]
        return f'http://{host}:{port}/'

    def start(self) -> 'ViewServer':
        self._thread.start()
        return self

    def close(self) -> None:
        self._server.shutdown()
        self._server.server_close()
        self._thread.join()

    def __enter__(self) -> 'ViewServer':
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()


PAGE = r'''<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>tether_hil view</title>
<style>
body { margin: 0; font: 13px sans-serif; background: #15181d; color: #d8dde6; }
header { padding: 6px 12px; background: #20252d; }
header b { color: #fff; }
main { display: flex; gap: 8px; padding: 8px; }
#scene { background: #0b0d10; border: 1px solid #333; cursor: grab; }
#plots { display: grid; grid-template-columns: 1fr 1fr; gap: 8px; flex: 1; }
#plots canvas { background: #0b0d10; border: 1px solid #333; width: 100%; }
#controls { padding: 0 12px 8px; display: flex; gap: 10px; align-items: center; }
#time { flex: 1; }
#readout { font-family: monospace; }
</style></head>
<body>
<header><b>tether_hil</b> &mdash; <span id="title"></span></header>
<div id="controls"><button id="play">Play</button>
<input id="time" type="range" min="0" value="0"><span id="readout"></span></div>
<main><canvas id="scene" width="560" height="560"></canvas>
<div id="plots"><canvas id="p0" width="420" height="270"></canvas>
<canvas id="p1" width="420" height="270"></canvas>
<canvas id="p2" width="420" height="270"></canvas>
<canvas id="p3" width="420" height="270"></canvas></div></main>
<script>
"use strict";
const DATA = /*__TETHER_HIL_DATA__*/null;
const N = DATA.orbits.length, L = DATA.nominal_length_km;
let index = N - 1, yaw = 0.6, pitch = 0.35, playing = null;
document.getElementById('title').textContent =
  `${DATA.bag}: ${DATA.law} law, ${DATA.equilibrium} equilibrium, ${DATA.steps} states, ` +
  `l* = ${L} km, band ${DATA.tension_min_n}..${DATA.tension_max_n} N`;
const slider = document.getElementById('time');
slider.max = N - 1; slider.value = index;

function project(p, cx, cy, s) {
  // screen right = y (along-track), up = x (local vertical), out = z (orbit normal)
  const r = p[1], u = p[0], o = p[2];
  const r1 = r * Math.cos(yaw) + o * Math.sin(yaw), o1 = -r * Math.sin(yaw) + o * Math.cos(yaw);
  const u2 = u * Math.cos(pitch) - o1 * Math.sin(pitch);
  return [cx + s * r1, cy - s * u2];
}

function drawScene() {
  const c = document.getElementById('scene'), g = c.getContext('2d');
  const w = c.width, h = c.height, s = 0.36 * Math.min(w, h) / L;
  const up = DATA.equilibrium === 'inward' ? -1 : 1;
  const centre = project([up * L / 2, 0, 0], 0, 0, s);
  const cx = w / 2 - centre[0], cy = h / 2 - centre[1];
  g.clearRect(0, 0, w, h);
  const O = project([0, 0, 0], cx, cy, s);
  const axes = [[[L, 0, 0], '#e44', 'x radial'], [[0, L, 0], '#4c4', 'y along-track'],
                [[0, 0, L], '#56f', 'z orbit normal']];
  g.lineWidth = 1.5; g.font = '12px sans-serif';
  for (const [tip, colour, name] of axes) {
    const P = project(tip, cx, cy, s);
    g.strokeStyle = colour; g.fillStyle = colour;
    g.beginPath(); g.moveTo(O[0], O[1]); g.lineTo(P[0], P[1]); g.stroke();
    g.fillText(name, P[0] + 4, P[1] - 4);
  }
  const pts = DATA.subsatellite_km;
  const first = Math.max(0, index - 400);
  for (let k = first + 1; k <= index; k++) {
    const a = project(pts[k - 1], cx, cy, s), b = project(pts[k], cx, cy, s);
    g.strokeStyle = `rgba(255,153,26,${((k - first) / (index - first + 1)).toFixed(3)})`;
    g.lineWidth = 1.2;
    g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.stroke();
  }
  const S = project(pts[index], cx, cy, s);
  g.strokeStyle = '#e6e633'; g.lineWidth = 2;
  g.beginPath(); g.moveTo(O[0], O[1]); g.lineTo(S[0], S[1]); g.stroke();
  g.fillStyle = '#bfbfcc'; g.beginPath(); g.arc(O[0], O[1], 9, 0, 2 * Math.PI); g.fill();
  g.fillStyle = '#ff991a'; g.beginPath(); g.arc(S[0], S[1], 6, 0, 2 * Math.PI); g.fill();
  g.fillStyle = '#d8dde6';
  g.fillText('main satellite', O[0] + 12, O[1] + 4);
  g.fillText('subsatellite', S[0] + 9, S[1] + 4);
  g.fillText('orbital frame, km (drag to turn)', 8, h - 8);
  drawInset(g, pts, first, 10, 28, 180);
}

function drawInset(g, pts, first, x, y, size) {
  // the subsatellite seen from above: along-track y right, orbit normal z up, magnified
  let m = 1e-9;
  for (let k = 0; k < N; k++) m = Math.max(m, Math.abs(pts[k][1]), Math.abs(pts[k][2]));
  const s = 0.45 * size / m, cx = x + size / 2, cy = y + size / 2;
  g.strokeStyle = '#333'; g.lineWidth = 1; g.strokeRect(x, y, size, size);
  g.beginPath(); g.moveTo(x, cy); g.lineTo(x + size, cy); g.moveTo(cx, y);
  g.lineTo(cx, y + size); g.stroke();
  for (let k = first + 1; k <= index; k++) {
    g.strokeStyle = `rgba(255,153,26,${((k - first) / (index - first + 1)).toFixed(3)})`;
    g.beginPath(); g.moveTo(cx + s * pts[k - 1][1], cy - s * pts[k - 1][2]);
    g.lineTo(cx + s * pts[k][1], cy - s * pts[k][2]); g.stroke();
  }
  g.fillStyle = '#ff991a'; g.beginPath();
  g.arc(cx + s * pts[index][1], cy - s * pts[index][2], 4, 0, 2 * Math.PI); g.fill();
  g.fillStyle = '#d8dde6';
  g.fillText(`from above: y, z within ${m.toPrecision(3)} km`, x, y - 6);
}

const PLOTS = [
  ['p0', 'phi [deg]', DATA.phi_deg, []],
  ['p1', 'theta - theta_eq [deg]', DATA.theta_offset_deg, []],
  ['p2', 'l - l* [m]', DATA.length_error_m, []],
  ['p3', 'tension -T [N] and band', DATA.tension_n, [DATA.tension_min_n, DATA.tension_max_n]],
];

function drawPlot(id, title, ys, band) {
  const c = document.getElementById(id), g = c.getContext('2d');
  const w = c.width, h = c.height, left = 56, right = 10, top = 22, bottom = 30;
  const xs = DATA.orbits;
  let lo = Infinity, hi = -Infinity;
  for (const y of ys.concat(band)) if (y !== null) { lo = Math.min(lo, y); hi = Math.max(hi, y); }
  if (!(hi > lo)) { lo -= 1; hi += 1; }
  const pad = 0.06 * (hi - lo); lo -= pad; hi += pad;
  const x0 = xs[0], x1 = xs[N - 1] > xs[0] ? xs[N - 1] : xs[0] + 1;
  const X = x => left + (w - left - right) * (x - x0) / (x1 - x0);
  const Y = y => top + (h - top - bottom) * (hi - y) / (hi - lo);
  g.clearRect(0, 0, w, h);
  g.fillStyle = '#d8dde6'; g.font = '12px sans-serif';
  g.fillText(title, left, 15);
  g.strokeStyle = '#333'; g.lineWidth = 1;
  for (let i = 0; i <= 4; i++) {
    const y = lo + (hi - lo) * i / 4, x = x0 + (x1 - x0) * i / 4;
    g.beginPath(); g.moveTo(left, Y(y)); g.lineTo(w - right, Y(y)); g.stroke();
    g.fillText(y.toPrecision(3), 4, Y(y) + 4);
    g.fillText(x.toFixed(1), X(x) - 8, h - 14);
  }
  g.fillText('orbits', w - 48, h - 2);
  g.setLineDash([6, 4]); g.strokeStyle = '#e44';
  for (const b of band) {
    g.beginPath(); g.moveTo(left, Y(b)); g.lineTo(w - right, Y(b)); g.stroke();
  }
  g.setLineDash([]);
  g.strokeStyle = '#6cf'; g.lineWidth = 1.3; g.beginPath();
  let pen = false;
  for (let k = 0; k < N; k++) {
    if (ys[k] === null) { pen = false; continue; }
    if (pen) g.lineTo(X(xs[k]), Y(ys[k])); else g.moveTo(X(xs[k]), Y(ys[k]));
    pen = true;
  }
  g.stroke();
  g.strokeStyle = '#fff8'; g.beginPath();
  g.moveTo(X(xs[index]), top); g.lineTo(X(xs[index]), h - bottom); g.stroke();
}

function show(value) { return value === null ? '-' : value.toPrecision(4); }

function draw() {
  drawScene();
  for (const p of PLOTS) drawPlot(...p);
  document.getElementById('readout').textContent =
    `orbit ${DATA.orbits[index].toFixed(2)}: phi ${show(DATA.phi_deg[index])} deg, ` +
    `theta~ ${show(DATA.theta_offset_deg[index])} deg, ` +
    `l-l* ${show(DATA.length_error_m[index])} m, ` +
    `-T ${show(DATA.tension_n[index])} N`;
}

slider.oninput = () => { index = +slider.value; draw(); };
document.getElementById('play').onclick = () => {
  if (playing) { clearInterval(playing); playing = null; return; }
  if (index >= N - 1) index = 0;
  playing = setInterval(() => {
    index = Math.min(N - 1, index + Math.max(1, Math.round(N / 600)));
    slider.value = index; draw();
    if (index >= N - 1) { clearInterval(playing); playing = null; }
  }, 30);
};
const scene = document.getElementById('scene');
let drag = null;
scene.onmousedown = e => { drag = [e.clientX, e.clientY, yaw, pitch]; };
window.onmouseup = () => { drag = null; };
window.onmousemove = e => {
  if (!drag) return;
  yaw = drag[2] + (e.clientX - drag[0]) * 0.01;
  pitch = Math.max(-1.5, Math.min(1.5, drag[3] + (e.clientY - drag[1]) * 0.01));
  drawScene();
};
draw();
</script></body></html>
'''

__all__ = ['MAX_POINTS', 'DATA_PATH', 'ViewServer', 'page_data', 'page_html',
           'sample_indices']
