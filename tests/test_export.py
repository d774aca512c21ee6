"""The exported policy: ONNX Runtime and torch.export give the torch policy's yaw rates, the numpy observation gives
the env's, and a flight driven by ONNX Runtime and the numpy observation follows the torch flight; bad input is
one line, exit 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import onnxruntime
import pytest
import torch
import yaml
from torchrl.envs.utils import ExplorationType, set_exploration_type

from tests.helpers import ROOT, cli
from uav_rl.api import Planner
from uav_rl.checkpoint import PRETRAINED_DIR, load_policy
from uav_rl.env.disturbance import MEASURED_DRIFT
from uav_rl.export import observation as numpy_observation
from uav_rl.export.writer import OPSET, export
from uav_rl.flight import load_actor, make_env

SHIPPED = sorted(path.stem for path in PRETRAINED_DIR.glob("*.pt"))
HELDOUT = ROOT / "uav_rl" / "benchmarks" / "heldout"
RECORDED_MAPS = ("03_sparse", "09_medium", "14_dense", "20_trap")  # 4 maps x 50 UAVs x 5 decisions = 1,000
TOLERANCE = 1e-5


def width(name: str) -> int:
    """Entries of the shipped policy's observation: 48 (sensor_geodesic, 16 rays, a 5 x 5 patch), 5 more per observed
    patrol (generalist_patrols: 4) and 2 more with ``observe_drift`` (generalist_wind)."""
    env = load_policy(name).config.env
    return 48 + 5 * env.observed_moving + (2 if env.observe_drift else 0)


def recorded_decisions(name: str) -> tuple[list[tuple[str, np.ndarray, np.ndarray, np.ndarray]], np.ndarray]:
    """1,000 decisions of the torch policy flown deterministically on held-out maps: per map its name, the poses
    ``[K, 3]``, the env's observations ``[K, D]`` and the drift measured ``[K, 2]`` (zeros unless the policy flies in
    wind, as it was trained); and the torch policy's yaw rates ``[1000]``."""
    record = load_policy(name)
    recorded, yaw_rates = [], []
    for map_name in RECORDED_MAPS:
        # The whole map known (a sensed policy's vehicle gives the numpy observation the map it knows: the same code)
        flying = record.with_changes({"env.map": str(HELDOUT / f"{map_name}.yaml"), "env.map_knowledge": "full"})
        env = make_env(flying.config, num_envs=50, seed=7, device=torch.device("cpu"))
        actor = load_actor(flying, env)
        td = env.reset()
        poses, observations, drifts = [], [], []
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            for _ in range(5):
                td = actor(td)
                poses.append(torch.cat([td["position"], td["heading"]], dim=-1).numpy())
                observations.append(td["observation"].numpy())
                drifts.append(td.get(MEASURED_DRIFT, torch.zeros(50, 2)).numpy())
                yaw_rates.append(td["action"].squeeze(-1).numpy())
                td = env.step(td)["next"]
        recorded.append((map_name, np.concatenate(poses), np.concatenate(observations), np.concatenate(drifts)))
    return recorded, np.concatenate(yaw_rates)


