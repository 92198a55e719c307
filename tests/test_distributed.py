"""Two processes on this host through jax.distributed (CPU collectives through gloo), started by
`python -m rl.learn.launch` and joined by the CLIs' own --distributed: a training whose gradients are
all-reduced across the processes gives the single-process parameters on the same device count,
is written by process 0 only, and resumes after SIGTERM to the bits of an uninterrupted run; an
evaluation in both worlds splits its episodes across the processes and gives the single-process
numbers; a dead
peer, a peer that never comes and a wrong coordinator address end in one line, without a hang.

Every child runs under a timeout of its own (`finish`); the slow ones compile a tiny training (one
forced CPU device per process, 2 in all; the one-process runs see 2 forced devices)."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

from rl.learn import checkpoint, launch, sharding
from sim import cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
UPDATES = 4
# The tiny 1v1slow training of tests/test_sharding.py (MAPPO-RNN, least-squares tracker: the
# particle filter turns last-bit differences of a partitioned program into other particle sets),
# through the CLI: 8 envs x 8 steps per update, one chunk per update.
TRAIN = ["-m", "rl.learn.train", "--preset", "1v1slow", "--cpu", "--seed", "0", "--num-envs", "8",
         "--network", "rnn", "--eval-envs", "0", "--steps", str(UPDATES * 64),
         "--set", "num_steps=8", "num_minibatches=2", "update_epochs=2", "log_every=1", "embed_dim=16",
         "rnn_hidden_dim=16", "rnn_mlp_features=[16]", "checkpoint_every_s=1e9",
         'task={"n_agents": 1, "n_targets": 1, "tracker": "ls"}',
         "--compile-cache", cli.default_compile_cache()]  # the test session's (tests/conftest.py)
EVAL = ["-m", "eval.gazebo_like", "--config", "1v1slow", "--world", "both", "--episodes", "3",
        "--steps", "4", "--particles", "32", "--policy", "random", "--seed", "1"]

# Imported first by every child (on its PYTHONPATH): an audit hook that notes each file the
# process opens for writing, in WRITES/<process id>, so a test sees which process wrote what.
SITECUSTOMIZE = textwrap.dedent("""
    import os, sys
    _folder = os.environ.get("LRAUV_TEST_WRITES")
    if _folder:
        _fd = os.open(os.path.join(_folder, os.environ.get("LRAUV_PROCESS_ID", "single")),
                      os.O_WRONLY | os.O_CREAT | os.O_APPEND)
        def _hook(event, args):
            if event == "open" and isinstance(args[0], str):
                mode, flags = args[1], args[2]
                if (isinstance(mode, str) and any(c in mode for c in "wax+")) or (
                        isinstance(flags, int) and flags & (os.O_WRONLY | os.O_RDWR)):
                    os.write(_fd, (args[0] + "\\n").encode())
        sys.addaudithook(_hook)
""")


@pytest.fixture(scope="module")
def hooks(tmp_path_factory):
    folder = tmp_path_factory.mktemp("site")
    (folder / "sitecustomize.py").write_text(SITECUSTOMIZE)
    return str(folder)


def child_env(devices: int, hooks: str | None = None, writes: str | None = None, **extra) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("LRAUV_", "JAX_COORDINATOR"))}
    env.update(XLA_FLAGS=f"--xla_force_host_platform_device_count={devices}", JAX_PLATFORMS="cpu",
               PYTHONPATH=os.pathsep.join(p for p in (hooks, ROOT, os.environ.get("PYTHONPATH")) if p),
               LRAUV_DISTRIBUTED_TIMEOUT="60")
    if writes:
        os.makedirs(writes, exist_ok=True)
        env["LRAUV_TEST_WRITES"] = writes
    env.update(extra)
    return env


def start(args, env, cwd=ROOT) -> subprocess.Popen:
    """`args` in a session of its own (so that a timeout can end it and its children)."""
    return subprocess.Popen(args, env=env, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)


def finish(proc: subprocess.Popen, timeout: float) -> tuple[int, str, str]:
    """(status, stdout, stderr) of `proc`, which is killed with its children past `timeout` s."""
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        pytest.fail(f"{proc.args} ran over {timeout} s (a hang?):\n{err[-3000:]}")
    return proc.returncode, out, err


def wait_line(proc: subprocess.Popen, prefix: str, timeout: float) -> None:
    """Read `proc`'s stdout up to a line starting with `prefix`; kill it past `timeout` s."""
    found = threading.Event()

    def read():
        for line in proc.stdout:
            if line.startswith(prefix):
                found.set()
                return

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    if not found.wait(timeout):
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        pytest.fail(f"no line {prefix!r} from {proc.args} within {timeout} s (status {proc.returncode})")
    reader.join()


