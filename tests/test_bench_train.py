"""bench/bench_train.py: one case per env count and rollout length, each timed and recorded."""
import json

import pytest

from bench import bench_train


@pytest.mark.slow
def test_every_rollout_length_is_a_case_of_its_own(tmp_path):
    out = tmp_path / "train.json"
    bench_train.main(["--out", str(out), "--networks", "transformer", "--presets", "1v1", "--cpu",
                      "--num-envs", "2", "--num-steps", "4,8", "--updates", "1", "--repeats", "1",
                      "--set", "embed_dim=16", 'task={"n_particles":50}'])
    records = json.loads(out.read_text())
    assert [(r["num_envs"], r["num_steps"]) for r in records] == [(2, 4), (2, 8)]
    assert all(r["env_steps_per_s"] > 0 and r["n_particles"] == 50 for r in records)
