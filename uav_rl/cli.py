"""Shared start-up of the Hydra apps: config -> validated dataclass -> run, with one-line errors.

Bad input never reaches a traceback: it ends the command with one line naming the field, the value and
what is allowed, exit code 2, and removes the run directory Hydra made for it (nothing was written yet).
"""

from __future__ import annotations

import logging
import shutil
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from uav_rl.checkpoint import CheckpointError
from uav_rl.config import ConfigError
from uav_rl.env.maps import MapError

EXIT_BAD_INPUT = 2
EXIT_FAILED = 1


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


def _error(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)


def _remove_empty_run_dir(run_dir: Path) -> None:
    """Remove a run dir that holds nothing but Hydra's own files (it was made for a run that never started)."""
    ours = {".hydra", "train.log", "evaluate.log", "plan.log"}
    if run_dir.is_dir() and all(p.name in ours or p.name.endswith(".log") for p in run_dir.iterdir()):
        shutil.rmtree(run_dir, ignore_errors=True)


def run_app(cfg: DictConfig, schema: type, main: Callable[[Any, Path], Any], *, check: Callable[[Any], None]) -> int:
    """Validate ``cfg`` against ``schema``, run ``check(config)``, then ``main(config, run_dir)``.

    Returns the exit code: 0, :data:`EXIT_BAD_INPUT` for input refused before or during the run (one line
    on stderr), :data:`EXIT_FAILED` for a run that failed (a non-finite loss, an unreadable checkpoint).
    """
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    library_logs_to_file()
    try:
        config = to_dataclass(cfg, schema)
        check(config)
    except (ConfigError, MapError, CheckpointError) as error:
        _error(str(error))
        _remove_empty_run_dir(run_dir)
        return EXIT_BAD_INPUT
    except (ValueError, OmegaConfBaseException) as error:
        _error(_first_line(error))
        _remove_empty_run_dir(run_dir)
        return EXIT_BAD_INPUT
    try:
        main(config, run_dir)
    except (ConfigError, MapError) as error:  # found once the run had its inputs (e.g. a checkpoint's shapes)
        _error(str(error))
        return EXIT_BAD_INPUT
    except (FloatingPointError, CheckpointError) as error:
        _error(str(error))
        return EXIT_FAILED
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


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    cause = error.__cause__ or error.__context__
    if isinstance(error, OmegaConfBaseException) and cause is not None and str(cause):
        text = str(cause)
    return text.splitlines()[0] if text else type(error).__name__
