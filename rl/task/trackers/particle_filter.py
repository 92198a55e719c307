"""Bootstrap particle filter for range-only tracking of one target by one agent, batched over
(agent, target) with vmap.

Per step (docs/task.md): the particles hold the belief at the ping time (the step's start); weight
them with a Gaussian range likelihood (the task's range noise, TaskParams.range_sigma) of every
range the agent has; if the effective sample size falls under 1% (or there is no track yet)
replace them by a ring around an observer at its measured range (speed prior N(0.6, 0.4) m/s,
uniform heading), weighted by the other ranges; systematic resampling; then predict to the step's end. The estimate is the particles' spatial
median (`estimate="median"`, the default: the eval's error is a distance, and with a split belief
the median takes the heavier mode where the mean sits between them) or their mean (the paper's). The
target's depth is known. A ping known to be lost can be weighed too (`silence`): it is always lost
beyond the sensor's range and with p_loss within it, so it moves the belief out of range.

The motion model is a `MotionModel` (static). `PAPER` is the paper's (heading random walk U(+-0.5) rad,
speed random walk U(+-0.05) m/s per step). `CLOCKED`, ours, is near-constant velocity (heading
U(+-0.03) rad, speed U(+-0.005) m/s) with the targets' own manoeuvre on their schedule (the task's
target motion's `rl.task.targets.Schedule`, traced): each particle carries a clock (steps to its
next turn, renewed on U{interval} after each, 5..15 for the task's default targets) and, when it
runs out, turns as the targets do (a constant-rate turn of a rudder in the schedule's range held
over the step, scaled by the particle's speed), so a particle that has just turned goes straight
for at least interval_min - 1 steps and one that has not turned for interval_max must turn; 5 % of
the particles turn instantly by U(+-1) rad each step, for what
the schedule does not cover; roughening after resampling (position and velocity jitter
proportional to the weighted posterior spread, Gordon et al. 1993) keeps the cloud from collapsing
onto a few ancestors with one 10 m range per step. `FILTERS` names the two whole filters the task
can run: ours and the paper's. Measurements: docs/tracker.md (the constant-rate variants measured
on the way are in git history before this module's FILTERS).

Written for throughput (the filter is most of an environment step):
- per-particle randomness is a counter-based integer hash of (particle index, one 32-bit seed per
  filter per step): no per-particle PRNG calls, nothing random stored, everything fuses;
- the ring proposal is computed from the same hash each step, so first initialisation after a reset
  and re-initialisation cost nothing extra and reset only clears a flag;
- weights are exp of the summed log-likelihood without a max-subtraction pass: the terms are <= 0,
  and a total underflow means every particle is > ~130 m off, which is a collapse (re-init) anyway;
- systematic resampling without sorting or search: each particle's offspring boundary is
  ceil(N*cumw - u), a histogram of those boundaries (scatter-add) and its prefix sum give every
  slot's parent in O(N); prefix sums are two small triangular matmuls, not XLA's cumsum; one gather
  moves the particles, and ring particles are recomputed at their parents rather than gathered.
"""
from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
from flax import struct

from rl.task.defaults import RANGE_SIGMA
from rl.task.targets import Schedule

MEDIAN_ITERATIONS = 8
ESTIMATES = ("mean", "median")  # the track's point estimate: the particles' mean or spatial median
ESS_FRACTION = 0.01


@dataclass(frozen=True)
class MotionModel:
    """Prior and motion model of the filter (static: part of the compiled program)."""

    speed_mean: float = 0.6  # ring initialisation: speed ~ N(speed_mean, speed_std) >= 0, m/s
    speed_std: float = 0.4
    heading_noise: float = 0.5  # per-step heading random walk U(+-heading_noise) rad
    speed_noise: float = 0.05  # per-step speed random walk U(+-speed_noise) m/s
    turn_prob: float = 0.0  # per-step probability that a particle manoeuvres...
    turn_noise: float = 0.0  # ...by an extra heading change U(+-turn_noise) rad at the step's start
    # The targets' manoeuvres on their schedule (a `Schedule`, traced: the task's target motion's):
    # each particle carries a clock and, when it runs out, turns as a target does, a rudder of random
    # side and size in the schedule's range held over the step, a constant-rate turn by turn_gain *
    # speed * rudder that ends on the arc, where turn_gain (rad of heading per rad of rudder per m/s
    # over the step) is the task's too: the fitted heading models at the targets' speed
    # (UTracking.target_turn_gain).
    scheduled: bool = False
    roughen: float = 0.0  # position jitter after resampling: c * posterior std * N^(-1/4)
    roughen_v: float = 0.0  # velocity jitter after resampling: c * posterior velocity std * N^(-1/4)


