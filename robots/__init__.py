"""Robot descriptions. `get_robot(name)` is the one way in; `register_robot` adds one (a test's inline model)."""

from .config import RobotCfg
from .quadruped import QUADRUPED

ROBOTS: dict[str, RobotCfg] = {"quadruped": QUADRUPED}


def get_robot(name: str) -> RobotCfg:
    if name not in ROBOTS:
        raise ValueError(f"unknown robot {name!r}; valid robots: {', '.join(sorted(ROBOTS))}")
    return ROBOTS[name]


def register_robot(robot: RobotCfg) -> RobotCfg:
    """Make `robot` known by its name to every command of this process."""
    ROBOTS[robot.name] = robot
    return robot


__all__ = ["ROBOTS", "RobotCfg", "get_robot", "register_robot"]
