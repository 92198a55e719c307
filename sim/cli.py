"""What every command-line tool of the project shares: a parser whose errors are one line, argparse
`type=` checks for numbers and output folders (a bad value is refused before anything runs, with the
flag and its valid range named), a stop request by SIGTERM / SIGINT for long runs, and counted
nouns for printed summaries, and JAX's persistent compilation cache (compiling is most of a short
run's time on a CPU). It sits on the lowest floor (sim) because every command above, `python -m sim.demo`
included, uses it."""
from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser, but a usage error is one line on stderr and exit status 2: the problem and
    the valid choices, without the whole usage (--help has it)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parse(kind, text: str):
    """`text` as a finite `kind`, or None; a whole number may also be written as 3e7."""
    if kind is int:
        try:
            return int(text)
        except ValueError:
            pass
    try:
        value = float(text)
    except ValueError:
        return None
    if not math.isfinite(value):
        return None
    if kind is int:
        return int(value) if value.is_integer() else None
    return value


def _number(kind, text: str, low, strict: bool):
    value = _parse(kind, text)
    if value is None or not (value > low if strict else value >= low):
        what = "a whole number" if kind is int else "a number"
        raise argparse.ArgumentTypeError(f"must be {what} {'>' if strict else '>='} {low:g}, got {text!r}")
    return value


def int_at_least(low: int):
    """The check of a whole number >= `low` (e.g. the samples of a line fit: 2)."""
    return lambda text: _number(int, text, low, strict=False)


def positive_int(text: str) -> int:
    """A count that must be at least 1 (episodes, steps, particles, envs)."""
    return _number(int, text, 1, strict=False)


def nonnegative_int(text: str) -> int:
    """A count where 0 means none (e.g. evaluation envs: 0 skips the evaluation)."""
    return _number(int, text, 0, strict=False)


def positive_float(text: str) -> float:
    """A quantity that must be above 0 (minutes, seconds, frame rates, lengths)."""
    return _number(float, text, 0, strict=True)


def nonnegative_float(text: str) -> float:
    """A quantity that may be 0 but not negative (an amplitude, a speed)."""
    return _number(float, text, 0, strict=False)


def folder(text: str) -> str:
    """An output folder, created later where missing: refused now if it, or the nearest of its parents
    that exists, is a file, or that parent cannot be written into."""
    existing = os.path.abspath(text)
    while not os.path.exists(existing):
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        where = "" if existing == os.path.abspath(text) else f" ({existing})"
        raise argparse.ArgumentTypeError(f"{text}{where} is an existing file; give a folder to write into")
    if not os.access(existing, os.W_OK):
        raise argparse.ArgumentTypeError(f"cannot write into {existing} (permission denied)")
    return text


def output_file(text: str) -> str:
    """A file to write (or append to), its folders created later where missing: refused now if it is
    a folder, cannot be written, or its folder cannot be made (`folder`), so that a run of minutes
    does not end on a traceback at its last line."""
    path = os.path.abspath(text)
    if os.path.isdir(path):
        raise argparse.ArgumentTypeError(f"{text} is a folder; give a file to write")
    if os.path.exists(path):
        if not os.access(path, os.W_OK):
            raise argparse.ArgumentTypeError(f"cannot write {text} (permission denied)")
        return text
    try:
        folder(os.path.dirname(path))
    except argparse.ArgumentTypeError as e:
        raise argparse.ArgumentTypeError(f"cannot write {text}: {e}") from None
    return text


def default_compile_cache() -> str:
    """The user's cache folder for compiled programs: $XDG_CACHE_HOME/lrauv-mjx/jax (else
    ~/.cache/lrauv-mjx/jax). JAX keys each entry by program, backend and version, so one folder
    serves every device and release."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "lrauv-mjx", "jax")


def enable_compile_cache(path: str | None) -> None:
    """Keep compiled programs in `path` (JAX's persistent compilation cache), so the next run of the
    same programs on the same kind of device and JAX version skips compiling them; None: off."""
    if path:
        os.makedirs(path, exist_ok=True)
        import jax
        jax.config.update("jax_compilation_cache_dir", os.path.abspath(path))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


def count(n: int, noun: str) -> str:
    """'1 episode', '2 episodes'."""
    return f"{n} {noun}{'' if n == 1 else 's'}"


@contextlib.contextmanager
def stop_on_signal():
    """Inside, SIGTERM and SIGINT (a job's time limit, Ctrl-C) only set `stop.signal`, so a long
    run can finish its chunk, write its checkpoint and return; the previous handlers come back on
    leaving."""
    stop = argparse.Namespace(signal=None)

    def on_signal(signum, frame):
        stop.signal = signum

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield stop
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
