"""The law's derivation and both reference bags, bit for bit under other CPU kernels (issue 22).

Each lever makes this machine pick other kernels: OpenBLAS's core type, numpy's SIMD
dispatch groups, glibc's hardware capabilities (its libm variants), and one combination. In
a subprocess per lever, every shipped config's law record (the JSON of ``law.summary()``)
must equal the one without a lever, as text. A lever whose kernel dies with SIGILL, or that
numpy refuses or that disables nothing here, is not applicable; at least three must run.
``bag check`` of both reference bags must pass under Prescott and with X86_V3 off.
README "Bit for bit across machines".
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tether_hil.rig.ros_env import BOOTSTRAP_FLAG

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = sorted(str(p.relative_to(ROOT)) for p in
                 [*ROOT.glob('config/*.yaml'), *ROOT.glob('config/cases/*.yaml')])
BAGS = ('centre_manifold', 'linear')
GLIBC = 'glibc.cpu.hwcaps=-AVX2,-FMA,-AVX'
LEVERS = {
    **{f'OPENBLAS_CORETYPE={c}': {'OPENBLAS_CORETYPE': c}
       for c in ('Prescott', 'Nehalem', 'Sandybridge', 'Haswell', 'SkylakeX')},
    'NPY X86_V3 off': {'NPY_DISABLE_CPU_FEATURES': 'X86_V3'},
    'NPY AVX-512 off': {'NPY_DISABLE_CPU_FEATURES': 'X86_V4 AVX512_ICL AVX512_SPR'},
    'glibc -AVX2,-FMA,-AVX': {'GLIBC_TUNABLES': GLIBC},
    'Prescott, X86_V3 off, glibc': {'OPENBLAS_CORETYPE': 'Prescott',
                                    'NPY_DISABLE_CPU_FEATURES': 'X86_V3',
                                    'GLIBC_TUNABLES': GLIBC},
}
MIN_LEVERS = 3
TIMEOUT_S = 300.0
# The child: numpy's state of the features the lever names, then one law record per config.
DERIVE = '''
import json, os, sys
from numpy._core._multiarray_umath import __cpu_features__ as features
from tether_controller.law import derive
from tether_controller.params import load_controller_config
named = os.environ.get('NPY_DISABLE_CPU_FEATURES', '').split()
print(json.dumps({'numpy': {f: features.get(f, False) for f in named},
                  'laws': {p: json.dumps(derive(load_controller_config(p)).summary(),
                                         sort_keys=True) for p in sys.argv[1:]}}))
'''


def child_env(lever: dict[str, str]) -> dict[str, str]:
    """This environment plus the lever, for a child that re-imports the ROS wheels."""
    env = {k: v for k, v in os.environ.items()
           if k not in ('OPENBLAS_CORETYPE', 'NPY_DISABLE_CPU_FEATURES', 'GLIBC_TUNABLES')}
    if 'LD_LIBRARY_PATH' not in env:  # the bootstrapper must re-exec to set it
        env.pop(BOOTSTRAP_FLAG, None)
    return env | lever


def run(args: list[str], lever: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run(args, cwd=ROOT, env=child_env(lever), stdin=subprocess.DEVNULL,
                          capture_output=True, text=True, timeout=TIMEOUT_S)


def derive_all(lever: dict[str, str]) -> dict | None:
    """{'numpy': ..., 'laws': {config: record}}, or None if the lever's kernel is SIGILL."""
    done = run([sys.executable, '-c', DERIVE, *CONFIGS], lever)
    if done.returncode == -signal.SIGILL:
        return None
    assert done.returncode == 0, done.stderr
    return {**json.loads(done.stdout), 'refused': 'cannot disable CPU features' in done.stderr}


@pytest.fixture(scope='module')
def reference() -> dict[str, str]:
    out = derive_all({})
    assert out is not None and len(out['laws']) == len(CONFIGS) >= 10
    return out['laws']


def test_every_law_record_is_bit_for_bit_under_every_lever(reference):
    ran, skipped, differ = [], [], {}
    for name, lever in LEVERS.items():
        out = derive_all(lever)
        npy = lever.get('NPY_DISABLE_CPU_FEATURES')
        if out is None or out['refused'] or (npy and not any_enabled(npy.split())):
            skipped.append(name)
            continue
        ran.append(name)
        changed = [p for p in CONFIGS if out['laws'][p] != reference[p]]
        if changed:
            differ[name] = changed
    print(f'levers run: {ran}; not applicable: {skipped}')
    assert not differ, f'law records differ from the run without a lever: {differ}'
    assert len(ran) >= MIN_LEVERS, f'only {ran} ran ({skipped} not applicable)'


def any_enabled(features: list[str]) -> bool:
    """Whether numpy, without a lever, dispatches any of ``features`` here (else disabling
    them changes nothing)."""
    from numpy._core._multiarray_umath import __cpu_features__
    return any(__cpu_features__.get(f, False) for f in features)


@pytest.mark.parametrize('lever', ['OPENBLAS_CORETYPE=Prescott', 'NPY X86_V3 off'])
@pytest.mark.parametrize('bag', BAGS)
def test_the_reference_bags_pass_bag_check_under(bag, lever):
    program = Path(sys.executable).parent / 'tether-hil'
    assert program.exists(), f'{program} not found: run the tests with ./dev test'
    done = run([str(program), 'bag', 'check', '--json', f'bags/{bag}'], LEVERS[lever])
    if done.returncode == -signal.SIGILL:
        pytest.skip(f'{lever}: SIGILL on this CPU')
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    result = json.loads(done.stdout)
    failed = [f for f in result['findings'] if f['status'] not in ('PASS', 'SKIP')]
    assert result['ok'] and result['counts']['fail'] == 0 and not failed, failed
