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
and LRAUV_NUM_PROCESSES / LRAUV_PROCESS_ID (`python -m rl.learn.launch` sets them for N processes on one
machine). With those three set, the processes first meet at the coordinator's port (`rendezvous`),
so that a process that never comes, or a wrong address, is a one-line DistributedError rather than
JAX's fatal log; LRAUV_DISTRIBUTED_TIMEOUT bounds that wait and JAX's heartbeat. Afterwards
`jax.devices()` lists every host's devices and the mesh spans them all; `to_host` gathers results
from every process.
"""
from __future__ import annotations

import atexit
import errno
import os
import socket
import sys
import threading
import time

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

AXIS = "envs"
DISTRIBUTED_ENV = "LRAUV_DISTRIBUTED"
COORDINATOR_ENV = "JAX_COORDINATOR_ADDRESS"  # JAX's own name
LRAUV_NUM_PROCESSES_ENV, LRAUV_PROCESS_ID_ENV = "LRAUV_NUM_PROCESSES", "LRAUV_PROCESS_ID"
TIMEOUT_ENV, DEFAULT_TIMEOUT_S = "LRAUV_DISTRIBUTED_TIMEOUT", 300
_HELLO = "lrauv-rendezvous"


class DistributedError(RuntimeError):
    """A multi-process run that cannot start: `status` 2 for a bad setting (the variable and its
    valid values named), 1 for a process that did not come within the timeout."""

    def __init__(self, message: str, status: int = 2):
        super().__init__(message)
        self.status = status


def _env_int(var: str, low: int, high: int | None = None) -> int | None:
    text = os.environ.get(var, "").strip()
    if not text:
        return None
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or value < low or (high is not None and value > high):
        bound = f">= {low}" if high is None else f"in {low}..{high}"
        raise DistributedError(f"{var}={text!r} must be a whole number {bound}")
    return value


def distributed_timeout() -> int:
    """Seconds to wait for every process to join, and for a silent one before the others stop
    (LRAUV_DISTRIBUTED_TIMEOUT, default 300)."""
    value = _env_int(TIMEOUT_ENV, 1)
    return DEFAULT_TIMEOUT_S if value is None else value


def coordinator_address() -> tuple[str, int] | None:
    """(host, port) of JAX_COORDINATOR_ADDRESS, or None where it is not set."""
    text = os.environ.get(COORDINATOR_ENV, "").strip()
    if not text:
        return None
    host, _, port = text.rpartition(":")
    host = host.strip("[]")  # an IPv6 address is written [::1]:1234
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise DistributedError(f"{COORDINATOR_ENV}={text!r} must be HOST:PORT (process 0's host, a port "
                               "1..65535), e.g. 10.0.0.1:1234")
    return host, int(port)


def _resolve(host: str, port: int):
    try:
        return socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
    except socket.gaierror as e:
        raise DistributedError(f"{COORDINATOR_ENV}: cannot resolve host {host!r} ({e.strerror})") from None


def rendezvous(host: str, port: int, num_processes: int, process_id: int, timeout: float) -> list:
    """Wait until all `num_processes` processes have reached process 0 at host:port, else raise a
    DistributedError naming who is missing and the timeout. Returns the connections made, as
    (process id at the other end, reader, socket): process 0's to every other, the others' to 0.

    JAX's own join ends a process with a fatal multi-line log when a peer never comes or the address
    is wrong, so this plain TCP handshake runs first, on the coordinator's port (free again before
    JAX binds it): process 0 listens, the others connect and say who they are, process 0 answers
    "go" once everyone is there, or why not (another process count, a process id taken twice)."""
    family, kind, proto, _, addr = _resolve(host, port)
    deadline = time.monotonic() + timeout
    where = f"{host}:{port}"
    if process_id == 0:
        server = socket.socket(family, kind, proto)
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            server.bind(addr)
        except OSError as e:
            what = ("is in use on this machine; choose another port" if e.errno == errno.EADDRINUSE else
                    "is not an address of this machine, where process 0 runs the coordinator; give "
                    "process 0's own host name or address" if e.errno == errno.EADDRNOTAVAIL else e.strerror)
            raise DistributedError(f"{COORDINATOR_ENV}={where}: {what}") from None
        server.listen(num_processes)
        peers: dict[int, tuple] = {}
        try:
            while len(peers) < num_processes - 1:
                left = deadline - time.monotonic()
                if left <= 0:
                    missing = sorted(set(range(1, num_processes)) - set(peers))
                    raise DistributedError(
                        f"process 0 of {num_processes}: process{'es' if len(missing) > 1 else ''} "
                        f"{', '.join(map(str, missing))} did not arrive at {where} within {timeout:g} s "
                        f"({TIMEOUT_ENV})", status=1)
                server.settimeout(left)
                try:
                    conn, _ = server.accept()
                except socket.timeout:
                    continue
                conn.settimeout(max(deadline - time.monotonic(), 0.1))
                reader = conn.makefile("r")
                try:
                    words = reader.readline().split()
                except OSError:
                    conn.close()
                    continue
                if len(words) != 3 or words[0] != _HELLO or not (words[1] + words[2]).isdigit():
                    conn.close()  # not one of ours: a port scan, say
                    continue
                n, pid = int(words[1]), int(words[2])
                problem = (f"it was started with {LRAUV_NUM_PROCESSES_ENV}={n}, process 0 with {num_processes}"
                           if n != num_processes else
                           f"{LRAUV_PROCESS_ID_ENV}={pid} came twice" if pid in peers else None)
                if problem:
                    conn.sendall(f"no {problem}\n".encode())
                    conn.close()
                    raise DistributedError(f"process {pid} joined {where}, but {problem}")
                peers[pid] = (pid, reader, conn)
            for _, _, conn in peers.values():
                conn.sendall(b"go\n")
        except BaseException:
            for _, _, conn in peers.values():
                conn.close()
            raise
        finally:
            server.close()
        return list(peers.values())
    while True:  # the others: knock until process 0 answers, then wait for its word
        left = deadline - time.monotonic()
        if left <= 0:
            raise DistributedError(
                f"process {process_id} of {num_processes}: no coordinator answered at {where} within "
                f"{timeout:g} s ({TIMEOUT_ENV}); is process 0 running there, and is {COORDINATOR_ENV} "
                "its address?", status=1)
        try:
            conn = socket.create_connection((host, port), timeout=min(left, 5.0))
        except OSError:  # refused (not listening yet), unreachable, timed out: knock again
            time.sleep(0.2)
            continue
        try:
            conn.sendall(f"{_HELLO} {num_processes} {process_id}\n".encode())
            conn.settimeout(max(deadline - time.monotonic(), 0.1))
            reader = conn.makefile("r")
            reply = reader.readline().strip()
        except OSError:
            reply = ""
        if reply == "go":
            return [(0, reader, conn)]
        conn.close()
        if reply.startswith("no "):
            raise DistributedError(f"process {process_id}: process 0 at {where} refused it: {reply[3:]}")
        # an empty reply: process 0 went away before answering (another run's?), knock again
        time.sleep(0.2)


_BYE = "bye"


def watch_peers(connections, process_id: int, prog: str) -> None:
    """Keep the rendezvous' connections for the run: a process that is killed or crashes closes
    them without a word, and the other end ends too, at once and in one line, rather than inside
    a collective that waits for it until JAX's heartbeat timeout and fatal log. A process that exits
    (normally, by an exception or by SIGTERM) says "bye" first (atexit), and is not mourned."""
    dead = threading.Event()

    def watch(peer, reader, conn):
        try:
            word = reader.readline().strip()
        except OSError:
            word = ""
        if word != _BYE:
            dead.set()
            print(f"{prog}: error: process {peer} ended without a word (killed or crashed); ending "
                  f"process {process_id} too", file=sys.stderr, flush=True)
            os._exit(1)

    def bye():
        for _, _, conn in connections:
            try:
                conn.sendall(f"{_BYE}\n".encode())
                conn.close()
            except OSError:
                pass

    previous = sys.excepthook

    def excepthook(kind, value, tb):
        # a collective that lost its peer raises in the main thread as the connection closes:
        # the watcher's one line stands for both (it ends the process while this waits)
        if dead.wait(2.0):
            time.sleep(10.0)
        previous(kind, value, tb)

    sys.excepthook = excepthook
    atexit.register(bye)
    for peer, reader, conn in connections:
        conn.settimeout(None)
        conn.setsockopt(socket.SOL_SOCKET, socket.SO_KEEPALIVE, 1)
        threading.Thread(target=watch, args=(peer, reader, conn), daemon=True,
                         name=f"watch process {peer}").start()


def initialize_distributed(enabled: bool | None = None, prog: str = "rl.learn.sharding") -> bool:
    """Join the other processes of a multi-host run through `jax.distributed.initialize()`.

    Does nothing unless `enabled` is true or, with `enabled=None`, the environment variable
    LRAUV_DISTRIBUTED is set to 1/true/yes. LRAUV_NUM_PROCESSES and LRAUV_PROCESS_ID, when set,
    are passed on (JAX auto-detects them on SLURM, Open MPI and Kubernetes); the coordinator comes
    from JAX_COORDINATOR_ADDRESS or the same auto-detection. Where all three are set, `rendezvous`
    checks first that every process is there. LRAUV_DISTRIBUTED_TIMEOUT bounds the wait for the
    others and, once running, how long a silent process is waited for before the others end.
    Then a process that is killed or crashes ends the others at once (`watch_peers`; `prog` names
    the program in that line). Must run before any JAX computation. Returns whether it initialised;
    raises DistributedError.
    """
    if enabled is None:
        enabled = os.environ.get(DISTRIBUTED_ENV, "").strip().lower() in ("1", "true", "yes")
    if not enabled:
        return False
    timeout = distributed_timeout()
    num_processes = _env_int(LRAUV_NUM_PROCESSES_ENV, 1)
    process_id = _env_int(LRAUV_PROCESS_ID_ENV, 0, None if num_processes is None else num_processes - 1)
    coordinator = coordinator_address()
    kwargs = {"initialization_timeout": timeout, "heartbeat_timeout_seconds": timeout}
    if num_processes is not None:
        kwargs["num_processes"] = num_processes
    if process_id is not None:
        kwargs["process_id"] = process_id
    if None not in (coordinator, num_processes, process_id) and num_processes > 1:
        watch_peers(rendezvous(*coordinator, num_processes, process_id, timeout), process_id, prog)
    jax.distributed.initialize(**kwargs)
    return True


def join_distributed(parser, enabled: bool) -> bool:
    """`initialize_distributed` for a CLI's --distributed (or LRAUV_DISTRIBUTED=1): a bad setting is
    a one-line error with exit status 2, a process that never came one with status 1."""
    try:
        return initialize_distributed(enabled or None, prog=parser.prog)
    except DistributedError as e:
        parser.exit(e.status, f"{parser.prog}: error: {e}\n")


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


def each_process(value: int) -> list[int]:
    """Every process's `value` (a whole number), in process order; [value] on one."""
    if jax.process_count() == 1:
        return [int(value)]
    from jax.experimental import multihost_utils
    return [int(v) for v in np.ravel(multihost_utils.process_allgather(np.asarray([value], np.int32)))]


def is_main_process() -> bool:
    """True in the process that writes files and prints (process 0; the only one on one host)."""
    return jax.process_index() == 0
