"""The README's parameter tables list exactly the parameters the nodes declare, with their
types and defaults (issue 12: the README defaults contract)."""
import re
from pathlib import Path

import pytest
import yaml

from tether_controller.params import CONTROLLER_PARAMS
from tether_hil.present.view import VIEW_PARAMS
from tether_hil.rig.recorder_config import RECORDER_PARAMS
from tether_rig.params import SHARED_PARAMS, coerce, scalar_value
from tether_sim.params import PLANT_PARAMS

README = Path(__file__).resolve().parents[2] / 'README.md'
TABLES = {  # heading line that opens the table -> the node's parameter table
    'Shared (`/**`):': SHARED_PARAMS,
    '`tether_plant`:': PLANT_PARAMS,
    '`tether_controller`:': CONTROLLER_PARAMS,
    '`tether_recorder`:': RECORDER_PARAMS,
    '`tether_view`:': VIEW_PARAMS,
}


def table_rows(heading: str) -> dict[str, tuple[str, str]]:
    """name -> (type, default) of the markdown table that follows ``heading``."""
    lines = README.read_text().splitlines()
    start = lines.index(heading)
    rows = {}
    for line in lines[start + 1:]:
        if not line.strip() and rows:
            break
        cells = [c.strip() for c in line.strip().strip('|').split('|')]
        name = re.fullmatch(r'`(\w+)`', cells[0]) if cells else None
        if name:
            rows[name.group(1)] = (cells[1], cells[2])
    return rows


@pytest.mark.parametrize('heading', list(TABLES))
def test_parameter_table_matches_the_specs(heading):
    rows = table_rows(heading)
    specs = TABLES[heading]
    assert set(rows) == {s.name for s in specs}
    for spec in specs:
        assert rows[spec.name][0] == spec.kind, spec.name


def readme_default(spec, cell: str):
    """The README's default cell as a value of ``spec``'s kind."""
    text = cell.strip('`')
    if text == 'unset':
        return None
    if text == '(required)':
        return ''
    if text[:1] in ('"', "'"):  # a quoted string, as YAML reads it
        return coerce(spec, yaml.safe_load(text))
    if spec.kind.endswith('_array'):
        return coerce(spec, yaml.safe_load(text))
    return coerce(spec, scalar_value(text, quoted=False))


@pytest.mark.parametrize('heading', list(TABLES))
def test_parameter_defaults_match_the_specs(heading):
    rows = table_rows(heading)
    for spec in TABLES[heading]:
        assert readme_default(spec, rows[spec.name][1]) == spec.default, spec.name


def test_readme_documents_the_run_summary_keys():
    """The paragraph on the run summary names every key ``summarize`` returns, no other."""
    from tether_controller.law import derive
    from tether_controller.params import load_controller_config
    from tether_hil.offline.loop import simulate, steps_for_orbits
    from tether_hil.offline.metrics import summarize
    from tether_sim.params import load_plant_config

    text = README.read_text()
    start = text.index('The run summary (')
    paragraph = text[start:text.index('\n\n', start)]
    documented = set(re.findall(r'`(\w+)`', paragraph)) - {'simulate', 'run', 'scheduled',
                                                           'pump'}
    config = README.parent / 'config' / 'default.yaml'
    plant, law = load_plant_config(config), derive(load_controller_config(config))
    summary = summarize(simulate(plant, law, steps_for_orbits(plant, 0.05)), law)
    assert documented == set(summary)
