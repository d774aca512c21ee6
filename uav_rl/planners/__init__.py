"""Classical planners with the UAV's kinematics: the yardsticks for path optimality, and the lookahead shield."""

from uav_rl.planners.hybrid_astar import PlannerConfig, PlanResult, plan
from uav_rl.planners.pilot import PlannerPilot
from uav_rl.planners.shield import Shield
from uav_rl.planners.visibility import LowerBound, visibility_lower_bound

__all__ = ["LowerBound", "PlanResult", "PlannerConfig", "PlannerPilot", "Shield", "plan", "visibility_lower_bound"]
