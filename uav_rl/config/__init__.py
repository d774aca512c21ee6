"""Structured configs: dataclass schemas stored in Hydra's ConfigStore, each validating itself.

The YAML files under ``conf/`` start from these schemas (``defaults: [base_..., _self_]``), so a mistyped key or a
wrong type fails at start with Hydra's own message, and a value out of range fails as the dataclass is built,
with :class:`ConfigError` (``FIELD=VALUE: must be ...``). ``train`` holds the training config's groups (the
``algo`` group in ``algo``), ``apps`` the configs of the apps that fly a trained policy and of the planner.
"""

from __future__ import annotations

from pathlib import Path

from hydra.core.config_store import ConfigStore

from uav_rl.config.algo import ALGORITHMS, CRITIC_LOSSES, POLICIES, AlgoConfig, FDConfig
from uav_rl.config.apps import (
    BenchmarkConfig,
    DistilConfig,
    EvaluateConfig,
    ExportConfig,
    FlightAppConfig,
    FlyConfig,
    PlanConfig,
    PolicyAppConfig,
)
from uav_rl.config.checks import ConfigError
from uav_rl.config.train import (
    BOOKKEEPING_FIELDS,
    COLLECTORS,
    LAYOUT_FIELDS,
    LOGGERS,
    RENDER_MODES,
    CheckpointConfig,
    CollectorConfig,
    EvalConfig,
    LoggerConfig,
    TrainConfig,
    TrainEnvConfig,
    render_mode,
    upgrade_stored_config,
)

__all__ = [
    "ALGORITHMS",
    "BOOKKEEPING_FIELDS",
    "COLLECTORS",
    "CONF_DIR",
    "CRITIC_LOSSES",
    "LAYOUT_FIELDS",
    "LOGGERS",
    "POLICIES",
    "RENDER_MODES",
    "AlgoConfig",
    "BenchmarkConfig",
    "CheckpointConfig",
    "CollectorConfig",
    "ConfigError",
    "DistilConfig",
    "EvalConfig",
    "EvaluateConfig",
    "ExportConfig",
    "FDConfig",
    "FlightAppConfig",
    "FlyConfig",
    "LoggerConfig",
    "PlanConfig",
    "PolicyAppConfig",
    "TrainConfig",
    "TrainEnvConfig",
    "register_configs",
    "render_mode",
    "upgrade_stored_config",
]

# The Hydra config tree, by absolute path: the apps work however they are started (python -m, import, tests).
CONF_DIR = str(Path(__file__).resolve().parents[2] / "conf")


def register_configs() -> None:
    """Store the schemas so YAML files can start from them (``defaults: [base_train, _self_]``)."""
    store = ConfigStore.instance()
    store.store(name="base_train", node=TrainConfig)
    store.store(name="base_evaluate", node=EvaluateConfig)
    store.store(name="base_plan", node=PlanConfig)
    store.store(name="base_benchmark", node=BenchmarkConfig)
    store.store(name="base_fly", node=FlyConfig)
    store.store(name="base_distil", node=DistilConfig)
    store.store(name="base_export", node=ExportConfig)
    store.store(group="env", name="base_env", node=TrainEnvConfig)
    store.store(group="algo", name="base_algo", node=AlgoConfig)
    store.store(group="logger", name="base_logger", node=LoggerConfig)
    store.store(group="collector", name="base_collector", node=CollectorConfig)
