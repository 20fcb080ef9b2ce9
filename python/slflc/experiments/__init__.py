"""Many flights: campaigns (design of experiments on Dask), tuning (Optuna) and identification of a
vehicle from its logs."""

from slflc.experiments.campaign import run_campaign
from slflc.experiments.campaign_spec import Campaign, load_campaign, parse_campaign
from slflc.experiments.tune import run_tune
from slflc.experiments.identification import Identification, identify, identified_scenario

__all__ = [
    "Campaign", "load_campaign", "parse_campaign", "run_campaign", "run_tune", "Identification", "identify",
    "identified_scenario",
]
