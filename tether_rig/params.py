"""Parameters of the rig: :class:`ParamSpec`, the shared ``/**`` table, the client
library's own, their coercion and the rcl-compatible params-file reader.

Each node's own table lives with the code that validates it (``tether_sim.params``,
``tether_controller.params``, ``tether_hil.rig.recorder_config``,
``tether_hil.present.view``; the registry ``tether_hil.rig.node_params``). How the reader follows
rcl's ``rcl_yaml_param_parser`` (typing by ``strtol``/``strtod``, merged sections, refused
aliases, unset values) and its bounds: README "Parameters", checked case by case against a
real node in ``test/ros/test_params_agree.py``.
"""
from __future__ import annotations

import difflib
import math
import os
import re
import stat
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Mapping, Optional, Sequence

import yaml

from tether_rig.errors import QUOTE_LIMIT, ConfigError, quote
from tether_rig.sections import (components, fully_qualified, matches, node_section,
                                 normalised)
from tether_rig.names import MODES, NODE_NAMES, ROS_PARAMETERS, SHARED_SECTION

MAX_FILE_BYTES = 1 << 20  # 1 MiB; the shipped files are ~2 kB
MAX_DEPTH = 16  # nested mappings and lists; qos_overrides, the deepest real use, needs 6
# 'None': what rclpy's params-file loader (ros2 param load) sends for a null, as a string
UNSET_WORDS = frozenset({'null', 'Null', 'NULL', '~', 'None'})


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter: name, kind (float, int, str, bool, float_array, str_array),
    default (None: optional, unset), help."""

    name: str
    kind: str
    default: Any
    description: str


# Shared by every node (the ``/**`` section): physics, actuator limits and the rig's clock.
SHARED_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('orbit_radius', 'float', 6_678_137.0,
              'r0 [m]: radius of the main satellite\'s circular orbit'),
    ParamSpec('gravitational_parameter', 'float', 3.986004418e14,
              'mu [m^3/s^2]: gravitational parameter of the central body'),
    ParamSpec('subsatellite_mass', 'float', 500.0, 'm [kg]: subsatellite mass'),
    ParamSpec('nominal_length', 'float', 20_000.0, 'l* [m]: station-keeping tether length'),
    ParamSpec('equilibrium', 'str', 'outward',
              'outward (x0, theta = 0, subsatellite above) or inward (x~0, theta = pi)'),
    ParamSpec('tension_min', 'float', 5.0, 'smallest tether tension magnitude -T [N], >= 0'),
    ParamSpec('tension_max', 'float', 100.0, 'largest tether tension magnitude -T [N]'),
    ParamSpec('control_period', 'float', 5.0,
              'simulation time between commands [s] (and between states, unless plant_rate is '
              'set); T is held over it'),
    ParamSpec('mode', 'str', 'lockstep',
              'lockstep (the plant waits for each command, the controller answers each '
              'state) or realtime (wall clock x time_scale; the controller on its own timer '
              'at control_period)'),
    ParamSpec('time_scale', 'float', 1.0,
              'realtime mode: simulated seconds per wall-clock second'),
    ParamSpec('pairing_token', 'str', '',
              'key of the seal on each tension command (tether_rig.pairing): the plant '
              'obeys only the controller sealing with the same token; tether-hil run draws '
              'a random one per run'),
    ParamSpec('freeze_parameters', 'bool', False,
              'refuse every run-time parameter change (tether-hil run --freeze-parameters); '
              'off: the changes a node takes are recorded (tether/parameter_changes)'),
)

# The rig's clock: every node must see the same values (check_shared_clock).
CLOCK_PARAMS = ('mode', 'time_scale')

# The ROS client library's own parameters, which every node has: accepted, type-checked,
# no physics.
CLIENT_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('use_sim_time', 'bool', False, 'client library: clock from /clock'),
    ParamSpec('start_type_description_service', 'bool', True,
              'client library: serve type descriptions'),
)
QOS_OVERRIDES_PREFIX = 'qos_overrides.'  # QoS overrides, read by the client library


def is_client_parameter(name: str) -> bool:
    """A parameter that the client library itself declares or reads (not the rig's)."""
    return name.startswith(QOS_OVERRIDES_PREFIX) or name in {s.name for s in CLIENT_PARAMS}


# --- values: coercion shared by nodes and the file reader -----------------------------------

def is_unset(value: Any) -> bool:
    """None (NOT_SET) or a null word (``null``, ``~``, ``None``): the parameter is not
    given."""
    return value is None or (isinstance(value, str) and value in UNSET_WORDS)


def coerce(spec: ParamSpec, value: Any) -> Any:
    """Check a raw value against its spec; integers are accepted where floats are meant.

    An unset value (:func:`is_unset`) gives the spec's default. Raises ConfigError.
    """
    if is_unset(value):
        return list(spec.default) if isinstance(spec.default, list) else spec.default

    def number(v: Any, what: str) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f'{what} = {quote(v)}: must be a number')
        try:
            return float(v)
        except OverflowError:  # an int beyond float range: rcl makes it a string anyway
            raise ConfigError(f'{what} = {quote(v)}: must be a number within float range '
                              '(|x| < 1.8e308)') from None

    if spec.kind == 'float':
        return number(value, spec.name)
    if spec.kind == 'int':
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f'{spec.name} = {quote(value)}: must be an integer')
        return value
    if spec.kind == 'str':
        if not isinstance(value, str):
            raise ConfigError(f'{spec.name} = {quote(value)}: must be a string')
        return value
    if spec.kind == 'bool':
        if not isinstance(value, bool):
            raise ConfigError(f'{spec.name} = {quote(value)}: must be true or false')
        return value
    if spec.kind == 'float_array':
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
            raise ConfigError(f'{spec.name} = {quote(value)}: must be a list of numbers')
        return [number(v, f'{spec.name}[{i}]') for i, v in enumerate(value)]
    if spec.kind == 'str_array':
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) \
                or not all(isinstance(v, str) for v in value):
            raise ConfigError(f'{spec.name} = {quote(value)}: must be a list of strings')
        return list(value)
    raise AssertionError(f'unknown parameter kind {spec.kind!r}')


