"""What a reward or observation term may read of the task: one explicit state object per env step.

The env fills a `TaskState` after every step (and reset); terms are plain functions of it and never
see the env. Tests build one with `TaskState.blank(...)` and the fields they care about.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np


@dataclass
class TaskState:
    dt: float
    """env step [s]"""
    cmd: np.ndarray
    """(N, 3) body-frame velocity command vx [m/s], vy [m/s], yaw rate [rad/s]"""
    period_scale: np.ndarray
    """(N,) gait period command [× nominal]"""
    amplitude_scale: np.ndarray
    """(N,) feedforward amplitude command [× nominal]"""
    gait_onehot: np.ndarray
    """(N, G) the commanded gait"""
    q: np.ndarray
    """(N, J) joint angles [rad]"""
    q0: np.ndarray
    """(J,) default pose [rad]"""
    dq: np.ndarray
    """(N, J) joint velocities [rad/s]"""
    last_dq: np.ndarray
    """(N, J) joint velocities one step earlier [rad/s]"""
    feedback: np.ndarray
    """(N, J) the learned part of the joint targets [rad]"""
    last_feedback: np.ndarray
    """(N, J) the same one step earlier [rad]"""
    a_ff: np.ndarray
    """(N, J) the gait's feedforward [rad]"""
    last_a_ff: np.ndarray
    """(N, J) the same one step earlier [rad]"""
    torques: np.ndarray
    """(N, J) actuator torques [N·m]"""
    phase: np.ndarray
    """(N, F) each leg's gait phase in [0, 1)"""
    lift: np.ndarray
    """(N, F) each leg's reference lift, as swing-joint flexion [rad]"""
    desired_contacts: np.ndarray
    """(N, F) feet the gait wants on the ground"""
    contacts: np.ndarray
    """(N, F) feet on the ground"""
    first_contact: np.ndarray
    """(N, F) feet that touched down this step"""
    last_air_time: np.ndarray
    """(N, F) each foot's air time before this step [s]"""
    foot_force: np.ndarray
    """(N, F) touch-sensor force on each foot [N]"""
    foot_vel: np.ndarray
    """(N, F, 3) world velocity of each foot over the last step [m/s]"""
    feet_trunk: np.ndarray | None
    """(N, F, 3) foot positions in the trunk frame [m]; None unless an active term reads it
    (core.imitation.READS_FEET)"""
    ref_feet_trunk: np.ndarray | None
    """(N, F, 3) the reference motion's foot positions in the trunk frame [m]; likewise"""
    undesired_contacts: np.ndarray
    """(N, C) links that should not touch the ground and do"""
    base_lin_vel: np.ndarray
    """(N, 3) trunk velocity in its own frame [m/s]"""
    base_ang_vel: np.ndarray
    """(N, 3) trunk angular velocity in its own frame [rad/s]"""
    world_lin_vel: np.ndarray
    """(N, 3) trunk velocity in the world frame [m/s]"""
    projected_gravity: np.ndarray
    """(N, 3) gravity direction in the trunk frame"""
    height: np.ndarray
    """(N,) trunk height [m]"""
    base_height: float
    """nominal trunk height [m]"""
    yaw: np.ndarray
    """(N,) heading [rad]"""
    heading_target: np.ndarray
    """(N,) the heading the command asks for: start heading + integrated yaw-rate command [rad]"""
    friction: np.ndarray
    """(N,) foot-ground friction μ of each world"""
    dr_params: np.ndarray | None = None
    """(N, k) domain randomization's drawn values (core.randomization), None while it is off"""
    height_scan: np.ndarray | None = None
    """(N, F × 5) each foot's height above the ground under it and 0.1 m ahead, behind, left and right of it
    (trunk-heading frame) [m], None unless `EnvCfg.height_scan`"""
    height_map: np.ndarray | None = None
    """(N, points) the trunk's height above the ground at a grid of points around it (trunk-heading frame),
    less its standing height [m], None unless `EnvCfg.height_map`"""

    @property
    def num_envs(self) -> int:
        return self.cmd.shape[0]

    @staticmethod
    def blank(n: int = 2, joints: int = 12, feet: int = 4, gaits: int = 6, **values) -> TaskState:
        """A robot at rest on flat ground, upright, with zero command; `values` override fields."""
        z = lambda *shape: np.zeros((n, *shape), np.float32)  # noqa: E731
        base = dict(
            dt=0.02,
            cmd=z(3),
            period_scale=np.ones(n, np.float32),
            amplitude_scale=np.ones(n, np.float32),
            gait_onehot=z(gaits),
            q=z(joints),
            q0=np.zeros(joints, np.float32),
            dq=z(joints),
            last_dq=z(joints),
            feedback=z(joints),
            last_feedback=z(joints),
            a_ff=z(joints),
            last_a_ff=z(joints),
            torques=z(joints),
            phase=z(feet),
            lift=z(feet),
            desired_contacts=np.ones((n, feet), bool),
            contacts=np.ones((n, feet), bool),
            first_contact=np.zeros((n, feet), bool),
            last_air_time=z(feet),
            foot_force=z(feet),
            foot_vel=z(feet, 3),
            feet_trunk=z(feet, 3),
            ref_feet_trunk=z(feet, 3),
            undesired_contacts=np.zeros((n, feet), bool),
            base_lin_vel=z(3),
            base_ang_vel=z(3),
            world_lin_vel=z(3),
            projected_gravity=np.tile(np.array([0, 0, -1.0], np.float32), (n, 1)),
            height=np.full(n, 0.27, np.float32),
            base_height=0.27,
            yaw=z(),
            heading_target=z(),
            friction=np.ones(n, np.float32),
        )
        unknown = set(values) - {f.name for f in fields(TaskState)}
        if unknown:
            raise ValueError(f"TaskState has no field {sorted(unknown)}")
        return TaskState(**(base | values))