# The paper's filter exactly (heading random walk U(+-0.5) rad, speed U(+-0.05) m/s, no roughening).
PAPER = MotionModel()
# Ours (docs/tracker.md has the measurements): near-constant velocity, the targets' manoeuvre on
# their schedule (the default targets': a rudder of 0.10-0.25 rad held over one step every 5-15
# steps, turning the vehicle at a constant rate by the task's turn gain * speed * rudder, so more
# for a faster particle and ending on the arc), 5 % instant turns of under 1 rad for what the
# schedule does not cover (a still target), roughening (half as much on the velocities: the
# scheduled turns renew them, and more jitter costs the one-observer task, 1v1fast surrogate:
# 20.81 m at 0.5, 19.53 m at 0.25).
CLOCKED = MotionModel(heading_noise=0.03, speed_noise=0.005, turn_prob=0.05, turn_noise=1.0,
                      scheduled=True, roughen=1.0, roughen_v=0.25)
MOTION_PRESETS = {"paper": PAPER, "clocked": CLOCKED}


@dataclass(frozen=True)
class FilterSettings:
    """A whole particle filter as the task runs it."""
    motion: MotionModel
    estimate: str  # one of ESTIMATES
    weigh_lost_pings: bool  # a ping known to be lost is evidence that the target is out of range


# The task's choice of filter (TaskConfig.pf_filter): ours, and the paper's for reference (its motion
# model, the particles' mean, lost pings ignored).
FILTERS = {"ours": FilterSettings(CLOCKED, "median", True), "paper": FilterSettings(PAPER, "mean", False)}


@struct.dataclass
class PFState:
    x: jax.Array  # [..., N] m
    y: jax.Array  # [..., N] m
    heading: jax.Array  # [..., N] rad
    speed: jax.Array  # [..., N] m/s
    clock: jax.Array  # [..., N] int32: steps left to the particle's next scheduled manoeuvre
    ready: jax.Array  # [...] bool: a track exists (particles are meaningful)


def _hash(x: jax.Array) -> jax.Array:
    """A 32-bit integer mixing function (xorshift-multiply); uint32 in, uint32 out."""
    x = x ^ (x >> 16)
    x = x * jnp.uint32(0x7FEB352D)
    x = x ^ (x >> 15)
    x = x * jnp.uint32(0x846CA68B)
    return x ^ (x >> 16)


