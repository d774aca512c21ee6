"""Shared start-up of the Hydra apps: config -> validated dataclass -> run, with one-line errors.

Bad input never reaches a traceback: it ends the command with one line naming the field, the value and
what is allowed, exit code 2, and removes the run directory Hydra made for it (nothing was written yet).
"""

from __future__ import annotations

import shutil
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from uav_rl.checkpoint import CheckpointError
from uav_rl.config import ConfigError, validate
from uav_rl.env.maps import MapError, load_map

EXIT_BAD_INPUT = 2
EXIT_FAILED = 1


def to_dataclass(cfg: DictConfig, schema: type) -> Any:
    """Resolve and convert to the schema's dataclass, running each dataclass's own validation."""
    merged = OmegaConf.merge(OmegaConf.structured(schema), cfg)
    return OmegaConf.to_object(merged)


def _error(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)


def _remove_empty_run_dir(run_dir: Path) -> None:
    """Remove a run dir that holds nothing but Hydra's own files (it was made for a run that never started)."""
    ours = {".hydra", "train.log", "evaluate.log", "plan.log"}
    if run_dir.is_dir() and all(p.name in ours or p.name.endswith(".log") for p in run_dir.iterdir()):
        shutil.rmtree(run_dir, ignore_errors=True)


def run_app(cfg: DictConfig, schema: type, main: Callable[[Any, Path], Any], *, check: Callable[[Any], None] | None = None) -> int:
    """Validate ``cfg`` against ``schema`` and call ``main(config, run_dir)``; returns the exit code."""
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        config = to_dataclass(cfg, schema)
        (check or _check_train)(config)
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


# Fields a resumed run may change; any other difference from the checkpoint's config is an error.
RESUMABLE_CHANGES = ("checkpoint", "logger", "progress", "device", "total_frames", "num_threads")


def _check_train(config: Any) -> None:
    validate(config)
    load_map(config.env.map)
    if config.checkpoint.resume:
        from uav_rl.checkpoint import load_checkpoint

        stored = load_checkpoint(config.checkpoint.resume)["config"]
        current = OmegaConf.to_container(OmegaConf.structured(config))
        difference = _first_difference(stored, current, RESUMABLE_CHANGES)
        if difference is not None:
            key, old, new = difference
            raise ConfigError(
                f"checkpoint.resume: {key}={new!r} differs from the checkpoint's {key}={old!r}; resume with the "
                "run's original overrides (only checkpoint.*, logger.*, total_frames, device, progress and "
                "num_threads may change)"
            )


def _first_difference(old: Any, new: Any, ignored: tuple[str, ...], prefix: str = "") -> tuple[str, Any, Any] | None:
    """The first dotted key whose value differs between two nested dicts (skipping ``ignored`` roots)."""
    for key in sorted(set(old) | set(new)):
        name = f"{prefix}{key}"
        if not prefix and key in ignored:
            continue
        a, b = old.get(key), new.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            found = _first_difference(a, b, ignored, f"{name}.")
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
