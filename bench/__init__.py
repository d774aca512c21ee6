"""Benchmarks and study reproducers, run from the repository root with ``python -m``: ``bench.perf`` (speed),
``bench.study`` (the results' sweeps and reports); ``bench.common`` holds what they share."""
