"""``python -m uav_rl.fly`` through the exported runtime (``runtime=auto|exported``): the shipped exports are of the
shipped files, the flight is the env's (``runtime=torch``) to float32 rounding, no torch is imported, and what the
runtime cannot fly exactly falls back to the env (``auto``) or is one line (``exported``)."""

from __future__ import annotations

import hashlib
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from tests.helpers import ROOT, cli
from uav_rl.checkpoint import PRETRAINED_DIR, load_policy
from uav_rl.export import flight, runtime
from uav_rl.export.writer import deterministic_policy, export, manifest

SHIPPED = sorted(path.stem for path in PRETRAINED_DIR.glob("*.pt"))
HELDOUT = ROOT / "uav_rl" / "benchmarks" / "heldout"
MOVING = ROOT / "uav_rl" / "benchmarks" / "moving"
POSITION_TOLERANCE = 1e-3  # m: the two runtimes' float32 rounding, over a whole flight (tests/test_export_flight.py)


@pytest.mark.parametrize("name", SHIPPED)
def test_each_shipped_policy_has_its_export_current(name: str) -> None:
    directory = runtime.EXPORTED_DIR / name
    stored = json.loads((directory / "policy.json").read_text())
    source = PRETRAINED_DIR / f"{name}.pt"
    assert stored["checkpoint"]["sha256"] == hashlib.sha256(source.read_bytes()).hexdigest()  # else: make exports
    record = load_policy(name)
    policy, config = deterministic_policy(record)
    assert stored == manifest(record, config, model="policy.onnx", fmt="onnx")  # policy.json as written today
    assert stored["checkpoint"]["file"] == f"uav_rl/pretrained/{name}.pt"  # the same on every machine
    onnx = flight.OnnxPolicy(directory / "policy.onnx")  # (flight.load refuses a sensed policy's kinematics)
    observations = np.random.default_rng(0).uniform(-1, 1, (256, onnx.size)).astype(np.float32)
    with torch.no_grad():
        expected = policy(torch.from_numpy(observations)).squeeze(-1).numpy()
    assert np.abs(onnx(observations) - expected).max() <= 1e-5


def test_the_shipped_export_is_what_export_writes(tmp_path: Path) -> None:
    written = export(load_policy(None), tmp_path, fmt="onnx", sources=False)
    assert sorted(path.name for path in written) == ["policy.json", "policy.onnx"]
    shipped = runtime.EXPORTED_DIR / "generalist_distilled"
    assert (tmp_path / "policy.onnx").read_bytes() == (shipped / "policy.onnx").read_bytes()
    assert (tmp_path / "policy.json").read_text() == (shipped / "policy.json").read_text()


def fly(tmp_path: Path, *args: str) -> dict:
    done = cli("uav_rl.fly", *args, f"hydra.run.dir={tmp_path}")
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads((tmp_path / "path.json").read_text())


@pytest.mark.parametrize("map_file, heading, policy", [
    (HELDOUT / "14_dense.yaml", 1.0, None), (MOVING / "12_patrols_trap.yaml", 4.5, None),
    (MOVING / "09_patrols_medium.yaml", 2.0, "generalist_patrols"),  # it observes the patrols: the numpy features
])
def test_fly_as_typed_flies_the_export_and_the_env_s_flight(tmp_path: Path, map_file: Path, heading: float,
                                                            policy: str | None) -> None:
    chosen = [] if policy is None else [f"checkpoint={policy}"]  # None: the default
    exported = fly(tmp_path / "auto", f"map={map_file}", f"heading={heading}", *chosen)
    env = fly(tmp_path / "torch", f"map={map_file}", f"heading={heading}", "runtime=torch", *chosen)
    assert (exported["runtime"], env["runtime"]) == ("exported", "torch")
    same = ("success", "outcome", "steps", "shielded", "decision_path_length", "lower_bound", "map")
    assert {key: exported.get(key) for key in same} == {key: env.get(key) for key in same}
    assert max(math.dist(p, q) for p, q in zip(exported["path"], env["path"], strict=True)) < POSITION_TOLERANCE
    assert exported["path_length"] == pytest.approx(env["path_length"], abs=POSITION_TOLERANCE)
    assert np.allclose(exported["yaw_rates"], env["yaw_rates"], atol=1e-4)
    assert Path(env["checkpoint"]).resolve() == (ROOT / exported["checkpoint"]).resolve()
    assert (tmp_path / "auto" / "path.png").stat().st_size > 0


