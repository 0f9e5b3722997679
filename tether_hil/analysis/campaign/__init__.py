"""Monte Carlo dispersion campaigns of the closed loop (``tether-hil campaign``): the file
(:mod:`.spec`), the samples (:mod:`.sample`), the runs (:mod:`.run`), the summary
(:mod:`.report`) and the rows (:mod:`.rows`)."""
from tether_hil.analysis.campaign.report import summarize, summary_text
from tether_hil.analysis.campaign.rows import (have_pyarrow, read_table, replay_outcome,
                                               write_row_params, write_table)
from tether_hil.analysis.campaign.run import CampaignResult, run_campaign
from tether_hil.analysis.campaign.spec import Campaign, load_campaign

__all__ = ['Campaign', 'CampaignResult', 'have_pyarrow', 'load_campaign', 'read_table',
           'replay_outcome', 'run_campaign', 'summarize', 'summary_text', 'write_row_params',
           'write_table']