def run(args, env, timeout: float) -> tuple[int, str, str]:
    return finish(start(args, env), timeout)


def launched(args, n=2) -> list[str]:
    """`args` as n processes of rl.learn.launch, with the CLI's own --distributed (the launcher sets
    LRAUV_DISTRIBUTED=1 too)."""
    return [sys.executable, "-m", "rl.learn.launch", "--processes", str(n), "--", sys.executable, *args,
            "--distributed"]


def written(writes: str, rank: str, name: str) -> int:
    """How many files named `name`, or atomic temporary files for it (rl/atomic.py: one a write),
    process `rank` opened to write."""
    path = os.path.join(writes, rank)
    if not os.path.exists(path):
        return 0
    with open(path) as f:
        return len({line for line in f if os.path.basename(line.strip()).lstrip(".").startswith(name)})


def one_line(err: str) -> str:
    """The one line a refusal prints (JAX's and gloo's chatter on the way does not count)."""
    lines = [line for line in err.strip().splitlines() if "error" in line.lower()]
    assert len(lines) == 1 and "Traceback" not in err, err[-3000:]
    return lines[0]


def flat(path: str) -> dict:
    """Every array of a checkpoint (its runner state), by name."""
    ckpt = checkpoint.load(path)
    import jax
    return {jax.tree_util.keystr(k): np.asarray(v)
            for k, v in jax.tree_util.tree_flatten_with_path(ckpt.state)[0]}


@pytest.fixture(scope="module")
def training(tmp_path_factory, hooks):
    """Four runs of the tiny training: one process on 2 devices; two processes uninterrupted; two
    processes stopped by SIGTERM to the launcher after the first update, then the same command."""
    base = tmp_path_factory.mktemp("train")
    ref_out, full_out, cut_out = (str(base / name) for name in ("one", "full", "cut"))
    writes = str(base / "writes")
    t0 = time.time()
    # the one-process run compiles meanwhile: it is light beside the two
    ref = start([sys.executable, *TRAIN, "--out", ref_out, "--results", ref_out + "/results.jsonl"],
                child_env(2))
    full = run(launched([*TRAIN, "--out", full_out, "--results", full_out + "/results.jsonl"]),
               child_env(1, hooks, writes), timeout=420)
    ref = finish(ref, timeout=300)
    cut_cmd = launched([*TRAIN, "--out", cut_out, "--results", cut_out + "/results.jsonl"])
    proc = start(cut_cmd, child_env(1))
    wait_line(proc, "update 1/", timeout=300)  # process 0's progress lines come through the launcher
    proc.send_signal(signal.SIGTERM)
    cut = finish(proc, timeout=120)
    resumed = run(cut_cmd, child_env(1), timeout=300)
    print(f"training runs: {time.time() - t0:.0f} s")
    return {"ref": (ref_out, ref), "full": (full_out, full), "cut": (cut_out, cut),
            "resumed": (cut_out, resumed), "writes": writes}


@pytest.mark.slow
def test_two_process_training_matches_one_process(training):
    for name in ("ref", "full"):
        assert training[name][1][0] == 0, training[name][1][2][-3000:]
    one = flat(os.path.join(training["ref"][0], "checkpoint.msgpack"))
    two = flat(os.path.join(training["full"][0], "checkpoint.msgpack"))
    assert one.keys() == two.keys()
    for name, value in one.items():  # the tolerances of tests/test_sharding.py
        if np.issubdtype(value.dtype, np.floating):
            tol = 1e-4 if name.startswith("['env']") else 1e-5
            np.testing.assert_allclose(two[name], value, rtol=tol, atol=tol, err_msg=name)
        else:
            np.testing.assert_array_equal(two[name], value, err_msg=name)
    with open(os.path.join(training["full"][0], "results.jsonl")) as f:
        records = [json.loads(line) for line in f]
    assert len(records) == 1 and records[0]["complete"] and records[0]["updates"] == UPDATES
    assert records[0]["device"] == "cpu:cpu x2"


