"""The paper's path-following + force controller (Wen & Pagilla 2021, §5-6), MuJoCo-free.

``PathFollowingController`` (converging path, orientation PID, impedance force control, tool
axis hold, landing law) and the naive controller ``NaiveController`` share one interface:
``reset(q)`` and ``command(q, normal_force_N, in_contact, dt) -> ControlCommand``.
"""

from planners.controller.command import ControlCommand
from planners.controller.gains import ControllerGains
from planners.controller.naive import NaiveController, NaiveGains
from planners.controller.path_following import PathFollowingController

__all__ = [
    "ControlCommand",
    "ControllerGains",
    "NaiveController",
    "NaiveGains",
    "PathFollowingController",
]