def resolve(specs: Sequence[ParamSpec], given: Mapping[str, Any], where: str,
            places: Optional[Mapping[str, str]] = None) -> dict[str, Any]:
    """Defaults overridden by ``given``; any name in ``given`` not in ``specs`` is an error.

    A default of None means "not set" (an optional alternative, such as n_bar). ``places``:
    where each given name was read (``params file 'x.yaml', line 7``), put before its error.
    """
    known = {s.name: s for s in specs}
    places = places or {}
    unknown = sorted(str(name) for name in set(given) - set(known))
    if unknown:
        names = ', '.join(n if len(n) <= QUOTE_LIMIT else quote(n) for n in unknown)
        near = difflib.get_close_matches(unknown[0], known, n=1)
        hint = f'did you mean {near[0]}?' if near else \
            'see the README\'s parameter tables for the known names'
        place = f'{places[unknown[0]]}: ' if unknown[0] in places else ''
        raise ConfigError(f'{place}{where}: unknown parameter(s) {names}; {hint}')

    def checked(name: str, spec: ParamSpec) -> Any:
        try:
            return coerce(spec, given.get(name))
        except ConfigError as err:
            if name not in places:
                raise
            raise ConfigError(f'{places[name]}: {err}') from None
    return {name: checked(name, s) for name, s in known.items()}