@pytest.fixture(scope="module", params=SHIPPED)
def exported(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> tuple[str, Path]:
    out = tmp_path_factory.mktemp(request.param)
    record = load_policy(request.param)
    export(record, out, fmt="onnx")
    export(record, out / "pt2", fmt="pt2")  # its own policy.json, naming policy.pt2
    return request.param, out


def test_onnx_runtime_and_torch_export_give_the_torch_policy_yaw_rates(exported: tuple[str, Path]) -> None:
    name, out = exported
    recorded, torch_yaw = recorded_decisions(name)
    observations = np.concatenate([obs for _, _, obs, _ in recorded])
    assert observations.shape == (1000, width(name))
    session = onnxruntime.InferenceSession(str(out / "policy.onnx"), providers=["CPUExecutionProvider"])
    onnx_yaw = session.run(None, {"observation": observations})[0][:, 0]
    assert np.abs(onnx_yaw - torch_yaw).max() <= TOLERANCE
    assert np.abs(onnx_yaw).max() > 0.5  # the decisions turn: a policy returning ~0 everywhere would pass otherwise
    program = torch.export.load(str(out / "pt2" / "policy.pt2"))
    pt2_yaw = program.module()(torch.from_numpy(observations))[:, 0].detach().numpy()
    assert np.abs(pt2_yaw - torch_yaw).max() <= TOLERANCE


def test_the_numpy_observation_is_the_env_s(exported: tuple[str, Path]) -> None:
    """Within 1e-5 in every entry of 99 % of the decisions (1e-4 in all), and so is the yaw rate flown from it.

    Not all entries of all decisions: torch's float32 ``sqrt`` on the CPU is not correctly rounded (measured with
    torch 2.13 on AVX2: 15 % of results 1 ulp off; numpy's are exact), and two places amplify that ulp, the
    ray-circle root where the ray grazes a circle (``b - sqrt(b² - c)`` cancels) and the patch slopes where the
    field is steep beside an obstacle. The env's own value carries that error; measured, up to 2e-5 in a few
    decisions per 1,000."""
    name, out = exported
    settings = numpy_observation.Settings.load(out / "policy.json")
    recorded, torch_yaw = recorded_decisions(name)
    built, expected = [], []
    for map_name, poses, observations, drifts in recorded:
        world = numpy_observation.World.from_map(yaml.safe_load((HELDOUT / f"{map_name}.yaml").read_text()))
        field = numpy_observation.geodesic_field(world, settings)
        built += [numpy_observation.observe(settings, world, tuple(pose.tolist()), field=field,
                                            drift=tuple(drift.tolist()) if settings.observe_drift else None)
                  for pose, drift in zip(poses, drifts, strict=True)]
        expected.append(observations)
    difference = np.abs(np.stack(built) - np.concatenate(expected)).max(-1)  # [1000]: the worst entry of each
    assert (difference <= TOLERANCE).mean() >= 0.99 and difference.max() <= 10 * TOLERANCE
    session = onnxruntime.InferenceSession(str(out / "policy.onnx"), providers=["CPUExecutionProvider"])
    deployed = np.abs(session.run(None, {"observation": np.stack(built)})[0][:, 0] - torch_yaw)
    assert (deployed <= TOLERANCE).mean() >= 0.99 and deployed.max() <= 10 * TOLERANCE


def test_a_flight_by_onnx_runtime_and_numpy_follows_the_torch_flight(exported: tuple[str, Path]) -> None:
    name, out = exported
    map_file = HELDOUT / "16_dense.yaml"
    calm = {"env.disturbance.wind": 0.0, "env.disturbance.gust": 0.0}  # the numpy flight's still air
    planned = Planner.load(name, shield=False, changes={"env.map_knowledge": "full", **calm}).plan(map_file, heading=1.0)
    settings = numpy_observation.Settings.load(out / "policy.json")
    world = numpy_observation.World.from_map(yaml.safe_load(map_file.read_text()))
    field = numpy_observation.geodesic_field(world, settings)
    session = onnxruntime.InferenceSession(str(out / "policy.onnx"), providers=["CPUExecutionProvider"])
    record = load_policy(name).with_changes({"env.map": str(map_file), "env.initial_heading": 1.0, **calm})
    env = make_env(record.config, num_envs=1, seed=0, device=torch.device("cpu"))  # the env flies the yaw rates
    td = env.reset()
    flown = []
    for _ in range(env.config.max_steps):
        pose = (*td["position"][0].tolist(), float(td["heading"][0]))
        obs = numpy_observation.observe(settings, world, pose, field=field)
        yaw = float(session.run(None, {"observation": obs[None]})[0][0, 0])
        flown.append(yaw)
        td = env.step(td.set("action", torch.tensor([[yaw]])))["next"]
        if bool(td["done"]):
            break
    # Decision for decision: the same number of decisions and the same outcome. The yaw rates agree within 1e-5 at
    # first and drift apart as a closed loop amplifies float32 noise (ONNX Runtime's matmul is not torch's, bit for
    # bit): measured up to 1.1e-4 rad/s by the 24th decision.
    assert len(flown) == planned.steps >= 10 and bool(td["success"]) == planned.success
    drift = np.abs(np.array(flown) - planned.yaw_rates)
    assert drift[:5].max() <= TOLERANCE and drift.max() <= 1e-3


def test_policy_json_describes_the_layout(exported: tuple[str, Path]) -> None:
    name, out = exported
    layout = json.loads((out / "policy.json").read_text())
    assert layout["model"]["opset"] == OPSET and layout["model"]["input"]["shape"] == ["batch", width(name)]
    names = [entry["name"] for entry in layout["observation"]]
    assert names[:6] == ["goal_distance", "goal_forward", "goal_left", "heading_cos", "heading_sin", "ray_00"]
    assert names[21:24] == ["geodesic_distance", "descent_forward", "descent_left"] and len(names) == width(name)
    tail = names[48:]
    if load_policy(name).config.env.observe_drift:
        assert tail[-2:] == ["drift_forward", "drift_left"] and layout["observation"][-1]["divided_by"] == 15.0
    if load_policy(name).config.env.observed_moving:
        assert tail[:5] == ["patrol_0_forward", "patrol_0_left", "patrol_0_velocity_forward", "patrol_0_velocity_left",
                            "patrol_0_radius"] and layout["observation"][50]["divided_by"] == 15.0
    assert layout["observation"][5]["divided_by"] == 150.0 and layout["observation"][0]["divided_by"] == 300.0
    assert layout["action"] == {"name": "yaw_rate", "unit": "rad/s", "low": -1.0, "high": 1.0, "held_for_s": 1.0}
    assert layout["checkpoint"]["name"] == name and len(layout["checkpoint"]["sha256"]) == 64
    assert (out / "observation.py").read_bytes() == Path(numpy_observation.__file__).read_bytes()


def test_the_numpy_observation_imports_no_torch() -> None:
    code = "import sys, uav_rl.export.observation; print(sorted(m for m in ('torch', 'torchrl', 'tensordict') if m in sys.modules))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert done.stdout.strip() == "[]", done.stderr


def test_an_unknown_format_is_one_line_exit_2(tmp_path: Path) -> None:
    refused = cli("uav_rl.export", "format=tflite", f"out={tmp_path / 'out'}", f"hydra.run.dir={tmp_path / 'run'}")
    assert (refused.returncode, refused.stderr.strip()) == (2, "error: format='tflite': must be one of ['onnx', 'pt2']")
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_the_cli_exports_and_refuses_in_one_line(tmp_path: Path) -> None:
    done = cli("uav_rl.export", "checkpoint=generalist", f"out={tmp_path / 'out'}", f"hydra.run.dir={tmp_path / 'run'}")
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["field.py", "flight.py", "observation.py", "policy.json",
                                                                 "policy.onnx", "transition.py", "world.py"]
    shipped = ", ".join(SHIPPED)
    for args, line in (((f"out={tmp_path}", "checkpoint=nope"),
                        f"error: checkpoint='nope': file not found (shipped policies, by name: {shipped})"),
                       ((), "error: out='': must be a directory to write the export into")):
        refused = cli("uav_rl.export", *args, f"hydra.run.dir={tmp_path / 'refused'}")
        assert (refused.returncode, refused.stderr.strip()) == (2, line)
