"""What one decision for one UAV costs: the policy alone and with its observation, through torch (eager, compiled)
and through the exported files (numpy observation + ONNX Runtime), with and without the shield. What one
``python -m uav_rl.fly`` costs end to end is :mod:`bench.perf.fly_cost`'s.

    python -m bench.perf.decision_latency [--policy generalist_distilled] [--map 14_dense] [--calls 2000] [--no-write]

The poses are those of the policy's own flight on a held-out map (``Planner.plan``, bare, heading 1 rad), cycled.
Each way is called ``--calls`` times, one UAV per call, after 50 calls of warm-up; reports the median and the 90th
percentile in µs (medians: the machine is shared and loaded, and a median is what a control loop meets most).
Writes docs/PERFORMANCE.md section decision-latency.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import onnxruntime
import torch
import yaml

from bench.common import write_section
from uav_rl.api import Planner
from uav_rl.benchmark import SUITES_DIR
from uav_rl.checkpoint import load_policy
from uav_rl.export import flight as numpy_flight
from uav_rl.export import observation as numpy_observation
from uav_rl.export import transition as numpy_transition
from uav_rl.export.writer import deterministic_policy, export


def timed(call: Callable[[int], object], calls: int, *, warmup: int = 50) -> tuple[float, float]:
    """Median and 90th percentile of ``call(i)`` for i in range(calls), µs."""
    for i in range(warmup):
        call(i)
    samples = []
    for i in range(calls):
        start = time.perf_counter()
        call(i)
        samples.append((time.perf_counter() - start) * 1e6)
    return statistics.median(samples), float(np.percentile(samples, 90))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="generalist_distilled")
    parser.add_argument("--map", default="14_dense", help="a map of the held-out suite")
    parser.add_argument("--calls", type=int, default=2000)
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    map_file = SUITES_DIR / "heldout" / f"{args.map}.yaml"
    bare, shielded = Planner.load(args.policy, shield=False), Planner.load(args.policy, shield=True)
    flight = bare.plan(map_file, heading=1.0)
    poses = [(*flight.positions[k].tolist(), float(flight.headings[k])) for k in range(flight.steps)]
    module, _ = deterministic_policy(load_policy(args.policy))
    with tempfile.TemporaryDirectory() as folder:
        export(load_policy(args.policy), Path(folder), fmt="onnx")
        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = options.inter_op_num_threads = 1
        session = onnxruntime.InferenceSession(str(Path(folder) / "policy.onnx"), options,
                                               providers=["CPUExecutionProvider"])
        settings = numpy_observation.Settings.load(Path(folder) / "policy.json")
        _, _, kinematics = numpy_flight.load(folder)
    world = numpy_observation.World.from_map(yaml.safe_load(map_file.read_text()))
    field = numpy_observation.geodesic_field(world, settings)
    patrols = numpy_transition.Patrols.of(world.moving, kinematics)
    lookahead = numpy_flight.Lookahead(kinematics, numpy_transition.Body.of(world, patrols, kinematics.uav_radius))
    inputs = [numpy_observation.observe(settings, world, pose, field=field)[None] for pose in poses]
    tensors = [torch.from_numpy(x) for x in inputs]
    compiled = torch.compile(module)
    n = len(poses)

    def eager(i: int) -> object:
        with torch.no_grad():
            return module(tensors[i % n])

    def compiled_call(i: int) -> object:
        with torch.no_grad():
            return compiled(tensors[i % n])

    def deployed(i: int) -> float:
        obs = numpy_observation.observe(settings, world, poses[i % n], field=field)
        return float(session.run(None, {"observation": obs[None]})[0][0, 0])

    def deployed_shielded(i: int) -> float:  # flight.fly's decision: the numpy shield's veto of the ONNX yaw rate
        x, y, heading = poses[i % n]
        action = np.float32(deployed(i))
        rate, _ = lookahead(action, np.array([x, y], np.float32), np.float32(heading), i % n)
        return float(rate)

    rows = [
        ("policy alone", "torch eager (`DeterministicPolicy`)", "no", timed(eager, args.calls)),
        ("policy alone", "torch compiled (`torch.compile`, inductor)", "no", timed(compiled_call, args.calls)),
        ("policy alone", "ONNX Runtime (`policy.onnx`)", "no",
         timed(lambda i: session.run(None, {"observation": inputs[i % n]}), args.calls)),
        ("observation alone", "numpy (`uav_rl.export.observation`)", "no",
         timed(lambda i: numpy_observation.observe(settings, world, poses[i % n], field=field), args.calls)),
        ("one decision", "numpy observation + ONNX Runtime (no torch)", "no", timed(deployed, args.calls)),
        ("one decision", "numpy observation + ONNX Runtime + numpy shield (`flight.Lookahead`; no torch)",
         "yes (lookahead shield)", timed(deployed_shielded, args.calls)),
        ("one decision", "torch eager (`Planner.decide`: the env's observation and actor)", "no",
         timed(lambda i: bare.decide(poses[i % n], flight.map, t=float(i % n)), args.calls)),
        ("one decision", "torch eager (`Planner.decide`)", "yes (lookahead shield)",
         timed(lambda i: shielded.decide(poses[i % n], flight.map, t=float(i % n)), max(args.calls // 4, 50))),
    ]
    lines = [f"### One decision for one UAV ({args.policy} on held-out {args.map}, the {n} poses of its bare flight, "
             f"median and p90 of {args.calls} calls, 1 thread)", "",
             "| what | how | shield | median µs | p90 µs |", "|---|---|---|---|---|"]
    for what, how, shield, (median, p90) in rows:
        lines.append(f"| {what} | {how} | {shield} | {median:.1f} | {p90:.1f} |")
        print(lines[-1], flush=True)
    body = "\n".join(lines) + (
        "\n\nThe shielded decision flies 5 rollouts of 4 decisions for the policy's yaw rate (and 9 x 5 more where "
        "it fails), in torch (`Planner.decide`) or in the exported numpy (`flight.py`'s `Lookahead`, what "
        "`python -m uav_rl.fly` flies). The machine is shared with other jobs: medians, not minima.")
    if not args.no_write:
        write_section("decision-latency", body)


if __name__ == "__main__":
    main()
