"""Test session setup: a persistent XLA compilation cache, so the same jitted programs built by
different tests (or test runs) compile once. The CLIs' own default cache (sim.cli.default_compile_cache,
under $XDG_CACHE_HOME) is pointed at the same folder, so a test that runs a CLI neither writes to the
user's cache nor moves the session's."""
import os
import tempfile

import jax

CACHE = os.environ.get("LRAUV_TEST_JAX_CACHE", os.path.join(tempfile.gettempdir(), "lrauv-jax-test-cache"))
os.environ["XDG_CACHE_HOME"] = os.path.join(CACHE, "xdg")  # default_compile_cache() = CACHE/xdg/lrauv-mjx/jax

from sim import cli  # noqa: E402  (after XDG_CACHE_HOME is set)

jax.config.update("jax_compilation_cache_dir", cli.default_compile_cache())
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)

