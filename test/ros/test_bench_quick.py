"""``bench/run.py --quick`` (the CI smoke run of the benchmarks) produces every figure.

Nothing here judges a speed: the figures only have to exist, be finite and be positive.
"""
import json
import math
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / 'bench' / 'run.py'
GROUPS = {  # --json group -> the BENCHMARKS.md section it backs
    'lockstep': 'Lockstep loop vs raw rclpy',
    'offline': 'Offline simulation speed',
    'step_costs': 'Per-step costs',
    'realtime': 'Real-time period keeping',
    'realtime_rate': 'Real time at a physics rate',
    'memory': 'Scale and memory',
    'startup': 'Start-up',
}
RUN_TIMEOUT_S = 240  # generous (the quick mode takes < 1 min), inside pytest's 300 s


def test_quick_benchmarks_report_every_group(tmp_path, run_program):
    report, figures = tmp_path / 'BENCHMARKS.md', tmp_path / 'figures.json'
    done = run_program([sys.executable, str(BENCH), '--quick', '--output', str(report),
                        '--json', str(figures)], RUN_TIMEOUT_S)
    assert done.returncode == 0, done.stdout + done.stderr[-4000:]
    result = json.loads(figures.read_text())
    assert result['failures'] == []
    assert set(result['figures']) == set(GROUPS)
    bad = {f'{group}/{name}': value for group, values in result['figures'].items()
           for name, value in values.items() if not (math.isfinite(value) and value > 0.0)}
    assert bad == {}
    assert all(len(result['figures'][group]) >= 2 for group in GROUPS)
    text = report.read_text()
    assert [title for title in GROUPS.values() if f'\n## {title}\n' not in text] == []
    for name in ('ping-pong: steps/s', 'tether-hil run: steps/s', 'ratio'):
        assert name in result['figures']['lockstep']
