"""The whole reproduction study of docs/RESULTS.md in one command: sweeps, tables, figures, Table 2.

    python bench/study.py [--stages defaults paper ablation] [--jobs 2] [--force] [--report-only]

Each stage is one Hydra multirun into ``multirun/study/<stage>`` (a stage whose runs are all there is not
rerun unless ``--force``), then ``uav_rl.compare`` turns it into a table with 95 % stratified-bootstrap CIs
(rliable) and a learning-curve figure (docs/figures/study_<stage>.png), written into docs/RESULTS.md between
markers. The Table-2 section puts the paper's numbers beside ours per map, with the hybrid-A* reference path,
the visibility-graph lower bound and the probability of improvement P(FD-PPO > PPO) per map. The stages took
13 (defaults), 75 (paper, sharing the machine with other work) and 12 (ablation) minutes here with two jobs
on 2 CPU cores.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import shutil
import statistics
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import DOCS, git_revision, write_section

from uav_rl.benchmark import benchmark_suites, markdown_report
from uav_rl.checkpoint import resolve_checkpoint
from uav_rl.compare import Improvement, find_runs, group_rows, improvements, markdown_table, write_curves
from uav_rl.config import BenchmarkConfig
from uav_rl.env import BUILTIN_MAPS
from uav_rl.planners import plan, visibility_lower_bound
from uav_rl.plotting import plot_suite

ROOT = Path(__file__).resolve().parents[1]
RESULTS = DOCS / "RESULTS.md"
MAPS = ("simple", "mixed", "dense")
STAGES: dict[str, tuple[list[str], str]] = {
    "defaults": (["env=simple,mixed,dense", "algo=ppo,fdppo", "seed=0,1,2,3,4"],
                 "PPO and FD-PPO with our defaults on the three maps, 5 seeds, 100k frames"),
    "paper": (["experiment=paper_ppo,paper_fdppo", "env=simple,mixed,dense", "seed=0,1,2,3,4"],
              "the paper presets (paper observation, the template's hyper-parameters, 300k frames), 5 seeds"),
    "ablation": (["env=mixed", "algo=fdppo", "algo.fd.k=2,3,4", "algo.fd.weights=geometric,uniform,sqrt",
                  "algo.fd.critic_heads=shared,per_segment", "seed=0,1,2", "total_frames=65536"],
                 "FD-PPO on mixed: k x segment weights x critic, 3 seeds, 65k frames"),
    "generalist": (["env=random", "env.geodesic.patch=0", "env.reward.a=10", "env.reward.d_obs=10", "env.observation=sensor,sensor_geodesic", "env.reward.shaping=none,geodesic",
                    "env.geodesic.inflation=5", "env.geodesic.inflation_speed=0.25",
                    "seed=0,1,2", "total_frames=300000", "eval.episodes=100", "eval.interval_frames=32768"],
                   "the generalist: FD-PPO on random maps (sensor vs + geodesic cue x geodesic shaping), 3 seeds, "
                   "300k frames, flown on the held-out suite"),
    "generalist_cue": (["env=random", "env.geodesic.patch=0", "env.reward.a=10", "env.reward.d_obs=10", "env.observation=sensor_geodesic", "env.geodesic.inflation=10,15",
                        "env.geodesic.inflation_speed=0.1", "env.reward.shaping=none,geodesic", "seed=0,1,2,3,4",
                        "total_frames=300000", "eval.episodes=100", "eval.interval_frames=32768"],
                       "the geodesic cue with a 10-15 m no-go margin: FD-PPO on random maps (sensor_geodesic, "
                       "inflation 10 / 15 m at front speed 0.1 x geodesic shaping), 5 seeds, 300k frames, flown on "
                       "the held-out suite"),
    "generalist_long": (["env=random", "env.geodesic.patch=0", "env.reward.a=10", "env.reward.d_obs=10", "seed=0,1,2,3,4", "total_frames=1000000", "eval.episodes=200",
                         "eval.interval_frames=65536"],
                        "the generalist default (sensor_geodesic, 10 m margin, geodesic shaping) trained longer: "
                        "FD-PPO on random maps, 5 seeds, 1M frames, flown on the held-out suite"),
    "generalist_capacity": (["env=random", "env.geodesic.patch=0", "env.reward.a=10", "env.reward.d_obs=10", "env.n_rays=16,32", "algo.hidden_sizes=[64,64],[128,128]",
                             "seed=0,1,2,3,4", "total_frames=300000", "eval.episodes=100",
                             "eval.interval_frames=32768"],
                            "what the generalist sees and holds: the env=random default with 16 or 32 rays x "
                            "64x64 or 128x128 networks, 5 seeds, 300k frames, flown on the held-out suite"),
    "generalist_length": (["env=random", "env.geodesic.patch=0", "env.reward.a=10", "env.reward.d_obs=10", "env.reward.step_cost=0,-0.25,-1", "seed=0,1,2,3,4", "total_frames=300000",
                           "eval.episodes=100", "eval.interval_frames=32768"],
                          "a charge per decision (path length, not in the paper): the env=random default with "
                          "reward.step_cost 0 / -0.25 / -1, 5 seeds, 300k frames, flown on the held-out suite"),
    "generalist_curriculum": (["env=random", "env.geodesic.patch=0", "env.reward.a=10", "env.reward.d_obs=10", "env.curriculum.enabled=false,true", "seed=0,1,2,3,4",
                               "total_frames=300000", "eval.episodes=100", "eval.interval_frames=32768"],
                              "a curriculum on obstacle count: the env=random default without and with "
                              "env.curriculum (counts from a quarter of each range, up a quarter whenever 90 % of "
                              "512 training episodes succeed), 5 seeds, 300k frames, flown on the held-out suite"),
    "generalist_patch": (["env=random", "env.reward.a=10", "env.reward.d_obs=10", "env.geodesic.patch=0,5,7", "seed=0,1,2,3,4", "total_frames=300000",
                          "eval.episodes=100", "eval.interval_frames=32768"],
                         "the way ahead: the env=random default observing the field's slope on a 5 x 5 or 7 x 7 "
                         "patch around the UAV (15 m apart, body frame) or not, 5 seeds, 300k frames, flown on the "
                         "held-out suite"),
    "generalist_orbit": (["env=random", "env.reward.a=0", "env.reward.d_obs=10", "env.geodesic.patch=0,5", "seed=0,1,2,3,4",
                          "total_frames=300000", "eval.episodes=100", "eval.interval_frames=32768"],
                         "without eq. (14)'s a / d1, which pays every step spent near the goal: the env=random "
                         "default with env.reward.a=0, without and with the 5 x 5 patch, 5 seeds, 300k frames, "
                         "flown on the held-out suite"),
    "generalist_wide": (["env=random", "env.reward.d_obs=10", "env.n_rays=32", "algo.hidden_sizes=[128,128]", "seed=0,1,2,3,4",
                         "total_frames=300000", "eval.episodes=100", "eval.interval_frames=32768"],
                        "the shipped recipe (the 5 x 5 patch, a = 0) with 32 rays and 128x128 networks, 5 seeds, "
                        "300k frames, flown on the held-out suite"),
    "generalist_berth": (["env=random", "env.reward.d_obs=5", "env.geodesic.inflation=10,5", "seed=0,1,2,3,4",
                          "total_frames=300000", "eval.episodes=100", "eval.interval_frames=32768"],
                         "a narrower berth: the shipped recipe with eq. (11)'s near-obstacle threshold d_obs at 5 m "
                         "(not 10), and the field's 10 m slow margin or a 5 m one, 5 seeds, 300k frames, flown on "
                         "the held-out suite"),
    "generalist_near": (["env=random", "env.reward.d_obs=2.5,1", "seed=0,1,2,3,4", "total_frames=300000",
                         "eval.episodes=100", "eval.interval_frames=32768"],
                        "closer still: the shipped recipe with eq. (11)'s near-obstacle threshold d_obs at 2.5 m or 1 m, "
                        "5 seeds, 300k frames, flown on the held-out suite"),
    "generalist_berth_long": (["env=random", "env.reward.d_obs=5", "seed=0,1,2,3,4", "total_frames=600000",
                               "eval.episodes=100", "eval.interval_frames=32768"],
                              "the 5 m berth trained twice as long: the shipped recipe with d_obs 5, 5 seeds, 600k "
                              "frames, flown on the held-out suite"),
    "generalist_charge": (["env=random", "env.reward.d_obs=5", "env.reward.step_cost=-0.5,-1", "seed=0,1,2,3,4",
                           "total_frames=300000", "eval.episodes=100", "eval.interval_frames=32768"],
                          "a charge per decision on top of the 5 m berth: the shipped recipe with "
                          "reward.step_cost -0.5 or -1, 5 seeds, 300k frames, flown on the held-out suite"),
    "generalist_charge_more": (["env=random", "env.reward.d_obs=5", "env.reward.step_cost=-2,-3", "seed=0,1,2,3,4",
                                "total_frames=300000", "eval.episodes=100", "eval.interval_frames=32768"],
                               "a larger charge per decision on top of the 5 m berth: the shipped recipe with "
                               "reward.step_cost -2 or -3, 5 seeds, 300k frames, flown on the held-out suite"),
    "generalist_eval": (["env=random", "env.reward.d_obs=5", "eval.episodes=400", "seed=0,1,2,3,4",
                         "total_frames=300000", "eval.interval_frames=32768"],
                        "a harder choice of best.pt: the shipped recipe with 400 evaluation episodes (not 100) at "
                        "each evaluation, 5 seeds, 300k frames, flown on the held-out suite"),
    "generalist_shielded": (["env=random", "env.reward.d_obs=5", "shield=true", "env.reward.step_cost=-2,-4",
                             "seed=0,1,2,3,4", "total_frames=300000", "eval.episodes=100",
                             "eval.interval_frames=32768"],
                            "trained inside the shield: the shipped recipe with a charge of 2 or 4 per decision, "
                            "the training env flying the lookahead shield's yaw rate (shield=true), 5 seeds, 300k "
                            "frames, flown inside the shield on the held-out suite"),
    "generalist_shielded_berth": (["env=random", "env.reward.d_obs=5", "shield=true", "env.reward.step_cost=-2",
                                   "env.geodesic.inflation=7.5,5", "seed=0,1,2,3,4", "total_frames=300000",
                                   "eval.episodes=100", "eval.interval_frames=32768"],
                                  "a tighter field inside the shield: trained inside the shield with a charge of 2 "
                                  "per decision and the field's slow margin at 7.5 or 5 m (not 10), 5 seeds, 300k "
                                  "frames, flown inside the shield on the held-out suite"),
    "generalist_shielded_fine": (["env=random", "env.reward.d_obs=5", "shield=true", "env.reward.step_cost=-2",
                                  "env.geodesic.resolution=5", "env.geodesic.inflation=5,7.5", "seed=0,1,2,3,4",
                                  "total_frames=300000", "eval.episodes=100", "eval.interval_frames=32768"],
                                 "a finer field inside the shield: trained inside the shield with a charge of 2 per "
                                 "decision and the field marched on 5 m cells (not 10) with its slow margin at 5 or "
                                 "7.5 m, 5 seeds, 300k frames, flown inside the shield on the held-out suite"),
    "generalist_shielded_finer": (["env=random", "env.reward.d_obs=5", "shield=true", "env.reward.step_cost=-2",
                                   "env.geodesic.resolution=5", "env.geodesic.inflation=2.5,5",
                                   "env.geodesic.inflation_speed=0.25", "seed=0,1,2,3,4", "total_frames=300000",
                                   "eval.episodes=100", "eval.interval_frames=32768"],
                                  "a finer field, a lighter margin: trained inside the shield with a charge of 2 per "
                                  "decision and the field on 5 m cells with its front slowing to 0.25 (not 0.1) "
                                  "within 2.5 or 5 m of an obstacle, 5 seeds, 300k frames, flown inside the shield "
                                  "on the held-out suite"),
    "generalist_shielded_lightest": (["env=random", "env.reward.d_obs=5", "shield=true", "env.reward.step_cost=-2",
                                     "env.geodesic.resolution=5", "env.geodesic.inflation=2.5",
                                     "env.geodesic.inflation_speed=0.5,1", "seed=0,1,2,3,4", "total_frames=300000",
                                     "eval.episodes=100", "eval.interval_frames=32768"],
                                    "lighter still: the shipped recipe (inside the shield, a charge of 2 per "
                                    "decision, the field on 5 m cells, a 2.5 m margin) with the field's front at "
                                    "0.5 or 1 (no slowdown near obstacles) instead of 0.25, 5 seeds, 300k frames, "
                                    "flown inside the shield on the held-out suite"),
    "generalist_shielded_long": (["env=random", "env.reward.d_obs=5", "shield=true", "env.reward.step_cost=-2",
                                  "env.geodesic.resolution=5", "env.geodesic.inflation=2.5",
                                  "env.geodesic.inflation_speed=0.25", "seed=0,1,2", "total_frames=600000",
                                  "eval.episodes=100", "eval.interval_frames=32768"],
                                 "twice as long: the shipped recipe (inside the shield, a charge of 2 per decision, "
                                 "the field on 5 m cells, front 0.25 within 2.5 m) trained for 600k frames, 3 seeds "
                                 "(a first look, not a 5-seed comparison), flown inside the shield on the held-out "
                                 "suite"),
    "generalist_shielded_finest": (["env=random", "env.reward.d_obs=5", "shield=true", "env.reward.step_cost=-2",
                                    "env.geodesic.resolution=2.5", "env.geodesic.inflation=2.5",
                                    "env.geodesic.inflation_speed=0.25", "seed=0,1,2,3,4", "total_frames=300000",
                                    "eval.episodes=100", "eval.interval_frames=32768"],
                                   "the finest field: the shipped recipe (inside the shield, a charge of 2 per "
                                   "decision, front 0.25 within 2.5 m of an obstacle) with the field marched on "
                                   "2.5 m cells (not 5), 5 seeds, 300k frames, flown inside the shield on the "
                                   "held-out suite"),
    "paper_paths": (["env=mixed,dense", "env.observation=sensor,sensor_geodesic", "seed=0,1,2,3,4",
                     "total_frames=200000"],
                    "path optimality on the paper maps: FD-PPO per map with the paper's reward, the sensor "
                    "observation vs + the geodesic cue (default field: 5 m margin at front speed 0.25), 5 seeds, "
                    "200k frames, flown against hybrid A* from the same headings"),
    "paper_paths_shaping": (["env=mixed,dense", "env.observation=sensor_geodesic", "env.reward.shaping=geodesic",
                             "env.reward.near_obstacle=-1,0", "seed=0,1,2,3,4", "total_frames=200000"],
                            "path optimality on the paper maps, options beyond the paper's reward: FD-PPO per map "
                            "with the geodesic cue and geodesic shaping, the near-obstacle penalty kept (-1) or off "
                            "(0), 5 seeds, 200k frames, flown against hybrid A* from the same headings"),
    "paper_paths_length": (["env=mixed,dense", "env.observation=sensor_geodesic", "env.reward.shaping=geodesic",
                            "env.reward.step_cost=-0.25,-1", "seed=0,1,2,3,4", "total_frames=200000"],
                           "path optimality on the paper maps with a charge per decision (not in the paper): FD-PPO "
                           "per map with the geodesic cue, geodesic shaping and reward.step_cost -0.25 or -1, 5 seeds, "
                           "200k frames, flown against hybrid A* from the same headings"),
    "paper_paths_length_dense": (["env=dense", "env.observation=sensor_geodesic", "env.reward.shaping=geodesic",
                                  "env.reward.step_cost=-1.5,-2,-2.5", "seed=0,1,2,3,4", "total_frames=200000"],
                                 "a larger charge per decision on dense: FD-PPO with the geodesic cue, geodesic shaping "
                                 "and reward.step_cost -1.5, -2 or -2.5, 5 seeds, 200k frames, flown against hybrid A* "
                                 "from the same headings"),
    "paper_paths_shielded": (["env=mixed,dense", "env.observation=sensor_geodesic", "shield=true", "seed=0,1,2,3,4",
                              "total_frames=200000"],
                             "path optimality on the paper maps, trained inside the shield: FD-PPO per map with the "
                             "paper's reward and the geodesic cue, the training env flying the lookahead shield's "
                             "yaw rate (shield=true), 5 seeds, 200k frames, flown inside the shield against hybrid A* "
                             "from the same headings"),
    "moving": (["env=mixed_moving,dense_moving", "algo=ppo,fdppo", "seed=0,1,2,3,4"],
               "PPO and FD-PPO on the paper maps with four patrols each (sensor + the 4 nearest patrols), 5 seeds, "
               "100k frames"),
    "generalist_moving": (["env=random", "env.geodesic.patch=0", "env.reward.a=10", "env.reward.d_obs=10", "env.observation=sensor", "env.random.num_moving=[0,4]",
                           "env.observed_moving=4", "env.reward.shaping=geodesic", "env.geodesic.inflation=5",
                           "env.geodesic.inflation_speed=0.25", "seed=0,1,2", "total_frames=300000", "eval.episodes=100",
                           "eval.interval_frames=32768"],
                          "the generalist with patrols in its curriculum: FD-PPO on random maps with 0-4 patrols "
                          "(sensor + 4 nearest patrols, geodesic shaping), 3 seeds, 300k frames, flown on the "
                          "held-out, moving and paper suites"),
    "reward_scale": (["env=mixed", "algo=ppo,ppo_returns,ppo_symlog,ppo_popart,fdppo,fdppo_uniform,fdppo_normalized",
                      "env.reward.scale=0.1,1,10,100", "seed=0,1,2,3,4", "algo.minibatch_size=512"],
                     "reward scale: PPO (plain, standardised returns, symlog, PopArt) and FD-PPO (sqrt, uniform, "
                     "per-segment normalised) on mixed with every reward term x 0.1 / 1 / 10 / 100, 5 seeds, 100k frames "
                     "(128 envs, minibatch 512)"),
    "reward_bonus": (["env=mixed", "algo=ppo,ppo_returns,ppo_symlog,ppo_popart,fdppo,fdppo_uniform,fdppo_normalized",
                      "env.reward.goal_bonus=100,1000", "seed=0,1,2,3,4", "algo.minibatch_size=512"],
                     "goal bonus: the same seven learners on mixed with a goal bonus of 100 / 1000 (default 10), "
                     "5 seeds, 100k frames (128 envs, minibatch 512)"),
}
# The reward-robustness stages: reported together, one table per (scale, goal bonus) cell.
REWARD_STAGES = ("reward_scale", "reward_bonus")
REWARD_LEARNERS = ("ppo", "ppo_returns", "ppo_symlog", "ppo_popart", "fdppo", "fdppo_uniform", "fdppo_normalized")
# Stages reported per suite by report_suites (a trained generalist flown on frozen suites), not by report_stage.
SUITE_STAGES = {"generalist_moving": ("heldout", "moving", "paper")}
# Stages reported per variant by report_generalist (trained on random maps, flown on the held-out and paper suites).
GENERALIST_STAGES = ("generalist", "generalist_cue", "generalist_long", "generalist_capacity", "generalist_length",
                     "generalist_curriculum", "generalist_patch", "generalist_orbit", "generalist_wide",
                     "generalist_berth", "generalist_near",
                     "generalist_berth_long", "generalist_charge",
                     "generalist_charge_more", "generalist_eval", "generalist_shielded",
                     "generalist_shielded_berth", "generalist_shielded_fine",
                     "generalist_shielded_finer", "generalist_shielded_lightest",
                     "generalist_shielded_long", "generalist_shielded_finest")
# Stages of per-map runs each flown on its own map against hybrid A* by report_paper_paths.
PAPER_PATH_STAGES = ("paper_paths", "paper_paths_shaping", "paper_paths_length", "paper_paths_length_dense",
                     "paper_paths_shielded")
# Table 2 of the paper (one unpublished map; 200 test episodes).
PAPER_TABLE2 = {"fdppo": (29.59, 377.75, 97.5), "ppo": (18.36, 431.82, 91.9)}


def expected_runs(overrides: list[str]) -> int:
    """Runs of a sweep: the product of each override's values (commas inside [...] are one list value)."""
    def values(value: str) -> int:
        depth, count = 0, 1
        for char in value:
            depth += char == "["
            depth -= char == "]"
            count += char == "," and depth == 0
        return count
    return math.prod(values(o.split("=", 1)[1]) for o in overrides)