def recorded_values(recorded: Mapping[str, Any], specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """Resolve a node's full parameter set as fetched from it or recorded in a bag.

    The ROS client library adds its own parameters (use_sim_time, ...), which are dropped;
    None (NOT_SET) stands for an optional parameter left unset.
    """
    names = {s.name for s in specs}
    return resolve(specs, {k: v for k, v in recorded.items() if k in names},
                   'recorded parameters')


# --- the params-file reader (rcl's rules, see the README) --------------------------------

_TRUE = frozenset('Y y yes Yes YES true True TRUE on On ON'.split())
_FALSE = frozenset('N n no No NO false False FALSE off Off OFF'.split())
_SPECIAL_FLOATS = {f'{sign}.{word}': float(f'{sign or "+"}{word}')
                   for sign in ('', '+', '-') for word in ('inf', 'Inf', 'INF')}
_SPECIAL_FLOATS.update({f'.{word}': math.nan for word in ('nan', 'NaN', 'NAN')})
_WS = '[ \t\n\v\f\r]*'  # C's isspace, which strtol and strtod skip first
_STRTOL = re.compile(_WS + r'([-+]?)(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)')
_STRTOD = re.compile(_WS + r'[-+]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?'
                     r'|0[xX](?:[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)(?:[pP][-+]?[0-9]+)?'
                     r'|inf(?:inity)?|nan(?:\([0-9A-Za-z_]*\))?)', re.IGNORECASE)
_INT64 = 1 << 63
_STR_TAG = 'tag:yaml.org,2002:str'


def _c_int(text: str) -> Optional[int]:
    """``strtol(text, &end, 0)`` read whole without ERANGE, else None."""
    match = _STRTOL.fullmatch(text)
    if match is None:
        return None
    sign, digits = match.groups()
    base = 16 if digits[:2] in ('0x', '0X') else 8 if digits[:1] == '0' else 10
    value = int(digits, base) * (-1 if sign == '-' else 1)
    return value if -_INT64 <= value < _INT64 else None


def _c_float(text: str) -> Optional[float]:
    """``strtod(text, &end)`` read whole without ERANGE (overflow, underflow), else None."""
    if text in _SPECIAL_FLOATS:
        return _SPECIAL_FLOATS[text]
    if _STRTOD.fullmatch(text) is None:
        return None
    body = text.lstrip(' \t\n\v\f\r').lower()
    if body.lstrip('+-').startswith(('inf', 'nan')):
        return float(body.split('(')[0])
    hexadecimal = 'x' in body
    try:
        value = float.fromhex(body) if hexadecimal else float(body)
    except OverflowError:  # float.fromhex: too large
        return None
    if math.isinf(value):
        return None  # overflow: ERANGE
    mantissa = body.split('p' if hexadecimal else 'e')[0].lstrip('+-').removeprefix('0x')
    if abs(value) < sys.float_info.min and re.search('[1-9a-f]', mantissa):
        return None  # underflow (to zero or a subnormal): glibc sets ERANGE
    return value


def scalar_value(text: str, quoted: bool) -> Any:
    """A scalar typed as rcl's ``get_value``: bool, int, float or string."""
    if quoted:
        return text
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    as_int = _c_int(text)
    if as_int is not None:
        return as_int
    as_float = _c_float(text)
    return text if as_float is None else as_float


def bounded_text(p: Path, what: str = 'params file') -> str:
    """The file's text, refused if it is not a regular file (a FIFO or a device: checked on
    a descriptor opened without blocking, before anything is read) or beyond
    ``MAX_FILE_BYTES`` (never read past the bound); ``what`` names it in the errors."""
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as err:
        raise ConfigError(f'{what} {str(p)!r}: cannot read it ({err.strerror})') from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        if stat.S_ISDIR(mode):
            raise ConfigError(f'{what} {str(p)!r}: cannot read it (Is a directory)')
        kind = 'a FIFO' if stat.S_ISFIFO(mode) else 'a socket' if stat.S_ISSOCK(mode) \
            else 'a device'
        raise ConfigError(f'{what} {str(p)!r}: not a regular file ({kind}); give a YAML file')
    with os.fdopen(fd, 'rb') as stream:
        try:
            data = stream.read(MAX_FILE_BYTES + 1)
        except OSError as err:
            raise ConfigError(f'{what} {str(p)!r}: cannot read it ({err.strerror})') from None
    if len(data) > MAX_FILE_BYTES:
        raise ConfigError(f'{what} {str(p)!r}: larger than {MAX_FILE_BYTES} bytes, the '
                          f'bound the tools read (a {what} is a few kB)')
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as err:
        raise ConfigError(f'{what} {str(p)!r}: not UTF-8 text (byte {err.start})') from None


def check_depth(p: Path, text: str, what: str) -> None:
    """ConfigError if the YAML ``text`` nests deeper than ``MAX_DEPTH`` (a syntax error or
    an alias ends the check quietly: the caller's parser says what it makes of them)."""
    for _ in _events(p, text, bounds_only=True, what=what):
        pass


def _events(p: Path, text: str, bounds_only: bool = False, what: str = 'params file'
            ) -> Iterator[yaml.Event]:
    """YAML events with clear one-line errors; the depth bound is checked as they come.

    ``bounds_only``: only the depth bound refuses; the events end quietly at an alias or a
    syntax error (for a caller that leaves those to rcl).
    """
    depth = 0
    try:
        for event in yaml.parse(text, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader)):
            if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                depth += 1
                if depth > MAX_DEPTH:
                    raise ConfigError(
                        f'{what} {str(p)!r}: nested deeper than {MAX_DEPTH} levels at line '
                        f'{event.start_mark.line + 1} (a params file needs at most 6; the bound '
                        'keeps a parser bomb out)')
            elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                depth -= 1
            elif isinstance(event, yaml.AliasEvent):
                if bounds_only:
                    return
                raise ConfigError(f'params file {str(p)!r}: alias *{event.anchor} at line '
                                  f'{event.start_mark.line + 1}: aliases and merge keys are not '
                                  'supported (rcl refuses them)')
            yield event
    except yaml.YAMLError as err:  # one line: where and what, as the YAML parser says
        if bounds_only:
            return
        mark = getattr(err, 'problem_mark', None)
        where = '' if mark is None else f' at line {mark.line + 1}, column {mark.column + 1}'
        what = getattr(err, 'problem', None) or str(err).replace('\n', ' ')
        raise ConfigError(f'params file {str(p)!r}: YAML syntax error{where}: {what}') from None


