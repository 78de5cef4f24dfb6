"""Campaigns: many trials (worlds x seeds x parameter sweeps) on Dask, with a results database (DuckDB).

``run_campaign(spec, out, scheduler=None, workers=None, progress=None)`` runs or resumes a campaign into the
folder ``out`` (``out/results.duckdb``); ``navscope.campaign.report.build_campaign_report(out)`` writes the
tables and figures across trials. See :mod:`navscope.campaign.spec` for the campaign file.
"""

from __future__ import annotations

import importlib

# resolved on first access, so that a worker importing navscope.campaign.trial does not load the engine
_LAZY = {
    "run_campaign": "navscope.campaign.engine",
    "CampaignSummary": "navscope.campaign.engine",
    "SERIAL": "navscope.campaign.engine",
    "CampaignSpec": "navscope.campaign.spec",
    "Trial": "navscope.campaign.spec",
    "expand": "navscope.campaign.spec",
    "load_spec": "navscope.campaign.spec",
    "trial_id": "navscope.campaign.spec",
}
__all__ = list(_LAZY)


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'navscope.campaign' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)
