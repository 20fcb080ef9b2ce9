"""Many flights: campaigns (design of experiments on Dask), tuning (Optuna) and identification of a
vehicle from its logs."""
