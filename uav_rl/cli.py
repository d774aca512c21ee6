"""Shared start-up of the Hydra apps: config -> validated dataclass -> run, with one-line errors.

Bad input never reaches a traceback: it ends the command with one line naming the field, the value and
what is allowed, exit code 2, and removes the run directory Hydra made for it (nothing was written yet).

Inside a multirun (``-m``) a job that fails keeps its run dir with ``failed.json`` (exit code and error) and
raises :class:`JobFailed` instead of exiting: Hydra's launcher then records the job as failed and lets the
sweep's other jobs finish and keep their outputs (on Ray an exit inside a task would end the whole sweep at
the first ``ray.get``), and ``python -m uav_rl.compare`` lists it among the failed runs.
"""

from __future__ import annotations

import json
import logging
import shutil
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from uav_rl.checkpoint import CheckpointError
from uav_rl.config import ConfigError
from uav_rl.env.maps import MapError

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


def override_key(override: str) -> str:
    """The dotted key of a Hydra override string: ``+env.dt=0.5`` -> ``env.dt``, ``~logger`` -> ``logger``."""
    return override.lstrip("+~").split("=", 1)[0]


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


def run_app(cfg: DictConfig, schema: type, main: Callable[[Any, Path], Any], *, check: Callable[[Any], None]) -> int:
    """Validate ``cfg`` against ``schema``, run ``check(config)``, then ``main(config, run_dir)``.

    Returns the exit code: 0, :data:`EXIT_BAD_INPUT` for input refused before or during the run (one line
    on stderr), :data:`EXIT_FAILED` for a run that failed (a non-finite loss, an unreadable checkpoint). Any
    failure is recorded in the run dir's :data:`FAILED_FILE`; input refused before the run removes the run
    dir instead, except in a multirun, where the sweep keeps a record of every job.
    """
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    library_logs_to_file()
    try:
        config = to_dataclass(cfg, schema)
        check(config)
    except (ConfigError, MapError, CheckpointError, ValueError, OmegaConfBaseException) as error:
        if not in_multirun():
            _remove_empty_run_dir(run_dir)
        ours = isinstance(error, (ConfigError, MapError, CheckpointError))
        return _fail(run_dir, EXIT_BAD_INPUT, str(error) if ours else first_line(error))
    try:
        main(config, run_dir)
    except (ConfigError, MapError) as error:  # found once the run had its inputs (e.g. a checkpoint's shapes)
        return _fail(run_dir, EXIT_BAD_INPUT, str(error))
    except (FloatingPointError, CheckpointError) as error:
        return _fail(run_dir, EXIT_FAILED, str(error))
    except Exception as error:  # a bug or an unexpected failure: recorded, then the traceback as usual
        record_failure(run_dir, EXIT_FAILED, f"{type(error).__name__}: {first_line(error)}")
        raise
    return 0


def first_difference(old: Any, new: Any, ignored: tuple[str, ...], prefix: str = "") -> tuple[str, Any, Any] | None:
    """The first dotted key whose value differs between two nested dicts (skipping ``ignored`` roots)."""
    for key in sorted(set(old) | set(new)):
        name = f"{prefix}{key}"
        if not prefix and key in ignored:
            continue
        a, b = old.get(key), new.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            found = first_difference(a, b, ignored, f"{name}.")
            if found is not None:
                return found
        elif a != b:
            return name, a, b
    return None


def first_line(error: BaseException) -> str:
    """The first line of ``error``'s message (of its cause's, for an OmegaConf error), or its type's name."""
    text = str(error).strip()
    cause = error.__cause__ or error.__context__
    if isinstance(error, OmegaConfBaseException) and cause is not None and str(cause):
        text = str(cause)
    return text.splitlines()[0] if text else type(error).__name__