def _unit(word: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Two uniforms on (0, 1) from the halves of a uint32 (16 bits each is plenty here)."""
    scale = jnp.float32(1.0 / 65536.0)
    hi = (word >> 16).astype(jnp.float32)
    lo = (word & jnp.uint32(0xFFFF)).astype(jnp.float32)
    return (hi + 0.5) * scale, (lo + 0.5) * scale


def _log_likelihood(x, y, z, obs, r, mask, silence=None, sigma=RANGE_SIGMA):
    """Sum over the agent's ranges of log N(r; |p - obs|, sigma), up to a constant. x, y [N].
    `silence` (missed [M] bool, log_p_loss, max_range): a ping known to be lost says the target is
    beyond max_range (where a ping is always lost) or was unlucky (p_loss) within it."""
    d = jnp.sqrt((x[:, None] - obs[None, :, 0]) ** 2 + (y[:, None] - obs[None, :, 1]) ** 2
                 + (z - obs[None, :, 2]) ** 2)
    ll = -0.5 / sigma**2 * jnp.sum(jnp.where(mask[None, :], (d - r[None, :]) ** 2, 0.0), -1)
    if silence is not None:
        missed, log_p_loss, max_range = silence
        ll = ll + jnp.sum(jnp.where(missed[None, :] & (d <= max_range), log_p_loss, 0.0), -1)
    return ll


def _prefix_sum(w: jax.Array, block: int = 64) -> jax.Array:
    """Inclusive cumulative sum of w [N] as two small triangular matmuls (within blocks of 64, then
    across blocks). XLA's cumsum (reduce-window) recomputes a fused producer (here the likelihood)
    per window element; a matmul reads its input once and runs on tensor cores."""
    n = w.shape[0]
    nb = -(-n // block)
    blocks = jnp.pad(w, (0, nb * block - n)).reshape(nb, block)
    hi = jax.lax.Precision.HIGHEST
    inner = jnp.matmul(blocks, jnp.triu(jnp.ones((block, block), w.dtype)), precision=hi)
    offset = jnp.matmul(inner[:, -1], jnp.triu(jnp.ones((nb, nb), w.dtype), 1), precision=hi)
    return (inner + offset[:, None]).reshape(-1)[:n]


def _systematic_parents(w: jax.Array, u: jax.Array) -> jax.Array:
    """Parent index of each of the N slots under systematic resampling with offset u in (0, 1)."""
    n = w.shape[0]
    cum = _prefix_sum(w)
    cum = cum / cum[-1]
    # Slot k (position (k+u)/N) belongs to the first particle j with cum_j > (k+u)/N; particle j
    # covers the slots below boundary_j = ceil(N*cum_j - u), so parent(k) = #{j: boundary_j <= k}.
    boundary = jnp.clip(jnp.ceil(n * cum - u), 0, n).astype(jnp.int32)
    hist = jnp.zeros(n + 1, jnp.float32).at[boundary].add(1.0)
    return jnp.minimum(_prefix_sum(hist)[:n].astype(jnp.int32), n - 1)


def _ring(index, seed, center, r_h, m: MotionModel, sigma=RANGE_SIGMA, schedule: Schedule | None = None):
    """Ring particles [N] at horizontal range r_h (+ N(0, sigma)) around center [3], uniform bearing
    and heading, speed ~ N(m.speed_mean, m.speed_std) >= 0, each a pure function of its index: so the
    resampled ring particles are recomputed at their parents instead of being stored and gathered.
    Their manoeuvre clocks are a renewal process's residual: k ~ U{schedule's interval}, then U{1..k}."""
    w1 = _hash(_hash(index ^ seed) ^ jnp.uint32(0x9E3779B9))
    w2 = _hash(w1 ^ jnp.uint32(0x85EBCA6B))
    bearing, heading = _unit(w1)
    g1, g2 = _unit(w2)  # Box-Muller: two independent standard normals
    rad = jnp.sqrt(-2.0 * jnp.log(g1))
    radial, speed_n = rad * jnp.cos(2 * jnp.pi * g2), rad * jnp.sin(2 * jnp.pi * g2)
    rho = r_h + sigma * radial
    if m.scheduled:
        k_min, k_max = schedule.interval_min, schedule.interval_max
        c1, c2 = _unit(_hash(w2 ^ jnp.uint32(0x27D4EB2F)))
        interval = k_min + jnp.floor(c1 * (k_max - k_min + 1))
        clock = (1 + jnp.floor(c2 * interval)).astype(jnp.int32)
    else:
        clock = jnp.zeros(index.shape, jnp.int32)  # unused without a schedule
    return (center[0] + rho * jnp.cos(2 * jnp.pi * bearing), center[1] + rho * jnp.sin(2 * jnp.pi * bearing),
            2 * jnp.pi * heading, jnp.maximum(m.speed_mean + m.speed_std * speed_n, 0.0), clock)


def _matched_turn(u, speed, turn_gain, schedule: Schedule):
    """The vehicle's manoeuvre from one uniform u: side from u < 0.5, rudder size on the schedule's
    range from |2u - 1| (uniform on (0, 1) too); the heading change over the step is turn_gain *
    speed * rudder (a held rudder turns at a constant rate, faster the faster the vehicle)."""
    lo, hi = schedule.rudder_min, schedule.rudder_max
    side = jnp.where(u < 0.5, -1.0, 1.0)
    size = lo + (hi - lo) * jnp.abs(2 * u - 1)
    return side * turn_gain * speed * size


def spatial_median(x, y, iterations: int = MEDIAN_ITERATIONS):
    """The point minimising the summed distance to the particles [N] (Weiszfeld's iteration from
    their mean; the 1 m floor on a distance keeps a particle at the point from dividing by 0). The
    eval's error is a distance, not a squared one: where the belief is split (a range-only mirror
    image) the mean sits between the modes, the median nearer the heavier one."""
    def step(point, _):
        w = 1.0 / jnp.maximum(jnp.sqrt((x - point[0]) ** 2 + (y - point[1]) ** 2), 1.0)
        return jnp.stack([jnp.sum(w * x), jnp.sum(w * y)]) / jnp.sum(w), None

    point, _ = jax.lax.scan(step, jnp.stack([jnp.mean(x), jnp.mean(y)]), None, length=iterations)
    return point


def cloud_summary(x, y, heading, speed):
    """[var_x, var_y, cov_xy (m^2), v_x, v_y (m/s)] of equally weighted particles [N] (they are,
    after resampling): how uncertain the track is and where it is going, for the observation
    (rl.task.observations)."""
    dx, dy = x - jnp.mean(x), y - jnp.mean(y)
    return jnp.stack([jnp.mean(dx * dx), jnp.mean(dy * dy), jnp.mean(dx * dy),
                      jnp.mean(speed * jnp.cos(heading)), jnp.mean(speed * jnp.sin(heading))])


def filter_step(p: PFState, seed, u_resample, obs, r, mask, own, target_z, step_s,
                motion: MotionModel | None = None, silence=None, estimate: str = "median",
                sigma=RANGE_SIGMA, turn_gain=None, schedule: Schedule | None = None):
    """One filter (one agent, one target). p fields [N]; seed uint32 []; obs [M,3]; r, mask [M];
    own: index of this agent's own range in the M ranges; silence: None, or (missed [M] bool: pings
    known to be lost, log of the loss probability within range, max_range) to weigh the particles
    by them too; sigma: the ranges' noise (m), the task's own; turn_gain: the vehicle's manoeuvre's
    rad of heading per rad of rudder per m/s over this step, and schedule: when the manoeuvres
    come and how large their rudder is (both needed by a scheduled model: the task's).
    Returns (PFState, estimate [3])."""
    m = PAPER if motion is None else motion
    if m.scheduled and (turn_gain is None or schedule is None):
        raise ValueError("this motion model takes the targets' manoeuvres: pass turn_gain and schedule "
                         "(the task's: UTracking.target_turn_gain, its target motion's schedule)")
    n = p.x.shape[0]
    index = jnp.arange(n, dtype=jnp.uint32)
    any_meas = jnp.any(mask)
    # a lost ping only reweighs an existing track (it says where the target is not)
    informed = any_meas if silence is None else any_meas | (jnp.any(silence[0]) & p.ready)

    # Ring proposal around one observer: its own range when it has it, else the first received one.
    m0 = jnp.where(mask[own], own, jnp.argmax(mask))
    dz = target_z - obs[m0, 2]
    r_h = jnp.sqrt(jnp.maximum(r[m0] ** 2 - dz**2, 1.0))
    ring_x, ring_y, ring_h, ring_s, _ = _ring(index, seed, obs[m0], r_h, m, sigma, schedule)

    # Weight the current particles; collapse (ESS < 1%) or no track yet -> use the ring instead,
    # weighted by the other ranges.
    w = jnp.exp(_log_likelihood(p.x, p.y, target_z, obs, r, mask, silence, sigma))
    sw, sw2 = jnp.sum(w), jnp.sum(w * w)
    collapsed = (sw <= 1e-30) | (sw * sw < ESS_FRACTION * n * sw2)
    use_ring = any_meas & (~p.ready | collapsed)
    others = mask & (jnp.arange(mask.shape[0]) != m0)
    w_ring = jnp.exp(_log_likelihood(ring_x, ring_y, target_z, obs, r, others, silence, sigma))
    w = jnp.where(use_ring, w_ring, w)
    # Nothing heard: keep the particles as they are (uniform weights resample to identity).
    w = jnp.where(informed & (jnp.sum(w) > 1e-30), w, 1.0)
    rough = m.roughen > 0.0 or m.roughen_v > 0.0
    if rough:
        # Weighted moments of the posterior at the ping (for the roughening kernels): plain sums of
        # elementwise terms over the same operands as sum(w), so XLA fuses them into that one
        # reduction pass (variances as E[d^2] - E[d]^2, positions centred on the observer).
        px = jnp.where(use_ring, ring_x, p.x) - obs[m0, 0]
        py = jnp.where(use_ring, ring_y, p.y) - obs[m0, 1]
        ws = jnp.sum(w)
        mx, my = jnp.sum(w * px) / ws, jnp.sum(w * py) / ws
        var_xy = jnp.maximum((jnp.sum(w * (px * px + py * py)) / ws - mx * mx - my * my) / 2, 0.0)
    if m.roughen_v > 0.0:
        ph = jnp.where(use_ring, ring_h, p.heading)
        ps = jnp.where(use_ring, ring_s, p.speed)
        pvx, pvy = ps * jnp.cos(ph), ps * jnp.sin(ph)
        mvx, mvy = jnp.sum(w * pvx) / ws, jnp.sum(w * pvy) / ws
        var_v = jnp.maximum((jnp.sum(w * ps * ps) / ws - mvx * mvx - mvy * mvy) / 2, 0.0)

    parent = _systematic_parents(w, u_resample)
    ring = _ring(parent.astype(jnp.uint32), seed, obs[m0], r_h, m, sigma, schedule)
    x, y, hd, sp, clock = (jnp.where(use_ring, a, b[parent])
                           for a, b in zip(ring, (p.x, p.y, p.heading, p.speed, p.clock)))

    # Predict to the end of the step.
    word = _hash(index ^ seed)
    dh, ds = _unit(word)
    hd = hd + m.heading_noise * (2 * dh - 1)
    sp = jnp.maximum(sp + m.speed_noise * (2 * ds - 1), 0.0)
    dpsi = jnp.zeros_like(hd)  # heading change along the step (an arc), on top of the instant one
    if m.turn_prob > 0.0:
        # Manoeuvre mixture: a few particles take a large heading change this step.
        pick, turn = _unit(_hash(word ^ jnp.uint32(0x27D4EB2F)))
        hd = hd + jnp.where(pick < m.turn_prob, m.turn_noise * (2 * turn - 1), 0.0)
    if m.scheduled:
        # Scheduled manoeuvres: the particle's clock ran out -> the targets' turn, and a new interval.
        k_min, k_max = schedule.interval_min, schedule.interval_max
        c_turn, c_next = _unit(_hash(word ^ jnp.uint32(0x94D049BB)))
        due = clock <= 1
        dpsi = dpsi + jnp.where(due, _matched_turn(c_turn, sp, turn_gain, schedule), 0.0)
        interval = (k_min + jnp.floor(c_next * (k_max - k_min + 1))).astype(jnp.int32)
        clock = jnp.where(due, interval, clock - 1)
    # Roughening (Gordon et al. 1993): uniform jitter of std c * (posterior std) * N^(-1/4), d = 4.
    # Only after a real resampling: without a range the cloud is not impoverished, and jitter
    # proportional to its own spread would grow it geometrically while the target is out of reach.
    bandwidth = jnp.where(any_meas, jnp.sqrt(3.0) * n ** (-1.0 / 4.0), 0.0)
    if m.roughen > 0.0:
        jx, jy = _unit(_hash(word ^ jnp.uint32(0x165667B1)))
        k = m.roughen * bandwidth * jnp.sqrt(var_xy)
        x, y = x + k * (2 * jx - 1), y + k * (2 * jy - 1)
    if m.roughen_v > 0.0:
        # Velocity jitter of the same size along and across the heading.
        jh, js = _unit(_hash(word ^ jnp.uint32(0xC2B2AE3D)))
        kv = m.roughen_v * bandwidth * jnp.sqrt(var_v)
        hd = hd + kv * (2 * jh - 1) / jnp.maximum(sp, 0.05)
        sp = jnp.maximum(sp + kv * (2 * js - 1), 0.0)
    # Along the arc of a constant-rate turn by dpsi (a straight line when dpsi = 0).
    chord = sp * step_s * jnp.sinc(dpsi / (2 * jnp.pi))
    x = x + chord * jnp.cos(hd + 0.5 * dpsi)
    y = y + chord * jnp.sin(hd + 0.5 * dpsi)
    hd = hd + dpsi
    ready = p.ready | any_meas
    centre = jnp.stack([jnp.mean(x), jnp.mean(y)]) if estimate == "mean" else spatial_median(x, y)
    est = jnp.concatenate([centre, jnp.reshape(target_z, (1,))])
    return PFState(x=x, y=y, heading=hd, speed=sp, clock=clock, ready=ready), est


@dataclass(frozen=True)
class ParticleFilterTracker:
    n_particles: int = 5000
    motion: MotionModel = CLOCKED
    estimate: str = "median"  # one of ESTIMATES

    def init(self, n_agents: int, n_targets: int) -> PFState:
        z = jnp.zeros((n_agents, n_targets, self.n_particles), jnp.float32)
        return PFState(x=z, y=z, heading=z, speed=z, clock=z.astype(jnp.int32),
                       ready=jnp.zeros((n_agents, n_targets), bool))

    def reset(self, state: PFState, done) -> PFState:
        return state.replace(ready=state.ready & ~done)

    def update(self, key, state: PFState, observer_pos, ranges, mask, target_z, step_s, silence=None,
               sigma=RANGE_SIGMA, turn_gain=None, schedule: Schedule | None = None):
        """`silence`: None (the paper's filter: a lost ping says nothing), or (missed [A,T,A] like mask:
        the receiver knows the sender's ping was lost, p_loss, max_range) to weigh by those too.
        `sigma`: the ranges' noise (m); the task passes its own (TaskParams.range_sigma), so a task
        of other noise gets a filter that knows it. `turn_gain`: the targets' turn law (rad of
        heading per rad of rudder per m/s over the step), and `schedule` (a `rl.task.targets.Schedule`:
        when the targets turn and by how much rudder), the task's own for the same reason."""
        n_agents, n_targets = state.ready.shape
        k_seed, k_u = jax.random.split(key)
        seed = jax.random.bits(k_seed, (n_agents, n_targets), jnp.uint32)
        u = jax.random.uniform(k_u, (n_agents, n_targets), minval=1e-6, maxval=1.0 - 1e-6)
        missed, log_p_loss, max_range = (None, None, None) if silence is None else (
            silence[0], jnp.log(jnp.maximum(silence[1], 1e-12)), silence[2])

        def step(p, seed, u, obs, r, mask, own, z, missed):
            heard_lost = None if missed is None else (missed, log_p_loss, max_range)
            return filter_step(p, seed, u, obs, r, mask, own, z, step_s, self.motion, heard_lost,
                               self.estimate, sigma, turn_gain, schedule)

        # None (no silence) is an empty pytree: vmap passes it through
        per_target = jax.vmap(step, in_axes=(0, 0, 0, None, 1, 0, None, 0, 0))
        per_agent = jax.vmap(per_target, in_axes=(0, 0, 0, None, None, 0, 0, None, 0))
        new, est = per_agent(state, seed, u, observer_pos, ranges, mask, jnp.arange(n_agents),
                             target_z, missed)
        return new, est, new.ready, jax.vmap(jax.vmap(cloud_summary))(new.x, new.y, new.heading, new.speed)
