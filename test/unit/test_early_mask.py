"""The installed ``a0_tether_hil_signals.pth`` runs at every start of this Python: it must
never disturb one, even with another checkout's ``tether_rig`` first on the path."""
from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
from pathlib import Path

PTH = Path(sysconfig.get_path('purelib')) / 'a0_tether_hil_signals.pth'


def test_the_signal_mask_is_installed_beside_the_ros_wheels_bootstrapper():
    assert PTH.is_file()
    assert 'tether_rig.early_mask' in PTH.read_text()


def test_a_python_with_another_tether_rig_first_on_the_path_starts_quietly(tmp_path):
    (tmp_path / 'tether_rig').mkdir()
    (tmp_path / 'tether_rig' / '__init__.py').write_text('')  # no early_mask in it
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    out = subprocess.run([sys.executable, '-c', 'print("started")'], env=env,
                         capture_output=True, text=True, timeout=60)
    assert (out.returncode, out.stdout, out.stderr) == (0, 'started\n', '')
