"""The override file `leglab robots inspect` writes and `--robot-cfg FILE` reads back: what to fix in a
detection. Every key is optional; an unknown one is an error that names the file and the valid keys."""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path


@dataclass
class Overrides:
    name: str | None = None
    """the robot's id (default: the file's stem)"""
    trunk: str | None = None
    """the trunk body (default: the free joint's body)"""
    feet: list[str] = field(default_factory=list)
    """the foot bodies (default: the low ends of the jointed chains below the trunk)"""
    legs: list[str] = field(default_factory=list)
    """leg names, one per foot, in the detected order (default: FL, FR, RL, RR; L, R; …)"""
    default_pose: dict[str, float] = field(default_factory=dict)
    """joint → default angle [rad]"""
    kp: dict[str, float] = field(default_factory=dict)
    """joint → PD stiffness [N·m/rad]"""
    kd: dict[str, float] = field(default_factory=dict)
    """joint → PD damping [N·m·s/rad]"""
    torque_limits: dict[str, float] = field(default_factory=dict)
    """joint → torque limit [N·m]"""
    lift: dict[str, float] = field(default_factory=dict)
    """joint → feedforward lift per unit amplitude (the swing shape)"""
    base_height: float | None = None
    """standing trunk height [m] (default: measured by settling)"""
    control: list[str] = field(default_factory=list)
    """held joints (arms, a waist) to put in the action after the legs' joints, instead of holding them"""
    timestep: float | None = None
    """physics step [s] of the task model (default 0.005, the built-ins': the policy step is 4 of them)"""
    collision: str = "mesh"
    """'mesh' keeps collision meshes; 'primitive' fits capsules to them (faster batches)"""

    @staticmethod
    def load(path: str | Path) -> Overrides:
        path = Path(path)
        try:
            d = json.loads(path.read_text())
        except FileNotFoundError:
            raise FileNotFoundError(f"no robot override file {path}") from None
        except (OSError, ValueError) as e:
            raise ValueError(f"{path}: not a JSON robot override file: {e}") from e
        if not isinstance(d, dict):
            raise ValueError(f"{path}: a robot override file holds one JSON object")
        valid = [f.name for f in fields(Overrides)]
        unknown = sorted(set(d) - set(valid))
        if unknown:
            raise ValueError(f"{path}: unknown keys {', '.join(unknown)}; valid keys: {', '.join(valid)}")
        if d.get("collision", "mesh") not in ("mesh", "primitive"):
            raise ValueError(f"{path}: collision must be 'mesh' or 'primitive', got {d['collision']!r}")
        if d.get("timestep") is not None and not (
            isinstance(d["timestep"], int | float) and d["timestep"] > 0
        ):
            raise ValueError(f"{path}: timestep must be a positive number of seconds, got {d['timestep']!r}")
        return Overrides(**d)
