"""Run `policy.onnx` in plain MuJoCo (one MjData, mj_step) from its deploy contract and the model file alone.

Nothing here imports leglab's env, observation, gait or action code: the controller below is what a
deployment on the robot would write from deploy/SCHEMA.md, so a contract that lost a joint order, a scale,
a gain or a dt shows here as a refusal or as a policy that no longer walks.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from .metadata import MetadataError, model_hash, parse_metadata


class Controller:
    """Sensors → observation → ONNX output → joint targets, and the gait clock, for one robot."""

    def __init__(
        self, meta: dict, model: mujoco.MjModel, gait: str | None = None, command: dict | None = None
    ):
        self.meta = meta
        j, g, obs = meta["joints"], meta["gaits"], meta["observation"]
        self.names = list(j["names"])
        self.q0 = np.array(j["default_pose"], np.float64)
        self.low = np.array([-np.inf if v is None else v for v in j["range_low"]])
        self.high = np.array([np.inf if v is None else v for v in j["range_high"]])
        joints = joint_actuators(model, self.names)
        self.qadr = [int(model.jnt_qposadr[jid]) for jid, _ in joints]
        self.vadr = [int(model.jnt_dofadr[jid]) for jid, _ in joints]
        self.act_ids = [act for _, act in joints]
        free = np.flatnonzero(model.jnt_type == mujoco.mjtJoint.mjJNT_FREE)
        if free.size != 1:
            raise MetadataError("robot: the model needs exactly one free joint (the trunk)")
        self.free_q = int(model.jnt_qposadr[free[0]])
        self.gait_names = list(g["names"])
        gait = gait or g["default"]
        if gait not in self.gait_names:
            raise MetadataError(f"gaits: unknown gait {gait!r}; valid gaits: {', '.join(self.gait_names)}")
        self.gait = self.gait_names.index(gait)
        self.offsets = np.array(g["offsets"][self.gait], np.float64)
        self.duty = float(g["duty"][self.gait])
        self.period = float(g["period"][self.gait])
        if g["mapping"]["swing_profile"] != "sqrt_half_sine":
            raise MetadataError(
                f"gaits.mapping.swing_profile {g['mapping']['swing_profile']!r} is not known here"
            )
        fade = g.get("start_fade")  # contracts from before it have none: the gait applies at once
        self.fade_cycles = float(fade["cycles"]) if fade else 0.0
        self.leg_of_joint = np.array(g["mapping"]["leg_of_joint"], np.int64)
        self.joint_dirs = np.array(g["mapping"]["joint_dirs"], np.float64)
        c = meta["commands"]
        self.command = dict(zip(c["names"], c["defaults"], strict=True))
        unknown = set(command or {}) - set(self.command)
        if unknown:
            raise MetadataError(
                f"commands: unknown command {sorted(unknown)}; valid: {', '.join(self.command)}"
            )
        self.command.update(command or {})
        self.action = meta["action"]
        if self.action["type"] not in ("instruction", "joint"):
            raise MetadataError(f"action.type {self.action['type']!r} is not known here (instruction, joint)")
        self.base_height = float(meta["robot"]["base_height"])
        self.terms = obs["terms"]
        self.term_dims = {t["name"]: int(t["dim"]) for t in self.terms}
        for t in self.terms:
            if t["name"] not in OBSERVATIONS:
                raise MetadataError(
                    f"observation.terms: {t['name']!r} is not known here; known: {', '.join(OBSERVATIONS)}"
                )
        self.gyro = sensor_slice(model, "gyro", "observation.terms base_ang_vel")
        self.reset(0.0)

    def reset(self, clock: float) -> None:
        self.clock = clock
        self.feedback = np.zeros(len(self.names))
        self.fade = 0.0 if self.fade_cycles > 0 else 1.0
        """how far the start's fade-in has gone, 0 → 1 (`gaits.start_fade`)"""

    @property
    def gain(self) -> float:
        """The feedforward's gain: a smoothstep of the fade-in after a reset, then 1."""
        s = min(max(self.fade, 0.0), 1.0)
        return s * s * (3.0 - 2.0 * s)

    # -- the gait clock and the feedforward (seed 000's oscillator) --------------------------------
    @property
    def phase(self) -> np.ndarray:
        return np.mod(self.clock + self.offsets, 1.0)

    def desired_contacts(self) -> np.ndarray:
        return (self.phase < self.duty) | (self.gain < 0.5)

    @property
    def ff_phase(self) -> np.ndarray:
        """The feedforward's phase: `phase_leads[gait]` cycles ahead of the schedule (older contracts: one
        `phase_lead` for every gait, or none: 0)."""
        g = self.meta["gaits"]
        lead = g["phase_leads"][self.gait] if "phase_leads" in g else g.get("phase_lead", 0.0)
        return np.mod(self.phase + lead, 1.0)

    def feedforward(self) -> np.ndarray:
        lead, ph = self.meta["gaits"]["swing_lead"], self.ff_phase
        start = self.duty - lead if self.duty < 1.0 else 1.0
        s = np.clip((ph - start) / max(1.0 - start, 1e-6), 0.0, 1.0)
        lift = np.where(ph >= start, np.sqrt(np.sin(np.pi * s)), 0.0)
        g = self.meta["gaits"]
        # per-gait lifts, in `names` order; a contract from before them lifts every gait the same
        lift *= (
            g["amplitude"]
            * g.get("lifts", [1.0] * len(self.gait_names))[self.gait]
            * self.command["amplitude_scale"]
        )
        return (lift[self.leg_of_joint] * self.joint_dirs + self.stride()) * self.gain

    def stride(self) -> np.ndarray:
        st = self.meta["gaits"].get("stride") or {"gain": 0.0}  # a contract from before strides has none
        # per-gait gains, in `names` order; a contract from before them has one gain for every gait
        gain = st["gains"][self.gait] if "gains" in st else st["gain"]
        if not gain or self.duty >= 1.0:
            return np.zeros(len(self.names))
        if st["profile"] != "linear_stance_cosine_swing":
            raise MetadataError(f"gaits.stride.profile {st['profile']!r} is not known here")
        feet, c = np.array(st["feet"], np.float64), self.command
        stance_s = self.period * c["period_scale"] * self.duty * gain
        length_x = (c["vx"] - c["yaw"] * feet[:, 1]) * stance_s
        length_y = (c["vy"] + c["yaw"] * feet[:, 0]) * stance_s
        ph = self.ff_phase
        s = np.clip((ph - self.duty) / (1.0 - self.duty), 0.0, 1.0)
        p = np.where(ph < self.duty, 0.5 - ph / self.duty, -0.5 + 0.5 * (1.0 - np.cos(np.pi * s)))
        return np.concatenate([p * length_x, p * length_y]) @ np.array(st["joints"], np.float64)

    def advance(self) -> None:
        dt = self.meta["control"]["control_dt"]
        cycles = dt / (self.period * self.command["period_scale"])
        self.clock = float(np.mod(self.clock + cycles, 1.0))
        if self.fade_cycles > 0:
            self.fade = min(self.fade + cycles / self.fade_cycles, 1.0)

    # -- observation and action --------------------------------------------------------------------
    def observe(self, data: mujoco.MjData) -> np.ndarray:
        parts = [np.asarray(OBSERVATIONS[t["name"]](self, data), np.float64) * t["scale"] for t in self.terms]
        return np.concatenate(parts).astype(np.float32)

    def act(self, u: np.ndarray) -> np.ndarray:
        u = np.nan_to_num(np.asarray(u, np.float64), nan=0.0, posinf=0.0, neginf=0.0)
        a = self.action
        if a["type"] == "instruction":
            self.feedback = a["bound"] * np.tanh(u)
            target = self.q0 + self.feedforward() + self.feedback
        else:
            self.feedback = a["scale"] * np.clip(u, -a["clip"], a["clip"])
            target = self.q0 + self.feedback
        return np.clip(target, self.low, self.high)

    def quat(self, data: mujoco.MjData) -> np.ndarray:
        return data.qpos[self.free_q + 3 : self.free_q + 7]


