"""Many flights: campaigns (design of experiments on Dask), and tuning (Optuna)."""

from slflc.experiments.campaign import run_campaign
from slflc.experiments.campaign_spec import Campaign, load_campaign, parse_campaign
from slflc.experiments.tune import run_tune

__all__ = [
    "Campaign", "load_campaign", "parse_campaign", "run_campaign", "run_tune",
]