def sweep_dir(stage: str) -> Path:
    return ROOT / "multirun" / "study" / stage


# Hydra launchers a stage can run on: the plugin that provides each, and its overrides for ``jobs`` at a time.
LAUNCHERS: dict[str, tuple[str, list[str]]] = {
    "joblib": ("hydra_plugins.hydra_joblib_launcher", ["hydra/launcher=joblib", "hydra.launcher.n_jobs={jobs}"]),
    "submitit_local": ("hydra_plugins.hydra_submitit_launcher",
                       ["hydra/launcher=submitit_local", "hydra.sweeper.max_batch_size={jobs}",
                        "hydra.launcher.cpus_per_task=1", "hydra.launcher.timeout_min=240"]),
    "submitit_slurm": ("hydra_plugins.hydra_submitit_launcher",
                       ["hydra/launcher=submitit_slurm", "hydra.launcher.array_parallelism={jobs}",
                        "hydra.launcher.cpus_per_task=1", "hydra.launcher.timeout_min=240"]),
    "ray": ("hydra_plugins.hydra_ray_launcher",
            ["hydra/launcher=ray", "+hydra.launcher.ray.init.num_cpus={jobs}", "+hydra.launcher.ray.remote.num_cpus=1"]),
}


def launcher_overrides(launcher: str, jobs: int) -> list[str]:
    """The Hydra overrides that run a sweep on ``launcher``, ``jobs`` jobs at a time.

    Raises:
        SystemExit: the launcher's plugin is not installed (one line naming the pip command).
    """
    import importlib.util

    plugin, overrides = LAUNCHERS[launcher]
    if importlib.util.find_spec(plugin) is None:
        extra = "uav-rl" if launcher == "joblib" else "uav-rl[cluster]"
        raise SystemExit(f"error: --launcher {launcher} needs {plugin.split('.')[-1].replace('_', '-')}: "
                         f"pip install '{extra}'")
    return [o.format(jobs=jobs) for o in overrides]


