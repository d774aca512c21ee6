"""Classical reference planners with the UAV's kinematics (the yardstick for path optimality)."""

from uav_rl.planners.hybrid_astar import PlannerConfig, PlanResult, plan
from uav_rl.planners.visibility import LowerBound, visibility_lower_bound

__all__ = ["LowerBound", "PlanResult", "PlannerConfig", "plan", "visibility_lower_bound"]
