"""Params fuzz (issue 13, Deliver 4, the params half): bounded, seeded mutations of the
shipped ``config/*.yaml`` fed to ``tether-hil law`` and ``simulate --orbits 0.1``.

Each run is a subprocess with a deadline. It must end with exit status 0 or 2 (the
documented set for a tool given a params file), never a traceback; on 2 with one line
``tether-hil: error: ...`` and no bag written, on 0 (``simulate``) with the bag. The
mutations are the file's text changed a few times by :func:`mutate`; the seeds are fixed,
so a failure is reproduced by its case id. The node half is
``test/ros/test_params_fuzz_node.py``.
"""
from __future__ import annotations

import random
import sys
from pathlib import Path

import pytest

CONFIG = Path(__file__).resolve().parents[2] / 'config'
FILES = sorted(CONFIG.glob('*.yaml'))
CASES_PER_FILE = 10
TOOL_TIMEOUT_S = 240.0  # start-up, a derivation and at most 10^6 steps on a loaded machine
# Replacement values: the catalogue's troublemakers and YAML's corners.
NASTY = ('1e300', '-1e300', '1e-305', '.nan', '.inf', '-.inf', '0', '-0.0', '1', '1' * 401,
         '1e11', '0x10', '010', '6_678_137.0', 'null', '~', '[]', "'text'", 'true', 'off',
         '[1.0, 2]', '[[1.0]]', '{a: 1.0}', '&x 1.0', '*x', '"', '1e400', '-1', '0.001',
         '[0.0, 0.0, 0.0, 0.0, 1.0e-305, 0.0]', '5: 1.0')


def mutate(text: str, rng: random.Random) -> str:
    """One to three random edits of ``text``: values, lines, characters, indentation."""
    for _ in range(rng.randint(1, 3)):
        lines = text.splitlines()
        if not lines:
            return text
        i = rng.randrange(len(lines))
        kind = rng.choices(range(6), weights=(6, 1, 1, 1, 1, 1))[0]
        if kind == 0:  # a parameter's value replaced
            params = [j for j, line in enumerate(lines) if line.startswith('    ') and ':' in line]
            i = rng.choice(params or [i])
            lines[i] = f'{lines[i].split(":", 1)[0]}: {rng.choice(NASTY)}'
        elif kind == 1:  # a line deleted
            del lines[i]
        elif kind == 2:  # a line repeated
            lines.insert(i, lines[i])
        elif kind == 3:  # a key misspelt
            line = lines[i]
            if line.strip():
                j = rng.randrange(len(line))
                lines[i] = line[:j] + rng.choice('abz_/&*[{') + line[j + 1:]
        elif kind == 4:  # indentation changed
            lines[i] = lines[i][2:] if rng.random() < 0.5 else '  ' + lines[i]
        else:  # the file cut short
            return '\n'.join(lines[:i]) + '\n' + lines[i][:rng.randrange(len(lines[i]) + 1)]
        text = '\n'.join(lines) + '\n'
    return text


CASES = [(f.name, seed) for f in FILES for seed in range(CASES_PER_FILE)]


@pytest.mark.parametrize('name, seed', CASES, ids=[f'{n}-{s}' for n, s in CASES])
def test_mutated_params_file_gives_a_clean_exit(name, seed, tmp_path, run_program):
    rng = random.Random(f'{name}-{seed}')
    path = tmp_path / 'params.yaml'
    path.write_text(mutate((CONFIG / name).read_text(), rng))
    program = str(Path(sys.executable).with_name('tether-hil'))
    bag = tmp_path / 'bag'
    if seed % 2:
        args = [program, 'law', '--params-file', str(path)]
    else:
        args = [program, 'simulate', '--orbits', '0.1', '--params-file', str(path),
                '--bag', str(bag)]
    result = run_program(args, TOOL_TIMEOUT_S)
    assert 'Traceback' not in result.stderr, result.stderr
    assert result.returncode in (0, 2), result.stderr
    if result.returncode == 2:
        assert result.stdout == '' and not bag.exists(), result.stderr
        lines = result.stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith('tether-hil: error: '), result.stderr
    elif seed % 2 == 0:
        assert (bag / 'metadata.yaml').is_file()
