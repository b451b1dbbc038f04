"""`--set env.commands.gait_change_share=0.5 ppo.num_mini_batches=8`: any config field from the command line.

The flags name the choices most runs make; a study (reports/gaits/NOTES.md) sets fields they do not. The
value is JSON where it parses (numbers, lists, objects, true/false/null), else a plain string, and it must
fit the field's current type, so a typo fails here with the valid names instead of deep in a run.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

ROOTS = ("env", "ppo")
"""what a key starts with: the env's config (core.config.EnvCfg) or PPO's (policies.ppo_cfg.PPOCfg)"""


def parse(items: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    """`KEY=VALUE` items → {root: {dotted path under it: value}}; a malformed item is a one-line error."""
    out: dict[str, dict[str, Any]] = {r: {} for r in ROOTS}
    for item in items:
        key, eq, text = item.partition("=")
        root, dot, path = key.strip().partition(".")
        if not eq or not dot or not path:
            raise ValueError(f"--set takes KEY=VALUE with KEY under {' or '.join(ROOTS)}., got {item!r}")
        if root not in ROOTS:
            raise ValueError(f"--set {key}: KEY starts with one of {', '.join(ROOTS)}, got {root!r}")
        try:
            value = json.loads(text)
        except json.JSONDecodeError:
            value = text
        out[root][path] = value
    return out


def _fit(old: Any, value: Any, key: str) -> Any:
    """`value` as the type of the field's current value `old` (a field that is None takes any value)."""
    if old is None or value is None:
        return value
    if isinstance(old, bool) == isinstance(value, bool):
        if isinstance(old, float) and isinstance(value, int):
            return float(value)
        if isinstance(old, tuple) and isinstance(value, list):
            return tuple(value)
        if isinstance(value, type(old)):
            return value
    raise ValueError(f"--set {key}: {value!r} does not fit the field ({type(old).__name__}, now {old!r})")


def apply(cfg: Any, sets: dict[str, Any], root: str) -> Any:
    """Set each dotted path of `sets` on the dataclass `cfg` in place; returns `cfg`."""
    for path, value in sets.items():
        obj, *parents = cfg, *path.split(".")[:-1]
        key = root
        for name in parents:
            obj = _field(obj, name, key)
            key = f"{key}.{name}"
            if not dataclasses.is_dataclass(obj):
                raise ValueError(f"--set {key}: {key} is a value, not a group of fields")
        last = path.split(".")[-1]
        old = _field(obj, last, key)
        if dataclasses.is_dataclass(old):
            names = ", ".join(f.name for f in dataclasses.fields(old))
            raise ValueError(f"--set {key}.{last}: name one of its fields ({names})")
        setattr(obj, last, _fit(old, value, f"{key}.{last}"))
    return cfg


def _field(obj: Any, name: str, key: str) -> Any:
    names = [f.name for f in dataclasses.fields(obj)]
    if name not in names:
        raise ValueError(f"--set {key}.{name}: {key} has no field {name!r}; valid: {', '.join(names)}")
    return getattr(obj, name)
