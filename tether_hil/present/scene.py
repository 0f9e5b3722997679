"""The 3-D scene of the rig in the orbital frame: main satellite, tether, subsatellite.

Frame ``FRAME_ID`` is :mod:`tether_sim.model`'s rotating orbital frame with its origin at
the main satellite: x radial (outward, the local vertical), y along-track, z along the orbit
normal. The subsatellite sits at l (cos phi cos theta, cos phi sin theta, sin phi). The
scene is in kilometres, the unit a viewer's grid reads well at the scale of a tether (1 to
100 km). The satellites are drawn much larger than they are (a fraction of l*), so that
they show at that scale.

Shapes (:class:`tether_rig.shapes.Shape`, namespace / id):

* ``main_satellite`` / 0: sphere at the origin;
* ``tether`` / 0: line from the main satellite to the subsatellite, of length l;
* ``subsatellite`` / 0: sphere at the subsatellite;
* ``trail`` / 0: line through the last ``trail_points`` subsatellite positions shown,
  fading from transparent (oldest) to opaque (newest); absent until two are known;
* ``axes`` / 0, 1, 2: arrows of length l* along x (local vertical, red), y (along-track,
  green) and z (orbit normal, blue), when ``axes`` is on.

Pure numpy: :mod:`tether_rig.messages` converts the shapes to a MarkerArray.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from tether_rig.errors import ConfigError, quote
from tether_rig.names import LENGTH, PHI, STATE_NAMES, THETA
from tether_rig.shapes import Shape

FRAME_ID = 'orbital'  # the frame of every marker (header.frame_id)
M_PER_KM = 1000.0
MAX_TRAIL_POINTS = 100_000
# Sizes as fractions of l* (so the scene reads alike for a 1 km or a 100 km tether).
MAIN_DIAMETER = 0.06
SUB_DIAMETER = 0.04
TETHER_WIDTH = 0.005
TRAIL_WIDTH = 0.003
AXIS_SHAFT = 0.006
MAIN_COLOR = (0.75, 0.75, 0.8, 1.0)
SUB_COLOR = (1.0, 0.6, 0.1, 1.0)
TETHER_COLOR = (0.9, 0.9, 0.2, 1.0)
TRAIL_COLOR = (1.0, 0.6, 0.1)
AXIS_COLORS = ((0.9, 0.2, 0.2, 1.0), (0.2, 0.8, 0.2, 1.0), (0.3, 0.4, 1.0, 1.0))


def subsatellite_position(state: Sequence[float]) -> np.ndarray:
    """Position of the subsatellite relative to the main satellite [m], orbital frame.

    Parameters
    ----------
    state : the state in ``STATE_NAMES`` order (phi [rad], theta [rad], l [m] are used)
    """
    if len(state) != len(STATE_NAMES):
        raise ConfigError(f'state has {len(state)} values, expected {len(STATE_NAMES)} '
                          f'({", ".join(STATE_NAMES)})')
    phi, theta, length = float(state[PHI]), float(state[THETA]), float(state[LENGTH])
    if not all(math.isfinite(v) for v in (phi, theta, length)):
        raise ConfigError(f'state: non-finite phi, theta or length ({phi!r}, {theta!r}, '
                          f'{length!r})')
    return length * np.array([math.cos(phi) * math.cos(theta),
                              math.cos(phi) * math.sin(theta), math.sin(phi)])


@dataclass(frozen=True)
class SceneConfig:
    """What the scene draws.

    Parameters
    ----------
    nominal_length : l* [m], which sets the sizes of the satellites and the axes
    trail_points : subsatellite positions kept in the trail (0: no trail)
    axes : draw the local vertical, along-track and orbit-normal axes
    """

    nominal_length: float
    trail_points: int = 200
    axes: bool = True

    def __post_init__(self) -> None:
        length = self.nominal_length
        if isinstance(length, bool) or not isinstance(length, (int, float)) \
                or not math.isfinite(length) or length <= 0.0:
            raise ConfigError(f'nominal_length = {quote(length)}: must be a finite number > 0')
        points = self.trail_points
        if isinstance(points, bool) or not isinstance(points, int) \
                or not 0 <= points <= MAX_TRAIL_POINTS:
            raise ConfigError(f'trail_points = {quote(points)}: must be an integer in '
                              f'[0, {MAX_TRAIL_POINTS}]')
        if not isinstance(self.axes, bool):
            raise ConfigError(f'axes = {quote(self.axes)}: must be true or false')


def shapes(state: Sequence[float], config: SceneConfig,
           trail: Iterable[np.ndarray] = ()) -> list[Shape]:
    """The scene of one state; ``trail``: earlier subsatellite positions [m], oldest first
    (the newest, this state's, included)."""
    size = config.nominal_length / M_PER_KM  # l* [km]
    sub = subsatellite_position(state) / M_PER_KM
    origin = np.zeros(3)
    out = [
        Shape('main_satellite', 0, 'SPHERE', origin, [MAIN_DIAMETER * size] * 3, MAIN_COLOR),
        Shape('tether', 0, 'LINE_STRIP', [origin, sub], [TETHER_WIDTH * size, 0, 0],
              TETHER_COLOR),
        Shape('subsatellite', 0, 'SPHERE', sub, [SUB_DIAMETER * size] * 3, SUB_COLOR),
    ]
    path = [np.asarray(p, dtype=float) / M_PER_KM for p in trail]
    if len(path) >= 2:
        alpha = np.linspace(0.0, 1.0, len(path))
        out.append(Shape('trail', 0, 'LINE_STRIP', path, [TRAIL_WIDTH * size, 0, 0],
                         TRAIL_COLOR + (1.0,),
                         colors=[TRAIL_COLOR + (a,) for a in alpha]))
    if config.axes:
        shaft = AXIS_SHAFT * size
        for axis, color in enumerate(AXIS_COLORS):
            head = np.zeros(3)
            head[axis] = size
            out.append(Shape('axes', axis, 'ARROW', [origin, head],
                             [shaft, 2.0 * shaft, 4.0 * shaft], color))
    return out


class Scene:
    """The scene of successive states, with the trail of the subsatellite they showed."""

    def __init__(self, config: SceneConfig) -> None:
        self.config = config
        self._trail: deque[np.ndarray] = deque(maxlen=config.trail_points)

    def update(self, state: Sequence[float]) -> list[Shape]:
        """The shapes of ``state``, which joins the trail."""
        if self.config.trail_points:
            self._trail.append(subsatellite_position(state))
        return shapes(state, self.config, self._trail)


__all__ = ['FRAME_ID', 'M_PER_KM', 'SceneConfig', 'Scene', 'shapes', 'subsatellite_position']
