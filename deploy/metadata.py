"""The deploy contract: everything a controller outside leglab needs to run `policy.onnx` (deploy/SCHEMA.md).

`deploy_metadata(env, ...)` writes it from the env the policy was trained in (gains and limits as the
compiled model holds them, not as configured); `write_metadata` stores it in the ONNX file's
metadata_props, where onnxruntime's `custom_metadata_map` reads it back; `parse_metadata` checks it.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

SCHEMA = "leglab.deploy"
SCHEMA_VERSION = 1
"""bump when a key changes meaning; a reader refuses other versions with a message saying what to do"""
KEY = "leglab.deploy"
"""the metadata_props key that holds the JSON document"""

REQUIRED: dict[str, tuple[str, ...]] = {
    "robot": ("name", "model_sha256", "legs", "foot_sensors", "trunk_sensor", "base_height"),
    "joints": ("names", "default_pose", "kp", "kd", "torque_limits", "range_low", "range_high"),
    "control": ("physics_dt", "decimation", "control_dt"),
    "action": ("type", "bound", "scale", "clip"),
    "gaits": ("names", "offsets", "duty", "period", "default", "trained", "amplitude", "swing_lead"),
    "gaits.mapping": ("leg_of_joint", "joint_dirs", "swing_profile"),
    "commands": ("names", "units", "defaults", "train_ranges"),
    "observation": ("dim", "terms"),
    "policy": ("kind", "method", "input", "output", "state", "checkpoint", "iteration"),
    "evaluation": ("velocity_sensor", "contact_threshold", "min_height", "max_tilt_cos"),
}


class MetadataError(ValueError):
    """The file's contract is missing, old, or does not fit the model; the message names the field."""


def model_hash(mjcf_text: str) -> str:
    return hashlib.sha256(mjcf_text.encode()).hexdigest()


def _floats(x) -> list[float]:
    return [float(v) for v in np.asarray(x, dtype=np.float64).ravel()]


def _or_none(x: np.ndarray, keep: np.ndarray) -> list[float | None]:
    return [float(v) if k else None for v, k in zip(x, keep, strict=True)]


