"""Classical reference planners with the UAV's kinematics (the yardstick for path optimality)."""

from uav_rl.planners.hybrid_astar import PlannerConfig, PlanResult, plan

__all__ = ["PlanResult", "PlannerConfig", "plan"]
