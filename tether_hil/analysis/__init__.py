"""What the rig's results mean: replaying a bag (:mod:`.replay`), tuning the law
(:mod:`.tune`), comparing the laws (:mod:`.compare`), their regions of attraction
(:mod:`.roa`) and robustness (:mod:`.robustness`), the time-optimal bound (:mod:`.optimal`)
and Monte Carlo campaigns (:mod:`.campaign`). Analyses return results; they never print or
plot (``commands`` and ``present`` do)."""
# (a function named as its module, compare.compare, would hide the module: not here)
from tether_hil.analysis.campaign import CampaignResult, run_campaign
from tether_hil.analysis.compare import comparison_configs, with_ratios
from tether_hil.analysis.optimal import OptimalResult, time_optimal
from tether_hil.analysis.replay import CheckReport, check_bag
from tether_hil.analysis.roa import RoaResult, estimate
from tether_hil.analysis.tune import TuneResult, tuned_or_tune

__all__ = ['CampaignResult', 'CheckReport', 'OptimalResult', 'RoaResult', 'TuneResult',
           'check_bag', 'comparison_configs', 'estimate', 'run_campaign', 'time_optimal',
           'tuned_or_tune', 'with_ratios']