def test_a_flight_through_the_export_imports_no_torch(tmp_path: Path) -> None:
    code = ("import runpy, sys\n"
            f"sys.argv = ['fly', 'map={HELDOUT / '03_sparse.yaml'}', 'heading=0.5', 'hydra.run.dir={tmp_path}']\n"
            "try:\n    runpy.run_module('uav_rl.fly', run_name='__main__')\nexcept SystemExit as done:\n"
            "    assert not done.code, done.code\n"
            "print(sorted(m for m in ('torch', 'tensordict', 'torchrl') if m in sys.modules))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip().splitlines()[-1] == "[]"
    assert json.loads((tmp_path / "path.json").read_text())["runtime"] == "exported"


def test_an_export_dir_flies_as_the_checkpoint(tmp_path: Path) -> None:
    export(load_policy("generalist_shielded"), tmp_path / "deploy", fmt="onnx")
    written = fly(tmp_path / "run", f"map={HELDOUT / '09_medium.yaml'}", "heading=2.0", f"checkpoint={tmp_path / 'deploy'}",
                  "runtime=exported")
    assert written["runtime"] == "exported" and written["checkpoint"] == "uav_rl/pretrained/generalist_shielded.pt"
    assert "shielded" in written  # trained inside the shield: flown inside it, as the env flies it


@pytest.mark.parametrize("args, why", [
    (["runtime=exported"], "runtime=exported: heading=null: the heading is drawn from torch's generator"),
    (["heading=1.0", "runtime=exported", "refine=true"], "runtime=exported: refine=true: the refiner flies in the env"),
    (["heading=1.0", "runtime=exported", "env.uav_radius=1.0"], "runtime=exported: env.uav_radius=1.0: the exported "
     "runtime flies the policy's own env settings"),
    (["heading=1.0", "runtime=exported", "checkpoint=generalist_sensed"], "runtime=exported: "
     "env.map_knowledge='sensed' (the policy's): the exported runtime knows the whole map"),
    (["heading=1.0", "runtime=exported", "checkpoint=generalist_wind"], "runtime=exported: "
     "env.disturbance.wind=5.0 (the policy's): the exported runtime flies the nominal model"),
    (["heading=1.0", "runtime=tflite"], "runtime='tflite': must be one of ['auto', 'exported', 'torch']"),
])
def test_what_the_export_cannot_fly_is_one_line_exit_2(tmp_path: Path, args: list[str], why: str) -> None:
    done = cli("uav_rl.fly", f"map={HELDOUT / '03_sparse.yaml'}", *args, f"hydra.run.dir={tmp_path}")
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().splitlines() == [f"error: {why}"]


def test_auto_flies_the_env_where_the_export_cannot(tmp_path: Path) -> None:
    written = fly(tmp_path / "drawn", f"map={HELDOUT / '03_sparse.yaml'}", "seed=3")  # heading drawn from the seed
    assert written["runtime"] == "torch"
    windy = fly(tmp_path / "wind", f"map={HELDOUT / '03_sparse.yaml'}", "heading=1.0", "checkpoint=generalist_wind")
    assert windy["runtime"] == "torch"  # trained in wind: its stored wind is the env's to fly


def test_a_stale_shipped_export_is_not_flown(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    stale = tmp_path / "generalist_distilled"
    stale.mkdir()
    stored = json.loads((runtime.EXPORTED_DIR / "generalist_distilled" / "policy.json").read_text())
    stored["checkpoint"]["sha256"] = "0" * 64
    (stale / "policy.json").write_text(json.dumps(stored))
    monkeypatch.setattr(runtime, "EXPORTED_DIR", tmp_path)
    with pytest.raises(runtime.Unsupported, match=re.escape("exported from another generalist_distilled.pt")):
        runtime.export_dir(None)