def run_stage(stage: str, jobs: int, force: bool, launcher: str = "joblib") -> None:
    overrides, _ = STAGES[stage]
    folder = sweep_dir(stage)
    done = len(list(folder.rglob("summary.json"))) if folder.exists() else 0
    if done >= expected_runs(overrides) and not force:
        print(f"{stage}: all {done} runs present in {folder}, not rerun (--force to rerun)")
        return
    command = [sys.executable, "-m", "uav_rl.train", "-m", *launcher_overrides(launcher, jobs),
               "logger=csv", "progress=false", *overrides, f"hydra.sweep.dir={folder}"]
    print(" ".join(command[1:]), flush=True)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "REVISION").write_text(git_revision() + "\n")  # the code the runs were made with
    subprocess.run(command, cwd=ROOT, check=True)


def provenance(stage: str, jobs: int) -> tuple[str, str]:
    """The stage's sweep command and the revision its runs were made at (``unknown`` without REVISION)."""
    command = (f"python -m uav_rl.train -m hydra/launcher=joblib hydra.launcher.n_jobs={jobs} logger=csv "
               f"progress=false {' '.join(STAGES[stage][0])}")
    made = sweep_dir(stage) / "REVISION"
    return command, made.read_text().strip() if made.is_file() else "unknown"