def _section_name(p: Path, name: str) -> str:
    """``name`` as written, once checked: a pattern rcl accepts whose node level is a rig
    node or a wildcard (:mod:`tether_rig.sections`)."""
    parts = components(name)
    if parts is None or parts[-1] not in NODE_NAMES + ('*', '**'):
        raise ConfigError(f'params file {str(p)!r}: unknown section {quote(name)}; expected '
                          f'{SHARED_SECTION}, a node name ({", ".join(NODE_NAMES)}) or one '
                          f'under a namespace, e.g. {node_section(NODE_NAMES[0])}')
    return name


class Sections(dict):
    """``{section: {name: value}}`` of a params file, sections as written and in file order
    (what rcl keeps), with ``places[section, name]``: the file and line each value was read
    from (for errors that name them)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.places: dict[tuple[str, str], str] = {}


def _parse(p: Path, events: Iterator[yaml.Event], strict: bool = True
           ) -> dict[str, dict[str, Any]]:
    """rcl's walk over the events: node keys, then ``ros__parameters``, then values.

    Section names are checked once the whole file has parsed, so a file that rcl refuses
    is refused for rcl's reason; ``strict`` false keeps them unchecked (a node's file may
    configure other nodes too).
    """
    raw: dict[str, dict[str, Any]] = {}
    lines: dict[tuple[str, str], int] = {}

    def fail(event: yaml.Event, what: str) -> ConfigError:
        return ConfigError(f'params file {str(p)!r}: {what} at line {event.start_mark.line + 1}')

    def value(event: yaml.Event, where: str) -> Any:
        if isinstance(event, yaml.ScalarEvent):
            quoted = event.style in ("'", '"')
            if not event.value and not quoted:
                raise fail(event, 'no value')
            return scalar_value(event.value, quoted or event.tag == _STR_TAG)
        if not isinstance(event, yaml.SequenceStartEvent):
            raise fail(event, 'expected a value or a list')
        items = []
        for item in events:
            if isinstance(item, yaml.SequenceEndEvent):
                break
            if not isinstance(item, yaml.ScalarEvent):
                raise fail(item, 'a list of parameters holds only numbers, strings or bools')
            items.append(value(item, where))
        kinds = {type(v).__name__ for v in items}
        if len(kinds) > 1:  # rcl: "Sequence should be of same type"
            raise fail(event, f'{where} = {quote(items)} mixes {" and ".join(sorted(kinds))}; ROS '
                       'needs one type per list (write 0.0, not 0, in a list of floats)')
        return items or None  # [] is NOT_SET in rcl

    def parameters(params: dict[str, Any], section: str, prefix: str) -> None:
        for key in events:
            if isinstance(key, yaml.MappingEndEvent):
                return
            if not isinstance(key, yaml.ScalarEvent) or not key.value:
                raise fail(key, 'a parameter name must be a non-empty scalar')
            name = prefix + key.value
            head = next(events)
            if isinstance(head, yaml.MappingStartEvent):
                parameters(params, section, name + '.')
            else:
                params[name] = value(head, f'{section}.{name}')  # a repeated key: the later wins
                lines[section, name] = key.start_mark.line + 1

    def nodes(names: tuple[str, ...]) -> None:
        for key in events:
            if isinstance(key, yaml.MappingEndEvent):
                return
            if not isinstance(key, yaml.ScalarEvent) or not key.value:
                raise fail(key, 'a node name must be a non-empty scalar (rcl: "Sequences '
                           'cannot be key")')
            head = next(events)
            if key.value.startswith(ROS_PARAMETERS):
                if not names:
                    raise fail(key, f'{ROS_PARAMETERS} needs a node name above it')
                if not isinstance(head, yaml.MappingStartEvent):
                    raise fail(head, f'{ROS_PARAMETERS} must be a mapping of parameter names '
                               'to values')
                section = '/'.join(names)
                parameters(raw.setdefault(section, {}), section, '')
            elif isinstance(head, yaml.MappingStartEvent):
                nodes(names + (key.value,))
            else:
                raise fail(head, f'cannot have a value before {ROS_PARAMETERS}')

    for event in events:
        if isinstance(event, yaml.MappingStartEvent):
            nodes(())
        elif isinstance(event, (yaml.SequenceStartEvent, yaml.ScalarEvent)):
            raise fail(event, 'expected a mapping of node sections')
    sections = Sections()
    for name, params in raw.items():
        node = _section_name(p, name) if strict else name  # (a node's file may name others)
        sections.setdefault(node, {}).update(params)
        sections.places.update({(node, key): f'params file {str(p)!r}, line {lines[name, key]}'
                                for key in params})
    return sections


def read_params_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Parse a ROS 2 params file into ``{section: {name: value}}`` as rcl does.

    Sections are ``/**`` and node names; values as rcl types them (README "Parameters").
    Raises ConfigError with one line naming the file, the place and the rule, also when the
    nodes would disagree on the rig's clock (:func:`check_shared_clock`).
    """
    p = Path(path)
    sections = _parse(p, _events(p, bounded_text(p)))
    check_shared_clock(sections, f'params file {str(p)!r}')
    return sections


