"""Benchmarks: `python -m bench.NAME` prints a table and writes bench/out/NAME.json."""
