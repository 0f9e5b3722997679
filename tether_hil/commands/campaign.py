"""``tether-hil campaign``: Monte Carlo dispersion analysis from a campaign file."""
from __future__ import annotations

import argparse
from pathlib import Path

from tether_hil.commands.common import (add_engine_options, check_folder, engine_settings,
                                        finite_float, json_text, print_json, say)
from tether_rig.errors import ConfigError, SolverError

HELP = 'Monte Carlo dispersions (physics, initial state, faults) from a campaign file'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('campaign', type=Path,
                        help='campaign file (YAML; example: the package\'s '
                             'config/campaigns/default.yaml)')
    parser.add_argument('-o', '--output', type=Path, required=True,
                        help='folder to write: runs table, summary, plots, worst cases\' '
                             'params files (created; an existing one must be empty unless '
                             '--overwrite)')
    parser.add_argument('--format', choices=('parquet', 'csv'), default=None,
                        help='runs table format (default: parquet when pyarrow is '
                             'installed, else csv)')
    parser.add_argument('--confidence', type=finite_float, default=0.95,
                        help='level of the success-rate interval (Wilson; default 0.95)')
    parser.add_argument('--overwrite', action='store_true',
                        help='write into an existing folder, replacing a previous campaign\'s '
                             'files')
    parser.add_argument('--replay-worst', action='store_true',
                        help='replay each worst case with the scalar simulator (as '
                             'tether-hil simulate runs its params file) and record its outcome '
                             'beside the campaign\'s (replayed_outcome)')
    parser.add_argument('--json', action='store_true', help='machine-readable output (JSON)')
    add_engine_options(parser)


def check_output(folder: Path, overwrite: bool) -> None:
    """ConfigError unless the campaign may write ``folder`` (before any work)."""
    if folder.exists():
        check_folder(folder, '-o')
        if any(folder.iterdir()) and not overwrite:
            raise ConfigError(f'-o: {folder} exists and is not empty; pass --overwrite to '
                              'replace its campaign files')
    else:
        check_folder(folder.parent, '-o')


def main(args: argparse.Namespace) -> int:
    from tether_hil.analysis.campaign.report import summarize, summary_text
    from tether_hil.analysis.campaign.rows import (have_pyarrow, replay_outcome, write_row_params,
                                                   write_table)
    from tether_hil.analysis.campaign.run import run_campaign
    from tether_hil.analysis.campaign.spec import load_campaign
    from tether_hil.present.figures import plot_dispersions, plot_histograms
    from tether_hil.present.progress import progress_line

    if not 0.0 < args.confidence < 1.0:
        raise ConfigError(f'--confidence {args.confidence!r}: must be in (0, 1)')
    campaign = load_campaign(args.campaign)
    settings = engine_settings(args)
    fmt = args.format or ('parquet' if have_pyarrow() else 'csv')
    if fmt == 'parquet' and not have_pyarrow():
        raise ConfigError('--format parquet needs pyarrow, which is not installed: pass '
                          '--format csv')
    check_output(args.output, args.overwrite)
    report = say('campaign')
    if args.format is None and fmt == 'csv':
        report('pyarrow is not installed: the runs table is CSV')
    result = run_campaign(campaign, settings, progress_line('campaign: runs', 'tasks'),
                          say=report)
    out = args.output
    out.mkdir(exist_ok=True)
    worst_dir = out / 'worst'
    worst_dir.mkdir(exist_ok=True)
    for old in worst_dir.glob('row_*.yaml'):
        old.unlink()
    summary = summarize(result, args.confidence)
    for row in summary['laws'].values():
        for w in row['worst']:
            w['params_file'] = str(write_row_params(result, w['row'],
                                                    worst_dir / f'row_{w["row"]}.yaml'))
            if args.replay_worst:
                try:
                    outcome, reason, _ = replay_outcome(Path(w['params_file']),
                                                        campaign.horizon_orbits, campaign.target)
                except SolverError as err:  # the plant failed: as the campaign's failed row
                    outcome, reason = 'failed', str(err)
                w['replayed_outcome'] = outcome if not reason else f'{outcome} ({reason})'
                report(f'row {w["row"]} replayed: {w["replayed_outcome"]}')
    for stale in ('runs.parquet', 'runs.csv'):
        (out / stale).unlink(missing_ok=True)
    paths = {'table': write_table(result, out / f'runs.{fmt}', fmt),
             'histograms': plot_histograms(result, out / 'histograms.png'),
             'dispersions': plot_dispersions(result, out / 'dispersions.png'),
             'summary_json': out / 'summary.json', 'summary_text': out / 'summary.txt'}
    summary['outputs'] = {k: str(v) for k, v in paths.items()}
    (out / 'summary.json').write_text(json_text(summary) + '\n')
    text = summary_text(summary, summary['outputs'])
    (out / 'summary.txt').write_text(text)
    if args.json:
        print_json(summary)
    else:
        print(text, end='')
    return 0
