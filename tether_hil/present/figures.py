"""The figures of ``compare``, ``roa`` and ``campaign`` (the bag's own is
:mod:`tether_hil.present.bag_plot`); each writes one PNG and returns its path."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from tether_hil.analysis.campaign import CampaignResult
from tether_hil.analysis.compare import TARGET_DEG, Run
from tether_hil.analysis.roa import VERDICTS, RoaResult
from tether_hil.offline.metrics import amplitude, theta_offset_deg
from tether_hil.present.style import (OUTCOME_COLOURS, OUTCOME_MARKERS, OUTSIDE_RIGHT,
                                      law_colour, parameter_unit, pyplot)
from tether_sim.model import OMEGA_PHI, PHI, THETA
from tether_sim.params import PlantConfig
from tether_sim.plant import NS_PER_S


def per_orbit_envelope(orbits: np.ndarray, values: np.ndarray, bins: int
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(bin centres, min, max) of ``values`` over ``bins`` equal time bins."""
    edges = np.linspace(orbits[0], orbits[-1], bins + 1)
    index = np.clip(np.searchsorted(edges, orbits, side='right') - 1, 0, bins - 1)
    lo = np.full(bins, np.inf)
    hi = np.full(bins, -np.inf)
    np.minimum.at(lo, index, values)
    np.maximum.at(hi, index, values)
    return 0.5 * (edges[:-1] + edges[1:]), lo, hi


ZOOM_ORBITS = 3.0  # compare: the left column's first orbits, where the laws act [orbits]


