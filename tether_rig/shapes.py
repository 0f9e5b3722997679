"""The shapes of the rig's 3-D view, as plain arrays (no ROS client library).

A :class:`Shape` is one ``visualization_msgs/Marker`` without the ROS types: the scene is
computed from a state by :mod:`tether_hil.present.scene` and converted to and from a
``visualization_msgs/MarkerArray`` by :mod:`tether_rig.messages` (``markers_to_msg``,
``msg_to_shapes``), the one conversion module.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from tether_rig.errors import ConfigError

# Marker kinds, named as visualization_msgs/Marker names its type constants.
KINDS = ('ARROW', 'SPHERE', 'LINE_STRIP')


def rgba(values) -> np.ndarray:
    """Colours as float64 arrays holding float32 values: what a ColorRGBA carries."""
    return np.asarray(values, dtype=np.float32).astype(float)


@dataclass(frozen=True, eq=False)
class Shape:
    """One marker of the scene.

    Parameters
    ----------
    ns, id : the marker's namespace and id (the pair names it for the viewer)
    kind : one of ``KINDS``
    points : (N, 3) positions [km] in the scene's frame: the centre of a SPHERE (N = 1),
        the tail and head of an ARROW (N = 2), the vertices of a LINE_STRIP (N >= 2)
    scale : (3,) [km]: a SPHERE's diameters; a LINE_STRIP's width in x; an ARROW's shaft
        and head diameters in x, y and head length in z
    color : (4,) RGBA in [0, 1], kept at float32 precision (as ``std_msgs/ColorRGBA``)
    colors : (N, 4) RGBA per point (a LINE_STRIP's fading trail), or None
    """

    ns: str
    id: int
    kind: str
    points: np.ndarray
    scale: np.ndarray
    color: np.ndarray
    colors: Optional[np.ndarray] = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ConfigError(f'shape {self.ns}/{self.id}: kind = {self.kind!r}: must be one of '
                              f'{", ".join(KINDS)}')
        points = np.asarray(self.points, dtype=float).reshape(-1, 3)
        minimum = {'SPHERE': 1, 'ARROW': 2, 'LINE_STRIP': 2}[self.kind]
        exact = self.kind != 'LINE_STRIP'
        if len(points) < minimum or (exact and len(points) != minimum):
            raise ConfigError(f'shape {self.ns}/{self.id}: a {self.kind} has '
                              f'{"" if exact else "at least "}{minimum} point(s), '
                              f'not {len(points)}')
        object.__setattr__(self, 'points', points)
        object.__setattr__(self, 'scale', np.asarray(self.scale, dtype=float).reshape(3))
        object.__setattr__(self, 'color', rgba(self.color).reshape(4))
        if self.colors is not None:
            colors = rgba(self.colors).reshape(-1, 4)
            if len(colors) != len(points):
                raise ConfigError(f'shape {self.ns}/{self.id}: {len(colors)} colours for '
                                  f'{len(points)} points')
            object.__setattr__(self, 'colors', colors)
        for name in ('points', 'scale', 'color', 'colors'):
            value = getattr(self, name)
            if value is not None and not np.all(np.isfinite(value)):
                raise ConfigError(f'shape {self.ns}/{self.id}: non-finite {name}')

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Shape):
            return NotImplemented
        same_colors = (self.colors is None and other.colors is None) or (
            self.colors is not None and other.colors is not None
            and np.array_equal(self.colors, other.colors))
        return (self.ns, self.id, self.kind) == (other.ns, other.id, other.kind) \
            and same_colors and all(
            np.array_equal(getattr(self, n), getattr(other, n))
            for n in ('points', 'scale', 'color'))


__all__ = ['KINDS', 'Shape', 'rgba']