def _gravity(c: Controller, d: mujoco.MjData) -> np.ndarray:
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, c.quat(d))
    return mat.reshape(3, 3).T @ np.array([0.0, 0.0, -1.0])


OBSERVATIONS = {
    "base_ang_vel": lambda c, d: d.sensordata[c.gyro],
    "projected_gravity": _gravity,
    "velocity_command": lambda c, d: [c.command["vx"], c.command["vy"], c.command["yaw"]],
    "period_scale": lambda c, d: [c.command["period_scale"]],
    "amplitude_scale": lambda c, d: [c.command["amplitude_scale"]],
    "gait": lambda c, d: np.eye(len(c.gait_names))[c.gait],
    "joint_pos": lambda c, d: d.qpos[c.qadr] - c.q0,
    "joint_vel": lambda c, d: d.qvel[c.vadr],
    "last_feedback": lambda c, d: c.feedback,
    "phase_sin": lambda c, d: np.sin(2 * np.pi * c.phase),
    "phase_cos": lambda c, d: np.cos(2 * np.pi * c.phase),
    "feedforward": lambda c, d: c.feedforward(),
    "height_map": lambda c, d: np.full(
        c.term_dims["height_map"], np.clip(d.qpos[c.free_q + 2] - c.base_height, -1.0, 1.0)
    ),  # this check walks on flat ground: the ground is at 0 under every point
}
"""what each observation term of the contract is, computed from MjData and the controller's own state"""