def check_shared_clock(sections: Mapping[str, Mapping[str, Any]], where: str) -> None:
    """ConfigError if the nodes the file configures (has a section naming them for) would
    see different values of a ``CLOCK_PARAMS`` parameter, in the root namespace or any
    other: one set in a node's section only, say ``mode: realtime`` under ``tether_plant``
    with a ``tether_controller`` section too, leaves the controller answering each state as
    in lockstep. (A file for one node, as ``ros2 param dump`` writes, has nothing to
    disagree with.)"""
    named = {normalised(s).rsplit('/', 1)[-1] for s in sections}
    nodes = [node for node in NODE_NAMES if node in named]
    for namespace in _namespaces(sections):
        for name in CLOCK_PARAMS:
            spec = next(s for s in SHARED_PARAMS if s.name == name)
            seen, own = {}, []
            for node in nodes:
                fqn = fully_qualified(node, namespace)
                reaching = [s for s in sections if matches(s, fqn) and name in sections[s]]
                seen[node] = sections[reaching[-1]][name] if reaching else spec.default
                if reaching and normalised(reaching[-1]).endswith('/' + node):
                    own.append(node)
            if not all(_valid_clock(spec, value) for value in seen.values()):
                continue  # a bad value: its own error (naming the parameter and rule) later
            differ = [(a, b) for a in own for b in nodes if seen[a] != seen[b]]
            if differ:
                a, b = (fully_qualified(n, namespace) if namespace != '/' else n
                        for n in differ[0])
                raise ConfigError(
                    f'{where}: {name} is {quote(seen[differ[0][0]])} for {a} but '
                    f'{quote(seen[differ[0][1]])} for {b}: {name} is the rig\'s clock and '
                    f'every node must share it; set it under {SHARED_SECTION}, not in a '
                    'node\'s section')


