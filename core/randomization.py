"""Domain randomization (seed 002, Table 3): per-world model fields and faults, drawn at every reset.

Each range is a switch: None turns that randomization off. Model fields are made per world with
`mujoco.batch.Batch.expand` (one copy of the field per world; the rest of the model stays shared). The
critic sees every drawn value (`privileged`); the actor sees only its noisy observations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .sim import BatchSim

REFERENCE_MASS_KG = 15.0
"""the robot mass Table 3's added-mass and CoM ranges apply to as given (the built-in quadruped's; the paper
does not give Zerith1's); a robot of mass m gets them × m / 15 (CoM × (m / 15)^(1/3))"""

Range = tuple[float, float] | None


@dataclass
class DRCfg:
    enabled: bool = False
    """the master switch (`--dr`)"""
    friction: Range = (0.1, 1.5)
    """foot-ground sliding friction μ (replaces EnvCfg.friction while enabled)"""
    restitution: Range = (0.0, 0.25)
    """foot-ground coefficient of restitution (through the contact's damping ratio)"""
    base_mass_kg: Range = (-2.0, 5.0)
    """mass added to the trunk [kg], scaled to the robot's mass"""
    com_offset_m: Range = (-0.07, 0.1)
    """trunk centre-of-mass offset along each axis [m], scaled to the robot's size"""
    link_mass_scale: Range = (0.8, 1.4)
    """every other body's mass (and inertia) × this"""
    kp_scale: Range = (0.85, 1.15)
    """each joint's PD stiffness × this"""
    kd_scale: Range = (0.85, 1.15)
    """each joint's PD damping × this"""
    delay_s: Range = (0.0, 0.040)
    """action delay [s]: whole control steps plus the physics-step remainder"""
    push_interval_s: float | None = 5.0
    """time between pushes [s] (None: no pushes)"""
    push_vel: float = 0.4
    """a push adds a velocity drawn uniformly in ±this to the trunk, along x and y [m/s]"""
    noise_gyro: float = 0.2
    """uniform noise on the actor's gyro [rad/s]"""
    noise_joint_pos: float = 0.01
    """uniform noise on the actor's joint positions [rad]"""
    noise_joint_vel: float = 1.5
    """uniform noise on the actor's joint velocities [rad/s]"""

    def validate(self) -> None:
        for name in ("friction", "restitution", "link_mass_scale", "kp_scale", "kd_scale", "delay_s"):
            r = getattr(self, name)
            if r is not None and not (len(r) == 2 and r[0] <= r[1] and r[0] >= 0):
                raise ValueError(f"dr.{name} must be a range (low, high) with 0 <= low <= high, got {r}")
        if self.restitution is not None and self.restitution[1] >= 1:
            raise ValueError(f"dr.restitution must stay below 1, got {self.restitution}")
        if self.push_interval_s is not None and not self.push_interval_s > 0:
            raise ValueError(f"dr.push_interval_s must be positive [s], got {self.push_interval_s}")


def damping_ratio(restitution: np.ndarray) -> np.ndarray:
    """The damping ratio of a mass-spring contact whose bounce keeps this fraction of the impact speed."""
    e = np.clip(restitution, 1e-6, 1.0)
    log = np.log(e)
    return np.where(restitution <= 1e-6, 1.0, -log / np.sqrt(np.pi**2 + log**2))


