"""The report's two targets, judged on learning curves (one point per checkpoint), and INL vs IML on each.

The speed target is what seed 000's comparison was first measured on: vx error ≤ 0.1 m/s. A policy can meet
it without its gait (the BC + curriculum baseline did, its feet on the trot's schedule 14 % of the time), so
the gait target asks for the instructed gait at that speed as well: contact match ≥ 0.8, survival ≥ 0.95.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ...policies.methods import IML_METHODS

TARGET_VX_ERROR = 0.1
TARGET_CONTACT_MATCH = 0.8
TARGET_SURVIVAL = 0.95
"""the gait target: the instructed gait (contact match) at the commanded speed (vx error), standing up"""


def meets_speed(p: dict) -> bool:
    """The speed-only target: vx error ≤ 0.1 m/s under the gait's command."""
    return p["vx_error"] is not None and p["vx_error"] <= TARGET_VX_ERROR


def meets_gait(p: dict) -> bool:
    """The gait target: the speed target and the instructed gait (contact match ≥ 0.8), survival ≥ 0.95."""
    cm, surv = p.get("contact_match"), p.get("survival")
    return (
        meets_speed(p)
        and cm is not None
        and cm >= TARGET_CONTACT_MATCH
        and surv is not None
        and surv >= TARGET_SURVIVAL
    )


def steps_to_target(curve: list[dict], target=meets_speed) -> int | None:
    """Env steps at the first checkpoint that meets `target`, or None when none does."""
    for p in curve:
        if target(p):
            return p["env_steps"]
    return None


def why_not_faster(comparison: dict, last_curves: dict[str, list[dict]]) -> str:
    """Why INL is not 3× faster under the gait target, from the numbers: who reached it when, and where the
    others' speed and gait ended (`last_curves`: one trot curve per method, the last seed's)."""
    if comparison.get("met"):
        return ""
    parts = []
    for m, curve in last_curves.items():
        if not curve:
            continue
        end = curve[-1]
        best_cm = max((p["contact_match"] or 0.0) for p in curve)
        parts.append(
            f"{m}: at {end['env_steps'] / 1e6:.2f} M steps vx error {end['vx_error']}, contact match"
            f" {end['contact_match']} (best {best_cm:.2f})"
        )
    head = comparison.get("note") or (
        f"the better IML baseline ({comparison['best_iml']}) needed {comparison['best_iml_steps'] / 1e6:.2f} M"
        f" steps against INL's {comparison['inl_steps'] / 1e6:.2f} M"
        if comparison.get("ratio") is not None
        else "no ratio"
    )
    return f"{head[0].upper()}{head[1:]}. Where each method's last trot run ended: " + "; ".join(parts) + "."


def mean_steps(per_seed: dict[str, dict[str, list]]) -> dict[str, dict[str, float | None]]:
    """{method: {gait: mean steps to target}}; None where a seed never got there (it is "> budget")."""
    return {
        m: {g: (None if None in v else float(np.mean(v))) for g, v in gs.items()}
        for m, gs in per_seed.items()
    }


def compare(per_seed: dict[str, dict[str, list]], budget: Callable[[str], int]) -> dict:
    """INL's env steps to a target on trot vs the better IML baseline's, from `per_seed` ({method: {gait:
    [steps or None per seed]}}, for either target); a baseline that never got there counts as its full
    `budget(method)` [env steps], which makes the ratio a lower bound."""

    def mean_steps(m: str) -> tuple[float | None, bool]:
        v = per_seed.get(m, {}).get("trot")
        if not v:
            return None, False
        b = budget(m)
        return float(np.mean([b if x is None else x for x in v])), None in v

    inl, inl_censored = mean_steps("inl")
    iml = {m: mean_steps(m) for m in IML_METHODS if m in per_seed}
    if inl is None or not iml:
        return {"ratio": None, "note": "needs inl and at least one IML method"}
    if inl_censored:
        return {"ratio": None, "note": "INL did not reach the target in every seed within the budget"}
    best = min(iml, key=lambda m: iml[m][0])
    ratio = iml[best][0] / inl
    return {
        "inl_steps": inl,
        "best_iml": best,
        "best_iml_steps": iml[best][0],
        "ratio": round(ratio, 2),
        "ratio_is_lower_bound": iml[best][1],
        "target_ratio": 3.0,
        "met": ratio >= 3.0,
    } | _fixed_start(mean_steps("inl_fixed_start"), iml[best][0])


def _fixed_start(fixed: tuple[float | None, bool], best_iml: float) -> dict:
    """INL under seed 001's fixed-command start: the same comparison with the command schedule held equal."""
    steps, censored = fixed
    if steps is None:
        return {}
    return {
        "inl_fixed_start_steps": steps,
        "ratio_vs_inl_fixed_start": round(best_iml / steps, 2),
        "inl_fixed_start_reached_every_seed": not censored,
    }
