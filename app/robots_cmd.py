"""`leglab robots`: the built-in robots, and what leglab detects in a robot file of your own."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import tyro


@dataclass
class Robots:
    """List the built-in robots, or `leglab robots inspect FILE`: what is detected in an MJCF/URDF file (trunk,
    feet, joint order, default pose, gains, mass, leg count) and why, with an override file to edit and pass back
    with --robot-cfg."""

    action: tyro.conf.Positional[Literal["list", "inspect"]] = "list"
    path: tyro.conf.Positional[Path | None] = None
    """the MJCF or URDF file to inspect"""
    robot_cfg: Path | None = None
    """an override file to apply before printing (as train's --robot-cfg)"""
    out: Path | None = None
    """where to write the override file (default: FILE's folder, <stem>.leglab.json)"""

    def __call__(self) -> None:
        from ..robots import ROBOTS, detect_robot

        if self.action == "list":
            for name, r in sorted(ROBOTS.items()):
                print(f"{name:>10}: {r.num_feet} legs, {r.num_joints} joints ({', '.join(r.legs)})")
            print("or any MJCF/URDF file: `leglab robots inspect FILE`, then `--robot FILE` on any command")
            return
        if self.path is None:
            raise ValueError("give the robot file to inspect: leglab robots inspect FILE")
        from ..robots.detect import write_overrides

        det = detect_robot(self.path, self.robot_cfg)
        print(det.report())
        out = self.out or self.path.with_name(f"{self.path.stem}.leglab.json")
        write_overrides(det, out)
        print(f"wrote {out}: edit it and pass it back with --robot {self.path} --robot-cfg {out}")
