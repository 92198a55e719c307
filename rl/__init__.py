"""The UTracking task on the fitted surrogate (JaxLrauv), its trackers, and MAPPO / TransfMAPPO
training: `python -m rl.train`, `python -m rl.curriculum`."""
