"""The law rebuilt from a bag's law record (issue 22): the same numbers the tension reads
as the derived law, for every law, so the controller replay needs no re-derivation."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tether_controller.law import LawBank, derive
from tether_controller.params import load_controller_config
from tether_hil.analysis.replay.law_record import recorded_law
from tether_rig.errors import ConfigError

CONFIG = Path(__file__).resolve().parents[2] / 'config'
CASES = {'centre_manifold': 'default.yaml', 'linear': 'linear.yaml', 'pump': 'pump.yaml',
         'scheduled': 'scheduled.yaml', 'tuned': 'tuned.yaml'}


def configs():
    for name, file in CASES.items():
        yield name, load_controller_config(CONFIG / file)
    base = load_controller_config(CONFIG / 'default.yaml')
    yield 'rupp', base.with_law('rupp')


@pytest.mark.parametrize('name, config', list(configs()), ids=lambda v: v
                         if isinstance(v, str) else '')
def test_the_law_of_its_record_reads_the_same_numbers(name, config):
    law = derive(config)
    record = json.loads(json.dumps(law.summary(), allow_nan=False))
    rebuilt = recorded_law(record, law)
    assert rebuilt.coefficients == law.coefficients
    assert (rebuilt.schedule is None) == (law.schedule is None)
    if law.schedule is not None:
        assert rebuilt.schedule.row() == law.schedule.row()
    assert rebuilt.pump == law.pump
    states = np.random.default_rng(1).normal(size=(200, 6)) * [0.3, 1e-3, 0.3, 1e-3, 50, 0.1]
    states += [0.0, 0.0, 0.0, 0.0, config.system.nominal_length, 0.0]
    rows = tuple(states.T)
    bank = LawBank((rebuilt,), np.zeros(200, dtype=np.intp))
    assert np.array_equal(bank.tension(rows), law.tension_array(rows))
    assert [rebuilt.tension(tuple(x)) for x in states] == [law.tension(tuple(x)) for x in states]


def test_a_record_of_another_law_or_none_is_refused():
    law = derive(load_controller_config(CONFIG / 'default.yaml'))
    record = json.loads(json.dumps(law.summary()))
    with pytest.raises(ConfigError, match='the bag has no law record'):
        recorded_law(None, law)
    with pytest.raises(ConfigError, match="the law record is of law 'linear', the recorded "
                       'parameters configure law centre_manifold'):
        recorded_law(dict(record, law='linear'), law)
    with pytest.raises(ConfigError, match='lacks or mistypes a1, lambda'):
        recorded_law(dict({k: v for k, v in record.items() if k != 'lambda'}, a1=True), law)
