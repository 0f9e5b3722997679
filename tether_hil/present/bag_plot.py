"""A bag as one figure: phi's decay against the law's prediction, theta, l and T.

Pure Python (no ROS client library): states are deserialized with rosbags' Jazzy typestore.
Time is the states' header stamp (simulation time), shown in orbits t Omega / (2 pi).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Optional

import numpy as np

from tether_hil import bag
from tether_hil.analysis.compare import OPTIMAL
from tether_hil.analysis.replay.record import PhaseProgress, Progress, configs, run_from_bag
from tether_hil.present.style import OUTSIDE_RIGHT, law_colour, pyplot
from tether_rig.errors import ConfigError, DamagedBagError
from tether_rig.messages import NS_PER_S, STATE_TOPIC
from tether_rig.names import CONTROLLER_NODE, PLANT_NODE

THETA_EQUILIBRIUM = {'outward': 0.0, 'inward': math.pi}  # [rad]
LAW_NUMBERS = ('orbit_rate', 'a1', 'predicted_decay_per_orbit', 'lambda', 'nominal_tension_N')


def _check_law(law: dict, where: Path) -> None:
    """The law record holds what the plot reads (a bag from another writer may not)."""
    band = law.get('tension_band_N')
    bad = [k for k in LAW_NUMBERS if not isinstance(law.get(k), (int, float))
           or isinstance(law.get(k), bool)]
    if law.get('equilibrium') not in THETA_EQUILIBRIUM or not isinstance(law.get('law'), str):
        bad.append('equilibrium/law')
    if not (isinstance(band, list) and len(band) == 2
            and all(isinstance(v, (int, float)) for v in band)):
        bad.append('tension_band_N')
    if bad:
        raise DamagedBagError(f'{where}: the {bag.LAW_RECORD} record lacks or mistypes '
                              f'{", ".join(bad)}: nothing to plot against')


def series(recorded: bag.Bag, progress: Optional[Progress] = None) -> dict[str, Any]:
    """The plotted curves of a bag, as arrays.

    Returns
    -------
    dict
        ``orbits`` (time / orbit period), ``amplitude_deg`` (A = sqrt(phi^2 +
        (omega_phi / a1)^2)), ``predicted_deg`` (from 1/A^2 = 1/A0^2 + decay * orbits; NaN
        where that would be infinite), ``theta_offset_deg`` (theta - theta_eq, wrapped),
        ``length_offset_m`` (l - l*), ``pull_N`` (the applied tension as a magnitude, -T,
        from effort[2]) and the ``law`` summary.

    ConfigError if the bag has fewer than two states, no law record or no controller
    parameters (``progress``: of decoding the messages).
    """
    law, controller = recorded.law, recorded.parameters.get(CONTROLLER_NODE)
    external = recorded.parameters.get(PLANT_NODE, {}).get('controller') == 'external'
    run = None
    if law is None and external:  # the physics of the rig's law on the plant's parameters,
        run = run_from_bag(recorded, progress)  # no prediction: the controller is not it
        law = dict(configs(run)[1].summary(), law='external',
                   predicted_decay_per_orbit=math.nan)
        controller = recorded.parameters[PLANT_NODE]
    if law is None:
        raise ConfigError(f'bag {recorded.directory} has no {bag.LAW_RECORD} record (the '
                          'recorder never reached the controller): nothing to compare with')
    _check_law(law, recorded.directory)
    if controller is None:
        raise ConfigError(f'bag {recorded.directory} has no {CONTROLLER_NODE} parameters: '
                          'l* is unknown')
    if run is None:
        run = run_from_bag(recorded, progress)
    if run.states.shape[0] < 2:
        raise ConfigError(f'bag {recorded.directory} has {run.states.shape[0]} message(s) on '
                          f'{STATE_TOPIC}: a plot needs two states at least')
    t = run.state_stamps_ns / NS_PER_S
    phi, omega_phi, theta, _, length, _ = run.truth.T  # true states (faults: not measured)
    tension = run.applied
    orbits = t * law['orbit_rate'] / (2.0 * math.pi)
    amplitude = np.hypot(phi, omega_phi / law['a1'])
    elapsed = orbits - orbits[0]
    inverse_sq = 1.0 / amplitude[0] ** 2 + law['predicted_decay_per_orbit'] * elapsed
    with np.errstate(divide='ignore', invalid='ignore'):
        predicted = np.where(inverse_sq > 0.0, 1.0 / np.sqrt(inverse_sq), np.nan)
    theta_eq = THETA_EQUILIBRIUM[law['equilibrium']]
    theta_offset = np.remainder(theta - theta_eq + math.pi, 2.0 * math.pi) - math.pi
    return {'orbits': orbits, 'amplitude_deg': np.degrees(amplitude),
            'predicted_deg': np.degrees(predicted), 'theta_offset_deg': np.degrees(theta_offset),
            'length_offset_m': length - controller['nominal_length'], 'pull_N': -tension,
            'law': law}


def commands_source(law: dict, profile: Optional[dict]) -> str:
    """What produced the bag's commands, for the title."""
    if profile is not None:
        return (f'stored profile ({profile.get("source", "?")}), '
                f'{profile.get("objective", "?")} objective')
    if law['law'] == 'external':
        return 'commands from an external controller'
    return f'commands from the {law["law"]} law' + (
        f', lambda = {law["lambda"]:.4g} s^2' if predicts(law, None) else '')


