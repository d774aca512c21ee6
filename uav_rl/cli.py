"""Shared start-up of the Hydra apps: config -> validated dataclass -> run, with one-line errors.

Bad input never reaches a traceback: it ends the command with one line naming the field, the value and
what is allowed, exit code 2, and removes the run directory Hydra made for it (nothing was written yet).

Inside a multirun (``-m``) a job that fails keeps its run dir with ``failed.json`` (exit code and error) and
raises :class:`JobFailed` instead of exiting: Hydra's launcher then records the job as failed and lets the
sweep's other jobs finish and keep their outputs (on Ray an exit inside a task would end the whole sweep at
the first ``ray.get``), and ``python -m uav_rl.compare`` lists it among the failed runs.
"""

from __future__ import annotations

import functools
import json
import logging
import shutil
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from uav_rl.checkpoint import CheckpointError
from uav_rl.config import ConfigError
from uav_rl.env.maps import MapError
from uav_rl.interrupt import Interrupted, RunFailed

Inputs = TypeVar("Inputs")
Result = TypeVar("Result")

EXIT_BAD_INPUT = 2
EXIT_FAILED = 1
FAILED_FILE = "failed.json"
"""Written into the run dir of a run that ended in an error: ``{"exit_code": int, "error": str}``."""


class JobFailed(RuntimeError):
    """A multirun job that failed, raised instead of exiting so that the launcher keeps the other jobs going."""


def in_multirun() -> bool:
    """Whether this process runs a job of a Hydra multirun (``-m``)."""
    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


def record_failure(run_dir: Path, code: int, message: str) -> None:
    """Write :data:`FAILED_FILE` into ``run_dir`` (if the run dir is still there)."""
    if run_dir.is_dir():
        (run_dir / FAILED_FILE).write_text(json.dumps({"exit_code": code, "error": message}, indent=2) + "\n")


def exit_on_failure(code: int) -> None:
    """End a command whose app returned ``code``: nothing for 0, ``sys.exit(code)`` in a single run, and
    :class:`JobFailed` in a multirun job (its error line is already on stderr and in ``failed.json``)."""
    if not code:
        return
    if in_multirun():
        raise JobFailed(f"the job failed with exit code {code}; see {FAILED_FILE} in its run dir")
    sys.exit(code)


def to_dataclass(cfg: DictConfig, schema: type) -> Any:
    """Resolve and convert to the schema's dataclass, running each dataclass's own validation."""
    merged = OmegaConf.merge(OmegaConf.structured(schema), cfg)
    return OmegaConf.to_object(merged)


@functools.cache
def _overrides_parser() -> OverridesParser:
    return OverridesParser.create()  # builds Hydra's grammar: once per process


def override_key(override: str) -> str:
    """The dotted key of a Hydra override string as Hydra's own parser reads it: ``+env.dt=0.5`` -> ``env.dt``,
    ``~logger`` -> ``logger``, ``env=dense`` -> ``env`` (a group)."""
    return str(_overrides_parser().parse_override(override).key_or_group)


def task_override_keys() -> list[str]:
    """The keys this job's command line overrode: Hydra's own record of the task overrides, parsed by Hydra."""
    overrides = _overrides_parser().parse_overrides(list(HydraConfig.get().overrides.task))
    return [str(override.key_or_group) for override in overrides]


def library_logs_to_file() -> None:
    """Keep libraries' INFO lines (torchrl's storage messages, ...) out of the terminal and the progress bar.

    torchrl logs through its own stdout handler and does not propagate; its records go to the run's log file
    (Hydra's file handler, ``<app>.log``) instead, and Hydra's console handler shows warnings and errors only.
    """
    root_handlers = logging.getLogger().handlers
    torchrl_logger = logging.getLogger("torchrl")
    for handler in list(torchrl_logger.handlers):
        torchrl_logger.removeHandler(handler)
    for handler in root_handlers:
        if isinstance(handler, logging.FileHandler):
            torchrl_logger.addHandler(handler)
        elif isinstance(handler, logging.StreamHandler):
            handler.setLevel(logging.WARNING)


def _fail(run_dir: Path, code: int, message: str) -> int:
    """Print ``error: message``, record it in the run dir and return ``code``."""
    print(f"error: {message}", file=sys.stderr)
    record_failure(run_dir, code, message)
    return code


def _remove_empty_run_dir(run_dir: Path) -> None:
    """Remove a run dir that holds nothing but Hydra's own files (it was made for a run that never started)."""
    ours = {".hydra", "train.log", "evaluate.log", "plan.log"}
    if run_dir.is_dir() and all(p.name in ours or p.name.endswith(".log") for p in run_dir.iterdir()):
        shutil.rmtree(run_dir, ignore_errors=True)


def run_app(cfg: DictConfig, schema: type, main: Callable[[Any, Path, Inputs], Result], *,
            check: Callable[[Any], Inputs]) -> tuple[int, Result | None]:
    """Build ``cfg`` as ``schema`` (its dataclasses validate themselves), ``inputs = check(config)`` (the checks
    that read files, returning what they read so the run reads it once), then ``main(config, run_dir, inputs)``.

    Returns the exit code and ``main``'s result (None unless it finished): 0; :data:`EXIT_BAD_INPUT` for input
    refused before or during the run (one line on stderr); :data:`EXIT_FAILED` for a run that failed (a non-finite
    loss, an unreadable checkpoint, a :class:`~uav_rl.interrupt.RunFailed`). Any failure is recorded in the run
    dir's :data:`FAILED_FILE`; input refused before the run removes the run dir instead, except in a multirun,
    where the sweep keeps a record of every job. A run stopped by a signal exits ``128 + signal`` at once, in a
    multirun too (a signal stops the whole sweep, not one job).
    """
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    library_logs_to_file()
    try:
        config = to_dataclass(cfg, schema)
        inputs = check(config)
    except (ConfigError, MapError, CheckpointError, ValueError, OmegaConfBaseException) as error:
        if not in_multirun():
            _remove_empty_run_dir(run_dir)
        ours = isinstance(error, (ConfigError, MapError, CheckpointError))
        return _fail(run_dir, EXIT_BAD_INPUT, str(error) if ours else first_line(error)), None
    try:
        return 0, main(config, run_dir, inputs)
    except (ConfigError, MapError) as error:  # found once the run had its inputs (e.g. a checkpoint's shapes)
        return _fail(run_dir, EXIT_BAD_INPUT, str(error)), None
    except (FloatingPointError, CheckpointError, RunFailed) as error:
        return _fail(run_dir, EXIT_FAILED, str(error)), None
    except Interrupted as stop:
        print(stop, file=sys.stderr)
        code = 128 + stop.signum  # the shell's convention for "ended by this signal"
        record_failure(run_dir, code, str(stop))
        sys.exit(code)
    except Exception as error:  # a bug or an unexpected failure: recorded, then the traceback as usual
        record_failure(run_dir, EXIT_FAILED, f"{type(error).__name__}: {first_line(error)}")
        raise


def first_line(error: BaseException) -> str:
    """The first line of ``error``'s message (of its cause's, for an OmegaConf error), or its type's name."""
    text = str(error).strip()
    cause = error.__cause__ or error.__context__
    if isinstance(error, OmegaConfBaseException) and cause is not None and str(cause):
        text = str(cause)
    return text.splitlines()[0] if text else type(error).__name__
