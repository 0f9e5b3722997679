"""Which params-file sections reach which node: the wildcard matching of rclpy (Jazzy).

A section name is a node's fully qualified name or a pattern: ``/**`` stands for any
number of namespace levels (none too), ``/*`` for exactly one, and a name without a leading
``/`` is read as if it had one (``tether_plant`` is ``/tether_plant``: the root namespace
only). Every section that matches a node's name reaches it, in file order, a later value
winning; repeated sections merge by their exact spelling (rcl keeps ``tether_plant`` and
``/tether_plant`` apart, so their order decides). Checked against a real node in
``test/ros/test_namespace.py``.

The project writes node sections as ``/**/NAME`` (:func:`node_section`), which reach the
node in any namespace, as ``/**`` does.
"""
from __future__ import annotations

import re
from typing import Any, Iterable, Mapping, Optional

from tether_rig.errors import ConfigError, quote

ANY_NAMESPACE = '/**'
# Topics the rig names absolutely: a rig in a namespace remaps them into it
# (-r /clock:=clock, the replacement relative to the node's namespace: /sat1/clock)
GLOBAL_TOPICS = ('/clock', '/diagnostics')
_COMPONENT = re.compile(r'\*\*|\*|[A-Za-z0-9_]+')
_NAMESPACE = re.compile(r'(/[A-Za-z0-9_]+)*')  # a namespace without the trailing /: /sat1
_NODE = re.compile(r'(/?([A-Za-z_][A-Za-z0-9_]*/)*)?[A-Za-z_][A-Za-z0-9_]*')


def node_section(node: str) -> str:
    """The section the tools write for ``node``: it reaches the node in every namespace."""
    return f'{ANY_NAMESPACE}/{node}'


def normalised(section: str) -> str:
    """``section`` with the leading ``/`` that rclpy adds."""
    return section if section.startswith('/') else '/' + section


def components(section: str) -> Optional[list[str]]:
    """The levels of a section name, None if rcl would refuse it (characters other than
    alphanumerics, ``_``, ``/``, and ``*`` as a whole level)."""
    parts = normalised(section)[1:].split('/')
    return parts if all(_COMPONENT.fullmatch(p) for p in parts) else None


def _pattern(section: str) -> re.Pattern:
    """rclpy's regular expression of a section: ``/**`` -> ``(/\\w+)*``, ``/*`` -> ``(/\\w+)``."""
    text = ''
    for part in normalised(section)[1:].split('/'):
        text += r'(/\w+)*' if part == '**' else r'(/\w+)' if part == '*' \
            else '/' + re.escape(part)
    return re.compile(text)


def matches(section: str, fqn: str) -> bool:
    """True if ``section`` reaches the node named ``fqn`` (``/sat1/tether_plant``)."""
    return _pattern(section).fullmatch(fqn) is not None


def fully_qualified(node: str, namespace: str = '/') -> str:
    """``/sat1/tether_plant`` of node ``tether_plant`` in namespace ``/sat1`` (or ``sat1``)."""
    return f'{normalised(namespace).rstrip("/")}/{node}'


def node_name(name: str, namespace: str = '/') -> str:
    """The fully qualified name a node in ``namespace`` reads ``name`` as: ``/a/b`` as it
    is, ``tether_recorder`` in ``namespace``; ConfigError if no node could have it."""
    if not _NODE.fullmatch(name):
        raise ConfigError(f'node name {quote(name)}: a ROS node name is a name of letters, '
                          'digits and _ not starting with a digit, optionally after a '
                          'namespace (tether_recorder, /sat1/tether_recorder)')
    return name if name.startswith('/') else fully_qualified(name, namespace)


def check_namespace(namespace: str, what: str = '--namespace') -> str:
    """The namespace as ROS writes it (``/sat1``; ``/`` the root), or ConfigError."""
    ns = normalised(namespace.strip()).rstrip('/') or '/'
    if ns != '/' and (not _NAMESPACE.fullmatch(ns)
                      or any(p[0].isdigit() for p in ns[1:].split('/'))):
        raise ConfigError(f'{what} {quote(namespace)}: a ROS namespace is names of letters, '
                          'digits and _ separated by /, none starting with a digit (sat1, '
                          '/fleet/sat1)')
    return ns


def stray_sections(sections: Iterable[str], node: str, fqn: str) -> list[str]:
    """The sections naming ``node`` (its name as their last level) that do not reach it at
    ``fqn``, when none naming it does: the node would run without its own values."""
    named = [s for s in sections if normalised(s).rsplit('/', 1)[-1] == node]
    if any(matches(s, fqn) for s in named):
        return []
    return named


def stray_line(where: str, section: str, fqn: str) -> str:
    """The one line that refuses a section written for ``fqn``'s node in another namespace."""
    namespace = fqn.rsplit('/', 1)[0] or '/'
    node = fqn.rsplit('/', 1)[1]
    return (f'{where}: section {quote(section)} does not reach node {fqn} (namespace '
            f'{namespace}), which would run without its values; name the section '
            f'{node_section(node)} (any namespace) or {fqn}')


def beaten_by(sections: Mapping[str, Mapping[str, Any]], fqn: str,
              values: Mapping[str, Any]) -> Optional[tuple[str, str]]:
    """A later params file's section ``fqn`` (``values``) merges into this file's section of
    that spelling, at its place (rcl): the first section after it that reaches the node and
    sets one of ``values`` otherwise (it would win over the later file), as (section, name);
    None if none does (or the file has no section ``fqn``: the later one comes last)."""
    names = list(sections)
    if fqn not in sections:
        return None
    for section in names[names.index(fqn) + 1:]:
        shared = [name for name, value in values.items()
                  if name in sections[section] and sections[section][name] != value]
        if shared and matches(section, fqn):
            return section, shared[0]
    return None


def rig_namespace(topics: Iterable[str], state_topic: str = 'tether/state') -> str:
    """The namespace a bag's rig ran in, from its recorded topic names: the prefix of its
    ``state_topic`` (``/sat1/tether/state`` -> ``/sat1``); the root if none is recorded."""
    found = sorted(t for t in topics if normalised(t).endswith('/' + state_topic))
    return normalised(found[0])[:-len(state_topic) - 1] or '/' if found else '/'


def rig_topic(topic: str, namespace: str) -> str:
    """A recorded topic as the rig names it outside any namespace: ``/sat1/tether/state``
    -> ``tether/state``, ``/sat1/clock`` -> ``/clock`` (``GLOBAL_TOPICS``); others as they
    are."""
    if namespace == '/' or not topic.startswith(namespace + '/'):
        return topic
    rest = topic[len(namespace) + 1:]
    return '/' + rest if '/' + rest in GLOBAL_TOPICS else rest


__all__ = ['ANY_NAMESPACE', 'GLOBAL_TOPICS', 'node_section', 'normalised', 'components',
           'matches', 'fully_qualified', 'node_name', 'check_namespace', 'stray_sections',
           'stray_line', 'beaten_by', 'rig_namespace', 'rig_topic']