def deploy_metadata(env, method: str, checkpoint: str, iteration: int) -> dict:
    """The contract of a policy trained in `env` (a core.env.VelocityEnv)."""
    from ..core.commands import COMMANDS
    from ..core.gaits import ALIGN_STEPS

    cfg, robot, m = env.cfg, env.robot, env.sim.model
    jids = [int(m.actuator_trnid[i, 0]) for i in range(m.nu)]
    limited = m.jnt_limited[jids].astype(bool)
    forced = m.actuator_forcelimited.astype(bool)
    names = env.gait_names
    terms = []
    for t in env.actor_obs.describe():
        dim = t["stop"] - t["start"]
        terms.append(
            {
                "name": t["name"],
                "dim": dim,
                "scale": _floats(np.broadcast_to(np.asarray(t["scale"], np.float64), (dim,))),
                "unit": t["unit"],
                "meaning": t["meaning"],
            }
        )
    return {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "robot": {
            "name": robot.name,
            "model_file": Path(robot.mjcf).name if robot.mjcf else None,
            "model_sha256": model_hash(robot.mjcf_text()),
            "legs": list(robot.legs),
            "foot_sensors": list(robot.foot_sensors),
            "trunk_sensor": robot.trunk_sensor,
            "base_height": robot.base_height,
        },
        "joints": {
            "names": list(robot.joint_names),
            "default_pose": _floats(robot.default_pose),
            "kp": _floats(m.actuator_gainprm[:, 0]),
            "kd": _floats(-m.actuator_biasprm[:, 2]),
            "torque_limits": _or_none(m.actuator_forcerange[:, 1], forced),
            "range_low": _or_none(m.jnt_range[jids, 0], limited),
            "range_high": _or_none(m.jnt_range[jids, 1], limited),
        },
        "control": {
            "physics_dt": float(m.opt.timestep),
            "decimation": int(cfg.decimation),
            "control_dt": float(env.dt),
            "actuator": "position servo: torque = kp (target - q) - kd dq, clamped to +-torque_limits",
        },
        "action": {
            "type": cfg.action.kind,
            "bound": float(cfg.action.bound) if cfg.action.kind == "instruction" else None,
            "scale": float(cfg.action.joint_scale) if cfg.action.kind == "joint" else None,
            "clip": 10.0 if cfg.action.kind == "joint" else None,
            "formula": (
                "feedback = bound tanh(u); target = default_pose + feedforward + feedback"
                if cfg.action.kind == "instruction"
                else "feedback = scale clip(u, -clip, clip); target = default_pose + feedback"
            )
            + "; target clipped to [range_low, range_high] where a joint has a range; non-finite u counts as 0",
        },
        "gaits": {
            "names": list(names),
            "offsets": [_floats(o) for o in env.gait_offsets],
            "duty": _floats(env.gait_duty),
            "period": _floats(env.gait_period),
            "default": cfg.gait,
            "trained": list(cfg.commands.gaits) or [cfg.gait],
            "amplitude": float(cfg.action.amplitude),
            "lifts": _floats(env.gait_lift),
            "swing_lead": float(cfg.action.swing_lead),
            "phase_lead": float(cfg.action.phase_lead),
            "phase_leads": _floats(env.gait_lead),
            "stride": {
                "gain": float(cfg.action.stride),
                "gains": _floats(env.gait_stride),
                "feet": [_floats(f) for f in env.stride.feet],
                "joints": [_floats(r) for r in env.stride.joints],
                "profile": "linear_stance_cosine_swing",
                "formula": "phase below is the feedforward's, (phase + phase_leads[gait]) mod 1; with stance_s = period[gait] period_scale duty[gait] gains[gait], each leg's stride "
                "length_x = (vx - yaw feet[leg][1]) stance_s and length_y = (vy + yaw feet[leg][0]) stance_s; "
                "p = 0.5 - phase/duty while phase < duty, else -0.5 + (1 - cos(pi (phase - duty)/(1 - duty)))/2 "
                "(0 when duty is 1); feedforward += [p length_x for each leg, p length_y for each leg] @ joints",
            },
            "start_fade": {"cycles": float(cfg.action.gait_change_cycles)} if env.start_fade else None,
            "clock": "clock += control_dt / (period[gait] period_scale) after each step, mod 1; "
            "phase[leg] = (clock + offsets[gait][leg]) mod 1; stance while phase < duty[gait]",
            "transition": "when the gait changes mid-episode, each leg's offset moves the shortest way round "
            f"to the new gait's over {cfg.action.gait_change_cycles:g} cycle of the clock (smoothstep of the "
            "cycles since the change), the duty, the phase lead, the stride gain and the lift likewise; into or out of a gait with duty 1 the lift fades out or in instead; at a reset "
            "the gait applies at once (with start_fade, its feedforward then fades in: see SCHEMA.md)"
            + (
                "; aligned (transition_align): the new gait's offsets are first all shifted by the one c in "
                f"{{k/{ALIGN_STEPS} - 1/2}} whose largest per-leg move is least (ties: the least mean square "
                "move, then the smallest |c|), and phase[leg] = (clock + offsets[g][leg] + c) mod 1 until the "
                "next change or reset"
                if cfg.action.gait_change_align
                else ""
            )
            + (
                "; a commanded change waits until (clock + c) mod 1, the phase of the gait the legs walk "
                f"(c: its shift, 0 without one), next passes transition_phase = {cfg.action.gait_change_phase:g}, "
                "and starts then"
                if cfg.action.gait_change_phase is not None
                else ""
            ),
            "transition_align": bool(cfg.action.gait_change_align),
            "transition_phase": cfg.action.gait_change_phase,
            "mapping": {
                "leg_of_joint": list(robot.leg_of_joint),
                "joint_dirs": _floats(robot.joint_dirs),
                "swing_profile": "sqrt_half_sine",
            },
        },
        "commands": {
            "names": [f.name for f in COMMANDS],
            "units": [f.unit for f in COMMANDS],
            "defaults": [float(f.default) for f in COMMANDS],
            "train_ranges": [_floats(getattr(cfg.commands, f.name)) for f in COMMANDS],
        },
        "observation": {"dim": int(env.actor_obs.dim), "terms": terms},
        "policy": {
            "kind": "mlp",
            "method": method,
            "input": {"name": "obs", "shape": [1, int(env.actor_obs.dim)]},
            "output": {"name": "actions", "shape": [1, int(env.num_actions)]},
            "obs_normalization": "inside the graph",
            "state": [],
            "checkpoint": checkpoint,
            "iteration": int(iteration),
        },
        "evaluation": {
            "velocity_sensor": "local_linvel",
            "contact_threshold": 1.0,
            "min_height": float(cfg.min_height_for(robot.base_height)),
            "max_tilt_cos": float(cfg.max_tilt_cos),
        },
    }


def write_metadata(onnx_path: Path, meta: dict) -> None:
    import onnx

    model = onnx.load(str(onnx_path))
    del model.metadata_props[:]
    for k, v in ((KEY, json.dumps(meta)), ("leglab.schema_version", str(meta["schema_version"]))):
        entry = model.metadata_props.add()
        entry.key, entry.value = k, v
    tmp = Path(onnx_path).with_suffix(".onnx.tmp")
    onnx.save(model, str(tmp))
    tmp.replace(onnx_path)


def parse_metadata(props: dict[str, str], source: str = "policy.onnx") -> dict:
    """The contract from an ONNX file's metadata map, checked for its version and every required key."""
    if KEY not in props:
        raise MetadataError(
            f"{source} has no {KEY!r} metadata (exported before the deploy contract?); "
            "re-export it with `leglab export RUN`"
        )
    try:
        meta = json.loads(props[KEY])
    except json.JSONDecodeError as e:
        raise MetadataError(f"{source}: the {KEY!r} metadata is not valid JSON ({e})") from e
    if not isinstance(meta, dict):
        raise MetadataError(f"{source}: the {KEY!r} metadata is not a JSON object")
    version = meta.get("schema_version")
    if not isinstance(version, int):
        raise MetadataError(f"{source}: missing metadata key 'schema_version'")
    if version < SCHEMA_VERSION:
        raise MetadataError(
            f"{source}: schema_version {version} is older than this leglab's {SCHEMA_VERSION}; "
            "re-export it with `leglab export RUN`"
        )
    if version > SCHEMA_VERSION:
        raise MetadataError(
            f"{source}: schema_version {version} is newer than this leglab's {SCHEMA_VERSION}; update leglab"
        )
    for section, keys in REQUIRED.items():
        node = meta
        for part in section.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        if not isinstance(node, dict):
            raise MetadataError(f"{source}: missing metadata key {section!r}")
        for k in keys:
            if k not in node:
                raise MetadataError(f"{source}: missing metadata key '{section}.{k}'")
    return meta


