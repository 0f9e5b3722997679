"""The run's parameters over time: the recorded start-up values with each recorded run-time
change (``tether/parameter_changes``, :mod:`tether_rig.changes`) applied from its state on,
as :class:`Schedule` (the plant's configuration and the law in force at each state), and
the check that every recorded change is one the rig's nodes take (:func:`check_changes`).
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

from tether_controller.law import TensionLaw, derive
from tether_controller.params import CONTROLLER_PARAMS, ControllerConfig
from tether_hil.analysis.replay.finding import Finding
from tether_hil.analysis.replay.law_record import recorded_law
from tether_hil.analysis.replay.record import RunRecord
from tether_hil.bag.format import shorten
from tether_rig import changes
from tether_rig.errors import ConfigError
from tether_rig.names import CONTROLLER_NODE, PLANT_NODE
from tether_rig.params import SHARED_PARAMS, recorded_values
from tether_sim.params import PLANT_PARAMS, PLANT_RUNTIME_PARAMS, PlantConfig


@dataclass(frozen=True)
class Segment:
    """From the state stamped ``start_ns`` on (until the next segment's): ``plant`` and
    ``law`` in force."""

    start_ns: int
    plant: PlantConfig
    law: TensionLaw


@dataclass(frozen=True)
class Schedule:
    """The segments of a run, in time order; the first starts at 0 (the start-up values)."""

    segments: tuple[Segment, ...]

    @cached_property
    def _starts(self) -> list[int]:
        return [s.start_ns for s in self.segments]

    def at(self, stamp_ns: int) -> Segment:
        """The segment in force at the state stamped ``stamp_ns``."""
        return self.segments[max(0, bisect.bisect_right(self._starts, stamp_ns) - 1)]

    def law_at(self, stamp_ns: int) -> TensionLaw:
        return self.at(stamp_ns).law

    def plant_at(self, stamp_ns: int) -> PlantConfig:
        return self.at(stamp_ns).plant

    @property
    def final_plant(self) -> PlantConfig:
        return self.segments[-1].plant

    def law_segments(self) -> list[tuple[int, Optional[int], TensionLaw]]:
        """(start, end or None, law) of each span of one law (changes of the plant's
        parameters do not split it)."""
        spans: list[tuple[int, TensionLaw]] = []
        for seg in self.segments:
            if not spans or seg.law is not spans[-1][1]:
                spans.append((seg.start_ns, seg.law))
        ends = [start for start, _ in spans[1:]] + [None]
        return [(start, end, law) for (start, law), end in zip(spans, ends)]


def step_of(change: Mapping[str, Any], period_ns: int) -> int:
    """The plant step a change applies from: its state's stamp over the plant's step."""
    return int(change['stamp_ns']) // period_ns


def schedule(run: RunRecord, plant: PlantConfig, law: TensionLaw) -> Schedule:
    """The segments of ``run`` from its start-up ``plant`` and (replayed) ``law`` and its
    recorded changes; ConfigError for a change the replay cannot build (the plant's or
    the controller's values refused, a law record of the wrong law)."""
    values = {node: dict(run.parameters.get(node, {})) for node in (PLANT_NODE, CONTROLLER_NODE)}
    segments = [Segment(0, plant, law)]
    for change in sorted(run.parameter_changes, key=lambda c: (c['stamp_ns'], c['wall_ns'])):
        node, name = change['node'], change['name']
        if node not in values:
            continue
        values[node][name] = change['value']
        where = f'the change of {node} {name} to {shorten(repr(change["value"]), 40)}'
        try:
            if node == PLANT_NODE:
                plant = PlantConfig.from_values(
                    recorded_values(values[node], SHARED_PARAMS + PLANT_PARAMS))
            else:
                derived = derive(ControllerConfig.from_values(
                    recorded_values(values[node], SHARED_PARAMS + CONTROLLER_PARAMS)))
                law = recorded_law(change['law'], derived) if isinstance(
                    change.get('law'), dict) else derived
        except (ValueError, RuntimeError) as err:
            raise ConfigError(f'{where}: {err}') from None
        start = int(change['stamp_ns'])
        if segments[-1].start_ns == start:
            segments[-1] = Segment(start, plant, law)
        else:
            segments.append(Segment(start, plant, law))
    return Schedule(tuple(segments))


def refused_reason(change: Mapping[str, Any], in_force: Any, period_ns: int,
                   frozen: bool) -> Optional[str]:
    """Why the rig's node would not have taken ``change`` (``in_force``: the value the
    record says was in force before), or None."""
    node, name, value = change['node'], change['name'], change['value']
    # (a change before the first state may be in the start-up record already: taken before
    # the recorder read the parameters)
    if change['old'] != in_force and not (change['stamp_ns'] == 0 and value == in_force):
        return f'its old value {change["old"]!r} is not the {in_force!r} in force'
    reason = changes.refusal(name, change['old'], value, frozen)
    if reason is not None:
        return reason
    if node == PLANT_NODE and name not in PLANT_RUNTIME_PARAMS:
        return f'the plant takes only {", ".join(PLANT_RUNTIME_PARAMS)} at run time'
    if node == PLANT_NODE and name == 'stop_after_steps':
        return changes.stop_refusal(value, step_of(change, period_ns))
    if node not in (PLANT_NODE, CONTROLLER_NODE):
        return f'{node} takes no run-time change'
    return None


def check_changes(run: RunRecord, period_ns: int) -> Finding:
    """Every recorded change is sealed by the rig's node and one it takes; the changes
    listed (node, name, old -> new, step)."""
    if run.foreign_changes:
        return Finding('parameter changes', False, f'{run.foreign_changes} record(s) on '
                       'tether/parameter_changes not from the rig\'s nodes; first: '
                       f'{run.first_foreign_change}')
    if not run.parameter_changes:
        return Finding('parameter changes', True, 'none at run time: the start-up values '
                       'held throughout')
    frozen = run.parameters.get(PLANT_NODE, {}).get(changes.FREEZE_PARAMETER) is True
    in_force = {node: dict(run.parameters.get(node, {}))
                for node in (PLANT_NODE, CONTROLLER_NODE)}
    shown = []
    for change in sorted(run.parameter_changes, key=lambda c: (c['stamp_ns'], c['wall_ns'])):
        values = in_force.setdefault(change['node'], {})
        why = refused_reason(change, values.get(change['name']), period_ns, frozen)
        what = (f'{change["node"]} {change["name"]} {shorten(repr(change["old"]), 30)} -> '
                f'{shorten(repr(change["value"]), 30)} from step {step_of(change, period_ns)}')
        if why is not None:
            return Finding('parameter changes', False, f'{what}: the rig refuses it ({why})')
        values[change['name']] = change['value']
        shown.append(what)
    return Finding('parameter changes', True, f'{len(shown)} replayed at their steps: '
                   + shorten('; '.join(shown)))


def listed(recorded: Sequence[Mapping[str, Any]], period_ns: Optional[int]
           ) -> list[dict[str, Any]]:
    """The recorded changes for ``bag info``: node, name, old, value, step (None without a
    plant step to count in), stamp_ns, wall_ns, in time order."""
    out = []
    for change in sorted(recorded, key=lambda c: (c['stamp_ns'], c['wall_ns'])):
        out.append({'node': change['node'], 'name': change['name'], 'old': change['old'],
                    'value': change['value'],
                    'step': None if period_ns is None else step_of(change, period_ns),
                    'stamp_ns': change['stamp_ns'], 'wall_ns': change['wall_ns']})
    return out


def bag_changes(directory: str | Path, parameters: Mapping[str, Mapping[str, Any]],
                namespace: str = '/') -> list[dict[str, Any]]:
    """:func:`listed` of the rig's change records in the bag at ``directory`` (its recorded
    ``parameters`` give the token and the plant's step; ``namespace``: the rig's, as
    recorded); a stray node's are left out (``bag check`` names them)."""
    from tether_hil.analysis.replay.record import parameter_change
    from tether_hil.bag.reader import topic_messages
    from tether_rig.messages import PARAMETER_CHANGES_TOPIC
    from tether_rig.sections import fully_qualified

    plant = parameters.get(PLANT_NODE, {})
    token = None if plant.get('command_seal') == 'off' else plant.get('pairing_token')
    try:
        period_ns: Optional[int] = PlantConfig.from_values(
            recorded_values(plant, SHARED_PARAMS + PLANT_PARAMS)).step_ns
    except (ValueError, RuntimeError):
        period_ns = None
    recorded = fully_qualified(PARAMETER_CHANGES_TOPIC, namespace)
    found = [parameter_change(m.data, PARAMETER_CHANGES_TOPIC, token)[0]
             for m in topic_messages(directory, recorded)]
    return listed([c for c in found if c is not None], period_ns)
