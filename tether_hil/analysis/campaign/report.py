"""The campaign's summary: success rates with Wilson intervals, percentiles, the worst cases
per law, and its text.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping

import numpy as np

from tether_hil.analysis.campaign.run import CampaignResult
from tether_hil.analysis.campaign.spec import OUTCOMES, Target


def wilson(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a success rate (``trials`` >= 1)."""
    from scipy.special import ndtri

    z = float(ndtri(0.5 + 0.5 * confidence))
    p = successes / trials
    z2n = z * z / trials
    centre = (p + 0.5 * z2n) / (1.0 + z2n)
    half = z / (1.0 + z2n) * math.sqrt(p * (1.0 - p) / trials + z2n / (4.0 * trials))
    return max(0.0, centre - half), min(1.0, centre + half)


PERCENTILES = (5, 50, 95, 99)
WORST = 5  # worst cases per law in the summary


def badness(table: Mapping[str, Any], i: int, target: Target) -> tuple:
    """Sort key, worst first: failed (earliest), not converged (farthest past the target:
    the largest of final A / target and each in-plane maximum / its bound), then converged
    (slowest)."""
    outcome = OUTCOMES.index(table['outcome'][i])
    if outcome == 2:
        return (-2, np.nan_to_num(table['failed_at_orbit'][i], nan=-1.0))
    if outcome == 1:
        ratios = [table['final_amplitude_deg'][i] / target.amplitude_deg]
        if target.theta_max_deg is not None:
            ratios.append(table['theta_max_deg'][i] / target.theta_max_deg)
        if target.length_max is not None:
            ratios.append(table['length_max_fraction'][i] / target.length_max)
        return (-1, -max(ratios))
    return (0, -table['orbits_to_target'][i])


def reason_kinds(outcome: str, reason: str) -> list[str]:
    """The kinds of a row's reason, without its numbers (what the summary counts)."""
    if outcome == 'failed':
        return [reason.split(' at orbit')[0].split(':')[0]]
    if outcome == 'not converged':
        return [part.split(' reached')[0].split(' above')[0] + ' beyond the target'
                for part in reason.split('; ')]
    return []


def summarize(result: CampaignResult, confidence: float = 0.95) -> dict:
    """Per law: success rate and its Wilson interval, outcome and reason counts,
    percentiles, tension range, the worst rows."""
    t = result.table
    c = result.campaign
    laws = {}
    for law in dict.fromkeys(t['law']):
        rows = [i for i, name in enumerate(t['law']) if name == law]
        outcome = [t['outcome'][i] for i in rows]
        k = outcome.count('converged')
        reached = np.array([t['orbits_to_target'][i] for i in rows
                            if t['outcome'][i] == 'converged'])
        reasons: dict[str, int] = {}
        for i in rows:
            for kind in reason_kinds(t['outcome'][i], t['reason'][i]):
                reasons[kind] = reasons.get(kind, 0) + 1
        worst = sorted(rows, key=lambda i: badness(t, i, c.target))[:WORST]
        lo, hi = wilson(k, len(rows), confidence)
        laws[law] = {
            'runs': len(rows), 'converged': k,
            'not_converged': outcome.count('not converged'), 'failed': outcome.count('failed'),
            'success_rate': k / len(rows), 'success_interval': [lo, hi],
            'reasons': reasons,
            'orbits_to_target_percentiles': {
                f'p{q}': float(np.percentile(reached, q)) if reached.size else None
                for q in PERCENTILES},
            'tension_min_N': float(np.nanmin(np.asarray(t['tension_min_N'])[rows]))
            if np.isfinite(np.asarray(t['tension_min_N'])[rows]).any() else None,
            'tension_max_N': float(np.nanmax(np.asarray(t['tension_max_N'])[rows]))
            if np.isfinite(np.asarray(t['tension_max_N'])[rows]).any() else None,
            'theta_max_deg_p95': float(np.nanpercentile(np.asarray(t['theta_max_deg'])[rows],
                                                        95))
            if np.isfinite(np.asarray(t['theta_max_deg'])[rows]).any() else None,
            'worst': [{'row': int(i), 'sample': int(t['sample'][i]),
                       'outcome': t['outcome'][i], 'reason': t['reason'][i],
                       'orbits_to_target': t['orbits_to_target'][i],
                       'final_amplitude_deg': t['final_amplitude_deg'][i],
                       'values': {d.parameter: t[d.parameter][i] for d in c.dispersions}}
                      for i in worst],
        }
    return {'campaign': str(c.source), 'params_file': str(c.params_file), 'seed': c.seed,
            'samples': c.samples, 'horizon_orbits': c.horizon_orbits, 'steps': result.steps,
            'target': dataclasses.asdict(c.target), 'confidence': confidence,
            'dispersed': [d.parameter for d in c.dispersions], 'model_error': c.model_error,
            'tasks': result.tasks,
            'laws': laws}


def summary_text(summary: Mapping[str, Any], paths: Mapping[str, Any]) -> str:
    """The summary for people: a table per law, the worst cases and their replay."""
    lines = [f'campaign {summary["campaign"]}: {summary["samples"]} samples, seed '
             f'{summary["seed"]}, {summary["horizon_orbits"]:g} orbits ({summary["steps"]} '
             f'steps), target A <= {summary["target"]["amplitude_deg"]:g} deg',
             f'dispersed: {", ".join(summary["dispersed"]) or "nothing"}'
             + (' (model error: the laws designed on the base case\'s physics, the sampled '
                'physics the plant\'s alone)' if summary['model_error'] else ''), '']
    conf = f'{100 * summary["confidence"]:g} %'
    lines.append(f'{"law":<16} {"converged":>10} {conf + " interval":>20} {"failed":>7} '
                 f'{"orbits to target p5/p50/p95":>28} {"-T range [N]":>16}')
    for law, row in summary['laws'].items():
        lo, hi = row['success_interval']
        pct = row['orbits_to_target_percentiles']
        orbits = '/'.join('-' if pct[f'p{q}'] is None else f'{pct[f"p{q}"]:.2f}'
                          for q in (5, 50, 95))
        band = '-' if row['tension_min_N'] is None \
            else f'{row["tension_min_N"]:.1f}..{row["tension_max_N"]:.1f}'
        lines.append(f'{law:<16} {100 * row["success_rate"]:>9.1f}% '
                     f'{f"{100 * lo:.1f}..{100 * hi:.1f} %":>20} {row["failed"]:>7} '
                     f'{orbits:>28} {band:>16}')
    for law, row in summary['laws'].items():
        if row['reasons']:
            lines.append(f'{law}: ' + ', '.join(f'{n} {k}' for k, n in row['reasons'].items()))
    lines.append('')
    lines.append('worst cases (replay: tether-hil simulate --params-file FILE --orbits '
                 f'{summary["horizon_orbits"]:g} --bag BAG):')
    for law, row in summary['laws'].items():
        for w in row['worst']:
            what = w['outcome'] + (f' ({w["reason"]})' if w['reason'] else
                                   f' after {w["orbits_to_target"]:.2f} orbits')
            replayed = f' [replayed: {w["replayed_outcome"]}]' if 'replayed_outcome' in w else ''
            lines.append(f'  row {w["row"]:>6} {law:<16} {what}{replayed}: '
                         f'{w.get("params_file", "")}')
    lines.append('')
    lines += [f'{name}: {value}' for name, value in paths.items()]
    return '\n'.join(lines) + '\n'