def read_metadata(onnx_path: Path) -> dict:
    """The checked contract of an ONNX file (read with onnx, without building a session)."""
    import onnx

    path = Path(onnx_path)
    if not path.is_file():
        raise MetadataError(f"no ONNX file at {path}")
    try:
        model = onnx.load(str(path), load_external_data=False)
    except Exception as e:
        raise MetadataError(f"{path} is not a readable ONNX file ({type(e).__name__}: {e})") from e
    return parse_metadata({p.key: p.value for p in model.metadata_props}, str(path))


def format_table(meta: dict) -> str:
    """The contract as text tables: per joint, per observation term, then the scalars."""
    j, g, mp = meta["joints"], meta["gaits"], meta["gaits"]["mapping"]
    legs = meta["robot"]["legs"]

    def num(v) -> str:
        return "-" if v is None else f"{v:g}"

    rows = [
        f"{'joint':<18} {'q0':>7} {'kp':>6} {'kd':>5} {'tau max':>8} {'range':>17} {'leg':>4} {'ff dir':>6}"
    ]
    for i, name in enumerate(j["names"]):
        rng = f"[{num(j['range_low'][i])}, {num(j['range_high'][i])}]"
        rows.append(
            f"{name:<18} {j['default_pose'][i]:>7.3f} {num(j['kp'][i]):>6} {num(j['kd'][i]):>5} "
            f"{num(j['torque_limits'][i]):>8} {rng:>17} {legs[mp['leg_of_joint'][i]]:>4} "
            f"{mp['joint_dirs'][i]:>6g}"
        )
    rows += ["", f"{'columns':>9}  {'observation term':<18} {'unit':<16} {'scale':<14} meaning"]
    col = 0
    for t in meta["observation"]["terms"]:
        sc = sorted(set(t["scale"]))
        scale = f"{sc[0]:g}" if len(sc) == 1 else ",".join(f"{s:g}" for s in t["scale"])
        rows.append(
            f"{col:>4}-{col + t['dim'] - 1:<4}  {t['name']:<18} {t['unit']:<16} {scale:<14} {t['meaning']}"
        )
        col += t["dim"]
    c, a, p = meta["control"], meta["action"], meta["policy"]
    rows += [
        "",
        f"{'schema':<14} {meta['schema']} v{meta['schema_version']}",
        f"{'robot':<14} {meta['robot']['name']} ({meta['robot']['model_file']}, sha256 "
        f"{meta['robot']['model_sha256'][:12]}…)",
        f"{'control':<14} dt {c['control_dt']:g} s = physics {c['physics_dt']:g} s × decimation {c['decimation']}",
        f"{'action':<14} {a['type']}: {a['formula']}",
        f"{'gaits':<14} "
        + ", ".join(
            f"{n} (T {t:g} s, duty {d:g})" for n, t, d in zip(g["names"], g["period"], g["duty"], strict=True)
        ),
        f"{'':<14} default {g['default']}; trained on {', '.join(g['trained'])}; amplitude {g['amplitude']:g} rad;"
        f" stride gain {_stride_gains(g)}; feedforward"
        f" {', '.join(f'{x:g}' for x in sorted(set(g.get('phase_leads') or [g.get('phase_lead', 0.0)])))} cycle ahead",
        f"{'commands':<14} "
        + ", ".join(
            f"{n} [{u}] {lo:g}..{hi:g}"
            for n, u, (lo, hi) in zip(
                meta["commands"]["names"],
                meta["commands"]["units"],
                meta["commands"]["train_ranges"],
                strict=True,
            )
        ),
        f"{'policy':<14} {p['kind']} ({p['method']}), {p['input']['name']} {p['input']['shape']} → "
        f"{p['output']['name']} {p['output']['shape']}, from {p['checkpoint']} (iteration {p['iteration']})",
        *(
            f"{'memory':<14} {st['name']} {st['shape']} → {st['output']} (zeros at an episode start)"
            for st in p["state"]
        ),
    ]
    return "\n".join(rows)


def _stride_gains(g: dict) -> str:
    """The contract's stride gain, with the gaits that have their own ("1, pace 2")."""
    st = g.get("stride") or {}
    base = float(st.get("gain", 0.0))
    own = [f"{n} {k:g}" for n, k in zip(g["names"], st.get("gains") or [], strict=False) if k != base]
    return ", ".join([f"{base:g}", *own])
