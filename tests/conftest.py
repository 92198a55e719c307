"""Test session setup: a persistent XLA compilation cache, so the same jitted programs built by
different tests (or test runs) compile once."""
import os
import tempfile

import jax

jax.config.update("jax_compilation_cache_dir",
                  os.environ.get("LRAUV_TEST_JAX_CACHE", os.path.join(tempfile.gettempdir(), "lrauv-jax-test-cache")))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