def per_seed_table(runs: list) -> str:
    """One row per run from its summary.json (frames_to_target: first evaluation at >= 97.5 %)."""
    lines = ["| group | seed | final success % | frames_to_target | path length m | average reward | wall s |",
             "|---|---|---|---|---|---|---|"]
    for run in sorted(runs, key=lambda r: (r.group, r.summary.get("seed", 0))):
        s = run.summary
        path = "–" if s.get("path_length") is None else f"{s['path_length']:.1f}"
        lines.append(f"| {run.group} | {s.get('seed')} | {100 * s['success_rate']:.1f} | {s.get('frames_to_target') or '–'} | "
                     f"{path} | {s['average_reward']:.2f} | {s.get('wall_time_s', math.nan):.1f} |")
    return "\n".join(lines)


def trajectory_figures(runs: list) -> str:
    """Copy each map's seed-0 evaluation paths (trajectories.png of the run) for both algorithms into docs."""
    images = []
    for run in sorted(runs, key=lambda r: (r.summary["env"], r.summary["algo"])):
        if run.summary.get("seed") == 0 and (run.path / "trajectories.png").is_file():
            name = f"trajectories_{run.summary['algo']}_{run.summary['env']}.png"
            shutil.copyfile(run.path / "trajectories.png", DOCS / "figures" / name)
            images.append(f"![{run.summary['algo']} on {run.summary['env']}, seed 0: evaluation paths](figures/{name})")
    return "Evaluation paths of seed 0 (the first 12 of the 200 start headings; failed paths grey, ending in a cross):\n\n" + "\n".join(images)


def report_stage(stage: str, jobs: int) -> tuple[list[dict], list[Improvement]]:
    """Write the stage's section; return its group rows and its P(FD-PPO > PPO) per map (for Table 2)."""
    _, title = STAGES[stage]
    runs = find_runs([sweep_dir(stage)])
    rows = group_rows(runs)
    figure = DOCS / "figures" / f"study_{stage}.png"
    write_curves(runs, figure)
    command, revision = provenance(stage, jobs)
    body = (f"### {title}\n\nSweep: `{command}` ({len(runs)} runs, `multirun/study/{stage}`, made at revision "
            f"{revision})\n\n"
            + markdown_table(rows) + f"\n\n![{stage}: evaluation success and reward against frames]"
            f"(figures/{figure.name})")
    if stage == "defaults":
        body += "\n\n" + trajectory_figures(runs)
    if stage != "ablation":  # 54 rows there; the group table says it
        body += "\n\nPer seed:\n\n" + per_seed_table(runs)
    write_section(f"study-{stage}", body, path=RESULTS)
    print(body)
    return rows, improvements(runs, "fdppo", "ppo")