def plot_compare(runs: list[Run], plant: PlantConfig, path: Path, title: str) -> Path:
    """Amplitude (log), tension envelope and in-plane angle of every run, in one PNG: the
    first ``ZOOM_ORBITS`` orbits on the left, the whole horizon on the right (one column
    when the horizon is short), one legend below."""
    plt = pyplot()
    horizon = max(float(r.trajectory.stamps_ns[-1]) / NS_PER_S / plant.system.orbit_period
                  for r in runs)
    spans = [min(ZOOM_ORBITS, horizon), horizon] if horizon > 2.0 * ZOOM_ORBITS else [horizon]
    fig, axes = plt.subplots(3, len(spans), sharey='row', squeeze=False,
                             figsize=(6.0 + 5.0 * len(spans), 10.5), layout='constrained',
                             gridspec_kw={'height_ratios': [3, 2, 1.4]})
    fig.suptitle(title)
    lowest = TARGET_DEG
    for run in runs:
        traj, colour = run.trajectory, law_colour(run.name)
        orbits = traj.stamps_ns / NS_PER_S / plant.system.orbit_period
        amp = np.degrees(amplitude(traj.states, run.a1))
        theta = theta_offset_deg(traj.states, plant)
        reached = run.row['orbits_to_1_deg']
        label = (f'{run.name}: 1 deg ' + ('not reached' if reached is None
                                          else f'after {reached:.1f} orbits')
                 + f', -T {run.row["tension_min_N"]:.1f}..{run.row["tension_max_N"]:.1f} N')
        lowest = min(lowest, float(np.min(amp)))
        for col, span in zip(axes.T, spans):
            keep = orbits <= span
            col[0].semilogy(orbits[keep], amp[keep], color=colour, lw=1.4,
                            label=label if span == spans[0] else None)
            bins = max(10, min(160, int(40 * span)))  # time bins of the envelopes
            pulls = keep[1:]
            centre, lo, hi = per_orbit_envelope(orbits[1:][pulls], -traj.applied[pulls], bins)
            col[1].fill_between(centre, lo, hi, color=colour, alpha=0.35, lw=0)
            centre, lo, hi = per_orbit_envelope(orbits[keep], theta[keep], bins)
            col[2].fill_between(centre, lo, hi, color=colour, alpha=0.35, lw=0)
    lim = plant.limits
    for col, span in zip(axes.T, spans):
        ax = col[0]
        ax.axhline(TARGET_DEG, color='k', ls=':', lw=1.0)
        ax.set_ylim(max(0.05, 0.8 * lowest), None)
        ax.set_title(f'first {span:.3g} orbits' if span < horizon else f'all {span:.3g} orbits')
        ax.grid(True, which='both', alpha=0.3)
        ax = col[1]
        for value, text in ((lim.tension_min, 'tension_min'), (lim.tension_max, 'tension_max')):
            ax.axhline(value, color='k', lw=1.0)
            ax.annotate(text, (0.995, value), xycoords=('axes fraction', 'data'), ha='right',
                        va='bottom' if value == lim.tension_min else 'top', fontsize=8)
        ax.axhline(plant.system.nominal_tension_magnitude(), color='k', ls=':', lw=1.0)
        ax.grid(True, alpha=0.3)
        col[2].set_xlabel('time [orbits]')
        col[2].grid(True, alpha=0.3)
        for ax in col:
            ax.set_xlim(0.0, span)
    axes[0][0].set_ylabel('out-of-plane amplitude A [deg]\nsqrt(phi^2 + (omega_phi/a1)^2)')
    axes[1][0].set_ylabel('tension -T [N]\n(range per time bin)')
    axes[2][0].set_ylabel('theta~ [deg]\n(range per time bin)')
    fig.legend(loc='outside lower center', ncols=min(3, len(runs)), fontsize=9)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_roa(result: RoaResult, plant: PlantConfig, a1: float, path: Path, title: str) -> Path:
    """Converged fraction against A0 for every law, and each law's samples by verdict."""
    plt = pyplot()
    s = result.settings
    summary = result.summary(a1)
    names = result.names
    cols = 3
    rows = 1 + math.ceil(len(names) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(13.0, 3.9 * rows), constrained_layout=True)
    fig.suptitle(title)
    top = plt.subplot2grid((rows, cols), (0, 0), colspan=cols, fig=fig)
    for ax in axes[0]:
        ax.remove()
    edges = np.array(summary['bin_edges_deg'])
    centres = 0.5 * (edges[:-1] + edges[1:])
    for name in names:
        f = np.array([np.nan if v is None else 100.0 * v
                      for v in summary['laws'][name]['converged_by_bin']])
        top.plot(centres, f, marker='o', color=law_colour(name),
                 label=f'{name} ({100 * summary["laws"][name]["converged"]:.0f} % overall)')
    top.set_xlabel('initial out-of-plane amplitude A0 [deg]')
    top.set_ylabel(f'converged within {s.orbits:g} orbits [%]')
    top.set_ylim(-3, 103)
    top.set_xlim(0, s.max_phi_deg)
    top.grid(True, alpha=0.3)
    a0 = np.degrees(np.hypot(result.offsets[:, PHI], result.offsets[:, OMEGA_PHI] / a1))
    inplane = np.degrees(result.offsets[:, THETA])
    for k, name in enumerate(names):
        ax = axes[1 + k // cols][k % cols]
        shares = []
        for i, verdict in enumerate(VERDICTS):
            mask = result.verdict[k] == i
            ax.scatter(a0[mask], inplane[mask], s=6, color=OUTCOME_COLOURS[verdict],
                       label=verdict if k == 0 else None)
            shares.append(f'{100 * np.mean(mask):.0f} %')
        ax.set_title(f'{name}: ' + ' / '.join(shares), color=law_colour(name), fontsize=10)
        ax.set_xlabel('A0 [deg]')
        ax.set_ylabel('theta~0 [deg]')
        ax.set_xlim(0, s.max_phi_deg)
    for k in range(len(names), (rows - 1) * cols):
        axes[1 + k // cols][k % cols].remove()
    laws, verdicts = (ax.get_legend_handles_labels() for ax in (top, axes[1][0]))
    top.legend(laws[0] + verdicts[0], laws[1] + [f'sample: {v}' for v in verdicts[1]],
               fontsize=9, title='panels\' titles: ' + ' / '.join(VERDICTS), title_fontsize=8,
               **OUTSIDE_RIGHT)
    fig.supxlabel(f'{s.samples} samples/law, seed {s.seed}: theta~0 +-{s.max_theta_deg:g} deg, '
                  f'l~0 +-{100 * s.max_length:g} % l*, rates +-Omega x those; converged: '
                  f'final-orbit max A <= max({s.ratio:g} A0, {s.floor_deg:g} deg), '
                  f'|theta~| <= {s.theta_tol_deg:g} deg, |l~| <= {100 * s.length_tol:g} % l*',
                  fontsize=8, x=0.01, ha='left')
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_histograms(result: CampaignResult, path: Path) -> Path:
    """Histograms per law: orbits to target, the applied tension range, max |theta~|."""
    plt = pyplot()
    t = result.table
    laws = list(dict.fromkeys(t['law']))
    fig, axes = plt.subplots(1, 3, figsize=(14.0, 4.6), layout='constrained')
    law_of = np.array(t['law'])

    def finite(name: str) -> np.ndarray:
        v = np.asarray(t[name], dtype=float)
        return v[np.isfinite(v)]

    def bins(*names: str):  # shared by the laws, so their histograms compare
        v = np.concatenate([finite(name) for name in names])
        return np.histogram_bin_edges(v, 40) if v.size else 10
    edges = (bins('orbits_to_target'), bins('tension_min_N', 'tension_max_N'),
             bins('theta_max_deg'))
    for law in laws:
        rows, colour = law_of == law, law_colour(law)
        reached = np.asarray(t['orbits_to_target'])[rows]
        reached = reached[np.isfinite(reached)]
        axes[0].hist(reached, bins=edges[0], color=colour, alpha=0.6,
                     label=f'{law} ({reached.size} reached)')
        for name, style in (('tension_min_N', {'hatch': '////', 'alpha': 0.35}),
                            ('tension_max_N', {'alpha': 0.7})):
            v = np.asarray(t[name])[rows]
            axes[1].hist(v[np.isfinite(v)], bins=edges[1], color=colour, **style,
                         label=f'{law} {name.split("_")[1]}')
        v = np.asarray(t['theta_max_deg'])[rows]
        axes[2].hist(v[np.isfinite(v)], bins=edges[2], color=colour, alpha=0.6, label=law)
    axes[2].set_yscale('log')
    axes[0].set_xlabel(f'orbits to A <= {result.campaign.target.amplitude_deg:g} deg')
    axes[1].set_xlabel('applied -T over the run [N]: smallest (hatched) and largest')
    axes[2].set_xlabel('max |theta~| over the run [deg]')
    for ax in axes:
        ax.set_ylabel('runs')
        ax.legend(fontsize=8, loc='lower center', bbox_to_anchor=(0.5, 1.0), ncols=2,
                  frameon=False)
        ax.grid(True, alpha=0.3)
    fig.suptitle(f'{result.campaign.source.name}: {result.campaign.samples} samples, seed '
                 f'{result.campaign.seed}, {result.campaign.horizon_orbits:g} orbits; commands '
                 f'from the laws {", ".join(laws)}')
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_dispersions(result: CampaignResult, path: Path) -> Path:
    """Final amplitude against each dispersed parameter, coloured by law, one marker per
    outcome."""
    plt = pyplot()
    t = result.table
    names = [d.parameter for d in result.campaign.dispersions] or ['sample']
    cols = min(4, len(names))
    rows = math.ceil(len(names) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.0 * rows + 0.8), squeeze=False,
                             layout='constrained')
    outcome = np.array(t['outcome'])
    law_of = np.array(t['law'])
    final = np.asarray(t['final_amplitude_deg'], dtype=float)
    final = np.where(np.isfinite(final), final, np.nanmax(final, initial=1.0) * 2.0)
    for k, name in enumerate(names):
        ax = axes[k // cols][k % cols]
        x = np.asarray(t[name], dtype=float)
        for law in dict.fromkeys(t['law']):
            for verdict, marker in OUTCOME_MARKERS.items():
                mask = (outcome == verdict) & (law_of == law)
                if mask.any():
                    ax.scatter(x[mask], final[mask], s=12, color=law_colour(law),
                               marker=marker, alpha=0.7, linewidths=1.0,
                               label=f'{law}: {verdict}' if k == 0 else None)
        ax.axhline(result.campaign.target.amplitude_deg, color='k', lw=0.8, ls='--')
        ax.set_yscale('log')
        unit = parameter_unit(name) if name != 'sample' else ''
        ax.set_xlabel(f'{name} [{unit}]' if unit else name)
        ax.set_ylabel('final A [deg]')
        ax.grid(True, alpha=0.3)
    for k in range(len(names), rows * cols):
        axes[k // cols][k % cols].remove()
    fig.legend(loc='outside lower center', ncols=3, fontsize=8)
    fig.suptitle(f'{result.campaign.source.name}: outcome against each dispersed parameter, '
                 f'commands from the laws {", ".join(dict.fromkeys(t["law"]))} (failed: '
                 f'plotted above the top; dashed: the {result.campaign.target.amplitude_deg:g} '
                 'deg target)')
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
