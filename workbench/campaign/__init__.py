"""Campaigns: many independent study runs, their executors and result store.

The public face: :func:`campaign_from_file` reads a :class:`Campaign` (its
:class:`CampaignRun` s); :func:`run_campaign` executes the unfinished ones on an executor
(:func:`executor_from_name`) into a folder (:func:`finished_keys`, :func:`run_file`).
"""

from workbench.campaign.executors import executor_from_name
from workbench.campaign.run import CampaignResult, run_campaign
from workbench.campaign.runs import CampaignRun
from workbench.campaign.spec import Campaign, campaign_from_file, campaign_from_mapping
from workbench.campaign.store import finished_keys, run_file

__all__ = [
    "Campaign",
    "CampaignResult",
    "CampaignRun",
    "campaign_from_file",
    "campaign_from_mapping",
    "executor_from_name",
    "finished_keys",
    "run_campaign",
    "run_file",
]
