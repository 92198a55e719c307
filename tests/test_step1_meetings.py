"""bench/step1_meetings.py: the pair it names met along the arcs it flew, from a gap over d_safe."""
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "bench"))

import step1_meetings  # noqa: E402


def test_the_named_pair_met_in_step_1_and_not_before():
    # spawn 11 of seed 2 (5v5) is one of the circle's step-1 meetings (BENCHMARKS.md "Session 18")
    r = step1_meetings.step1_meetings("5v5", 12, seed=2, particles=50)
    assert r["step1_meetings"] == 1 and r["spawns_meeting"] >= 1
    m = r["meetings"][0]
    assert m["episode"] == 11 and m["pair"] == [1, 4]
    # no contact in step 0, so the pair starts step 1 at least d_safe apart; the surrogate world
    # flies the same arcs as the script, so the step-1 arcs of the actions taken come within d_safe
    assert m["gap_at_step1"] >= r["d_safe"] > m["closest_flown"]
    assert m["spawn_gap"] >= 50.0  # SPEC's spawn
    assert m["partable"] == (m["best_joint_clearance"] >= r["d_safe"])
