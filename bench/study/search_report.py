"""The Optuna search's trials and best parameters as a generated section (search-<study>).

    python -m uav_rl.train -m hydra/sweeper=fdppo_search hydra.sweeper.n_trials=8 logger=csv progress=false \\
        hydra.sweeper.storage=sqlite:///multirun/study/fdppo_search.db hydra.sweep.dir=multirun/study/fdppo_search
    python -m bench.study.search_report [--storage sqlite:///multirun/study/fdppo_search.db] [--study fdppo_search]

Reads every trial of the study from its storage (value = uav_rl.run_state.objective: final success, minus at most
0.01 for frames to 97.5 %), sorted best first.
"""

from __future__ import annotations

import argparse

from bench.common import STUDIES, write_section

PAGE = STUDIES / "search.md"
"""Where this module's section goes when no docs page holds it yet."""


def main() -> None:
    import optuna  # the search extra (pip install 'uav-rl[search]'): needed only when this runs

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--storage", default="sqlite:///multirun/study/fdppo_search.db")
    parser.add_argument("--study", default="fdppo_search")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    study = optuna.load_study(study_name=args.study, storage=args.storage)
    trials = sorted((t for t in study.trials if t.value is not None), key=lambda t: -t.value)
    names = list(trials[0].params) if trials else []
    lines = ["| trial | objective | " + " | ".join(names) + " |", "|---" * (len(names) + 2) + "|"]
    for t in trials:
        cells = [f"{t.params[n]:.4g}" if isinstance(t.params[n], float) else str(t.params[n]) for n in names]
        lines.append(f"| {t.number} | {t.value:.4f} | " + " | ".join(cells) + " |")
    failed = len(study.trials) - len(trials)
    body = (f"### Optuna search `{args.study}` ({len(trials)} complete trials, {failed} failed; TPE, seed 0; "
            "env mixed, 100k frames, seed 0 per trial)\n\n" + "\n".join(lines) + "\n\nOne training seed per trial: "
            "rankings within a few % of success are within seed noise (PPO's final success on mixed spans 98.5-100 % "
            "over 5 seeds of one configuration, study-reward-scale); a search is where a 5-seed comparison starts, "
            "not a result.")
    print(body)
    if not args.no_write:
        write_section(f"search-{args.study}", body, path=PAGE)


if __name__ == "__main__":
    main()
