"""The velocity-tracking task as an rsl_rl VecEnv over a BatchSim.

One `step`: actions → joint targets → physics → state → rewards → terminations → resets → observations.
Everything is numpy on the CPU; tensors are made once per step at the boundary. Joint and foot counts
come from the robot.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from ..robots import get_robot
from . import gaits, imitation, sensing
from .commands import VelocityCommand
from .config import EnvCfg
from .ground import Ground, to_world
from .observations import ACTOR_TERMS, DR_TERMS, MAP_TERMS, PRIVILEGED_TERMS, SCAN_TERMS, ObsLayout
from .randomization import DomainRandomizer
from .rewards import build_terms
from .sim import BatchSim, LoopCloser, build_model, mujoco_id
from .state import TaskState
from .stride import StrideMap
from .terrain import GRID


def yaw_of(quat: np.ndarray) -> np.ndarray:
    """Heading about world z [rad] of MuJoCo wxyz quaternions (..., 4)."""
    w, x, y, z = np.moveaxis(quat, -1, 0)
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def projected_gravity(quat: np.ndarray) -> np.ndarray:
    """Gravity direction in the body frame, from MuJoCo wxyz quaternions (N, 4)."""
    w, x, y, z = quat.T
    return -np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1)


class VelocityEnv(VecEnv):
    def __init__(self, cfg: EnvCfg, device: str = "cpu"):
        cfg.validate()
        self.cfg = cfg
        self.device = device
        self.robot = get_robot(cfg.robot, cfg.robot_cfg)
        self.gait_names = gaits.gait_names_for(self.robot.num_feet)
        """the gaits this robot's leg count has; a gait index points into it"""
        self.rng = np.random.default_rng(cfg.seed)
        self._make_ground()
        self.friction = self.rng.uniform(*self.friction_range, cfg.num_envs).astype(np.float32)
        self._build_sim()
        self.num_envs = cfg.num_envs
        self.num_actions = self.robot.num_joints
        self.dt = self.sim.dt
        self.max_episode_length = int(round(cfg.episode_s / self.dt))
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long)
        self.command = VelocityCommand(cfg.commands, self.num_envs, cfg.gait, self.gait_names, self.rng)
        self.command.heading_mode = (
            cfg.terrain == GRID if cfg.commands.heading is None else cfg.commands.heading
        )
        fade = cfg.action.start_fade
        self.start_fade = bool(cfg.commands.gaits) if fade is None else fade
        """a reset fades the feedforward in from standing (`ActionCfg.start_fade`, resolved)"""
        self.gait_offsets, self.gait_duty = gaits.gait_tables(self.gait_names, self.robot.num_feet)
        self.gait_lift = gaits.gait_lifts(self.gait_names, self.robot.num_feet)
        self.gait_period = np.array([self.cfg.action.period_for(g) for g in self.gait_names], np.float32)
        """nominal period of each gait [s], indexed like the gait tables"""
        self.gait_lead = np.array([self.cfg.action.lead_for(g) for g in self.gait_names], np.float32)
        """(G,) each gait's feedforward lead [cycles] (`ActionCfg.phase_lead`, `gait_phase_leads`)"""
        conditioned = bool(cfg.commands.gaits)
        self.gait_stride = np.array(
            [self.cfg.action.stride_for(g, conditioned) for g in self.gait_names], np.float32
        )
        """(G,) each gait's stride gain (`ActionCfg.stride`, `gait_strides`)"""

        m = self.sim.model
        self.q0 = np.array(self.robot.default_pose, dtype=np.float32)
        self.min_height = cfg.min_height_for(self.robot.base_height)
        jids = self.joint_ids
        limited = m.jnt_limited[jids].astype(bool)  # a joint without a range is not clipped
        self.q_low = np.where(limited, m.jnt_range[jids, 0], -np.inf).astype(np.float32)
        self.q_high = np.where(limited, m.jnt_range[jids, 1], np.inf).astype(np.float32)
        self.foot_idx = np.concatenate([self.sim.sensor(s) for s in self.robot.foot_sensors])
        self.trunk_idx = self.sim.sensor(self.robot.trunk_sensor)
        self.undesired_idx = np.concatenate(
            [self.sim.sensor(s) for s in self.robot.undesired_contact_sensors] or [np.zeros(0, np.int64)]
        )
        self.gyro_idx = self.sim.sensor("gyro")
        self.linvel_idx = self.sim.sensor("local_linvel")
        rewards = cfg.rewards.on_grid() if cfg.terrain == GRID else cfg.rewards
        self.reward_terms = build_terms(rewards, self.gait_names, self.dt)
        # the feet in the trunk frame cost a kinematics pass per step: only for the terms that read them
        self.needs_feet = any(t.name in imitation.READS_FEET for t in self.reward_terms)
        self.feet_table = (
            imitation.reference_feet_table(m, self.robot, self.sim.qpos0, self.foot_site_ids)
            if self.needs_feet
            else None
        )
        self.stride = StrideMap(m, self.robot, self.sim.qpos0, self.foot_site_ids)

        n, nj, nf = self.num_envs, self.robot.num_joints, self.robot.num_feet
        self.clock = self.rng.random(n).astype(np.float32)
        self.blend = gaits.GaitBlend(
            self.gait_offsets,
            self.gait_duty,
            self.command.gait_idx,
            self.cfg.action.gait_change_cycles,
            self.gait_lead,
            start_fade=self.start_fade,
            stride=self.gait_stride,
            align=self.cfg.action.gait_change_align,
            lift=self.gait_lift,
            start_phase=self.cfg.action.gait_change_phase,
        )
        """each world's offsets and duty, moving to a new gait over `gait_change_cycles` when its gait changes"""
        self.u = np.zeros((n, nj), np.float32)
        self.feedback = np.zeros((n, nj), np.float32)
        self.last_feedback = np.zeros((n, nj), np.float32)
        self.last_dq = np.zeros((n, nj), np.float32)
        self.air_time = np.zeros((n, nf), np.float32)
        self.heading_target = np.zeros(n, np.float32)
        """world-frame heading the command asks for: the start heading plus the integrated yaw-rate command [rad]"""
        self.last_air_time = np.zeros((n, nf), np.float32)
        self.first_contact = np.zeros((n, nf), bool)
        self.episode_sums = {t.name: np.zeros(n, np.float32) for t in self.reward_terms}
        self.unstable_count = 0
        self.step_listeners: list[Callable[[VelocityEnv], None]] = []
        """called after every step with the env (the frame stream subscribes here)"""
        self.last_rewards: dict[str, np.ndarray] = {}
        self._compute_phase()
        self.last_a_ff = self.a_ff
        self.reset_worlds(np.arange(n))
        self.command.sample(np.arange(n))
        self._compute_phase()
        self._read_state()
        self.actor_obs = ObsLayout(ACTOR_TERMS + (MAP_TERMS if cfg.height_map else ()), self.state)
        self.privileged_obs = ObsLayout(
            PRIVILEGED_TERMS
            + (DR_TERMS if self.dr is not None else ())
            + (SCAN_TERMS if cfg.height_scan else ()),
            self.state,
        )
        """the critic sees the actor's observation, then these"""
        self._obs = self._observations()

    def obs_slice(self, name: str) -> slice:
        """The actor observation's columns of term `name` (see core.observations)."""
        return self.actor_obs.slice(name)

    # -- the gait clock and the feedforward --------------------------------------------------------
    def _make_ground(self) -> None:
        """The preset terrain, or the terrain grid (with the level curriculum on 'grid') of `cfg.terrain`."""
        self.ground = Ground(self.cfg, self.rng)
        self.terrain, self.grid, self.levels = self.ground.preset, self.ground.grid, self.ground.levels

    def terrain_spec(self) -> dict | None:
        """The ground as JSON, for a recording (None on a preset)."""
        return self.ground.spec()

    def tiles_of(self, worlds: np.ndarray) -> np.ndarray | None:
        """(k, 2) the tile (row = level, column) each of `worlds` started its episode on; None off a grid."""
        return self.ground.tiles_of(worlds)

    def terrain_controls(self) -> list:
        """The page's terrain controls (on a curriculum grid; none otherwise)."""
        return self.ground.controls()

    def send_to(self, worlds: np.ndarray, kind: str | None = None, level: float | None = None) -> int:
        """Move worlds to a terrain type and/or level of the curriculum grid and restart them there (the
        page's terrain controls); returns how many moved."""
        worlds = np.asarray(worlds, np.int64)
        self.ground.move(worlds, kind, level)
        self.reset_now(worlds)
        return int(worlds.size)

    @property
    def friction_range(self) -> tuple[float, float]:
        d = self.cfg.dr
        return tuple(d.friction) if d.enabled and d.friction else tuple(self.cfg.friction)

    def _build_sim(self) -> None:
        """(Re)build the batched physics on `self.terrain`; the model's layout never changes with the terrain."""
        model = build_model(self.robot, self.terrain, self.grid)
        self.sim = BatchSim(self.robot, self.cfg.num_envs, self.cfg.decimation, self.cfg.nthread, model)
        if self.terrain.friction is not None:
            self.friction[:] = self.terrain.friction
        # domain randomisation: foot friction per world (feet have priority, so theirs is used)
        self._foot_geom_ids = np.array([mujoco_id(model, "geom", s) for s in self.robot.foot_geoms])
        self._friction_field = self.sim.batch.expand("geom_friction")
        self._friction_field[:, self._foot_geom_ids, 0] = self.friction[:, None]
        self.joint_ids = self.robot.joint_ids(model)
        """the actuated joints' ids, in action order"""
        self.qadr = model.jnt_qposadr[self.joint_ids]
        self.vadr = model.jnt_dofadr[self.joint_ids]
        """qpos and qvel columns of the actuated joints, in action order (a closed chain's passive joints and
        the joints a detected robot holds sit among them)"""
        self.loops = LoopCloser(model, self.joint_ids)
        self.site_xpos = self.sim.batch.bind("site_xpos")
        self.foot_site_ids = [mujoco_id(model, "site", s) for s in self.robot.foot_sites]
        self.trunk_body = int(model.jnt_bodyid[0])
        self.foot_pos = self.site_xpos[:, self.foot_site_ids].astype(np.float32)
        """world positions of the feet (N, feet, 3) [m]"""
        self.foot_vel = np.zeros_like(self.foot_pos)
        """world velocities of the feet over the last env step (N, feet, 3) [m/s]"""
        self.dr = None
        if self.cfg.dr.enabled:
            floor = [mujoco_id(model, "geom", self.robot.floor_geom)]
            self.dr = DomainRandomizer(self.cfg.dr, self.sim, self._foot_geom_ids.tolist(), floor, self.rng)

    def set_terrain(self, name: str) -> None:
        """Move every world onto another terrain (a curriculum stage); all worlds restart."""
        self.cfg.terrain, self.cfg.terrain_level = name, None
        self._make_ground()
        self.friction = self.rng.uniform(*self.friction_range, self.num_envs).astype(np.float32)
        self._build_sim()
        self.reset_now(np.arange(self.num_envs))

    @property
    def period(self) -> np.ndarray:
        return self.gait_period[self.command.gait_idx] * self.command.period_scale

    def _compute_phase(self) -> None:
        b = self.blend
        b.update(self.command.gait_idx, self.clock)
        self.phase = gaits.leg_phases(self.clock, b.offsets)
        self.duty = b.duty
        self.desired_contacts = b.desired_contact(self.phase)
        a = self.cfg.action
        amp = a.amplitude * self.command.amplitude_scale * b.gain * b.lift
        # the reference runs ahead of the schedule it is judged by, so PD-driven feet meet it on time
        if np.all(
            b.lead == np.float32(a.phase_lead)
        ):  # every world at the one lead: a scalar, as it always was
            ref_phase = np.mod(self.phase + a.phase_lead, 1.0) if a.phase_lead else self.phase
        else:
            ref_phase = np.mod(self.phase + b.lead[:, None], 1.0)
        self.lift = gaits.swing_lift(ref_phase, self.duty, a.swing_lead) * amp[:, None]
        """each foot's reference lift, as swing-joint flexion [rad] (the imitation reference reads it)"""
        self.a_ff = gaits.lift_to_joints(self.lift, self.robot.leg_of_joint, self.robot.joint_dirs)
        self.stride_feet = None
        """each foot's planar offset along the reference stride (N, legs, 2) [m], None without a stride"""
        if self.gait_stride.any():
            cmd, gain = self.command.cmd, b.gain * b.stride
            self.stride_feet = self.stride.foot_offsets(ref_phase, self.duty, self.period, cmd, gain)
            self.a_ff += self.stride.offsets(self.stride_feet)

    def joint_targets(self, u: np.ndarray) -> np.ndarray:
        """Map the policy output u (N, joints) to PD targets; sets `feedback`, the learned part [rad]."""
        a = self.cfg.action
        if a.kind == "instruction":
            self.feedback = a.bound * np.tanh(u)
            target = self.q0 + self.a_ff + self.feedback
        else:
            self.feedback = a.joint_scale * np.clip(u, -10.0, 10.0)
            target = self.q0 + self.feedback
        return np.clip(target, self.q_low, self.q_high)

    # -- VecEnv ------------------------------------------------------------------------------------
    def get_observations(self) -> TensorDict:
        return self._obs

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        u = actions.detach().cpu().numpy().astype(np.float32, copy=False)
        if u.shape != (self.num_envs, self.num_actions):
            raise ValueError(f"actions must have shape {(self.num_envs, self.num_actions)}, got {u.shape}")
        u = np.nan_to_num(u, nan=0.0, posinf=0.0, neginf=0.0)
        self.last_feedback = self.feedback
        self.u = u
        self.sim.ctrl[:] = targets = self.joint_targets(u)
        delayed = None if self.dr is None else self.dr.substep_targets(targets)
        unstable = self.sim.step(delayed)
        if self.dr is not None:  # legged_gym's pushes: a kick to the trunk after the physics step
            self.dr.apply_pushes(self.sim.time)
        foot_pos = self.site_xpos[:, self.foot_site_ids].astype(np.float32)
        self.foot_vel = (foot_pos - self.foot_pos) / self.dt
        self.foot_vel[unstable] = 0.0
        self.foot_pos = foot_pos

        cycles = self.dt / self.period
        self.clock = np.mod(self.clock + cycles, 1.0).astype(np.float32)
        self.blend.advance(cycles)
        self.command.tick(self.dt)
        self.command.steer(self.yaw)
        self.heading_target = self.heading_target + self.command.cmd[:, 2] * self.dt
        self.episode_length_buf += 1
        self.last_a_ff = self.a_ff
        self.last_dq = self.dq
        self._compute_phase()
        self._read_state()
        self.ground.track(self.cmd, self.base_lin_vel, self.yaw, self.dt)

        reward = np.zeros(self.num_envs, np.float32)
        self.last_rewards = {}
        g = self.command.gait_idx
        for term in self.reward_terms:
            r = (term(self.state) * term.weights[g]).astype(np.float32)
            r[unstable] = 0.0
            self.last_rewards[term.name] = r
            self.episode_sums[term.name] += r
            reward += r
        reward *= self.cfg.rewards.scale
        if not np.isfinite(reward).all():
            bad = [k for k, r in self.last_rewards.items() if not np.isfinite(r).all()]
            raise ValueError(f"reward terms {bad} gave NaN or inf in worlds whose physics is sound")

        terminated = (self.sensordata[:, self.trunk_idx[0]] > 1.0) | (self.up_z < self.cfg.max_tilt_cos)
        terminated |= self.height < self.min_height
        faults, off = self.ground.faults(self.height, self.world_lin_vel, self.sim.qpos[:, :2])
        if faults.any():  # fell through or launched: reset and counted as unstable
            unstable = np.union1d(unstable, np.flatnonzero(faults))
        terminated |= faults | off
        if self.cfg.reference_termination:  # DeepMimic's early termination: strayed from the reference
            strayed = np.sqrt(np.mean(np.square(self.q0 + self.a_ff - self.q), axis=1))
            terminated |= strayed > self.cfg.reference_termination
        terminated[unstable] = True
        time_out = self.episode_length_buf.numpy() >= self.max_episode_length
        done = terminated | time_out
        self.terminated, self.time_out = terminated, time_out
        extras: dict = {"time_outs": torch.from_numpy(time_out & ~terminated)}
        ids = np.flatnonzero(done)
        if ids.size:
            self.unstable_count += unstable.size
            extras["episode"] = self._episode_log(ids, unstable.size)
            lived = self.episode_length_buf.numpy()[ids] * self.dt
            timed_out = time_out[ids] & ~terminated[ids]
            self.ground.judge(
                ids, self.sim.qpos[ids, :2], self.cmd[ids, :2], self.yaw[ids], lived, timed_out, self.dt
            )
            self.reset_worlds(ids)
            self.command.sample(ids)
            self._compute_phase()
            if self.cfg.reference_start:
                self._start_on_reference(ids)
            self._read_state()
        self._obs = self._observations()
        for listener in self.step_listeners:
            listener(self)
        return self._obs, torch.from_numpy(reward), torch.from_numpy(done), extras

    def _episode_log(self, ids: np.ndarray, n_unstable: int) -> dict:
        secs = np.maximum(self.episode_length_buf.numpy()[ids] * self.dt, self.dt)
        log = {f"Episode_Reward/{k}": float(np.mean(v[ids] / secs)) for k, v in self.episode_sums.items()}
        for v in self.episode_sums.values():
            v[ids] = 0.0
        log["Episode_Termination/fall"] = float(np.sum(self.terminated[ids]))
        log["Episode_Termination/time_out"] = float(np.sum(self.time_out[ids] & ~self.terminated[ids]))
        log["Episode_Termination/unstable"] = float(n_unstable)
        log["Metrics/unstable_resets_total"] = float(self.unstable_count)
        log |= self.ground.log()
        return log

    # -- state -------------------------------------------------------------------------------------
    def reset_worlds(self, ids: np.ndarray) -> None:
        k = ids.size
        if k == 0:
            return
        qpos = np.tile(self.sim.qpos0, (k, 1))
        qpos[:, 2] = self.robot.base_height + 0.03 + self.terrain.roughness_cm / 100.0
        self.ground.spawn(ids, qpos, self.rng)
        yaw = self.rng.uniform(-np.pi, np.pi, k)
        qpos[:, 3], qpos[:, 6] = np.cos(yaw / 2), np.sin(yaw / 2)
        qpos[:, self.qadr] = self.q0 + self.rng.uniform(-0.1, 0.1, (k, self.robot.num_joints))
        qvel = self.rng.uniform(-0.2, 0.2, (k, self.sim.model.nv))
        self.loops.close(qpos, qvel)
        self.sim.set_state(ids, qpos, qvel)
        self.sim.ctrl[ids] = qpos[:, self.qadr]
        self.foot_pos[ids] = self.site_xpos[ids][:, self.foot_site_ids]
        self.episode_length_buf[torch.from_numpy(ids)] = 0
        self.clock[ids] = self.rng.random(k)
        self.blend.snap(ids)
        self.feedback[ids] = 0.0
        self.last_feedback[ids] = 0.0
        self.u[ids] = 0.0
        self.air_time[ids] = 0.0
        self.heading_target[ids] = yaw
        if self.dr is not None:
            self.friction[ids] = self.rng.uniform(*self.friction_range, k)
            self._friction_field[ids[:, None], self._foot_geom_ids[None, :], 0] = self.friction[ids, None]
            self.dr.draw(ids, self.sim.time[ids])
            self.dr.start_targets(ids, qpos[:, self.qadr])

    def _start_on_reference(self, ids: np.ndarray) -> None:
        """DeepMimic's reference state initialisation: worlds `ids` (just reset, at a random phase) start in
        the reference's joint pose at that phase, the trunk moving at the reference's own velocity, the
        command (after `_compute_phase`)."""
        qpos, qvel = self.sim.qpos[ids].copy(), self.sim.qvel[ids].copy()
        qpos[:, self.qadr] = np.clip(self.q0 + self.a_ff[ids], self.q_low, self.q_high)
        self.loops.close(qpos)
        c, yaw = self.command.cmd[ids], self.heading_target[ids]
        qvel[:, :2] = to_world(c[:, :2], yaw)
        qvel[:, 5] = c[:, 2]
        self.sim.set_state(ids, qpos, qvel)
        self.sim.ctrl[ids] = qpos[:, self.qadr]
        self.foot_pos[ids] = self.site_xpos[ids][:, self.foot_site_ids]

    def reset_now(self, ids: np.ndarray) -> TensorDict:
        """Reset worlds `ids` outside a step (a user's Reset, an evaluation's start); return fresh observations."""
        self.reset_worlds(np.asarray(ids, dtype=np.int64))
        return self.observe_now()

    def observe_now(self) -> TensorDict:
        """Re-read everything after the state was written from outside (a reset, a test); fresh observations."""
        self._compute_phase()
        self._read_state()
        self._obs = self._observations()
        return self._obs

    def _read_state(self) -> None:
        """Read the sim into the env's arrays and the terms' `TaskState` (after `_compute_phase`)."""
        s = self.sim
        self.sensordata = s.sensordata
        self.q = s.qpos[:, self.qadr].astype(np.float32)
        self.dq = s.qvel[:, self.vadr].astype(np.float32)
        self.height = self.ground.height_above(s.qpos[:, 2], self.site_xpos, self.foot_site_ids).astype(
            np.float32
        )
        self.projected_gravity = projected_gravity(s.qpos[:, 3:7]).astype(np.float32)
        self.up_z = -self.projected_gravity[:, 2]
        self.base_lin_vel = s.sensordata[:, self.linvel_idx].astype(np.float32)
        self.base_ang_vel = s.sensordata[:, self.gyro_idx].astype(np.float32)
        self.world_lin_vel = s.qvel[:, :3].astype(np.float32)
        self.yaw = yaw_of(s.qpos[:, 3:7]).astype(np.float32)
        self.torques = s.actuator_force.astype(np.float32)
        self.undesired_contacts = s.sensordata[:, self.undesired_idx] > 1.0
        foot_force = s.sensordata[:, self.foot_idx]
        contacts = foot_force > 1.0
        self.first_contact = (self.air_time > 0) & contacts
        self.last_air_time = self.air_time.copy()
        self.air_time = np.where(contacts, 0.0, self.air_time + self.dt).astype(np.float32)
        self.contacts = contacts
        self.cmd = self.command.cmd
        c = self.command
        self.state = TaskState(
            dt=self.dt,
            cmd=self.cmd,
            period_scale=c.period_scale,
            amplitude_scale=c.amplitude_scale,
            gait_onehot=self.blend.weights,
            q=self.q,
            q0=self.q0,
            dq=self.dq,
            last_dq=self.last_dq,
            feedback=self.feedback,
            last_feedback=self.last_feedback,
            a_ff=self.a_ff,
            last_a_ff=self.last_a_ff,
            torques=self.torques,
            phase=self.phase,
            lift=self.lift,
            desired_contacts=self.desired_contacts,
            contacts=contacts,
            first_contact=self.first_contact,
            last_air_time=self.last_air_time,
            foot_force=foot_force,
            foot_vel=self.foot_vel,
            feet_trunk=imitation.feet_in_trunk(
                self.site_xpos[:, self.foot_site_ids], s.xpos[:, self.trunk_body], s.xmat[:, self.trunk_body]
            )
            if self.needs_feet
            else None,
            ref_feet_trunk=imitation.reference_feet(self.feet_table, self.lift, self.stride_feet)
            if self.needs_feet
            else None,
            undesired_contacts=self.undesired_contacts,
            base_lin_vel=self.base_lin_vel,
            base_ang_vel=self.base_ang_vel,
            world_lin_vel=self.world_lin_vel,
            projected_gravity=self.projected_gravity,
            height=self.height,
            base_height=self.robot.base_height,
            yaw=self.yaw,
            heading_target=self.heading_target,
            friction=self.friction,
            dr_params=self.dr.privileged() if self.dr is not None else None,
            height_scan=sensing.height_scan(self.grid, self.yaw, self.site_xpos[:, self.foot_site_ids])
            if self.cfg.height_scan
            else None,
            height_map=sensing.height_map(self.grid, self.yaw, self.sim.qpos[:, :3], self.robot.base_height)
            if self.cfg.height_map
            else None,
        )

    def _observations(self) -> TensorDict:
        clean = self.actor_obs.compute(self.state)
        privileged = self.privileged_obs.compute(self.state)
        self.actor_obs.require_finite(clean)
        self.privileged_obs.require_finite(privileged)
        critic = torch.from_numpy(np.concatenate([clean, privileged], axis=1))
        actor = torch.from_numpy(self.dr.noisy(clean, self.actor_obs) if self.dr is not None else clean)
        groups = {"actor": actor, "critic": critic, "privileged": torch.from_numpy(privileged)}
        return TensorDict(groups, batch_size=[self.num_envs])