GENERALIST_EPISODES, GENERALIST_PLANNER_EPISODES = 100, 2


def compact_png(path: Path, colors: int = 64) -> None:
    """Re-save a figure with an adaptive palette (a 24-panel grid: ~400 kB -> ~100 kB in docs/)."""
    from PIL import Image

    with Image.open(path) as image:
        image.convert("RGB").quantize(colors=colors).save(path, optimize=True)


def varied(stage: str) -> list[str]:
    """The override keys a stage sweeps over, seeds aside (those whose value lists several)."""
    return [o.split("=", 1)[0] for o in STAGES[stage][0]
            if not o.startswith("seed=") and expected_runs([o]) > 1]


def shielded(stage: str) -> bool:
    """Whether the stage trains inside the lookahead shield (``shield=true``): its policies are flown inside it."""
    return "shield=true" in STAGES[stage][0]


def variant_label(run, keys: list[str]) -> str:
    """``inflation=10, shaping=geodesic``: a run's values of the swept ``keys`` (last part of each key)."""
    values = dict(o.split("=", 1) for o in run.overrides)
    return ", ".join(f"{key.split('.')[-1]}={values.get(key)}" for key in keys)


def fly_runs(runs: list, stage: str, settings: dict[str, BenchmarkConfig], jobs: int) -> dict[Path, dict]:
    """Each run's best.pt on every suite of ``settings``, ``jobs`` runs at a time, cached per run in
    ``benchmark_<stage>.json`` (the report then reruns in seconds); seed-0 runs also return their panels."""
    flown: dict[Path, dict] = {}
    pending = []
    for run in runs:
        cached = run.path / f"benchmark_{stage}.json"
        if cached.is_file():
            flown[run.path] = {"entries": json.loads(cached.read_text()), "panels": None}
        else:
            pending.append(run)
    with ProcessPoolExecutor(max_workers=max(1, jobs), mp_context=multiprocessing.get_context("fork")) as pool:
        futures = {run.path: pool.submit(benchmark_suites, resolve_checkpoint(run.path), settings) for run in pending}
        for run in pending:
            result = futures[run.path].result()
            entries = {suite: entry for suite, (entry, _) in result.items()}
            (run.path / f"benchmark_{stage}.json").write_text(json.dumps(entries))
            flown[run.path] = {"entries": entries, "panels": {suite: panels for suite, (_, panels) in result.items()}}
            print(f"flown {run.path.name}", flush=True)
    return flown


def report_generalist(stage: str, jobs: int) -> None:
    """Fly every run's best.pt of a generalist stage on the held-out and the paper suites; per variant (the
    overrides the stage sweeps, seeds aside) the means over seeds, and the best run per map."""
    _, title = STAGES[stage]
    runs = sorted(find_runs([sweep_dir(stage)]), key=lambda r: (r.group, r.summary["seed"]))
    keys = varied(stage)
    shield = shielded(stage)
    settings = {"heldout": BenchmarkConfig(episodes=GENERALIST_EPISODES, planner_episodes=GENERALIST_PLANNER_EPISODES,
                                           shield=shield),
                "paper": BenchmarkConfig(planner_episodes=0, shield=shield)}
    flown = fly_runs(runs, stage, settings, jobs)
    per_group: dict[str, list[tuple[dict, dict, Path]]] = {}
    seconds_by_group: dict[str, list[float]] = {}
    figures = []
    for run in runs:
        values = dict(o.split("=", 1) for o in run.overrides)
        label = variant_label(run, keys) or "env=random (defaults)"
        entries = flown[run.path]["entries"]
        per_group.setdefault(label, []).append((entries["heldout"], entries["paper"], resolve_checkpoint(run.path)))
        seconds_by_group.setdefault(label, []).append(run.summary["wall_time_s"])
        if run.summary["seed"] == 0:
            name = "_".join([stage, *(f"{key.split('.')[-1]}-{values.get(key)}" for key in keys)])
            name = name.replace("[", "").replace("]", "").replace(",", "x") + ".png"  # [64,64] -> 64x64
            panels = flown[run.path]["panels"]
            if panels is not None:
                plot_suite(panels["heldout"], path=DOCS / "figures" / name)
                compact_png(DOCS / "figures" / name)
            if (DOCS / "figures" / name).is_file():
                figures.append((label, name))
    lines = ["| FD-PPO on random maps | seeds | held-out success % (mean over maps; min-max over seeds) | maps ≥ 97.5 % | "
             "path / lower bound | path / hybrid A* | SPL | paper maps success % | training s |",
             "|---|---|---|---|---|---|---|---|---|"]
    best = None
    for group, items in sorted(per_group.items()):
        def stat(key: str, which: str = "heldout", items: list = items) -> str:
            values = [(h if which == "heldout" else p)["mean"][key] for h, p, _ in items]
            values = [v for v in values if v is not None]
            if not values:
                return "–"
            scale = 100 if key == "success_rate" else 1
            digits = 1 if scale == 100 else 3
            return (f"{scale * statistics.mean(values):.{digits}f} ({scale * min(values):.{digits}f}-"
                    f"{scale * max(values):.{digits}f})")
        seconds = seconds_by_group[group]
        at_target = "/".join(str(h["mean"]["maps_at_97_5"]) for h, _, _ in items)
        lines.append(f"| {group} | {len(items)} | {stat('success_rate')} | {at_target} of {items[0][0]['mean']['maps']} "
                     f"| {stat('path_ratio_lower_bound')} | {stat('path_ratio_planner')} | {stat('spl')} | "
                     f"{stat('success_rate', 'paper')} | {statistics.mean(seconds):.0f} |")
        for heldout, paper, source in items:
            key = (heldout["mean"]["success_rate"], heldout["mean"]["spl"] or 0.0)
            if best is None or key > best[0]:
                best = (key, source, group, heldout, paper)
    command, revision = provenance(stage, jobs)
    body = (f"### {title}\n\nSweep: `{command}` ({len(runs)} runs, `multirun/study/{stage}`, made at revision "
            f"{revision}); each run's `checkpoints/best.pt` flown with `python -m uav_rl.benchmark "
            f"checkpoint=RUN suite=heldout episodes={GENERALIST_EPISODES} "
            f"planner_episodes={GENERALIST_PLANNER_EPISODES}{' shield=true' if shield else ''}` and `suite=paper` (100 episodes per map, headings "
            "from seed 0 + 20 000, never the training or training-evaluation ones).\n\n" + "\n".join(lines))
    if best is not None:
        _, source, group, heldout, paper = best
        body += (f"\n\nBest single run: {group}, `{source.relative_to(ROOT) if source.is_relative_to(ROOT) else source}`: "
                 f"held-out {100 * heldout['mean']['success_rate']:.1f} % "
                 f"({heldout['mean']['maps_at_97_5']}/{heldout['mean']['maps']} maps ≥ 97.5 %), paper maps "
                 f"{100 * paper['mean']['success_rate']:.1f} %. Per map:\n\n"
                 + markdown_report({"checkpoints": [heldout]}) + "\n\n" + markdown_report({"checkpoints": [paper]}))
    if figures:
        body += "\n\n" + "\n".join(f"![{label}: seed-0 paths on the held-out suite](figures/{name})"
                                     for label, name in figures)
    write_section(f"study-{stage}", body, path=RESULTS)
    print(body)


