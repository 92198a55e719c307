"""Evaluation of policies in both worlds: `python -m eval.gazebo_like` (Table II), `python -m
eval.sweep` (robustness curves), baselines, rendering and a PettingZoo adapter."""
