"""Classical planners with the UAV's kinematics: the yardsticks for path optimality, and the lookahead shield.

The search parameters (:class:`PlannerConfig`) and the visibility bound need no torch; the search, the pilot and the
shield are imported when first named (``python -m uav_rl.fly`` prints the bound and flies without torch).
"""

from typing import TYPE_CHECKING, Any

from uav_rl.planners.config import PlannerConfig
from uav_rl.planners.visibility import LowerBound, visibility_lower_bound

if TYPE_CHECKING:
    from uav_rl.planners.hybrid_astar import PlanResult, plan
    from uav_rl.planners.pilot import PlannerPilot
    from uav_rl.planners.shield import Shield

__all__ = ["LowerBound", "PlanResult", "PlannerConfig", "PlannerPilot", "Shield", "plan", "visibility_lower_bound"]

_TORCH_NAMES = {"PlanResult": "hybrid_astar", "plan": "hybrid_astar", "PlannerPilot": "pilot", "Shield": "shield"}


def __getattr__(name: str) -> Any:
    # Lazy for start-up cost only (see the module docstring).
    if name in _TORCH_NAMES:
        import importlib

        return getattr(importlib.import_module(f"uav_rl.planners.{_TORCH_NAMES[name]}"), name)
    raise AttributeError(f"module 'uav_rl.planners' has no attribute {name!r}")