@pytest.mark.slow
def test_only_process_zero_writes_the_run(training):
    writes = training["writes"]
    # checkpoint_every_s=1e9: one checkpoint, at the end
    for name in ("checkpoint.msgpack", "history.jsonl", "results.jsonl", "learning.png"):
        assert written(writes, "0", name) == 1 and written(writes, "1", name) == 0, name


@pytest.mark.slow
def test_sigterm_to_the_launcher_stops_both_and_the_same_command_resumes(training):
    status, _, err = training["cut"][1]
    assert status == 128 + signal.SIGTERM, err[-3000:]
    assert "stopped by SIGTERM" in err
    assert training["resumed"][1][0] == 0, training["resumed"][1][2][-3000:]
    with open(os.path.join(training["cut"][0], "results.jsonl")) as f:
        records = [json.loads(line) for line in f]
    assert [r["stopped_by"] for r in records] == ["SIGTERM", None]
    assert 1 <= records[0]["updates"] < UPDATES and records[1]["updates"] == UPDATES
    full = flat(os.path.join(training["full"][0], "checkpoint.msgpack"))
    resumed = flat(os.path.join(training["cut"][0], "checkpoint.msgpack"))
    assert full.keys() == resumed.keys()
    for name, value in full.items():  # the same bits as the run that was not stopped
        np.testing.assert_array_equal(resumed[name], value, err_msg=name)


@pytest.mark.slow
def test_two_process_evaluation_matches_one_process(tmp_path, hooks):
    writes = str(tmp_path / "writes")
    ref = start([sys.executable, *EVAL, "--out", str(tmp_path / "one")], child_env(2))
    two = run(launched([*EVAL, "--out", str(tmp_path / "two")]), child_env(1, hooks, writes), timeout=300)
    ref = finish(ref, timeout=300)
    assert ref[0] == 0 and two[0] == 0, (ref[2] + two[2])[-3000:]
    results = []
    for name in ("one", "two"):
        with open(tmp_path / name / "results.json") as f:
            results.append(json.load(f))
    for r in results:
        r.pop("wall_s_total")
        for world in ("surrogate", "mjx"):
            r["worlds"][world].pop("wall_s")
    assert results[0] == results[1]  # every figure of both worlds, bit for bit
    for world in ("surrogate", "mjx"):
        assert len(results[1]["worlds"][world]["tracking_error_per_episode"]) == 3
    for name in ("results.json", "trajectories.png"):
        assert written(writes, "0", name) == 1 and written(writes, "1", name) == 0, name


@pytest.mark.slow
def test_a_dead_peer_ends_the_others_at_once_in_one_line(tmp_path):
    """Two processes started as a cluster would (the variables, no launcher); process 1 killed
    after update 1 of the training fixture's run (its programs in the compile cache)."""
    address = f"127.0.0.1:{free_port()}"
    procs = [start([sys.executable, *TRAIN, "--out", str(tmp_path / "run"), "--results", str(tmp_path / "r.jsonl"),
                    "--distributed"],
                   child_env(1, JAX_COORDINATOR_ADDRESS=address, LRAUV_NUM_PROCESSES="2", LRAUV_PROCESS_ID=str(rank)))
             for rank in range(2)]
    try:
        wait_line(procs[0], "update 1/", timeout=300)
        procs[1].kill()
        t0 = time.time()
        status, _, err = finish(procs[0], timeout=60)
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
    assert time.time() - t0 < 20  # not JAX's heartbeat timeout (60 s here)
    assert status == 1
    assert one_line(err) == ("python -m rl.learn.train: error: process 1 ended without a word (killed or crashed); "
                             "ending process 0 too")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def alone(rank: int, address: str, timeout_s: int = 3, args=TRAIN) -> tuple[int, str]:
    """One process of a 2-process run, started alone; its status and stderr."""
    env = child_env(1, JAX_COORDINATOR_ADDRESS=address, LRAUV_NUM_PROCESSES="2",
                    LRAUV_PROCESS_ID=str(rank), LRAUV_DISTRIBUTED_TIMEOUT=str(timeout_s))
    status, _, err = run([sys.executable, *args, "--distributed"], env, timeout=timeout_s + 60)
    return status, err


