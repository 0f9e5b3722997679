"""Replay a recorded run: its record (:mod:`.record`) and the checks of ``bag check``
(:mod:`.checks`)."""
from tether_hil.analysis.replay.checks import CheckReport, Finding, check_bag, check_run
from tether_hil.analysis.replay.record import RunRecord, configs, load_run, run_from_bag

__all__ = ['CheckReport', 'Finding', 'RunRecord', 'check_bag', 'check_run', 'configs',
           'load_run', 'run_from_bag']
