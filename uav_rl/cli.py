"""Shared start-up of the Hydra apps: config -> validated dataclass -> run, with one-line errors.

Bad input never reaches a traceback: it ends the command with one line naming the field, the value and
what is allowed, exit code 2, and removes the run directory Hydra made for it (nothing was written yet). That holds
from the first override Hydra reads (:func:`command` turns Hydra's own composition errors into one line too) to the
last file a run writes: a run dir or a file that cannot be written is one line naming the path and the OS error,
exit 1 mid-run (with the last good checkpoint named), and an unexpected failure (a bug) is one line naming the run's
log file, which holds the traceback. Ctrl-C outside a run's graceful stop is one line, exit 130.

Inside a multirun (``-m``) a job that fails keeps its run dir with ``failed.json`` (exit code and error) and
raises :class:`JobFailed` instead of exiting: Hydra's launcher then records the job as failed and lets the
sweep's other jobs finish and keep their outputs (on Ray an exit inside a task would end the whole sweep at
the first ``ray.get``), and ``python -m uav_rl.compare`` lists it among the failed runs.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import logging
import os
import re
import shutil
import sys
import tempfile
import traceback
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException, MissingConfigException, OverrideParseException
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import ConfigAttributeError, ConfigKeyError, OmegaConfBaseException

from uav_rl.config import ConfigError
from uav_rl.config.schema import check_known_keys, unknown_key_message
from uav_rl.env.maps import MapError
from uav_rl.files import CheckpointError, WriteError
from uav_rl.interrupt import Interrupted, RunFailed

Inputs = TypeVar("Inputs")
Result = TypeVar("Result")

EXIT_BAD_INPUT = 2
EXIT_FAILED = 1
EXIT_CTRL_C = 130  # the shell's 128 + SIGINT
FAILED_FILE = "failed.json"
"""Written into the run dir of a run that ended in an error: ``{"exit_code": int, "error": str}``."""


class _State:
    app_started = False
    """Whether :func:`run_app` was reached in this command (else an error is Hydra's, composing the config)."""


_state = _State()


class JobFailed(RuntimeError):
    """A multirun job that failed, raised instead of exiting so that the launcher keeps the other jobs going."""


def in_multirun() -> bool:
    """Whether this process runs a job of a Hydra multirun (``-m``)."""
    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


def record_failure(run_dir: Path, code: int, message: str) -> None:
    """Write :data:`FAILED_FILE` into ``run_dir`` (if the run dir is still there and can be written: the failure
    may be the disk's)."""
    if run_dir.is_dir():
        with contextlib.suppress(OSError):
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
    """Resolve and convert to the schema's dataclass, running each dataclass's own validation.

    Raises:
        ConfigError: ``cfg`` holds a key the schema has no field for (a Hydra ``+key=value`` Hydra let in: merged
            onto the schema it would be kept as a stray attribute and never read).
    """
    check_known_keys(cfg, schema)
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
        if run_dir.parent.parent.name == "outputs":  # Hydra's default outputs/DATE/TIME_app: the folders it made too
            for folder in (run_dir.parent, run_dir.parent.parent):
                with contextlib.suppress(OSError):  # only while empty: another run's outputs stay
                    folder.rmdir()


def run_app(cfg: DictConfig, schema: type, main: Callable[[Any, Path, Inputs], Result], *,
            check: Callable[[Any], Inputs]) -> tuple[int, Result | None]:
    """Build ``cfg`` as ``schema`` (its dataclasses validate themselves), ``inputs = check(config)`` (the checks
    that read files, returning what they read so the run reads it once), then ``main(config, run_dir, inputs)``.

    Returns the exit code and ``main``'s result (None unless it finished): 0; :data:`EXIT_BAD_INPUT` for input
    refused before or during the run (one line on stderr; a file that cannot be read too); :data:`EXIT_FAILED` for
    a run that failed (a non-finite loss, an unreadable checkpoint, a :class:`~uav_rl.interrupt.RunFailed`, a file
    that cannot be written, an unexpected error: one line, the traceback in the run's log file). Any failure is
    recorded in the run dir's :data:`FAILED_FILE`; input refused before the run removes the run dir instead, except
    in a multirun, where the sweep keeps a record of every job. A run stopped by a signal exits ``128 + signal`` at
    once, in a multirun too (a signal stops the whole sweep, not one job); so does Ctrl-C outside the run's graceful
    stop (:data:`EXIT_CTRL_C`, one line).
    """
    _state.app_started = True
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    library_logs_to_file()
    try:
        config = to_dataclass(cfg, schema)
        inputs = check(config)
    except (ConfigError, MapError, CheckpointError, ValueError, OmegaConfBaseException, OSError) as error:
        if not in_multirun():
            _remove_empty_run_dir(run_dir)
        ours = isinstance(error, (ConfigError, MapError, CheckpointError))
        message = str(error) if ours else os_error_line(error) if isinstance(error, OSError) else first_line(error)
        return _fail(run_dir, EXIT_BAD_INPUT, message), None
    except KeyboardInterrupt:
        if not in_multirun():
            _remove_empty_run_dir(run_dir)  # nothing was written yet
        _ctrl_c(run_dir, " before the run started")
    except Exception as error:
        return _fail(run_dir, EXIT_FAILED, unexpected_line(error, run_dir)), None
    try:
        return 0, main(config, run_dir, inputs)
    except (ConfigError, MapError) as error:  # found once the run had its inputs (e.g. a checkpoint's shapes)
        return _fail(run_dir, EXIT_BAD_INPUT, str(error)), None
    except (FloatingPointError, CheckpointError, RunFailed) as error:
        return _fail(run_dir, EXIT_FAILED, str(error)), None
    except OSError as error:  # a full disk, a file or dir that cannot be written: the machine's, not the input's
        _log_traceback(run_dir)
        return _fail(run_dir, EXIT_FAILED, os_error_line(error) + _last_good_checkpoint(run_dir)), None
    except Interrupted as stop:
        print(stop, file=sys.stderr)
        code = 128 + stop.signum  # the shell's convention for "ended by this signal"
        record_failure(run_dir, code, str(stop))
        sys.exit(code)
    except KeyboardInterrupt:  # Ctrl-C outside the run's GracefulStop (start-up, the final save)
        _ctrl_c(run_dir, _last_good_checkpoint(run_dir))
    except Exception as error:  # a bug or an unexpected failure: one line, the traceback in the run's log file
        return _fail(run_dir, EXIT_FAILED, unexpected_line(error, run_dir) + _last_good_checkpoint(run_dir)), None


def _ctrl_c(run_dir: Path, told: str) -> typing.NoReturn:
    """Ctrl-C outside a graceful stop: one line, recorded, exit :data:`EXIT_CTRL_C` (a multirun stops too)."""
    message = "interrupted (Ctrl-C)" + told
    print(f"error: {message}", file=sys.stderr)
    record_failure(run_dir, EXIT_CTRL_C, message)
    sys.exit(EXIT_CTRL_C)


def _last_good_checkpoint(run_dir: Path) -> str:
    """``; the last good checkpoint is RUN/checkpoints/last.pt`` where the run wrote one (files are written
    atomically, so the one on disk is whole), else ``""``."""
    last = run_dir / "checkpoints" / "last.pt"
    return f"; the last good checkpoint is {last}" if last.is_file() else ""


def os_error_line(error: OSError) -> str:
    """An OSError as one line naming the path: ``PATH: Permission denied [errno 13]`` (a
    :class:`~uav_rl.checkpoint.WriteError`: ``cannot write PATH: No space left on device [errno 28]``)."""
    if isinstance(error, WriteError):  # names the file it was writing
        return str(error)
    path = error.filename
    reason = error.strerror or first_line(error)
    code = f" [errno {error.errno}]" if error.errno is not None else ""
    return f"{path}: {reason}{code}" if path is not None else f"{type(error).__name__}: {reason}{code}"


def log_file() -> Path | None:
    """The run's log file (Hydra's ``<app>.log`` in the run dir), if logging writes one."""
    for handler in logging.getLogger().handlers:
        if isinstance(handler, logging.FileHandler):
            return Path(handler.baseFilename)
    return None


def _log_traceback(run_dir: Path | None) -> Path | None:
    """Append the exception being handled, with its traceback, to the run's log file (else a file in the temporary
    dir); where it went (None if nothing could be written)."""
    text = traceback.format_exc()
    for path in (log_file(), run_dir / "traceback.log" if run_dir is not None else None):
        if path is None:
            continue
        try:
            with open(path, "a") as handle:
                handle.write(text)
            return path
        except OSError:
            continue
    try:
        fd, name = tempfile.mkstemp(prefix="uav_rl-traceback-", suffix=".log")
        with os.fdopen(fd, "w") as handle:
            handle.write(text)
        return Path(name)
    except OSError:
        return None


def unexpected_line(error: BaseException, run_dir: Path | None) -> str:
    """An unexpected failure as one line, its traceback written to the log file it names (running out of memory
    is named as such: a setting asked for more than the machine, or its limit, gives)."""
    where = _log_traceback(run_dir)
    told = f"; the traceback is in {where}" if where is not None else ""
    if out_of_memory(error):
        return (f"out of memory ({type(error).__name__}: {first_line(error)[:300]}): a setting asks for more memory "
                f"than this machine gives (env.num_envs, eval.episodes, a map's size, ...){told}")
    return f"unexpected failure ({type(error).__name__}: {first_line(error)[:300]}){told}"


def out_of_memory(error: BaseException) -> bool:
    """Whether ``error`` is an allocation that failed (Python's MemoryError, torch's on the CPU or a GPU)."""
    torch = sys.modules.get("torch")  # an app that never imported torch (fly) cannot have failed in it
    if isinstance(error, MemoryError) or (torch is not None and isinstance(error, torch.OutOfMemoryError)):
        return True
    return isinstance(error, RuntimeError) and "can't allocate memory" in str(error)


AppMain = TypeVar("AppMain", bound=Callable[..., Any])


def command(hydra_main: AppMain) -> AppMain:
    """An app's entry point (above its ``@hydra.main``): what goes wrong before or around the run is one line too.

    Hydra composes the config before the app runs and reports its own errors over several lines (or with a
    traceback); here they are one ``error:`` line, exit 2: an unknown key (named with the fields it is close to, as
    :func:`to_dataclass` names a ``+key``), a value of the wrong type, a missing config group option, a malformed
    override, a run dir that cannot be made or written. Ctrl-C is one line, exit 130; a failed multirun job is one
    line, exit 1 (its error is already on stderr and in its ``failed.json``); anything else is an unexpected failure,
    one line and the file holding its traceback. With ``HYDRA_FULL_ERROR=1`` set, Hydra's own reports are kept.
    """

    @functools.wraps(hydra_main)
    def entry(*args: Any, **kwargs: Any) -> Any:
        previous = os.environ.get("HYDRA_FULL_ERROR")
        if previous == "1":  # the user asked for Hydra's full tracebacks
            return hydra_main(*args, **kwargs)
        os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra then raises its errors to us instead of printing them
        _state.app_started = False
        try:
            return hydra_main(*args, **kwargs)
        except KeyboardInterrupt:
            print("error: interrupted (Ctrl-C) outside a run (no run was in progress)", file=sys.stderr)
            sys.exit(EXIT_CTRL_C)
        except JobFailed as error:
            print(f"error: {type(error).__name__}: {error}", file=sys.stderr)
            sys.exit(EXIT_FAILED)
        except (HydraException, OmegaConfBaseException, ConfigError) as error:
            print(f"error: {hydra_error_line(error)}", file=sys.stderr)
            sys.exit(EXIT_BAD_INPUT)
        except OSError as error:  # Hydra making the run dir, its .hydra/ files or its log file
            print(f"error: {os_error_line(error)} (hydra.run.dir / hydra.sweep.dir must name a directory that can "
                  "be made and written)", file=sys.stderr)
            sys.exit(EXIT_BAD_INPUT)
        except Exception as error:
            if not _state.app_started:  # Hydra failed to compose the config from the command line
                where = _log_traceback(None)
                told = f"; the traceback is in {where}" if where is not None else ""
                print(f"error: overrides: the config could not be composed from them ({type(error).__name__}: "
                      f"{first_line(error)[:300]}){told}", file=sys.stderr)
                sys.exit(EXIT_BAD_INPUT)
            print(f"error: {unexpected_line(error, None)}", file=sys.stderr)
            sys.exit(EXIT_FAILED)
        finally:
            if previous is None:
                os.environ.pop("HYDRA_FULL_ERROR", None)
            else:
                os.environ["HYDRA_FULL_ERROR"] = previous

    return typing.cast(AppMain, entry)


def hydra_error_line(error: BaseException) -> str:
    """One line for an error Hydra raised while composing the config (see :func:`command`), led by the override or
    key it is about: ``KEY: ...``, ``KEY=VALUE: ...`` (``overrides: ...`` where Hydra names none)."""
    cause = error.__cause__
    full_key = getattr(cause, "full_key", None) if isinstance(cause, OmegaConfBaseException) else None
    if isinstance(cause, (ConfigAttributeError, ConfigKeyError)) and full_key:
        owner = getattr(cause, "object_type", None)
        if isinstance(owner, type) and dataclasses.is_dataclass(owner):  # a key the schema does not have
            return unknown_key_message(str(full_key), sorted(f.name for f in dataclasses.fields(owner)))
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    if full_key:  # a value Hydra could not merge onto the schema (a wrong type, a deletion)
        merging = re.fullmatch(r"Error merging override (.+)", lines[0]) if lines else None
        return f"{merging.group(1) if merging else full_key}: {str(cause).strip().splitlines()[0]}"
    if isinstance(error, MissingConfigException):  # a group option that does not exist: name the ones that do
        options = [line for line in lines[1:] if not line.startswith(("Available options", "Config search path",
                                                                       "provider="))]
        missing = re.search(r"Could not find '(.+)/([^/']+)'", lines[0] if lines else "")
        if missing is None:
            return "overrides: " + " ".join(lines[:1] + ([f"(available: {', '.join(options)})"] if options else []))
        group, option = missing.groups()
        return f"{group}={option}: no such option of {group} (available: {', '.join(options) or 'none'})"
    if isinstance(error, OverrideParseException):
        details = [line for line in lines if not line.startswith(("See https://", "Error parsing override"))]
        named = re.search(r"Error parsing override '(.*)'", str(error))
        where = named.group(1) if named else "overrides"
        return f"{where}: cannot be parsed ({'; '.join(details)}; see Hydra's override grammar)"
    if isinstance(cause, OmegaConfBaseException) and str(cause).strip():
        lines.append(str(cause).strip().splitlines()[0])
    return "overrides: " + (" ".join(lines) if lines else type(error).__name__)


def first_line(error: BaseException) -> str:
    """The first line of ``error``'s message (of its cause's, for an OmegaConf error), or its type's name."""
    text = str(error).strip()
    cause = error.__cause__ or error.__context__
    if isinstance(error, OmegaConfBaseException) and cause is not None and str(cause):
        text = str(cause)
    return text.splitlines()[0] if text else type(error).__name__


def sqlite_storage(path: str) -> str:
    """The SQLite URL of a study file at ``path``, its folder made first (SQLite does not make it).

    The Optuna sweeper's ``storage`` (conf/hydra/sweeper/fdppo_search.yaml) calls it with a file in
    ``hydra.sweep.dir``, so the study lands in the sweep dir, not the current directory, and before the sweeper's
    launcher has made that dir. A storage URL given on the command line (``hydra.sweeper.storage=URL``) replaces it.
    """
    file = Path(path).expanduser().resolve()
    file.parent.mkdir(parents=True, exist_ok=True)
    return f"sqlite:///{file}"