def _namespaces(sections: Mapping[str, Any]) -> list[str]:
    """Where the file's sections may reach a node differently: the root, each namespace a
    section names without wildcards, and one that none names."""
    named = {normalised(s).rsplit('/', 1)[0] for s in sections}
    return ['/'] + sorted(n for n in named if n and '*' not in n) + ['/tether_hil_other']


def _valid_clock(spec: ParamSpec, value: Any) -> bool:
    try:
        value = coerce(spec, value)
    except ConfigError:
        return False
    return value in MODES if spec.name == 'mode' else math.isfinite(value) and value > 0


def check_params_file(path: str | Path) -> list[str]:
    """ConfigError if the file breaks a bound of :func:`read_params_file` that rcl does not
    have (size, nesting depth) or splits the rig's clock (:func:`check_shared_clock`): the
    nodes call it before rcl reads the file, so that they refuse what the tools refuse.
    Everything else is left to rcl. The file's section names, as written (none when the
    tools cannot read it: rcl says why, or reads it as it does)."""
    p = Path(path)
    if p.is_dir() or not os.access(p, os.R_OK):
        return []  # rcl says why it cannot read it
    text = bounded_text(p)
    for _ in _events(p, text, bounds_only=True):
        pass
    try:
        sections = _parse(p, _events(p, text), strict=False)
    except ConfigError:
        return []  # rcl says why (or reads it as it does)
    check_shared_clock(sections, f'params file {str(p)!r}')
    return list(sections)


def params_file_arguments(args: Sequence[str]) -> list[str]:
    """The ``--params-file FILE`` paths of a command line (after ``--ros-args``)."""
    return [args[i + 1] for i in range(len(args) - 1) if args[i] == '--params-file']


def node_values(sections: Mapping[str, Mapping[str, Any]], node: str,
                specs: Sequence[ParamSpec],
                places: Optional[Mapping[tuple[str, str], str]] = None, namespace: str = '/',
                extra: Optional[Mapping[str, Any]] = None) -> dict[str, Any]:
    """What ``node`` in ``namespace`` sees: every section that reaches it
    (:func:`tether_rig.sections.matches`), in file order, then ``extra`` (a run's own
    values), resolved against ``specs`` (the node's table). The client library's own are
    checked, then dropped. ``places`` (default: those of :class:`Sections`): where each
    value was read, for its error."""
    fqn = fully_qualified(node, namespace)
    reaching = [section for section in sections if matches(section, fqn)]
    given: dict[str, Any] = {}
    for section in reaching:
        given.update(sections[section])
    given.update(extra or {})
    places = getattr(sections, 'places', {}) if places is None else places
    where = {name: places[section, name] for section in reaching
             for name in sections[section] if (section, name) in places}
    client = {s.name: s for s in CLIENT_PARAMS}
    for name in [n for n in given if is_client_parameter(n)]:
        if name in client:
            coerce(client[name], given[name])
        del given[name]
    return resolve(specs, given, f'node {node}', where)


class _ParamsDumper(yaml.SafeDumper):
    """Block mappings, flow lists: the layout of config/default.yaml."""


_ParamsDumper.add_representer(list, lambda dumper, data: dumper.represent_sequence(
    'tag:yaml.org,2002:seq', data, flow_style=True))


def params_file_text(sections: Mapping[str, Mapping[str, Any]]) -> str:
    """A params file of ``sections`` (section name -> parameters), as the shipped ones are
    laid out: what ``read_params_file`` reads back. A bare node name is written as
    ``/**/NAME`` (:func:`tether_rig.sections.node_section`), which reaches the node in any
    namespace, as rcl matches it."""
    def written(name: str) -> str:
        return node_section(name) if name in NODE_NAMES else name

    return yaml.dump({written(name): {ROS_PARAMETERS: dict(values)}
                      for name, values in sections.items()},
                     Dumper=_ParamsDumper, sort_keys=False, width=99)


__all__ = ['ParamSpec', 'SHARED_PARAMS', 'CLIENT_PARAMS', 'MAX_FILE_BYTES', 'MAX_DEPTH',
           'coerce', 'resolve', 'recorded_values', 'read_params_file', 'node_values',
           'check_params_file', 'check_shared_clock', 'CLOCK_PARAMS', 'params_file_arguments',
           'is_unset', 'is_client_parameter', 'scalar_value', 'params_file_text', 'Sections']