PAPER_PATH_PLANNER_EPISODES = 8


def report_paper_paths(stage: str, jobs: int) -> None:
    """Fly each per-map run's best.pt on its own map; per (map, variant) the means over seeds of success, path,
    path / lower bound and path / hybrid A* from the same headings (the issue's target: <= 1.05)."""
    _, title = STAGES[stage]
    runs = sorted(find_runs([sweep_dir(stage)]), key=lambda r: (r.group, r.summary["seed"]))
    keys = [key for key in varied(stage) if key != "env"]
    shield = shielded(stage)
    settings = {"paper": BenchmarkConfig(planner_episodes=PAPER_PATH_PLANNER_EPISODES, shield=shield)}
    flown = fly_runs(runs, stage, settings, jobs)
    cells: dict[tuple[str, str], list[dict]] = {}
    for run in runs:
        label = variant_label(run, keys)
        own = next(row for row in flown[run.path]["entries"]["paper"]["maps"] if row["map"] == run.summary["env"])
        cells.setdefault((run.summary["env"], label), []).append(own)
    lines = ["| map | variant | seeds | success % | path m | path / lower bound | path / hybrid A* (min-max over seeds) |",
             "|---|---|---|---|---|---|---|"]
    for (name, label), rows in sorted(cells.items()):
        def mean(key: str, rows: list = rows) -> float | None:
            values = [row[key] for row in rows if row.get(key) is not None]
            return statistics.mean(values) if values else None
        ratios = [row["path_ratio_planner"] for row in rows if row.get("path_ratio_planner") is not None]
        spread = f" ({min(ratios):.3f}-{max(ratios):.3f})" if ratios else ""
        path, bound, planner = mean("path_length"), mean("path_ratio_lower_bound"), mean("path_ratio_planner")
        lines.append(f"| {name} | {label} | {len(rows)} | {100 * mean('success_rate'):.1f} | "
                     f"{'–' if path is None else f'{path:.1f}'} | {'–' if bound is None else f'{bound:.3f}'} | "
                     f"{'–' if planner is None else f'{planner:.3f}'}{spread} |")
    command, revision = provenance(stage, jobs)
    body = (f"### {title}\n\nSweep: `{command}` ({len(runs)} runs, `multirun/study/{stage}`, made at revision "
            f"{revision}); each run's `checkpoints/best.pt` flown on its own map with `python -m uav_rl.benchmark "
            f"checkpoint=RUN suite=paper episodes=100 planner_episodes={PAPER_PATH_PLANNER_EPISODES}"
            f"{' shield=true' if shield else ''}` (headings from "
            "seed 0 + 20 000; path / hybrid A* over the first successful episodes, each against the search from its "
            "heading).\n\n" + "\n".join(lines))
    write_section(f"study-{stage}", body, path=RESULTS)
    print(body)


def report_suites(stage: str, jobs: int) -> None:
    """Fly every run's best.pt of ``stage`` on each of its suites; per suite the mean over maps, per run."""
    _, title = STAGES[stage]
    suites = SUITE_STAGES[stage]
    runs = sorted(find_runs([sweep_dir(stage)]), key=lambda r: r.summary["seed"])
    settings = BenchmarkConfig(episodes=GENERALIST_EPISODES, planner_episodes=GENERALIST_PLANNER_EPISODES)
    flights = fly_runs(runs, stage, dict.fromkeys(suites, settings), jobs)
    header = "| run | " + " | ".join(f"{suite}: success % · maps ≥ 97.5 % · path/A* · SPL · moving hit %"
                                      for suite in suites) + " | training s |"
    lines = [header, "|---" * (len(suites) + 2) + "|"]
    entries = []
    for run in runs:
        flown, panels = flights[run.path]["entries"], flights[run.path]["panels"]
        if panels is not None and run.summary["seed"] == 0:
            for suite in suites:
                figure = DOCS / "figures" / f"{stage}_{suite}.png"
                plot_suite(panels[suite], path=figure)
                compact_png(figure)
        entries.append((run, flown))

        def cell(mean: dict) -> str:
            ratio = "–" if mean.get("path_ratio_planner") is None else f"{mean['path_ratio_planner']:.3f}"
            spl_value = "–" if mean.get("spl") is None else f"{mean['spl']:.3f}"
            return (f"{100 * mean['success_rate']:.1f} · {mean['maps_at_97_5']}/{mean['maps']} · {ratio} · {spl_value} · "
                    f"{100 * (mean.get('moving_collision_rate') or 0.0):.1f}")
        lines.append(f"| seed {run.summary['seed']} | " + " | ".join(cell(flown[suite]["mean"]) for suite in suites)
                     + f" | {run.summary['wall_time_s']:.0f} |")
    command, revision = provenance(stage, jobs)
    body = (f"### {title}\n\nSweep: `{command}` ({len(runs)} runs, `multirun/study/{stage}`, made at revision "
            f"{revision}); each run's `checkpoints/best.pt` flown with `python -m uav_rl.benchmark checkpoint=RUN "
            f"suite=SUITE episodes={GENERALIST_EPISODES} planner_episodes={GENERALIST_PLANNER_EPISODES}` (headings "
            "from seed 0 + 20 000; on the moving suite hybrid A* is the space-time oracle).\n\n" + "\n".join(lines))
    if entries:
        best_run, best = max(entries, key=lambda item: item[1][suites[0]]["mean"]["success_rate"])
        body += (f"\n\nPer map, seed {best_run.summary['seed']} (best on {suites[0]}):\n\n"
                 + "\n\n".join(markdown_report({"checkpoints": [best[suite]]}) for suite in suites))
        figures = sorted((DOCS / "figures").glob(f"{stage}_*.png"))
        body += "\n\n" + "\n".join(f"![{f.stem}: seed-0 paths](figures/{f.name})" for f in figures)
    write_section(f"study-{stage}", body, path=RESULTS)
    print(body)


