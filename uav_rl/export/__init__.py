"""A trained policy as an artefact: ``python -m uav_rl.export [checkpoint=...] format=onnx|pt2 out=DIR``.

Writes ``policy.onnx`` (or ``policy.pt2``: observation -> deterministic yaw rate), ``policy.json`` (the observation
layout, the action bound, the env settings the observation depends on, the checkpoint's hash) and
``observation.py``, a copy of :mod:`uav_rl.export.observation`: the observation for one UAV in pure numpy, so a
vehicle builds the model's input from its pose, its map and its scan with numpy, scikit-fmm and ONNX Runtime only.
:mod:`uav_rl.export.writer` writes them (torch); this package's ``__init__`` imports nothing, so
``import uav_rl.export.observation`` stays free of torch. See docs/guide/api.md.
"""
