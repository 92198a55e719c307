"""The 'assigned' target view: each agent's observation shows only its own target; trackers,
rewards and the critic's world state are exactly those of the 'all' view."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rl.learn.presets import get_preset
from rl.task import TaskConfig, UTracking, observations
from rl.task.worlds.surrogate import SurrogateDynamics

pytestmark = pytest.mark.slow  # the fast tier (-m 'not slow') leaves this file out


def test_visible_targets_cover_every_agent_and_target():
    np.testing.assert_array_equal(observations.visible_targets(3, 3), np.eye(3, dtype=bool))
    np.testing.assert_array_equal(observations.visible_targets(3, 1), np.ones((3, 1), bool))
    # More agents than targets: agents 0 and 2 share target 0, agent 1 and 3 target 1.
    np.testing.assert_array_equal(observations.visible_targets(4, 2), [[1, 0], [0, 1], [1, 0], [0, 1]])
    # More targets than agents: agent 0 sees targets 0 and 2.
    np.testing.assert_array_equal(observations.visible_targets(2, 3), [[1, 0, 1], [0, 1, 0]])
    for a, t in ((1, 1), (2, 5), (5, 2), (5, 5)):
        v = observations.visible_targets(a, t)
        assert v.any(axis=1).all() and v.any(axis=0).all()


def run_both_views(n_steps=6):
    """Step the same keys and actions through both views; returns their per-step outputs."""
    outs = {}
    for view in ("all", "assigned"):
        env = UTracking(TaskConfig(n_agents=3, n_targets=3, n_particles=64, target_view=view),
                        SurrogateDynamics())
        params = env.default_params(horizon=50, reward_kind="follow")
        obs, state = jax.jit(env.reset)(jax.random.PRNGKey(0), params)
        step = jax.jit(env.step)
        steps = []
        for t in range(n_steps):
            obs, state, reward, _, info = step(jax.random.PRNGKey(t + 1), state, jnp.array([1, 2, 3]), params)
            steps.append((obs, state, reward, info))
        outs[view] = steps
    return outs


def test_assigned_view_masks_only_the_other_targets():
    outs = run_both_views()
    target_cols = slice(1 + 2, 1 + 2 + 3)  # self, 2 teammates, 3 targets
    for (o_all, s_all, r_all, i_all), (o_as, s_as, r_as, i_as) in zip(outs["all"], outs["assigned"]):
        # Same world, trackers and rewards.
        np.testing.assert_array_equal(s_all.est, s_as.est)
        np.testing.assert_array_equal(r_all, r_as)
        np.testing.assert_array_equal(i_all["tracking_error"], i_as["tracking_error"])
        np.testing.assert_array_equal(o_all.world_tokens, o_as.world_tokens)
        # Self and teammates' tokens are unchanged; target j is shown to agent j only.
        np.testing.assert_array_equal(o_all.tokens[:, :3], o_as.tokens[:, :3])
        mask_all, mask_as = np.asarray(o_all.token_mask[:, target_cols]), np.asarray(o_as.token_mask[:, target_cols])
        np.testing.assert_array_equal(mask_as, mask_all & np.eye(3, dtype=bool))
        tok_as = np.asarray(o_as.tokens[:, target_cols])
        np.testing.assert_array_equal(tok_as[~np.eye(3, dtype=bool)][:, 0:3], 0.0)
        diag = np.arange(3)
        np.testing.assert_array_equal(tok_as[diag, diag], np.asarray(o_all.tokens[:, target_cols])[diag, diag])
    # The trackers hold tracks by now, so the masking was exercised.
    assert np.asarray(outs["all"][-1][1].est_ok).all()


def test_unknown_view_is_refused_by_name():
    with pytest.raises(ValueError, match="target_view 'nearest'.*all, assigned"):
        UTracking(TaskConfig(n_agents=2, n_targets=2, target_view="nearest"), SurrogateDynamics())


def test_nvn_stages_use_the_assigned_view_and_nv1_stages_all():
    assert get_preset("3v3").task["target_view"] == "assigned"
    assert get_preset("3v1").task["target_view"] == "all"
    assert get_preset("1v1").task["target_view"] == "all"