class DomainRandomizer:
    """Draws a world's physics at its reset and applies delays, pushes and observation noise."""

    def __init__(self, cfg: DRCfg, sim: BatchSim, foot_geoms: list[int], floor_geoms: list[int], rng):
        cfg.validate()
        self.cfg, self.sim, self.rng = cfg, sim, rng
        m, n = sim.model, sim.num_worlds
        self.n, self.nj = n, m.nu
        self.trunk = int(m.jnt_bodyid[0])
        mass = float(m.body_subtreemass[self.trunk])
        self.mass_scale = mass / REFERENCE_MASS_KG
        self.contact_geoms = foot_geoms + floor_geoms
        b = sim.batch
        # only the fields a switched-on range needs become per-world copies
        self.solref = b.expand("geom_solref") if cfg.restitution else None
        need_mass = cfg.base_mass_kg is not None or cfg.link_mass_scale is not None
        self.body_mass = b.expand("body_mass") if need_mass else None
        self.body_inertia = b.expand("body_inertia") if cfg.link_mass_scale else None
        self.body_ipos = b.expand("body_ipos") if cfg.com_offset_m else None
        need_gains = cfg.kp_scale is not None or cfg.kd_scale is not None
        self.gainprm = b.expand("actuator_gainprm") if need_gains else None
        self.biasprm = b.expand("actuator_biasprm") if need_gains else None
        self.mass0, self.inertia0 = m.body_mass.copy(), m.body_inertia.copy()
        self.ipos0, self.kp0, self.kd0 = (
            m.body_ipos.copy(),
            m.actuator_gainprm[:, 0].copy(),
            -m.actuator_biasprm[:, 2],
        )
        links = np.ones(m.nbody, bool)
        links[[0, self.trunk]] = False
        self.links = np.flatnonzero(links)
        # the drawn values, nominal until a reset draws them
        self.restitution = np.zeros(n, np.float32)
        self.added_mass = np.zeros(n, np.float32)
        self.com_offset = np.zeros((n, 3), np.float32)
        self.link_scale = np.ones((n, self.links.size), np.float32)
        self.kp_scale = np.ones((n, self.nj), np.float32)
        self.kd_scale = np.ones((n, self.nj), np.float32)
        self.delay = np.zeros(n, np.float32)
        self.push = np.zeros((n, 2), np.float32)
        """the last push each world got [m/s]"""
        self.next_push = np.full(n, np.inf)
        dec = sim.decimation
        most = cfg.delay_s[1] if cfg.delay_s else 0.0
        self.physics_dt = float(m.opt.timestep)
        self.max_delay_sub = int(round(most / self.physics_dt))
        self.history = None
        if self.max_delay_sub:
            # targets of this and the last few control steps; substep s of a world delayed by D physics steps
            # applies the target of the control step it falls in, D substeps earlier
            self.history = np.zeros((self.max_delay_sub // dec + 2, n, self.nj), np.float32)

    def _u(self, r: Range, shape) -> np.ndarray:
        return self.rng.uniform(r[0], r[1], shape).astype(np.float32)

    def draw(self, ids: np.ndarray, time_s: np.ndarray) -> None:
        """New physics for worlds `ids` (at their reset; `time_s` their clocks, for the push schedule)."""
        c, k = self.cfg, ids.size
        if k == 0:
            return
        if c.restitution:
            self.restitution[ids] = self._u(c.restitution, k)
            zeta = damping_ratio(self.restitution[ids])
            for g in self.contact_geoms:
                self.solref[ids, g, 1] = zeta
        if c.base_mass_kg:
            self.added_mass[ids] = self._u(c.base_mass_kg, k) * self.mass_scale
        if c.link_mass_scale:
            self.link_scale[ids] = self._u(c.link_mass_scale, (k, self.links.size))
            self.body_mass[np.ix_(ids, self.links)] = self.mass0[self.links] * self.link_scale[ids]
            self.body_inertia[np.ix_(ids, self.links)] = (
                self.inertia0[self.links] * self.link_scale[ids][..., None]
            )
        if self.body_mass is not None:
            self.body_mass[ids, self.trunk] = self.mass0[self.trunk] + self.added_mass[ids]
        if c.com_offset_m:
            self.com_offset[ids] = self._u(c.com_offset_m, (k, 3)) * self.mass_scale ** (1 / 3)
            self.body_ipos[ids, self.trunk] = self.ipos0[self.trunk] + self.com_offset[ids]
        if c.kp_scale:
            self.kp_scale[ids] = self._u(c.kp_scale, (k, self.nj))
        if c.kd_scale:
            self.kd_scale[ids] = self._u(c.kd_scale, (k, self.nj))
        if self.gainprm is not None:
            kp = self.kp0 * self.kp_scale[ids]
            self.gainprm[ids, :, 0] = kp
            self.biasprm[ids, :, 1] = -kp
            self.biasprm[ids, :, 2] = -self.kd0 * self.kd_scale[ids]
        if c.delay_s:
            self.delay[ids] = np.round(self._u(c.delay_s, k) / self.physics_dt) * self.physics_dt
        if c.push_interval_s:
            self.next_push[ids] = time_s + c.push_interval_s
            self.push[ids] = 0.0

    def start_targets(self, ids: np.ndarray, targets: np.ndarray) -> None:
        """A reset world has no earlier targets: it holds its first ones."""
        if self.history is not None:
            self.history[:, ids] = targets

    def substep_targets(self, targets: np.ndarray):
        """None without delays, else a function substep → the ctrl every world applies in it."""
        if self.history is None:
            return None
        h = self.history
        h[1:] = h[:-1].copy()
        h[0] = targets
        dec, rows = self.sim.decimation, np.arange(self.n)
        lag = np.rint(self.delay / self.physics_dt).astype(np.int64)

        def at(s: int) -> np.ndarray:
            # substep s of this control step applies what was commanded `lag` substeps before it
            back = (lag - s + dec - 1) // dec
            return h[np.minimum(back, len(h) - 1), rows]

        return at

    def apply_pushes(self, time_s: np.ndarray) -> np.ndarray:
        """Push the worlds whose push is due (adds to the trunk's planar velocity); their ids."""
        c = self.cfg
        if not c.push_interval_s:
            return np.zeros(0, np.int64)
        due = np.flatnonzero(time_s >= self.next_push)
        if due.size:
            self.push[due] = self.rng.uniform(-c.push_vel, c.push_vel, (due.size, 2))
            self.sim.qvel[due, :2] += self.push[due]
            self.next_push[due] = time_s[due] + c.push_interval_s
        return due

    def noisy(self, obs: np.ndarray, layout) -> np.ndarray:
        """The actor's observation (laid out by `layout`, an ObsLayout) with sensor noise on the gyro and the
        joints, in each term's units before its scale; the critic's copy stays clean."""
        obs = obs.copy()
        c = self.cfg
        for name, scale in (
            ("base_ang_vel", c.noise_gyro),
            ("joint_pos", c.noise_joint_pos),
            ("joint_vel", c.noise_joint_vel),
        ):
            if scale:
                cols = layout.slice(name)
                term_scale = np.asarray(next(t.scale for t in layout.terms if t.name == name), np.float32)
                noise = self.rng.uniform(-scale, scale, (obs.shape[0], cols.stop - cols.start))
                obs[:, cols] += noise.astype(np.float32) * term_scale
        return obs

    def privileged(self) -> np.ndarray:
        """Every drawn value per world (N, k), for the critic."""
        return np.concatenate(
            [
                self.restitution[:, None],
                self.added_mass[:, None],
                self.com_offset,
                self.link_scale - 1.0,
                self.kp_scale - 1.0,
                self.kd_scale - 1.0,
                self.delay[:, None] * 10.0,
                self.push,
            ],
            axis=1,
        ).astype(np.float32)