def joint_actuators(
    model: mujoco.MjModel, names: list[str], source: str = "the model"
) -> list[tuple[int, int]]:
    """(joint id, id of the actuator driving it) for each joint the contract names, in policy order."""
    by_joint = {int(model.actuator_trnid[i, 0]): i for i in range(model.nu)}
    out = []
    for name in names:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise MetadataError(f"joints.names: joint {name!r} is not in {source}")
        if jid not in by_joint:
            raise MetadataError(f"joints.names: no actuator of {source} drives joint {name!r}")
        out.append((jid, by_joint[jid]))
    return out


def sensor_slice(model: mujoco.MjModel, name: str, field: str) -> slice:
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)
    if sid < 0:
        raise MetadataError(f"{field}: reads sensor {name!r}, which the model lacks")
    adr = int(model.sensor_adr[sid])
    return slice(adr, adr + int(model.sensor_dim[sid]))


# -- the model and the session ---------------------------------------------------------------------
def load_session(onnx_path: Path):
    """An onnxruntime session and the file's checked contract (read through onnxruntime alone)."""
    import onnxruntime as ort

    path = Path(onnx_path)
    if not path.is_file():
        raise MetadataError(f"no ONNX file at {path}")
    try:
        sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    except Exception as e:
        raise MetadataError(f"{path} is not a readable ONNX file ({type(e).__name__}: {e})") from e
    meta = parse_metadata(sess.get_modelmeta().custom_metadata_map, str(path))
    p = meta["policy"]
    inp = sess.get_inputs()[0]
    if inp.name != p["input"]["name"] or inp.shape[-1] != meta["observation"]["dim"]:
        raise MetadataError(
            f"observation.dim: the contract says {p['input']['name']!r} of width {meta['observation']['dim']}, "
            f"the graph takes {inp.name!r} of shape {inp.shape}"
        )
    return sess, meta


def load_model(meta: dict, mjcf_text: str, source: str, allow_model_change: bool = False) -> mujoco.MjModel:
    """Compile the model file and write the contract's gains into its actuators; refuse a model that differs."""
    if model_hash(mjcf_text) != meta["robot"]["model_sha256"]:
        msg = f"robot.model_sha256: {source} is not the model this policy was trained on ({meta['robot']['name']})"
        if not allow_model_change:
            raise MetadataError(msg + "; pass --allow-model-change to run it anyway")
        print(f"warning: {msg}; running it anyway (--allow-model-change)", file=sys.stderr)
    try:
        model = (
            mujoco.MjModel.from_xml_string(mjcf_text)
            if source == "<inline>"
            else mujoco.MjModel.from_xml_path(source)
        )
    except Exception as e:
        raise MetadataError(f"robot: cannot load {source}: {e}") from e
    c = meta["control"]
    if not np.isclose(model.opt.timestep, c["physics_dt"], rtol=1e-9, atol=0.0):
        raise MetadataError(
            f"control.physics_dt: the contract says {c['physics_dt']} s, {source} has {model.opt.timestep} s"
        )
    if not np.isclose(c["physics_dt"] * c["decimation"], c["control_dt"], rtol=1e-9, atol=0.0):
        raise MetadataError(
            f"control.control_dt: {c['control_dt']} s is not physics_dt {c['physics_dt']} s × decimation {c['decimation']}"
        )
    j = meta["joints"]
    for k, (_, i) in enumerate(joint_actuators(model, j["names"], source)):
        model.actuator_gaintype[i] = mujoco.mjtGain.mjGAIN_FIXED
        model.actuator_biastype[i] = mujoco.mjtBias.mjBIAS_AFFINE
        model.actuator_gainprm[i, 0] = j["kp"][k]
        model.actuator_biasprm[i, :3] = (0.0, -j["kp"][k], -j["kd"][k])
        if j["torque_limits"][k] is not None:
            model.actuator_forcelimited[i] = 1
            model.actuator_forcerange[i] = (-j["torque_limits"][k], j["torque_limits"][k])
    return model


@dataclass
class Episode:
    """One world's run: what the evaluation averages."""

    vx_err: list
    vy_err: list
    yaw_err: list
    vx: list
    match: list
    alive: bool = True
    unstable: bool = False


