"""Planning: reservations, space-time A* and prioritized fleet planning (paper, Shared Space-Time
Planner)."""

from vah.planning.astar import STATS, plan_path
from vah.planning.prefer import keep_prefix
from vah.planning.prioritized import (
    PlanFailure,
    Request,
    draw_failed_orders,
    plan_fleet,
    plan_fleet_or_wait,
)
from vah.planning.reservations import ReservationTable
from vah.planning.trajectory import Trajectory

__all__ = [
    "STATS",
    "PlanFailure",
    "Request",
    "ReservationTable",
    "Trajectory",
    "keep_prefix",
    "draw_failed_orders",
    "plan_fleet",
    "plan_fleet_or_wait",
    "plan_path",
]
