"""The view's scene (tether_hil.present.scene): geometry in the orbital frame, sizes, trail."""
import math

import numpy as np
import pytest

from tether_hil.present.scene import M_PER_KM, Scene, SceneConfig, shapes, subsatellite_position
from tether_rig.errors import ConfigError
from tether_rig.shapes import Shape

L_STAR = 20_000.0


def state(phi=0.0, theta=0.0, length=L_STAR):
    return (phi, 0.0, theta, 0.0, length, 0.0)


def by_name(scene):
    return {(s.ns, s.id): s for s in scene}


@pytest.mark.parametrize('phi, theta, expected', [
    (0.0, 0.0, (1.0, 0.0, 0.0)),            # outward equilibrium: up the local vertical
    (0.0, math.pi, (-1.0, 0.0, 0.0)),       # inward: below the main satellite
    (0.0, math.pi / 2, (0.0, 1.0, 0.0)),    # ahead along-track
    (math.pi / 2, 0.3, (0.0, 0.0, 1.0)),    # along the orbit normal
    (math.radians(30), math.radians(45),
     (math.cos(math.radians(30)) / math.sqrt(2), math.cos(math.radians(30)) / math.sqrt(2),
      0.5)),
])
def test_subsatellite_position_for_known_angles(phi, theta, expected):
    position = subsatellite_position(state(phi, theta, 1234.5))
    np.testing.assert_allclose(position, 1234.5 * np.array(expected), atol=1e-9)


def test_tether_runs_from_the_main_satellite_to_the_subsatellite_with_length_l():
    rng = np.random.default_rng(3)
    config = SceneConfig(nominal_length=L_STAR)
    for _ in range(20):
        phi, theta = rng.uniform(-1.4, 1.4), rng.uniform(-math.pi, math.pi)
        length = rng.uniform(1_000.0, 40_000.0)
        scene = by_name(shapes(state(phi, theta, length), config))
        tether = scene[('tether', 0)]
        assert tether.kind == 'LINE_STRIP'
        np.testing.assert_array_equal(tether.points[0], np.zeros(3))
        assert np.linalg.norm(tether.points[1] - tether.points[0]) == \
            pytest.approx(length / M_PER_KM, rel=1e-12)
        np.testing.assert_array_equal(scene[('subsatellite', 0)].points[0], tether.points[1])
        np.testing.assert_array_equal(scene[('main_satellite', 0)].points[0], np.zeros(3))


def test_axes_are_the_orbital_frame_scaled_to_l_star():
    scene = by_name(shapes(state(), SceneConfig(nominal_length=L_STAR)))
    for axis in range(3):
        arrow = scene[('axes', axis)]
        head = np.zeros(3)
        head[axis] = L_STAR / M_PER_KM
        np.testing.assert_array_equal(arrow.points, [np.zeros(3), head])
    assert not any(s.ns == 'axes' for s in shapes(state(), SceneConfig(L_STAR, axes=False)))


def test_trail_keeps_the_last_points_and_fades_to_the_newest():
    view = Scene(SceneConfig(nominal_length=L_STAR, trail_points=5))
    assert ('trail', 0) not in by_name(view.update(state(theta=0.0)))  # one point: no line
    for k in range(1, 9):
        scene = by_name(view.update(state(theta=0.01 * k)))
    trail = scene[('trail', 0)]
    assert len(trail.points) == 5
    np.testing.assert_allclose(trail.points[-1], scene[('subsatellite', 0)].points[0])
    np.testing.assert_allclose(trail.points[0],
                               subsatellite_position(state(theta=0.04)) / M_PER_KM)
    alpha = trail.colors[:, 3]
    assert alpha[0] == 0.0 and alpha[-1] == 1.0 and np.all(np.diff(alpha) > 0)
    no_trail = Scene(SceneConfig(nominal_length=L_STAR, trail_points=0))
    no_trail.update(state())
    assert ('trail', 0) not in by_name(no_trail.update(state(theta=0.1)))


@pytest.mark.parametrize('kwargs, words', [
    ({'nominal_length': 0.0}, 'nominal_length = 0.0'),
    ({'nominal_length': float('nan')}, 'nominal_length = nan'),
    ({'nominal_length': L_STAR, 'trail_points': -1}, 'trail_points = -1'),
    ({'nominal_length': L_STAR, 'trail_points': 2.5}, 'trail_points = 2.5'),
    ({'nominal_length': L_STAR, 'axes': 'yes'}, "axes = 'yes'"),
])
def test_bad_scene_settings_are_refused_by_name(kwargs, words):
    with pytest.raises(ConfigError, match=words.replace('.', r'\.')):
        SceneConfig(**kwargs)


def test_a_non_finite_or_short_state_is_refused():
    with pytest.raises(ConfigError, match='non-finite'):
        subsatellite_position(state(phi=float('nan')))
    with pytest.raises(ConfigError, match='expected 6'):
        subsatellite_position((0.0, 0.0, 1.0))


def test_shapes_check_their_points():
    with pytest.raises(ConfigError, match='a SPHERE has 1 point'):
        Shape('s', 0, 'SPHERE', [[0, 0, 0], [1, 1, 1]], [1, 1, 1], [1, 1, 1, 1])
    with pytest.raises(ConfigError, match='at least 2'):
        Shape('s', 0, 'LINE_STRIP', [[0, 0, 0]], [1, 0, 0], [1, 1, 1, 1])
    with pytest.raises(ConfigError, match='kind'):
        Shape('s', 0, 'CUBE', [[0, 0, 0]], [1, 1, 1], [1, 1, 1, 1])
    with pytest.raises(ConfigError, match='non-finite points'):
        Shape('s', 0, 'SPHERE', [[0, math.inf, 0]], [1, 1, 1], [1, 1, 1, 1])
