"""Test session setup: a persistent XLA compilation cache, so the same jitted programs built by
different tests (or test runs) compile once. The CLIs' own default cache (rl.cli.default_compile_cache,
under $XDG_CACHE_HOME) is pointed at the same folder, so a test that runs a CLI neither writes to the
user's cache nor moves the session's."""
import os
import tempfile

import jax

CACHE = os.environ.get("LRAUV_TEST_JAX_CACHE", os.path.join(tempfile.gettempdir(), "lrauv-jax-test-cache"))
os.environ["XDG_CACHE_HOME"] = os.path.join(CACHE, "xdg")  # default_compile_cache() = CACHE/xdg/lrauv-mjx/jax

from rl import cli  # noqa: E402  (after XDG_CACHE_HOME is set)

jax.config.update("jax_compilation_cache_dir", cli.default_compile_cache())
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


# The longest files first (measured cold on 2 cores: BENCHMARKS.md, the tests' times): pytest-xdist hands
# out whole files in collection order, so a long one collected late leaves one worker running it alone
# at the end while the other idles.
LONGEST_FIRST = ("test_learning.py", "test_eval.py", "test_vehicle.py", "test_curriculum.py",
                 "test_imitate.py", "test_sharding.py")


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: the rest keep their order
