"""Performance benches, each run from the repository root as ``python -m bench.perf.<name>``; each writes its
section of docs/PERFORMANCE.md (or wherever that section now lives) unless ``--no-write``."""
