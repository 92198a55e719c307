"""Benchmarks and floors: each module is a script (`python -m bench.NAME` or `python bench/NAME.py`)
whose results BENCHMARKS.md records; tests import them as `bench.NAME`."""
