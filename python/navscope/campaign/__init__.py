"""Campaigns: many trials (worlds x seeds x parameter sweeps) on Dask, with a results database (DuckDB).

``run_campaign(spec, out, scheduler=None, workers=None, progress=False)`` runs or resumes a campaign into the
folder ``out`` (``out/results.duckdb``); ``navscope.campaign.report.build_campaign_report(out)`` writes the
tables and figures across trials. See :mod:`navscope.campaign.spec` for the campaign file.
"""

from __future__ import annotations

from navscope.campaign.engine import SERIAL, CampaignSummary, run_campaign
from navscope.campaign.spec import CampaignSpec, Trial, expand, load_spec, trial_id

__all__ = ["run_campaign", "CampaignSummary", "CampaignSpec", "Trial", "expand", "load_spec", "trial_id", "SERIAL"]
