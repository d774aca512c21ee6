"""The whole reproduction study of the results pages in one command: sweeps, tables, figures, Table 2.

    python -m bench.study [--stages defaults paper ablation] [--jobs 2] [--force] [--report-only]
                          [--launcher joblib|submitit_local|submitit_slurm|ray]

Each stage of ``bench/study/stages.yaml`` is one Hydra multirun into ``multirun/study/<stage>`` (a stage whose
runs are all there is not rerun unless ``--force``), then ``uav_rl.compare`` turns it into a table with 95 %
stratified-bootstrap CIs (rliable) and a learning-curve figure (docs/figures/study_<stage>.png), written into
its section ``study-<stage>`` on whichever docs page holds it (a new one on docs/studies/study.md). The Table-2
section puts the paper's numbers beside ours per map, with the hybrid-A* reference path, the visibility-graph
lower bound and the probability of improvement P(FD-PPO > PPO) per map. The stages took 13 (defaults), 75
(paper, sharing the machine with other work) and 12 (ablation) minutes here with two jobs on 2 CPU cores.
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys

import torch

from bench.common import ONE_PROCESS, ROOT, git_revision
from bench.study.flown import report_generalist, report_paper_paths, report_suites
from bench.study.reward import report_reward
from bench.study.stages import STAGES, Study
from bench.study.tables import report_stage, table2
from uav_rl.compare import Improvement

DEFAULT_STAGES = ("defaults", "paper", "ablation")
"""The reproduction stages: what ``--stages`` runs when not given."""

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
    plugin, overrides = LAUNCHERS[launcher]
    if importlib.util.find_spec(plugin) is None:
        extra = "uav-rl" if launcher == "joblib" else "uav-rl[cluster]"
        raise SystemExit(f"error: --launcher {launcher} needs {plugin.split('.')[-1].replace('_', '-')}: "
                         f"pip install '{extra}'")
    return [o.format(jobs=jobs) for o in overrides]


def run_stage(study: Study, stage: str, *, force: bool = False, launcher: str = "joblib") -> None:
    """Sweep ``stage`` into its folder, ``study.jobs`` at a time, unless every run of it is there (or ``force``)."""
    spec = study.stages[stage]
    folder = study.sweep_dir(stage)
    done = len(list(folder.rglob("summary.json"))) if folder.exists() else 0
    if done >= spec.runs and not force:
        print(f"{stage}: all {done} runs present in {folder}, not rerun (--force to rerun)")
        return
    # Each job in one process (ONE_PROCESS): the sweep's parallel jobs fill the cores already, and the study's
    # numbers stay those of today's loop (eval.background=null would fly evaluations on a spare core).
    command = [sys.executable, "-m", "uav_rl.train", "-m", *launcher_overrides(launcher, study.jobs),
               "logger=csv", "progress=false", *ONE_PROCESS, *spec.overrides, f"hydra.sweep.dir={folder}"]
    print(" ".join(command[1:]), flush=True)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "REVISION").write_text(git_revision() + "\n")  # the code the runs were made with
    subprocess.run(command, cwd=ROOT, check=True)


def report_one(study: Study, stage: str, rows: dict[str, list[dict]], pairs: dict[str, list[Improvement]]) -> None:
    """Write the section of ``stage`` if its sweep exists; a ``table2`` stage adds its rows and P(FD-PPO > PPO)
    to ``rows`` and ``pairs`` (for Table 2). The reward stages are reported together, by :func:`report_reward`."""
    spec = study.stages[stage]
    if not study.sweep_dir(stage).exists():
        return
    if spec.report == "generalist":
        report_generalist(study, stage)
    elif spec.report == "paper_paths":
        report_paper_paths(study, stage)
    elif spec.report == "suites":
        report_suites(study, stage)
    elif spec.report == "table":
        table_rows, improvements = report_stage(study, stage)
        if spec.table2 is not None:  # the moving and ablation stages stay out of the paper's Table 2
            rows[stage], pairs[stage] = table_rows, improvements


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.study", description=__doc__.splitlines()[0])
    parser.add_argument("--stages", nargs="+", default=list(DEFAULT_STAGES), choices=list(STAGES),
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
    study = Study(jobs=args.jobs)
    rows: dict[str, list[dict]] = {}
    pairs: dict[str, list[Improvement]] = {}
    for stage in args.stages:  # each stage reported as soon as it ran: a later stage's failure loses nothing
        if not args.report_only:
            run_stage(study, stage, force=args.force, launcher=args.launcher)
        report_one(study, stage, rows, pairs)
    if any(study.stages[stage].report == "reward" for stage in args.stages):
        report_reward(study)
    if rows:  # the Table-2 section needs at least one of the stages that feed it
        table2(study, rows, pairs)


if __name__ == "__main__":
    main()