def test_a_peer_that_never_comes_is_one_line_naming_the_timeout():
    address = f"127.0.0.1:{free_port()}"
    status, err = alone(0, address)
    assert status == 1
    assert one_line(err) == (f"python -m rl.learn.train: error: process 0 of 2: process 1 did not arrive at "
                             f"{address} within 3 s (LRAUV_DISTRIBUTED_TIMEOUT)")
    status, err = alone(1, address, args=EVAL)
    assert status == 1
    assert one_line(err) == (f"python -m eval.gazebo_like: error: process 1 of 2: no coordinator answered "
                             f"at {address} within 3 s (LRAUV_DISTRIBUTED_TIMEOUT); is process 0 running "
                             f"there, and is JAX_COORDINATOR_ADDRESS its address?")


def test_a_wrong_coordinator_address_is_one_line():
    # 192.0.2.1 (TEST-NET-1) is no address of this machine: process 0 cannot serve there
    status, err = alone(0, "192.0.2.1:1234")
    assert status == 2
    assert "JAX_COORDINATOR_ADDRESS=192.0.2.1:1234: is not an address of this machine" in one_line(err)
    status, err = alone(1, "localhost")
    assert status == 2
    assert "JAX_COORDINATOR_ADDRESS='localhost' must be HOST:PORT" in one_line(err)
    with socket.socket() as busy:  # a port another program listens on
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        status, err = alone(0, f"127.0.0.1:{busy.getsockname()[1]}")
    assert status == 2 and "is in use on this machine; choose another port" in one_line(err)


def test_bad_process_settings_are_one_line(monkeypatch):
    monkeypatch.setenv("LRAUV_NUM_PROCESSES", "2")
    monkeypatch.setenv("LRAUV_PROCESS_ID", "2")
    with pytest.raises(sharding.DistributedError, match=r"LRAUV_PROCESS_ID='2' must be a whole number in 0..1"):
        sharding.initialize_distributed(True)
    monkeypatch.setenv("LRAUV_PROCESS_ID", "0")
    monkeypatch.setenv("LRAUV_DISTRIBUTED_TIMEOUT", "soon")
    with pytest.raises(sharding.DistributedError,
                       match=r"LRAUV_DISTRIBUTED_TIMEOUT='soon' must be a whole number >= 1"):
        sharding.initialize_distributed(True)


def test_launcher_refusals_and_a_failing_child(capsys):
    from tests.cli_checks import refused
    assert "no command given" in refused(launch.main, ["--processes", "2", "--"], capsys)
    assert "--processes" in refused(launch.main, ["--processes", "0", "--", "true"], capsys)
    assert "cannot run 'no-such-program-41'" in refused(
        launch.main, ["--processes", "2", "--", "no-such-program-41"], capsys)
    # the children see the variables; one that fails ends the launch with its status and a line
    script = ("import os, sys, time; rank = int(os.environ['LRAUV_PROCESS_ID']); "
              "assert os.environ['LRAUV_DISTRIBUTED'] == '1' and os.environ['LRAUV_NUM_PROCESSES'] == '3'; "
              "assert os.environ['JAX_COORDINATOR_ADDRESS'].startswith('127.0.0.1:'); "
              "sys.exit(7) if rank == 2 else time.sleep(60)")
    t0 = time.time()
    assert launch.main(["--processes", "3", "--", sys.executable, "-c", script]) == 7
    assert time.time() - t0 < 30  # the sleeping two were stopped, not waited for
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rl.learn.launch: process 2 (pid ")
    assert err[0].endswith("exited with status 7; stopping the other 2 processes")
    assert launch.main(["--processes", "2", "--", sys.executable, "-c", "pass"]) == 0


def test_the_launcher_forwards_signals_and_a_second_one_kills():
    for handler, signals, status, says in (
            ("lambda *a: sys.exit(143)", 1, 143, "process 0 exited with status 143, process 1 exited with status 143"),
            ("signal.SIG_IGN", 2, 128 + signal.SIGKILL,
             "process 0 was killed by SIGKILL, process 1 was killed by SIGKILL")):
        script = (f"import os, signal, sys, time; signal.signal(signal.SIGTERM, {handler}); "
                  "os.write(1, b'ready\\n'); time.sleep(60)")  # one write: the two lines do not interleave
        proc = start([sys.executable, "-m", "rl.learn.launch", "--processes", "2", "--", sys.executable, "-c", script],
                     child_env(1))
        wait_line(proc, "ready", timeout=30)
        wait_line(proc, "ready", timeout=30)
        for _ in range(signals):
            proc.send_signal(signal.SIGTERM)
            time.sleep(0.5)
        code, _, err = finish(proc, timeout=30)
        assert code == status
        assert err.strip() == f"rl.learn.launch: stopped by SIGTERM; {says}"
