"""Start a multi-process run on this machine: `python -m rl.learn.launch --processes N -- COMMAND...`.

    python -m rl.learn.launch --processes 2 -- python -m rl.learn.train --preset 2v2 --out runs/2v2
    python -m rl.learn.launch --processes 2 -- python -m eval.gazebo_like --config 3v3

Runs COMMAND N times, each with the variables `rl.learn.sharding.initialize_distributed` reads:
LRAUV_DISTRIBUTED=1, JAX_COORDINATOR_ADDRESS=127.0.0.1:PORT (process 0 serves it),
LRAUV_NUM_PROCESSES=N and LRAUV_PROCESS_ID=0..N-1; everything else of the environment is passed on
(XLA_FLAGS, say, for forced CPU devices). It is the one-host form of what a cluster's scheduler does
(README, "Several GPUs and hosts"): for trying a multi-process run, and for CPU hosts.

SIGTERM and SIGINT are forwarded to every process (rl.learn.train then checkpoints and exits 143 / 130,
and so does this launcher); a second one kills them. If a process fails, the others are stopped
at once (SIGTERM, SIGKILL after GRACE_S s: they may be waiting on the dead one inside a
collective), a line names it, and the launcher exits with its status (128 + the signal where one
killed it).
"""
from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import time

from rl.learn.sharding import (COORDINATOR_ENV, DISTRIBUTED_ENV, LRAUV_NUM_PROCESSES_ENV,
                                 LRAUV_PROCESS_ID_ENV)
from sim import cli

GRACE_S = 10.0  # after a failure, how long the other processes get to end before SIGKILL
POLL_S = 0.1


def free_port() -> int:
    """A TCP port nobody listens on now (the OS's pick), for the coordinator."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def child_env(rank: int, n: int, port: int) -> dict:
    """The environment of process `rank` of `n`: the variables rl.learn.sharding reads."""
    return {**os.environ, DISTRIBUTED_ENV: "1", COORDINATOR_ENV: f"127.0.0.1:{port}",
            LRAUV_NUM_PROCESSES_ENV: str(n), LRAUV_PROCESS_ID_ENV: str(rank)}


def status_of(code: int) -> int:
    """A shell's exit status for a Popen return code (a negative one: killed by that signal)."""
    return 128 - code if code < 0 else code


def describe(code: int) -> str:
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with status {code}"


def launch(command: list[str], n: int, port: int | None = None, prog: str = "rl.learn.launch") -> int:
    """Run `command` as processes 0..n-1 of one run; their exit status (see the module's doc)."""
    port = port or free_port()
    stop = {"signal": 0, "count": 0}

    def on_signal(signum, frame):
        stop["signal"] = signum
        stop["count"] += 1

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    procs: list[subprocess.Popen] = []
    try:
        for rank in range(n):
            # a session of their own: a terminal's Ctrl-C reaches them once, forwarded from here
            procs.append(subprocess.Popen(command, env=child_env(rank, n, port), start_new_session=True))
        forwarded, failed, kill_at = 0, None, None
        while True:
            codes = [p.poll() for p in procs]  # every one, each time: poll() is what sets returncode
            if stop["count"] > 1:  # asked again: the processes did not stop, end them
                for p in procs:
                    if p.poll() is None:
                        p.kill()
            elif stop["signal"] and not forwarded:
                forwarded = stop["signal"]
                for p in procs:
                    if p.poll() is None:
                        p.send_signal(forwarded)
            ended = [rank for rank, c in enumerate(codes) if c not in (None, 0)]
            if failed is None and not forwarded and ended:
                # of those seen ended together, one killed by a signal is the cause: the others
                # end themselves when a peer dies (rl.learn.sharding.watch_peers)
                failed = min(ended, key=lambda rank: (codes[rank] >= 0, rank))
                running = [p for p in procs if p.poll() is None]
                plural = "es" if len(running) > 1 else ""
                others = f"; stopping the other {len(running)} process{plural}" if running else ""
                print(f"{prog}: process {failed} (pid {procs[failed].pid}) {describe(codes[failed])}{others}",
                      file=sys.stderr, flush=True)
                for p in running:
                    p.terminate()
                kill_at = time.monotonic() + GRACE_S
            if None not in codes:
                break
            if kill_at is not None and time.monotonic() > kill_at:
                for p in procs:
                    if p.poll() is None:
                        p.kill()
                kill_at = None
            time.sleep(POLL_S)
    except BaseException:
        for p in procs:
            if p.poll() is None:
                p.kill()
        raise
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if failed is not None:
        return status_of(codes[failed]) or 1
    if forwarded:
        ends = ", ".join(f"process {rank} {describe(c)}" for rank, c in enumerate(codes))
        print(f"{prog}: stopped by {signal.Signals(forwarded).name}; {ends}", file=sys.stderr, flush=True)
        return max(status_of(c) for c in codes) or 128 + forwarded
    return 0


def main(argv=None) -> int:
    p = cli.ArgumentParser(prog="python -m rl.learn.launch", description=__doc__.split("\n")[0],
                           usage="python -m rl.learn.launch --processes N [--port PORT] -- COMMAND ...")
    p.add_argument("--processes", type=cli.positive_int, required=True,
                   help="how many processes to start (required)")
    p.add_argument("--port", type=cli.int_at_least(1),
                   help="the coordinator's port on 127.0.0.1 (default: a free one)")
    p.add_argument("command", nargs=argparse.REMAINDER, help="the command every process runs, after --")
    args = p.parse_args(argv)
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not command:
        p.error("no command given; put it after --, e.g. -- python -m rl.learn.train --preset 1v1slow")
    if args.port is not None and args.port > 65535:
        p.error(f"argument --port: must be 1..65535, got {args.port}")
    try:
        return launch(command, args.processes, args.port)
    except OSError as e:  # the command cannot be started (not found, not executable)
        p.exit(2, f"{p.prog}: error: cannot run {command[0]!r}: {e.strerror}\n")


if __name__ == "__main__":
    sys.exit(main())
