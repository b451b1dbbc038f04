"""Robot descriptions. `get_robot(name_or_path)` is the one way in: a built-in's id, or an MJCF/URDF file whose
legs are detected (leglab.robots.detect); `register_robot` adds one (a test's inline model)."""

from __future__ import annotations

from pathlib import Path

from .bennett import BENNETT
from .biped import BIPED
from .config import RobotCfg
from .quadruped import QUADRUPED

ROBOTS: dict[str, RobotCfg] = {"quadruped": QUADRUPED, "bennett": BENNETT, "biped": BIPED}
ROBOT_FILES = (".xml", ".mjcf", ".urdf")
_DETECTED: dict[tuple, RobotCfg] = {}


def is_robot_path(name: str) -> bool:
    return Path(name).suffix.lower() in ROBOT_FILES or "/" in name


def get_robot(name: str, robot_cfg: str | Path | None = None) -> RobotCfg:
    """The built-in robot `name`, or the robot in file `name` (with the override file `robot_cfg`)."""
    if name in ROBOTS and not is_robot_path(name):
        if robot_cfg:
            raise ValueError(f"--robot-cfg applies to a robot file, not the built-in {name!r}")
        return ROBOTS[name]
    if not is_robot_path(name):
        raise ValueError(
            f"unknown robot {name!r}; valid robots: {', '.join(sorted(ROBOTS))}, or a path to an MJCF/URDF file"
        )
    return _cached(name, robot_cfg) or detect_robot(name, robot_cfg).robot


def detect_robot(path: str | Path, robot_cfg: str | Path | None = None):
    """Detect the robot in `path` (see leglab.robots.detect); the result is kept for this process."""
    from .detect import detect
    from .overrides import Overrides

    overrides = Overrides.load(robot_cfg) if robot_cfg else None
    det = detect(path, overrides)
    _DETECTED[_key(path, robot_cfg)] = det.robot
    return det


def _key(path, robot_cfg) -> tuple:
    files = [Path(p) for p in (path, robot_cfg) if p]
    return tuple((str(f.resolve()), f.stat().st_mtime_ns if f.exists() else 0) for f in files)


def _cached(path, robot_cfg) -> RobotCfg | None:
    if not Path(path).exists():
        raise FileNotFoundError(f"no robot file {path}")
    return _DETECTED.get(_key(path, robot_cfg))


def register_robot(robot: RobotCfg) -> RobotCfg:
    """Make `robot` known by its name to every command of this process."""
    ROBOTS[robot.name] = robot
    return robot


__all__ = ["ROBOTS", "RobotCfg", "detect_robot", "get_robot", "is_robot_path", "register_robot"]
