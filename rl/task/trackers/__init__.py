"""Onboard trackers: every agent keeps one estimate per target, fed with its own and received ranges.

A tracker is a small object with
    init(n_agents, n_targets) -> state
    reset(state, done) -> state        # forget every track where done; O(A*T) work (big buffers kept)
    update(key, state, observer_pos, ranges, mask, target_z, step_s, silence=None, sigma=...,
           turn_gain=None, schedule=None) -> (state, est [A,T,3], ok [A,T], track [A,T,TRACK_FIELDS])
where observer_pos [A,3] are the agents' ping positions, ranges [A,T] the (noisy) range from each
sender agent to each target, mask [A,T,A] (receiver, target, sender) says which ranges a receiver
has this step (its own if the ping arrived, others' if the ping arrived and the link held),
target_z [T] the targets' known heights (-depth). `est` is the position estimate at the end of the
step (the ranges are from its start), `ok` whether a track exists, `track` the belief beyond the
point: [var_x, var_y, cov_xy] (m^2: the particle cloud's covariance, or the least-squares fix's)
and [v_x, v_y] (m/s: the particles' mean velocity; the least-squares fix assumes a still target).
`silence`, when given, is
(missed [A,T,A], p_loss, max_range): the pings a receiver knows were lost (its own, and a mate's
that said so over a link that held), which the particle filter weighs as evidence that the target
is beyond max_range (TaskConfig.pf_filter: ours does, the paper's does not). `sigma` is the ranges'
noise, `turn_gain` the targets' turn law (rad of heading per rad of rudder per m/s over the step)
and `schedule` when they turn and by how much rudder (a `rl.task.targets.Schedule`, from the task's
target motion; ours predicts the targets' turns with both), all the task's own.
"""
from rl.task.trackers.least_squares import LeastSquaresTracker

TRACK_FIELDS = 5  # the `track` output: covariance (3), velocity (2)
from rl.task.trackers.particle_filter import ESTIMATES, FILTERS, MotionModel, ParticleFilterTracker


def make_tracker(name: str, n_particles: int, motion: MotionModel | None = None, estimate: str = "median"):
    """'pf' (the particle filter: `motion` its `MotionModel`, default ours, `CLOCKED`; `estimate` its
    point estimate, the particles' spatial 'median' or their 'mean') or 'ls' (least squares)."""
    if name == "pf":
        if estimate not in ESTIMATES:
            raise ValueError(f"pf estimate must be one of {', '.join(ESTIMATES)}, got {estimate!r}")
        return ParticleFilterTracker(n_particles=n_particles, motion=motion or FILTERS["ours"].motion,
                                     estimate=estimate)
    if name == "ls":
        return LeastSquaresTracker()
    raise ValueError(f"tracker must be 'pf' or 'ls', got {name!r}")