def run_means(run, keys: tuple[str, ...]) -> dict[str, float | None]:
    """The mean over a run's logged batches of each ``group/name`` key (its csv logger's scalars)."""
    out: dict[str, float | None] = {}
    for key in keys:
        values = [float(line.split(",")[1]) for csv in run.path.glob(f"logs/*/scalars/{key}.csv")
                  for line in csv.read_text().splitlines() if line.strip()]
        out[key] = statistics.mean(values) if values else None
    return out


def reward_cell(run) -> tuple[float, float, str]:
    """(reward scale, goal bonus, learner preset) of a reward-stage run, from its overrides (defaults 1, 10, ppo)."""
    given = dict(o.split("=", 1) for o in run.overrides)
    return (float(given.get("env.reward.scale", 1)), float(given.get("env.reward.goal_bonus", 10)),
            given.get("algo", "fdppo"))


DEFAULT_BONUS = 10.0  # RewardConfig.goal_bonus
DIAGNOSTICS = ("fd/saturation", "fd/segment_0_full", "fd/segment_5_full", "train/advantage_std",
               "train/critic_target_std", "reward/abs_max", "train/explained_variance")


def report_reward(jobs: int) -> None:
    """One table per (reward scale, goal bonus) cell: every learner with CIs, P(learner > PPO), the best FD-PPO."""
    from uav_rl.compare import probability_of_improvement

    runs = [r for stage in REWARD_STAGES if sweep_dir(stage).exists() for r in find_runs([sweep_dir(stage)])]
    if not runs:
        return
    cells: dict[tuple[float, float], dict[str, list]] = {}
    for run in runs:
        scale, bonus, learner = reward_cell(run)
        cells.setdefault((scale, bonus), {}).setdefault(learner, []).append(run)
    sections, curves = [], {}
    for (scale, bonus), learners in sorted(cells.items()):
        cell_runs = [r for members in learners.values() for r in members]
        rows = {row["group"]: row for row in group_rows(cell_runs)}
        lines = ["| learner | seeds | success % [95 % CI] | reached 97.5 % | frames to 97.5 % (median) | "
                 "path m [95 % CI] | P(learner > ppo) [95 % CI] | FD saturated % | segment 0 / 5 full % | "
                 "advantage std | critic target std | explained variance |", "|---" * 12 + "|"]
        ranked = []
        for learner in REWARD_LEARNERS:
            members = learners.get(learner)
            if not members:
                continue
            row = rows[members[0].group]
            ci, pci = row["success_ci"], row["path_length_ci"]
            path = "–" if row["path_length"] is None else f"{row['path_length']:.1f} [{pci[0]:.1f}, {pci[1]:.1f}]"
            if learner != "ppo" and "ppo" in learners:
                pair = probability_of_improvement(cell_runs, members[0].group, learners["ppo"][0].group)
                improvement = f"{pair.probability:.2f} [{pair.ci[0]:.2f}, {pair.ci[1]:.2f}]"
            else:
                improvement = "–"
            d = {k: [v for v in (run_means(r, DIAGNOSTICS)[k] for r in members) if v is not None] for k in DIAGNOSTICS}

            def mean(key: str, scale_by: float = 1.0, digits: int = 2, d: dict = d) -> str:
                return f"{scale_by * statistics.mean(d[key]):.{digits}f}" if d[key] else "–"
            full = (f"{mean('fd/segment_0_full', 100, 1)} / {mean('fd/segment_5_full', 100, 1)}"
                    if d["fd/segment_0_full"] else "–")
            lines.append(f"| {learner} | {len(members)} | {row['success_mean']:.1f} [{ci[0]:.1f}, {ci[1]:.1f}] | "
                         f"{row['reached_target']} | {_frames(row['frames_to_target_median'])} | {path} | {improvement} | "
                         f"{mean('fd/saturation', 100, 1)} | {full} | {mean('train/advantage_std')} | "
                         f"{mean('train/critic_target_std')} | {mean('train/explained_variance')} |")
            ranked.append((learner, row))
            if bonus == DEFAULT_BONUS:  # the scale axis at the default bonus, the bonus axis at scale 1
                curves.setdefault(("reward scale", learner), []).append((scale, row))
            if scale == 1:
                curves.setdefault(("goal bonus (reward scale 1)", learner), []).append((bonus, row))
        fd_rows = [(name, row) for name, row in ranked if name.startswith("fdppo")]
        best = ""
        if fd_rows:
            name, row = max(fd_rows, key=lambda item: (item[1]["success_mean"], -(item[1]["path_length"] or math.inf)))
            best = f"Best FD-PPO here: **{name}** ({row['success_mean']:.1f} %)."
        sections.append(f"#### reward scale {scale:g}, goal bonus {bonus:g}\n\n" + "\n".join(lines) + "\n\n" + best)
    figure = DOCS / "figures" / "study_reward_scale.png"  # both axes: scale at bonus 10, bonus at scale 1
    plot_reward_curves(curves, figure)
    commands = "; ".join(f"`{provenance(stage, jobs)[0]}` (revision {provenance(stage, jobs)[1]})"
                         for stage in REWARD_STAGES if sweep_dir(stage).exists())
    body = ("### Reward scale and goal bonus: FD-PPO against the baselines that target the same problem\n\n"
            f"Sweeps: {commands}; {len(runs)} runs. Success: the final evaluation (200 episodes); CIs: 95 % "
            "stratified bootstrap over seeds (rliable); P(learner > ppo): rliable's probability of improvement of "
            "the final success over plain PPO in the same cell. Diagnostics are means over each run's logged "
            "batches: FD saturated % is the fraction of rewards beyond the decomposition's capacity "
            "(k^M - 1)/(k - 1) = 63, segment j full % the fraction that fill segment j, advantage std the raw GAE "
            "advantage's std before PPO standardises it per minibatch, critic target std the std of what the "
            "critic regresses (after the learner's transform).\n\n"
            f"![success against reward scale](figures/{figure.name})\n\n" + "\n\n".join(sections))
    write_section("study-reward-scale", body, path=RESULTS)
    print(body)


def _frames(value: float | None) -> str:
    return "–" if value is None else f"{value:,.0f}"


