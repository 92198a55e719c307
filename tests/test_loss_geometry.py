"""bench/loss_geometry.py: the excursion counter by hand, and a short run end to end."""

import numpy as np
import pytest

from bench import loss_geometry

pytestmark = pytest.mark.slow  # the fast tier (-m 'not slow') leaves this file out


def test_excursions_are_runs_of_lost_steps_per_episode():
    lost = np.array([[0, 1], [1, 1], [1, 0], [0, 0], [1, 1]], bool)  # [steps, episodes]
    # episode 0: runs of 2 and 1 (the last one open at the end); episode 1: 2, then 1
    assert loss_geometry.excursions(lost) == [2, 1, 2, 1]
    assert loss_geometry.excursions(np.zeros((4, 3), bool)) == []


def test_loss_geometry_runs_and_refuses_teams(tmp_path):
    out = tmp_path / "geometry.json"
    result = loss_geometry.main(["--config", "1v1slow", "--policy", "circle", "--episodes", "2",
                                 "--out", str(out)])
    assert out.exists()
    # the circle keeps ~65 m off a 0.3x target: every scored step falls in one of the bins
    assert sum(row["share"] for row in result["by_distance"]) == pytest.approx(1.0, abs=1e-6)
    assert sum(row["share"] for row in result["by_bearing"]) == pytest.approx(1.0, abs=1e-6)
    assert 0.0 <= result["lost_steps_scored"] <= 1.0
    with pytest.raises(ValueError, match="one agent"):
        loss_geometry.main(["--config", "3v3", "--policy", "circle", "--episodes", "1"])
