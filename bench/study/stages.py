"""The study's stages as data: ``stages.yaml`` loaded into :class:`Stage` records, and where a study keeps its runs.

A stage is one Hydra multirun of ``python -m uav_rl.train -m OVERRIDES`` and one generated section
(``study-<stage>``). Its ``report`` says how the section is made: ``table`` (the group table of
``uav_rl.compare``, for the reproduction stages), ``generalist`` (every run's best.pt flown on the held-out and
the paper suites), ``paper_paths`` (per-map runs flown on their own map against hybrid A*), ``suites`` (flown on
each of ``suites``) or ``reward`` (the reward-robustness stages, reported together).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Literal

import yaml

from bench.common import DOCS, ROOT, STUDIES, shown_path, write_section

STAGES_FILE = Path(__file__).with_name("stages.yaml")
REPORTS = ("table", "generalist", "paper_paths", "suites", "reward")
Report = Literal["table", "generalist", "paper_paths", "suites", "reward"]


@dataclass(frozen=True)
class Stage:
    """One stage of the study, as ``stages.yaml`` writes it.

    Attributes:
        name: the stage's key: its sweep folder ``multirun/study/<name>`` and its section ``study-<name>``.
        title: the section's heading.
        overrides: the sweep's Hydra overrides (``key=a,b`` sweeps over a and b).
        report: how its section is made (see the module docstring).
        suites: ``report: suites`` only: the suites every run is flown on.
        table2: a reproduction stage whose rows go into the Table-2 section, under this label.
        trajectories: the section shows each map's seed-0 evaluation paths.
        per_seed: the section ends with one row per run.
    """

    name: str
    title: str
    overrides: tuple[str, ...]
    report: Report = "table"
    suites: tuple[str, ...] = ()
    table2: str | None = None
    trajectories: bool = False
    per_seed: bool = True

    def __post_init__(self) -> None:
        if self.report not in REPORTS:
            raise ValueError(f"stage {self.name}: report={self.report!r}, expected one of {', '.join(REPORTS)}")
        if (self.report == "suites") != bool(self.suites):
            raise ValueError(f"stage {self.name}: suites go with report: suites, and only with it")
        bad = [o for o in self.overrides if "=" not in o]
        if bad:
            raise ValueError(f"stage {self.name}: overrides {bad} are not key=value")

    @property
    def runs(self) -> int:
        """How many runs the sweep makes."""
        return expected_runs(self.overrides)

    def varied(self) -> list[str]:
        """The override keys the stage sweeps over, seeds aside (those whose value lists several)."""
        return [o.split("=", 1)[0] for o in self.overrides if not o.startswith("seed=") and expected_runs([o]) > 1]

    @property
    def shielded(self) -> bool:
        """Whether the stage trains inside the lookahead shield (``shield=true``): its policies fly inside it."""
        return "shield=true" in self.overrides


def expected_runs(overrides: tuple[str, ...] | list[str]) -> int:
    """Runs of a sweep: the product of each override's values (commas inside [...] are one list value)."""
    def values(value: str) -> int:
        depth, count = 0, 1
        for char in value:
            depth += char == "["
            depth -= char == "]"
            count += char == "," and depth == 0
        return count
    return math.prod(values(o.split("=", 1)[1]) for o in overrides)


def load_stages(path: Path = STAGES_FILE) -> dict[str, Stage]:
    """Every stage of ``path``, in the file's order.

    Raises:
        ValueError: a stage has a field :class:`Stage` does not know, or misses ``title`` or ``overrides``.
    """
    raw = yaml.safe_load(path.read_text())
    known = {f.name for f in fields(Stage)} - {"name"}
    stages = {}
    for name, entry in raw.items():
        unknown = set(entry) - known
        if unknown or not {"title", "overrides"} <= set(entry):
            raise ValueError(f"{path.name}: stage {name}: unknown fields {sorted(unknown)} or no title/overrides")
        tuples = {key: tuple(entry[key]) for key in ("overrides", "suites") if key in entry}
        stages[name] = Stage(name=name, **{**entry, **tuples})
    return stages


STAGES = load_stages()


@dataclass(frozen=True)
class Study:
    """Which stages a study runs, where their sweeps and sections live, how many jobs ran at a time.

    Attributes:
        stages: the stages by name.
        sweeps: the folder of the stages' sweep folders.
        docs: the docs folder searched for each section (figures go to its ``figures/``).
        page: where a section found on no page goes, relative to ``docs``.
        jobs: training (and flying) jobs at a time.
    """

    stages: Mapping[str, Stage] = field(default_factory=lambda: STAGES)
    sweeps: Path = ROOT / "multirun" / "study"
    docs: Path = DOCS
    page: Path = STUDIES.relative_to(DOCS) / "study.md"
    jobs: int = 2

    @property
    def figures(self) -> Path:
        return self.docs / "figures"

    def sweep_dir(self, stage: str) -> Path:
        return self.sweeps / stage

    def shown(self, path: Path) -> str:
        """A path as the docs name it: inside the repository relative to it, inside ``sweeps`` elsewhere as
        ``<sweeps' name>/<stage>/...``, else as :func:`bench.common.shown_path` shows it."""
        if path.is_absolute() and not path.is_relative_to(ROOT) and path.is_relative_to(self.sweeps):
            return (Path(self.sweeps.name) / path.relative_to(self.sweeps)).as_posix()
        return shown_path(path)

    def provenance(self, stage: str) -> tuple[str, str]:
        """The stage's sweep command and the revision its runs were made at (``unknown`` without REVISION)."""
        command = (f"python -m uav_rl.train -m hydra/launcher=joblib hydra.launcher.n_jobs={self.jobs} logger=csv "
                   f"progress=false {' '.join(self.stages[stage].overrides)}")
        made = self.sweep_dir(stage) / "REVISION"
        return command, made.read_text().strip() if made.is_file() else "unknown"

    def write(self, name: str, body: str) -> None:
        """Write section ``name`` where it lives under ``docs`` (new: on ``page``), and print it."""
        write_section(name, body, path=self.docs / self.page, docs=self.docs)
        print(body)