def run_episode(sess, meta, model, ctrl: Controller, seconds: float, warmup_s: float, rng) -> Episode:
    """From the standing pose with a random heading, clock and small joint noise, until a fall or `seconds`."""
    data = mujoco.MjData(model)
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    if key >= 0:
        mujoco.mj_resetDataKeyframe(model, data, key)
    q = ctrl.free_q
    yaw = rng.uniform(-np.pi, np.pi)
    data.qpos[q + 2] = meta["robot"]["base_height"] + 0.03
    data.qpos[q + 3 : q + 7] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
    data.qpos[ctrl.qadr] = ctrl.q0 + rng.uniform(-0.1, 0.1, len(ctrl.qadr))
    data.qvel[:] = rng.uniform(-0.2, 0.2, model.nv)
    mujoco.mj_forward(model, data)
    ctrl.reset(float(rng.random()))
    ev, c = meta["evaluation"], meta["control"]
    vel = sensor_slice(model, ev["velocity_sensor"], "evaluation.velocity_sensor")
    feet = [sensor_slice(model, s, "robot.foot_sensors") for s in meta["robot"]["foot_sensors"]]
    trunk = sensor_slice(model, meta["robot"]["trunk_sensor"], "robot.trunk_sensor")
    inp, dt = meta["policy"]["input"]["name"], c["control_dt"]
    out = Episode([], [], [], [], [])
    obs = ctrl.observe(data)
    # a memory policy's state starts at zeros and each step's outputs feed the next step's inputs
    state = {s["name"]: np.zeros(s["shape"], np.float32) for s in meta["policy"]["state"]}
    for t in range(int(round(seconds / dt))):
        outs = sess.run(None, {inp: obs[None], **state})
        u = outs[0][0]
        state = {s["name"]: v for s, v in zip(meta["policy"]["state"], outs[1:], strict=True)}
        data.ctrl[ctrl.act_ids] = ctrl.act(u)
        t0 = data.time
        for _ in range(c["decimation"]):
            mujoco.mj_step(model, data)
        # MuJoCo resets a diverging MjData to its initial state itself: its clock falls back
        if data.time < t0 or not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()):
            out.alive, out.unstable = False, True
            break
        ctrl.advance()
        obs = ctrl.observe(data)
        up_z = -_gravity(ctrl, data)[2]
        if (
            data.sensordata[trunk][0] > ev["contact_threshold"]
            or up_z < ev["max_tilt_cos"]
            or data.qpos[q + 2] < ev["min_height"]
        ):
            out.alive = False
            break
        if t < int(round(warmup_s / dt)):
            continue
        v, w, cmd = data.sensordata[vel], data.sensordata[ctrl.gyro], ctrl.command
        out.vx_err.append(abs(v[0] - cmd["vx"]))
        out.vy_err.append(abs(v[1] - cmd["vy"]))
        out.yaw_err.append(abs(w[2] - cmd["yaw"]))
        out.vx.append(v[0])
        contacts = np.array([data.sensordata[f][0] > ev["contact_threshold"] for f in feet])
        out.match.append(bool(np.all(contacts == ctrl.desired_contacts())))
    return out


def sim2sim(
    onnx_path: Path,
    mjcf: Path | str,
    command: dict,
    gait: str | None = None,
    seconds: float = 20.0,
    worlds: int = 8,
    warmup_s: float = 1.0,
    seed: int = 12345,
    allow_model_change: bool = False,
) -> dict:
    """`worlds` episodes one after another in one MjData; the keys of `leglab eval`'s JSON.

    `mjcf` is a file path, or the MJCF text itself for a robot without a file. A world that falls stops
    counting, as in the evaluation; the reward keys are None (rewards are training code, not the contract).
    """
    if seconds <= 0 or worlds <= 0:
        raise ValueError(f"seconds and worlds must be positive, got {seconds} and {worlds}")
    sess, meta = load_session(onnx_path)
    is_path = isinstance(mjcf, Path)
    text = mjcf.read_text() if is_path else mjcf
    model = load_model(meta, text, str(mjcf) if is_path else "<inline>", allow_model_change)
    ctrl = Controller(meta, model, gait, command)
    rng = np.random.default_rng(seed)
    eps = [run_episode(sess, meta, model, ctrl, seconds, warmup_s, rng) for _ in range(worlds)]

    def mean(key: str) -> float:
        # a world that fell keeps what it measured before the fall, as in the evaluation
        xs = [x for e in eps for x in getattr(e, key)]
        return float(np.mean(xs)) if xs else float("nan")

    return {
        "vx_error": mean("vx_err"),
        "vy_error": mean("vy_err"),
        "yaw_error": mean("yaw_err"),
        "vx_mean": mean("vx"),
        "survival": float(np.mean([e.alive for e in eps])),
        "contact_match": mean("match"),
        "reward_per_step": None,
        "task_reward_per_step": None,
        "terrain": "flat",
        "checkpoint": meta["policy"]["checkpoint"],
        "iteration": meta["policy"]["iteration"],
        "command": {**ctrl.command, "gait": ctrl.gait_names[ctrl.gait], "terrain": None},
        "seconds": seconds,
        "num_envs": worlds,
        "unstable_resets": int(sum(e.unstable for e in eps)),
        "onnx": str(onnx_path),
        "model": str(mjcf) if is_path else "<inline>",
    }
