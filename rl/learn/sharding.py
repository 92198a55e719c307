"""Data parallelism over devices: the environment batch is split across every device JAX sees, the
networks and optimiser states are replicated, and `jax.jit` partitions the computation.

One code path for one device, N local devices and several hosts:

    mesh = env_mesh()                                   # 1-D mesh, axis "envs", over jax.devices()
    check_divisible(num_envs, mesh)                     # ValueError naming both numbers
    x = put(tree, batch_shardings(tree, mesh, axis=0))  # env batch on axis 0 of every leaf
    p = put(params, replicated(mesh))                   # the same on every device
    y = constrain_batch(tree, mesh, axis=1)             # inside jit: keep a [T, B, ...] split on B
    host = to_host(tree)                                # numpy, gathered from every process

On one device every sharding is trivial and the programs are those of an unsharded run. On several,
each device steps its slice of the envs; whatever reads across the env axis (PPO's shuffled
minibatches, means over envs) is computed by the partitioner exactly as written, so a sharded run
gives the one-device result up to the order of floating-point sums.

Several hosts: call `initialize_distributed()` first thing in the process (before any JAX
computation; `python -m rl.learn.train --distributed` does), on every host. It calls
`jax.distributed.initialize()`, which finds the coordinator, process count and rank by itself on
SLURM, Open MPI and Kubernetes; elsewhere set JAX_COORDINATOR_ADDRESS (host:port of process 0)
and LRAUV_NUM_PROCESSES / LRAUV_PROCESS_ID. Afterwards `jax.devices()` lists every host's devices
and the mesh spans them all; `to_host` gathers results from every process.
"""
from __future__ import annotations

import os

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

AXIS = "envs"
DISTRIBUTED_ENV = "LRAUV_DISTRIBUTED"


def initialize_distributed(enabled: bool | None = None) -> bool:
    """Join the other processes of a multi-host run through `jax.distributed.initialize()`.

    Does nothing unless `enabled` is true or, with `enabled=None`, the environment variable
    LRAUV_DISTRIBUTED is set to 1/true/yes. LRAUV_NUM_PROCESSES and LRAUV_PROCESS_ID, when set,
    are passed on (JAX auto-detects them on SLURM, Open MPI and Kubernetes); the coordinator comes
    from JAX_COORDINATOR_ADDRESS or the same auto-detection. Must run before any JAX computation.
    Returns whether it initialised.
    """
    if enabled is None:
        enabled = os.environ.get(DISTRIBUTED_ENV, "").strip().lower() in ("1", "true", "yes")
    if not enabled:
        return False
    kwargs = {}
    for name, var in (("num_processes", "LRAUV_NUM_PROCESSES"), ("process_id", "LRAUV_PROCESS_ID")):
        if os.environ.get(var):
            kwargs[name] = int(os.environ[var])
    jax.distributed.initialize(**kwargs)
    return True


def env_mesh(devices=None) -> Mesh:
    """A 1-D mesh with axis `AXIS` over `devices` (default `jax.devices()`: every process's)."""
    devices = jax.devices() if devices is None else list(devices)
    return Mesh(np.asarray(devices), (AXIS,))


def n_shards(mesh: Mesh) -> int:
    return int(mesh.shape[AXIS])


def check_divisible(n: int, mesh: Mesh, what: str = "num_envs") -> None:
    """Raise a ValueError unless `n` envs split evenly over the mesh's devices."""
    d = n_shards(mesh)
    if n % d:
        raise ValueError(f"{what} = {n} is not divisible by the number of devices ({d}); "
                         f"use a multiple of {d}")


def padded_size(n: int, mesh: Mesh) -> int:
    """The smallest multiple of the device count that holds `n`."""
    d = n_shards(mesh)
    return -(-n // d) * d


def replicated(mesh: Mesh) -> NamedSharding:
    """The same whole array on every device (parameters, optimiser states, keys, counters)."""
    return NamedSharding(mesh, PartitionSpec())


def batch_sharding(mesh: Mesh, axis: int = 0) -> NamedSharding:
    """Split over devices along `axis` (the env batch), whole along every other axis."""
    return NamedSharding(mesh, PartitionSpec(*([None] * axis), AXIS))


def batch_shardings(tree, mesh: Mesh, axis: int = 0):
    """`batch_sharding(mesh, axis)` for every leaf of `tree` (arrays or shape structs)."""
    def one(x):
        if np.ndim(x) <= axis:
            raise ValueError(f"a leaf of shape {np.shape(x)} has no env axis {axis}")
        check_divisible(np.shape(x)[axis], mesh, what=f"env axis {axis} of a leaf of shape {np.shape(x)}")
        return batch_sharding(mesh, axis)
    return jax.tree.map(one, tree)


def runner_shardings(state, mesh: Mesh):
    """Shardings of an `rl.learn.mappo.RunnerState` (or its `jax.eval_shape`): the env carry split on its
    env axis 0 (envs [N] and (env, agent) rows [B = N*A], env-major), the rest replicated."""
    rep = replicated(mesh)
    return state.replace(actor=jax.tree.map(lambda _: rep, state.actor),
                         critic=jax.tree.map(lambda _: rep, state.critic),
                         env=batch_shardings(state.env, mesh, 0), key=rep, update=rep)


def put(tree, shardings):
    """Place `tree` with `shardings` (one sharding, or a matching pytree of them).

    Leaves go through host memory and `jax.make_array_from_callback`, which builds a global array
    from the value every process holds, so this works alike on one and on several hosts (every
    process must pass the same values)."""
    if isinstance(shardings, jax.sharding.Sharding):
        shardings = jax.tree.map(lambda _: shardings, tree)
    host = to_host(tree)

    def one(x, s):
        x = np.asarray(x)
        return jax.make_array_from_callback(x.shape, s, lambda index: x[index])
    return jax.tree.map(one, host, shardings)


def constrain_batch(tree, mesh: Mesh | None, axis: int = 0):
    """Inside jit: keep every leaf of `tree` split over devices along `axis`. A no-op without a
    mesh, on one device, or for a leaf whose `axis` does not divide evenly (left to the partitioner)."""
    if mesh is None or n_shards(mesh) == 1:
        return tree
    spec = batch_sharding(mesh, axis)

    def one(x):
        if x.ndim <= axis or x.shape[axis] % n_shards(mesh):
            return x
        return jax.lax.with_sharding_constraint(x, spec)
    return jax.tree.map(one, tree)


def to_host(tree):
    """`tree` as numpy arrays on this host, gathering the parts other processes hold."""
    def one(x):
        if isinstance(x, jax.Array) and not x.is_fully_addressable:
            from jax.experimental import multihost_utils
            return np.asarray(multihost_utils.process_allgather(x, tiled=True))
        return np.asarray(jax.device_get(x))
    return jax.tree.map(one, tree)


def agree(values):
    """Process 0's value of a small pytree of numbers on every process (decisions taken from wall
    time, such as stopping or checkpointing, must be the same everywhere); the identity on one."""
    if jax.process_count() == 1:
        return values
    from jax.experimental import multihost_utils
    return multihost_utils.broadcast_one_to_all(values)


def is_main_process() -> bool:
    """True in the process that writes files and prints (process 0; the only one on one host)."""
    return jax.process_index() == 0