def plot_reward_curves(curves: dict[tuple[str, str], list[tuple[float, dict]]], path: Path) -> None:
    """Final success per learner (mean and 95 % CI) against reward scale and against goal bonus, a panel each."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    axes = sorted({axis for axis, _ in curves}, reverse=True)  # "reward scale" first
    figure = Figure(figsize=(5.6 * len(axes), 3.8))
    FigureCanvasAgg(figure)
    for i, axis in enumerate(axes):
        ax = figure.add_subplot(1, len(axes), i + 1)
        for j, learner in enumerate(REWARD_LEARNERS):
            points = sorted(curves.get((axis, learner), []), key=lambda item: item[0])
            if not points:
                continue
            x = [p[0] for p in points]
            y = [p[1]["success_mean"] for p in points]
            low = [p[1]["success_ci"][0] for p in points]
            high = [p[1]["success_ci"][1] for p in points]
            style = "-" if learner.startswith("fdppo") else "--"
            ax.plot(x, y, style, marker="o", color=f"C{j}", label=learner)
            ax.fill_between(x, low, high, color=f"C{j}", alpha=0.12)
        ax.set_xscale("log")
        ax.set_xlabel(axis)
        ax.set_ylabel("final success %")
        ax.set_ylim(-2, 102)
        ax.set_title(f"success against {axis.split(' (')[0]} (mixed, 5 seeds)")
        ax.grid(alpha=0.3)
    figure.axes[-1].legend(fontsize=7, loc="lower left")
    figure.tight_layout()
    figure.savefig(path, dpi=110)


def references(headings: int = 8) -> dict[str, tuple[float | None, int, float]]:
    """Per map: mean hybrid-A* path over evenly spaced start headings (None if none found), how many were
    found, and the visibility lower bound."""
    out = {}
    for name in MAPS:
        spec = BUILTIN_MAPS[name]
        lengths = [plan(spec, initial_heading=2 * math.pi * i / headings).path_length for i in range(headings)]
        found = [x for x in lengths if x is not None]
        out[name] = (statistics.mean(found) if found else None, len(found), visibility_lower_bound(spec).length)
    return out


def improvement_lines(improvements_by_stage: dict[str, list[Improvement]]) -> list[str]:
    """The P(FD-PPO > PPO) per map table: the chance that an FD-PPO run's success beats a PPO run's."""
    lines = ["| map | sweep | FD-PPO group | PPO group | runs FD-PPO / PPO | P(FD-PPO > PPO) [95 % CI] |",
             "|---|---|---|---|---|---|"]
    for name in MAPS:
        for stage, items in improvements_by_stage.items():
            for item in (i for i in items if i.map == name):
                lines.append(f"| {name} | {'paper preset' if stage == 'paper' else stage} | {item.x_group} | "
                             f"{item.y_group} | {item.x_runs} / {item.y_runs} | {item.probability:.2f} "
                             f"[{item.ci[0]:.2f}, {item.ci[1]:.2f}] |")
    return lines


def table2(rows_by_stage: dict[str, list[dict]], improvements_by_stage: dict[str, list[Improvement]]) -> None:
    refs = references()
    lines = ["| map | method | seeds | average reward | path length m | success % |", "|---|---|---|---|---|---|"]
    lines += [f"| paper's map | paper: {algo.upper().replace('DPPO', 'D-PPO')} | 1 | {r:.2f} | {p:.2f} | {s:.1f} |"
              for algo, (r, p, s) in PAPER_TABLE2.items()]
    for name in MAPS:
        for stage, rows in rows_by_stage.items():
            for row in rows:
                if f" on {name}" not in row["group"] or stage == "ablation":
                    continue
                label = f"{'paper preset' if stage == 'paper' else 'defaults'}: {row['group'].split(' on ')[0]}"
                ci, pci, rci = row["success_ci"], row["path_length_ci"], row["reward_ci"]
                path = f"{row['path_length']:.1f} [{pci[0]:.1f}, {pci[1]:.1f}]" if row["path_length"] else "–"
                lines.append(f"| {name} | {label} | {len(row['seeds'])} | {row['average_reward']:.2f} "
                             f"[{rci[0]:.2f}, {rci[1]:.2f}] | {path} | {row['success_mean']:.1f} "
                             f"[{ci[0]:.1f}, {ci[1]:.1f}] |")
        planned, found, bound = refs[name]
        length = "–" if planned is None else f"{planned:.1f}"
        lines.append(f"| {name} | hybrid A* (mean over the {found} of 8 start headings it solved) | – | – | {length} "
                     "| – |")
        lines.append(f"| {name} | lower bound (visibility graph, no turn limit) | – | – | {bound:.1f} | – |")
    body = ("### Table 2 side by side (ours: mean [95 % stratified-bootstrap CI] over seeds, 200 evaluation "
            "episodes per run)\n\n" + "\n".join(lines))
    pairs = {stage: items for stage, items in improvements_by_stage.items() if items and stage != "ablation"}
    if pairs:
        body += ("\n\nP(FD-PPO > PPO) per map: the probability that an FD-PPO run's success rate beats a PPO "
                 "run's (ties count 1/2; rliable, stratified-bootstrap 95 % CI over runs):\n\n"
                 + "\n".join(improvement_lines(pairs)))
    write_section("study-table2", body, path=RESULTS)
    print(body)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stages", nargs="+", default=["defaults", "paper", "ablation"], choices=list(STAGES),
                        help="default: the reproduction stages; generalist (~40 min), moving (~15 min, one job), "
                             "generalist_moving (~11 min, one job, flying three suites included), reward_scale "
                             "(140 runs) and reward_bonus (70 runs) are their own")
    parser.add_argument("--jobs", type=int, default=2, help="training jobs at a time")
    parser.add_argument("--launcher", default="joblib", choices=list(LAUNCHERS),
                        help="Hydra launcher of the sweeps: joblib (this machine), submitit_local / submitit_slurm "
                             "or ray (pip install 'uav-rl[cluster]'; ray: a local Ray instance, or the cluster of "
                             "RAY_ADDRESS)")
    parser.add_argument("--force", action="store_true", help="rerun stages whose runs are already there")
    parser.add_argument("--report-only", action="store_true", help="only rebuild the tables from existing runs")
    args = parser.parse_args()
    torch.set_num_threads(1)  # as every training job (num_threads=1): the machine line reports it so
    rows, pairs = {}, {}
    for stage in args.stages:
        if not args.report_only:
            run_stage(stage, args.jobs, args.force, args.launcher)
        if not sweep_dir(stage).exists():
            continue
        if stage in REWARD_STAGES:
            continue  # reported together below
        if stage in GENERALIST_STAGES:
            report_generalist(stage, args.jobs)
        elif stage in PAPER_PATH_STAGES:
            report_paper_paths(stage, args.jobs)
        elif stage in SUITE_STAGES:
            report_suites(stage, args.jobs)
        elif stage == "moving":
            report_stage(stage, args.jobs)  # beside the static results, not in the paper's Table 2
        else:
            rows[stage], pairs[stage] = report_stage(stage, args.jobs)
    if any(stage in REWARD_STAGES for stage in args.stages):
        report_reward(args.jobs)
    if rows:  # the Table-2 section needs at least one of the reproduction stages
        table2(rows, pairs)


if __name__ == "__main__":
    main()