def predicts(law: dict, profile: Optional[dict]) -> bool:
    """Whether the bag's commands follow the law's centre-manifold prediction (not a
    stored profile, not law pump's wave, not an external controller)."""
    return profile is None and law['law'] not in ('pump', 'external')


def plot_bag(directory: str | Path, out_png: str | Path,
             recorded: Optional[bag.Bag] = None,
             progress: Optional[PhaseProgress] = None) -> Path:
    """Draw the bag at ``directory`` (``recorded``, when the caller has read it already)
    into ``out_png``; returns the PNG's path. ``progress(label, unit)``: a callback per
    phase (reading, decoding), or None. ConfigError before any work if ``out_png``'s folder
    does not exist."""
    out = Path(out_png)
    if not out.parent.is_dir():
        raise ConfigError(f'-o {out}: folder {out.parent} does not exist')
    if out.is_dir():
        raise ConfigError(f'-o {out} is a folder: name the PNG file to write')

    def phase(label: str, unit: str) -> Optional[Progress]:
        return None if progress is None else progress(label, unit)

    if recorded is None:
        recorded = bag.read_bag(directory, phase('reading', 'messages'))
    s = series(recorded, phase('decoding', 'messages'))
    law = s['law']
    x = s['orbits']
    plt = pyplot()
    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(11.0, 10.0), layout='constrained')
    fig.suptitle(f'{Path(directory).name}: {commands_source(law, recorded.profile)}, '
                 f'{law["equilibrium"]} equilibrium')
    colour = law_colour(law['law']) if recorded.profile is None else law_colour(OPTIMAL)

    ax = axes[0]
    ax.plot(x, s['amplitude_deg'], color=colour, label='A = sqrt(phi^2 +\n(omega_phi/a1)^2)')
    if predicts(law, recorded.profile):
        ax.plot(x, s['predicted_deg'], color='grey', linestyle='--',
                label=f'predicted: 1/A^2 grows\n{law["predicted_decay_per_orbit"]:.3g} '
                      'rad^-2 per orbit')
    ax.set_ylabel('phi amplitude [deg]')
    ax.set_ylim(bottom=0.0)
    ax.legend(**OUTSIDE_RIGHT)

    axes[1].plot(x, s['theta_offset_deg'], color=colour)
    axes[1].set_ylabel('theta - theta_eq [deg]')

    axes[2].plot(x, s['length_offset_m'], color=colour)
    axes[2].set_ylabel('l - l* [m]')

    ax = axes[3]
    # state k's effort is the tension held over the step that ended at it: a stair over
    # [t_(k-1), t_k]; the first state ends no step
    ax.stairs(s['pull_N'][1:], x, baseline=None, color=colour,
              label='applied -T\n(held per step)')
    for value, label in zip(law['tension_band_N'], ('limits', None)):
        ax.axhline(value, color='black', linestyle=':', linewidth=1.0, label=label)
    ax.axhline(-law['nominal_tension_N'], color='grey', linestyle='--', linewidth=1.0,
               label='nominal')
    ax.set_ylim(0.0, 1.15 * max(max(law['tension_band_N']), float(np.max(s['pull_N']))))
    ax.set_ylabel('tether tension -T [N]')
    ax.set_xlabel('orbits')
    ax.legend(**OUTSIDE_RIGHT)
    for ax in axes:
        ax.grid(True, alpha=0.3)

    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
