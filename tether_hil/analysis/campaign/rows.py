"""One row of a campaign: its params file, its replay by the scalar simulator, and the table
of rows (Parquet or CSV).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Optional

import numpy as np

from tether_controller.law import derive
from tether_controller.params import USED_BY
from tether_hil.analysis.campaign.run import CampaignResult, judge
from tether_hil.analysis.campaign.sample import sample_plant
from tether_hil.analysis.campaign.spec import (COMMAND_FAULTS, PHYSICS, SENSOR_FIELDS, Campaign,
                                               Target)
from tether_hil.offline.metrics import orbits_to
from tether_rig.names import CONTROLLER_NODE, PLANT_NODE, SHARED_SECTION
from tether_rig.params import SHARED_PARAMS, params_file_text
from tether_sim.params import PlantConfig


def row_params(result: CampaignResult, row: int) -> dict[str, dict[str, Any]]:
    """The params file (sections) that runs ``row`` alone: the base case with the row's
    sampled values, its fault seed and its law, every value written out (a model-error
    campaign: the sampled physics in the plant's section only)."""
    from tether_controller.params import controller_values
    from tether_sim.params import plant_values

    t = result.table
    c = result.campaign
    values = {d.parameter: t[d.parameter][row] for d in c.dispersions}
    values['fault_seed'] = t['fault_seed'][row]
    plant = sample_plant(_base_plant(c), values)
    shared_names = [p.name for p in SHARED_PARAMS]
    plant_all = plant_values(c.params_file)
    controller_all = controller_values(c.params_file)
    shared = {k: plant_all[k] for k in shared_names if plant_all[k] is not None}
    truth = {k: float(getattr(plant.system, k)) for k in PHYSICS}
    node = {k: v for k, v in plant_all.items() if k not in shared_names and v is not None}
    if c.model_error:  # the controller keeps the base physics, the plant's section the truth
        shared |= {k: float(controller_all[k]) for k in PHYSICS}
        node |= {k: v for k, v in truth.items() if v != shared[k]}
    else:
        shared |= truth
    node['initial_offset'] = [float(v) for v in plant.initial_offset]
    for name, field in SENSOR_FIELDS.items():
        node[name] = [float(v) for v in getattr(plant.faults, field)]
    for name, field in COMMAND_FAULTS.items():
        node[name] = getattr(plant.faults, field)
    node['fault_seed'] = int(plant.faults.seed)
    law = t['law'][row]
    unused = {name for name, laws in USED_BY.items() if law not in laws}
    unused |= {f'k{i}' for i in range(1, 5)} if 'gains' in unused else set()
    controller = {k: v for k, v in controller_all.items()
                  if k not in shared_names and v is not None and k not in unused}
    controller['law'] = law
    return {SHARED_SECTION: shared, PLANT_NODE: node, CONTROLLER_NODE: controller}


def _base_plant(campaign: Campaign) -> PlantConfig:
    from tether_sim.params import load_plant_config

    return load_plant_config(campaign.params_file)


def write_row_params(result: CampaignResult, row: int, path: Path) -> Path:
    """The row's params file (:func:`row_params`), its outcome and replay in a header."""
    sections = row_params(result, row)
    t = result.table
    header = (f'# tether-hil campaign {result.campaign.source}, row {row} (sample '
              f'{t["sample"][row]}, law {t["law"][row]}): {t["outcome"][row]}'
              + (f' ({t["reason"][row]})' if t['reason'][row] else '') + '\n'
              f'# replay: tether-hil simulate --params-file {path} --orbits '
              f'{result.campaign.horizon_orbits:g} --bag BAG\n')
    path.write_text(header + params_file_text(sections))
    return path


def replay_outcome(params_file: Path, horizon_orbits: float, target: Target
                   ) -> tuple[str, str, Optional[float]]:
    """(outcome, reason, orbits to target) of one row replayed by the scalar simulator,
    as ``tether-hil simulate --params-file ROW.yaml`` runs it, judged as the campaign
    judges its rows (the amplitude at every step)."""
    from tether_controller.params import load_controller_config
    from tether_hil.offline.loop import simulate, steps_for_orbits
    from tether_hil.offline.metrics import amplitude, measured_in, theta_offset_deg
    from tether_sim.model import LENGTH
    from tether_sim.params import load_plant_config

    plant = load_plant_config(params_file)
    law = derive(load_controller_config(params_file))
    steps = steps_for_orbits(plant, horizon_orbits)
    traj = simulate(plant, law, steps)
    system, a1 = measured_in(traj, law)
    orbits = np.arange(steps + 1) * plant.control_period / system.orbit_period
    reached = orbits_to(amplitude(traj.states, a1), orbits, math.radians(target.amplitude_deg))
    ls = system.nominal_length
    outcome, reason = judge(
        np.array([-1]), np.array([-1]), [''],
        np.array([math.nan if reached is None else reached]),
        np.array([np.max(np.abs(theta_offset_deg(traj.states[1:], system)))]),
        np.array([np.max(np.abs(traj.states[1:, LENGTH] - ls)) / ls]),
        np.array([plant.control_period / system.orbit_period]), target)
    return outcome[0], reason[0], reached


TABLE_FORMATS = ('parquet', 'csv')


def have_pyarrow() -> bool:
    try:
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        return False
    return True


def write_table(result: CampaignResult, path: Path, fmt: str) -> Path:
    """One row per run: Parquet (pyarrow) or CSV, the columns of ``result.table``."""
    columns = {name: list(v) if isinstance(v, list) else np.asarray(v)
               for name, v in result.table.items()}
    if fmt == 'parquet':
        import pyarrow as pa
        import pyarrow.parquet as pq

        pq.write_table(pa.table(columns), path)
        return path
    import csv

    with path.open('w', newline='') as out:
        writer = csv.writer(out)
        writer.writerow(columns)
        for row in zip(*columns.values()):
            writer.writerow(['' if isinstance(v, float) and math.isnan(v)
                             else repr(float(v)) if isinstance(v, (float, np.floating))
                             else str(v) for v in row])
    return path


def read_table(path: Path) -> dict[str, list]:
    """The table written by :func:`write_table` (either format), as lists."""
    if path.suffix == '.parquet':
        import pyarrow.parquet as pq

        return pq.read_table(path).to_pydict()
    import csv

    with path.open(newline='') as f:
        rows = list(csv.reader(f))
    return {name: [r[j] for r in rows[1:]] for j, name in enumerate(rows[0])}
