"""``bag info`` for a reader: the bag's header, its topics, the law's key numbers and every
recorded parameter as aligned tables (``--json`` keeps the machine form)."""
from __future__ import annotations

import json
import re
from typing import Any, Mapping, Optional, Sequence

from tether_hil.bag.platform import platform_line
from tether_rig.params import ParamSpec

HEADER = ('path', 'version', 'message_count', 'start_ns', 'end_ns', 'duration_s', 'namespace')
UNIT = re.compile(r'\[(?!\d+\s*,)([^\]]+)\]')  # the first [unit] of a description, no range
NOT_A_UNIT = {'scheduled_faults'}  # its [N] is that of a T inside the list
# The law's key numbers: (record key, label, unit); others (eta, Routh-Hurwitz) in --json.
LAW_NUMBERS = (('law', 'law', ''), ('equilibrium', 'equilibrium', ''),
               ('lambda', 'lambda', 's^2'),
               ('predicted_decay_per_orbit', 'predicted decay of 1/A^2', 'rad^-2 per orbit'),
               ('k', 'gains K1..K4', '1/s^2, 1/s, 1/s^2, 1/s'), ('n_bar', 'n_bar', 's^2/rad'),
               ('m_bar', 'm_bar', 's/rad'), ('p_bar', 'p_bar', 'm s^2/rad^2'),
               ('a1', 'a1', 'rad/s'), ('nominal_tension_N', 'nominal tension T*', 'N'),
               ('tension_band_N', 'tension band -T', 'N'),
               ('pump_wave_amplitude_N', 'pump wave amplitude', 'N'),
               ('n_bar_max', 'n_bar_max (scheduled)', 's^2/rad'))


def unit_of(spec: ParamSpec) -> str:
    """The unit a parameter's description gives in brackets (``r0 [m]: ...`` -> m)."""
    found = UNIT.search(spec.description)
    return found.group(1) if found and spec.name not in NOT_A_UNIT else ''


def shown(value: Any) -> str:
    """A value as the tables show it: floats to 6 significant digits, null as in JSON."""
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    if isinstance(value, float):
        return f'{value:.6g}'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(shown(v) for v in value) + ']'
    if isinstance(value, Mapping):
        return json.dumps(value)
    return str(value)


def table(rows: Sequence[Sequence[str]], head: Sequence[str]) -> list[str]:
    """``rows`` in columns under ``head``, left-aligned, two spaces apart."""
    widths = [max(len(str(r[i])) for r in [head, *rows]) for i in range(len(head))]
    return ['  ' + '  '.join(f'{c:<{w}}' for c, w in zip(r, widths)).rstrip()
            for r in [head, *rows]]


def parameter_rows(parameters: Mapping[str, Mapping[str, Any]],
                   specs: Mapping[str, Sequence[ParamSpec]]) -> list[tuple[str, ...]]:
    """(node, name, value, unit, origin) per recorded parameter; origin ``default`` when the
    value is the table's default, else ``from the file`` (``?`` for a name no table has)."""
    rows = []
    for node, values in parameters.items():
        table_of = {s.name: s for s in specs.get(node, ())}
        for name, value in sorted(values.items()):
            spec = table_of.get(name)
            origin = '?' if spec is None else (
                'default' if value == spec.default else 'from the file')
            rows.append((node, name, shown(value), '' if spec is None else unit_of(spec),
                         origin))
    return rows


def law_lines(law: Mapping[str, Any], profile: Optional[Mapping[str, Any]]) -> list[str]:
    """The law's key numbers; a bag of ``tether-hil optimal`` says its commands are the
    stored profile (the law record is then only the controller's configuration)."""
    rows = [(label, shown(law[key]), unit) for key, label, unit in LAW_NUMBERS if key in law]
    lines = table(rows, ('', 'value', 'unit'))[1:]
    if profile is not None:
        lines[:0] = [f'  the commands: a stored profile ({profile.get("source")}), '
                     f'{profile.get("objective")} objective',
                     '  (the law below is the controller\'s configuration, not what ran)']
    return lines


def info_text(result: Mapping[str, Any], specs: Mapping[str, Sequence[ParamSpec]]) -> str:
    """:func:`tether_hil.bag.info`'s result as aligned blocks (``specs``: each node's
    parameter table, for units and defaults)."""
    lines = [f'bag {result["path"]}']
    lines += table([(k, shown(result[k])) for k in HEADER if k in result]
                   + [('platform', platform_line(result.get('platform')))], ('', ''))[1:]
    lines += ['', 'topics'] + table(
        [(name, t['type'], str(t['count'])) for name, t in result['topics'].items()],
        ('topic', 'type', 'count'))
    if result.get('law') is not None:
        lines += ['', 'law'] + law_lines(result['law'], result.get('profile'))
    if result.get('recovered') is not None:
        lines += ['', 'recovered'] + table([(k, shown(v)) for k, v in
                                            result['recovered'].items()], ('', ''))[1:]
    if result.get('parameters'):
        lines += ['', 'parameters'] + table(parameter_rows(result['parameters'], specs),
                                            ('node', 'name', 'value', 'unit', 'origin'))
    changes = result.get('parameter_changes')
    if changes is not None:
        lines += ['', 'parameter changes at run time'] + (table(
            [(c['node'], c['name'], shown(c['old']), shown(c['value']),
              shown(c['step'])) for c in changes],
            ('node', 'name', 'old', 'new', 'from step')) if changes else ['  none'])
    return '\n'.join(lines) + '\n'
