"""A run from a controller-only params dump (the plant's default: zero offset, no libration):
the decay check said "fitted nan vs predicted 40" and failed; it is a SKIP with the reason
(issue 24)."""
from __future__ import annotations

import yaml

from tether_hil import cli

CONTROLLER_DUMP = {'tether_controller': {'ros__parameters': {  # what ros2 param dump writes
    'law': 'centre_manifold', 'closed_loop_poles': [-1.0, -1.5, -2.0, -2.5], 'm_bar': 0.0,
    'p_bar': 0.0, 'decay_per_orbit': 40.0, 'k1': None, 'n_bar': None}}}


def test_a_run_from_the_equilibrium_skips_decay_naming_why(tmp_path, capsys):
    params = tmp_path / 'dump.yaml'
    params.write_text(yaml.safe_dump(CONTROLLER_DUMP))
    bag = tmp_path / 'bag'
    assert cli.main(['simulate', '--params-file', str(params), '--orbits', '2.5',
                     '--bag', str(bag)]) == 0, capsys.readouterr().err
    capsys.readouterr()
    code = cli.main(['bag', 'check', str(bag)])
    out = capsys.readouterr().out
    (decay,) = [line for line in out.splitlines() if ' decay: ' in line]
    assert decay.startswith('SKIP decay: not checked: no libration to decay'), out
    assert 'nan' not in out and code == 0, out
