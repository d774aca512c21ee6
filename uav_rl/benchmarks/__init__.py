"""The frozen benchmark suites (``paper``, ``heldout``, ``moving``: one YAML map file each, read by
``uav_rl.benchmark``) and the generator that wrote them (``python -m uav_rl.benchmarks.make_heldout``)."""
