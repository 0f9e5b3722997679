"""Replay a recorded run: its record (:mod:`.record`), the checks of ``bag check``
(:mod:`.checks`, each a :mod:`.finding`) and the law record's part in them
(:mod:`.law_record`)."""
from tether_hil.analysis.replay.checks import CheckReport, Finding, check_bag, check_run
from tether_hil.analysis.replay.record import RunRecord, configs, load_run, run_from_bag

__all__ = ['CheckReport', 'Finding', 'RunRecord', 'check_bag', 'check_run', 'configs',
           'load_run', 'run_from_bag']
