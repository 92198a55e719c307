"""Fit the JaxLrauv surrogate from the MJX world: `python -m surrogate_fit` (see surrogate_fit.__main__).

collect: batched MJX one-step samples (PyLrauv's episodes or the action mask's pairs of steps; the
course's and the yaw's change); fit: least squares; write: the coefficients file (atomic);
presets: what to collect; gazebo: our slopes and speed law beside the Gazebo fit the paper's came from; analysis, drift, report: what the linear models miss (`python -m surrogate_fit.report`).
"""
