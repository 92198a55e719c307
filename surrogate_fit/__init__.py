"""Fit the JaxLrauv surrogate from the MJX world: `python -m surrogate_fit` (see surrogate_fit.__main__).

collect: batched MJX one-step samples; fit: least squares; write: the coefficients file (atomic);
presets: what to collect; analysis, drift, report: what the linear models miss (`python -m surrogate_fit.report`).
"""
