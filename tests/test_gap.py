"""The closed-loop gap between the worlds (eval/gap.py), on hand-made per-episode errors."""
import numpy as np
import pytest

from eval.gap import closed_loop_gap, describe


def test_a_constant_offset_is_the_gap_by_median_and_mean_with_no_spread():
    mjx = np.full(20, 10.0)
    gap = closed_loop_gap(mjx + 0.5, mjx)
    assert gap["median_gap_m"] == pytest.approx(0.5) and gap["mean_gap_m"] == pytest.approx(0.5)
    assert gap["median_gap_relative"] == pytest.approx(0.05)
    assert gap["median_gap_relative_interval"] == pytest.approx([0.05, 0.05])
    assert gap["mean_gap_standard_error_m"] == pytest.approx(0.0)


def test_a_lost_track_in_one_world_moves_the_mean_not_the_median():
    """29 episodes agree at 15 m; the surrogate loses the 30th (300 m): the mean gap is 285/30 m with
    a paired standard error of 285/30 m (one nonzero difference), the median episode's gap is zero."""
    mjx = np.full(30, 15.0)
    sur = mjx.copy()
    sur[-1] = 300.0
    gap = closed_loop_gap(sur, mjx)
    assert gap["median_gap_m"] == 0.0
    assert gap["mean_gap_m"] == pytest.approx(285.0 / 30)
    assert gap["mean_gap_standard_error_m"] == pytest.approx(285.0 / 30)  # std(ddof=1) of one spike = 285/sqrt(30)
    lo, hi = gap["median_gap_relative_interval"]
    assert lo == 0.0 and hi == 0.0  # a resample's median is 15 m in both worlds unless over half are the spike
    assert "+0.00 m (+0.0 %" in describe(gap)


def test_the_interval_covers_a_noisy_true_gap_and_excludes_zero_when_it_is_large():
    rng = np.random.default_rng(1)
    mjx = 15.0 + rng.normal(0.0, 1.0, 200)
    sur = mjx * 1.05 + rng.normal(0.0, 0.3, 200)  # 5 % above, paired
    lo, hi = closed_loop_gap(sur, mjx)["median_gap_relative_interval"]
    assert lo < 0.05 < hi and lo > 0.0


@pytest.mark.parametrize("sur, mjx", [([1.0, 2.0], [1.0]), ([], []), ([[1.0]], [[1.0]])])
def test_unpaired_errors_are_refused(sur, mjx):
    with pytest.raises(ValueError, match="same episodes"):
        closed_loop_gap(sur, mjx)
