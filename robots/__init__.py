"""Robot descriptions. `get_robot(name)` is the one way in."""

from .config import RobotCfg
from .quadruped import QUADRUPED

ROBOTS: dict[str, RobotCfg] = {"quadruped": QUADRUPED}


def get_robot(name: str) -> RobotCfg:
    if name not in ROBOTS:
        raise ValueError(f"unknown robot {name!r}; valid robots: {', '.join(sorted(ROBOTS))}")
    return ROBOTS[name]


__all__ = ["ROBOTS", "RobotCfg", "get_robot"]
