"""A trained policy as an artefact: ``python -m uav_rl.export [checkpoint=...] format=onnx|pt2 out=DIR``.

Writes ``policy.onnx`` (or ``policy.pt2``: observation -> deterministic yaw rate), ``policy.json`` (the observation
layout, the action bound, the env settings the observation and the flight depend on, the checkpoint's hash),
``observation.py``, a copy of :mod:`uav_rl.export.observation`: the observation for one UAV in pure numpy (with its
siblings ``world.py``, the map as arrays, and ``field.py``, the geodesic field), so a vehicle builds the model's
input from its pose, its map and its scan with numpy, scikit-fmm and ONNX Runtime only,
and ``flight.py`` and ``transition.py``, copies of :mod:`uav_rl.export.flight` (a whole flight on a map inside the
lookahead shield, as the torch env flies it) and :mod:`uav_rl.export.transition` (the env's step it flies), with the
same three. :mod:`uav_rl.export.runtime` flies the shipped exports for ``python -m uav_rl.fly``. :mod:`uav_rl.export.writer` writes them (torch); this package's
``__init__`` imports nothing, so ``import uav_rl.export.observation`` and ``uav_rl.export.flight`` stay free of
torch. See docs/guide/api.md.
"""
