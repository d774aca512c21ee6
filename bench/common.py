"""What every bench and study module shares: the machine line, the generated docs sections, the bench config."""

from __future__ import annotations

import datetime as _dt
import os
import platform
import re
import subprocess
import sys
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

from uav_rl.cli import to_dataclass
from uav_rl.config import CONF_DIR, TrainConfig, register_configs

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PERFORMANCE = DOCS / "PERFORMANCE.md"
"""Where a perf section found on no page goes."""
STUDIES = DOCS / "studies"
"""The study pages: where a study section found on no page goes (each study module names its page)."""


def machine() -> str:
    """CPU model, core count, memory, torch version and thread count, in one line."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    memory = ""
    try:
        kb = int(re.search(r"MemTotal:\s+(\d+)", Path("/proc/meminfo").read_text()).group(1))  # type: ignore[union-attr]
        memory = f", {kb / 2**20:.0f} GiB"
    except (OSError, AttributeError):
        pass
    gpu = f", GPU {torch.cuda.get_device_name()}" if torch.cuda.is_available() else ""
    # What else ran: numbers taken beside other work (a load near the core count or above) are contended.
    load = f"; 1-min load average {os.getloadavg()[0]:.1f} when written (its own processes included)" if hasattr(os, "getloadavg") else ""
    return (f"{cpu}, {os.cpu_count()} cores{memory}{gpu}; Python {platform.python_version()}, "
            f"torch {torch.__version__}, {torch.get_num_threads()} torch thread(s){load}")


def shown_path(value: str | Path) -> str:
    """A path as generated text shows it: relative to the repository inside it, else ``…/`` and its last part
    (a scratch folder's location is this machine's, not the reader's); anything else unchanged."""
    text = str(value)
    if not text.startswith("/"):
        return text
    path = Path(text)
    return path.relative_to(ROOT).as_posix() if path.is_relative_to(ROOT) else f"…/{path.name}"


def display_name(source: str | Path) -> str:
    """How generated text names a checkpoint, run dir or map: a shipped name as given, a path by its last part
    (``multirun/study/distil/seed0`` -> ``seed0``; a run's ``checkpoints/best.pt`` by its run dir)."""
    text = str(source)
    if "/" not in text:
        return text
    path = Path(text)
    return path.parent.parent.name if path.suffix == ".pt" and path.parent.name == "checkpoints" else path.name


def _shown(argument: str) -> str:
    """A command-line argument as the docs show it (``key=/a/path`` too), quoted if it holds a space."""
    key, equals, value = argument.partition("=")
    argument = f"{key}={shown_path(value)}" if equals and value.startswith("/") else shown_path(argument)
    return argument if " " not in argument else repr(argument)


def command() -> str:
    """This process's command line as run from the repository root (``python -m bench.perf.soak --steps 1000``).

    ``python -m`` leaves the module's file path in ``sys.argv[0]``; the module's name is what a reader types, and
    a machine path must not reach the docs.
    """
    spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    if spec is not None and spec.name:
        head = ["python", "-m", spec.name.removesuffix(".__main__")]
    else:
        head = ["python", _shown(sys.argv[0])]
    return " ".join([*head, *(_shown(a) for a in sys.argv[1:])])


def git_revision() -> str:
    """The short hash of the repository's HEAD (``unknown`` outside a git checkout)."""
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              check=True, cwd=ROOT).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _markers(name: str) -> re.Pattern[str]:
    return re.compile(rf"<!-- {re.escape(name)}:start -->.*?<!-- {re.escape(name)}:end -->", re.S)


def section_page(name: str, *, docs: Path = DOCS) -> Path | None:
    """The page under ``docs`` (``*.md``, any depth) that holds section ``name``; None if none does.

    Raises:
        ValueError: two pages hold it (which one to rewrite would be a guess).
    """
    start = f"<!-- {name}:start -->"
    pages = [page for page in sorted(docs.rglob("*.md")) if start in page.read_text()]
    if len(pages) > 1:
        raise ValueError(f"section {name!r} is on {len(pages)} pages: "
                         + ", ".join(str(page.relative_to(docs)) for page in pages))
    return pages[0] if pages else None


def fmt(value: float | None, spec: str = ".3f", scale: float = 1.0) -> str:
    """A table cell: ``scale * value`` formatted with ``spec``, "–" for a missing value."""
    return "–" if value is None else format(scale * value, spec)


def publish(name: str, lines: list[str], *, write: bool, path: Path | None = None) -> None:
    """A bench's or study's generated text: printed, and written as section ``name`` (:func:`write_section`) unless
    ``write`` is false (the scripts' ``--no-write``)."""
    body = "\n".join(lines)
    print(body)
    if write:
        write_section(name, body, path=path)


def write_section(name: str, body: str, *, path: Path | None = None, docs: Path = DOCS) -> Path:
    """Rewrite the section between ``<!-- name:start -->`` and ``<!-- name:end -->`` where it lives.

    The section is rewritten on whichever page under ``docs`` holds it, so sections follow the pages they were
    moved to; only a section found on no page is appended to ``path`` (default ``docs/PERFORMANCE.md``). Links in
    ``body`` are written relative to ``docs`` (``figures/x.png``) and rebased onto the page's folder.

    Args:
        name: the section's marker name.
        body: its markdown, below the command / date / machine header this adds.
        path: the page a new section goes to.
        docs: the folder searched (tests point it at a scratch copy).

    Returns:
        The page written.
    """
    page = section_page(name, docs=docs) or (path or docs / PERFORMANCE.name)
    prefix = Path(os.path.relpath(docs, page.parent)).as_posix()
    if prefix != ".":  # a page below docs/: its figures are one folder up
        body = body.replace("](figures/", f"]({prefix}/figures/")
    header = (f"<!-- {name}:start -->\n_Command:_ `{command()}`  \n_Date:_ {_dt.date.today().isoformat()}, "
              f"revision {git_revision()}  \n_Machine:_ {machine()}\n\n")
    block = f"{header}{body.rstrip()}\n<!-- {name}:end -->"
    if page.exists():
        text = page.read_text()
    elif page == docs / PERFORMANCE.name:
        text = "# Performance\n\nEvery figure here was written by a module of `bench/perf/`.\n"
    else:
        text = (f"# {page.stem.replace('_', ' ').capitalize()}\n\nThe sections between markers are written by the "
                "modules of `bench/study/`.\n")
    pattern = _markers(name)
    text = pattern.sub(lambda _: block, text) if pattern.search(text) else text.rstrip() + "\n\n" + block + "\n"
    page.parent.mkdir(parents=True, exist_ok=True)
    page.write_text(text)
    return page


ONE_PROCESS = ("collector=single", "eval.background=false")
"""Overrides for the loop in one process (the default on one core; on two, ``eval.background=null`` flies evaluations on the spare one): for the
benches that time its phases or drive its parts."""


def bench_config(*overrides: str) -> TrainConfig:
    """The training config a benchmark runs: the defaults plus ``overrides``, no logger, no bar, CPU."""
    register_configs()  # the YAML files start from the schemas in Hydra's ConfigStore
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose("config", overrides=["logger=none", "progress=false", "device=cpu", *overrides])
    return to_dataclass(cfg, TrainConfig)
