"""reports/huwo/'s figures and README, from the report's numbers."""

from __future__ import annotations

import numpy as np

from .huwo_report import COMPARISON, TERRAINS


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_fig4(summary: dict, path) -> None:
    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.2))
    for m, d in summary["methods"].items():
        if d["levels"]:
            lv = np.array(d["levels"], float)
            a.plot(lv[:, 0] / 1e6, lv[:, 1], label=m)
        if d["rewards"]:
            rw = np.array(d["rewards"], float)
            b.plot(rw[:, 0] / 1e6, rw[:, 1], label=m)
    a.set_xlabel("env steps [M]")
    a.set_ylabel("mean terrain level (0-9)")
    b.set_xlabel("env steps [M]")
    b.set_ylabel("mean episode reward")
    for ax in (a, b):
        ax.legend(fontsize=7)
    fig.suptitle("Fig. 4: terrain level and reward over env steps (grid, fair curriculum, DR)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_fig5(methods: dict, plan, path) -> None:
    plt = _plt()
    shown = [m for m in COMPARISON if m in methods] or list(methods)
    fig, axes = plt.subplots(2, len(TERRAINS), figsize=(4 * len(TERRAINS), 7))
    for j, t in enumerate(TERRAINS):
        top, box = axes[0, j], axes[1, j]
        first = methods[shown[0]]["terrains"][t]["trace"]
        tt = [r[0] for r in first]
        top.plot(tt, [r[1] for r in first], "k--", lw=1.2, label="command")
        for m in shown:
            tr = methods[m]["terrains"][t]["trace"]
            top.plot([r[0] for r in tr], [r[2] for r in tr], lw=0.9, label=m)
        top.set_title(f"{t} ({TERRAINS[t]}{'' if t == 'plane' else f', level {plan.level}'})")
        top.set_xlabel("t [s]")
        top.set_ylabel("vx [m/s]")
        errs = [methods[m]["terrains"][t]["vx_errors"] or [np.nan] for m in methods]
        box.boxplot(errs, showfliers=False)
        box.set_xticks(range(1, len(methods) + 1), list(methods), rotation=45, fontsize=7)
        box.set_ylabel("vx error per world [m/s]")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Fig. 5: a sinusoidal vx command, actual vs commanded (world 0), and vx error per world")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_fig6(course: dict, path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(10, 4))
    t = np.array(course["t"])
    for u, v in zip(course["units"], course["values"], strict=True):
        ax.plot(t, v, lw=1, label=f"unit {u}")
    sloped = np.array(course["sloped"], bool)
    for k in np.flatnonzero(sloped):  # shade each step on sloped ground
        ax.axvspan(t[k] - 0.01, t[k] + 0.01, color="orange", alpha=0.15, lw=0)
    ax.set_xlabel("t [s] (shaded: the trunk is over the slope)")
    ax.set_ylabel("activation")
    ax.set_title(f"Fig. 6: six units of {course['method']}'s {course['latent']}, plane → slope → plane")
    ax.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _f(x, nd: int = 3) -> str:
    return "–" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{x:.{nd}f}"


def segment_shift(course: dict) -> float | None:
    """How far the six units move between flat and sloped ground: the mean over units of |mean on slope −
    mean on flat| / their std over the course (None without both kinds of ground)."""
    v, s = np.array(course["values"], float), np.array(course["sloped"], bool)
    if v.size == 0 or s.all() or not s.any():
        return None
    sd = v.std(axis=1) + 1e-9
    return float(np.mean(np.abs(v[:, s].mean(axis=1) - v[:, ~s].mean(axis=1)) / sd))


def readme(s: dict) -> str:
    plan, vx, lim = s["plan"], s["vx_error_median"], s["machine"]["limit_sps"]
    methods = list(s["methods"])
    lines = [
        f"# Policies with memory: seed 002's comparison on the {s.get('robot', 'quadruped')}",
        "",
        f"Made by `{s['command']}` on {s['machine']['processor']} (physics limit {lim:.0f} env steps/s, flat).",
        "",
        f"- Every method: the INL {s.get('gait', 'trot')} on the terrain grid with the fair level curriculum and domain "
        f"randomization, {plan['num_envs']} worlds, seed {plan['seed']}, **{plan['env_steps']:,} env "
        "steps each** (the same budget), every critic seeing the privileged state and the height scan.",
        f"- Transformer sizes: {plan['sizes']} (Table 1 is 128 wide, 4 blocks, 4 heads, memory 8: "
        "`--table1`). PPO rate 1e-4 and entropy 1e-5 for huwo (Table 1), leglab's defaults for the others; "
        "reconstruction and estimator rates 1e-6 (Table 1).",
        "",
        "| method | train steps/s | final level | final reward | " + " | ".join(TERRAINS) + " |",
        "|---" * (4 + len(TERRAINS)) + "|",
    ]
    for m in methods:
        d = s["methods"][m]
        cells = [_f(vx[t].get(m)) for t in TERRAINS]
        lines.append(
            f"| {m} | {_f(d['train_sps_median'], 0)} | {_f(d['final_mean_level'], 2)} | "
            f"{_f(d['final_reward'], 2)} | " + " | ".join(cells) + " |"
        )
    lines += [
        "",
        f"Terrain cells: the median over {plan['eval_worlds']} worlds of each world's mean |vx − command| [m/s] "
        f"under vx = 0.5 (1 − cos 2πt / {plan['period_s']:.0f} s) for {plan['eval_seconds']:.0f} s, "
        f"slope/stairs/discrete at level {plan['level']} (`summary.json` → `vx_error_median`).",
        "",
        "## Target",
        "",
    ]
    for t, r in s["ranking"].items():
        v = vx[t]
        lines.append(
            f"- {t}: huwo {_f(v['huwo'])} vs mlp {_f(v['mlp'])}, lstm {_f(v['lstm'])}, oracle {_f(v['oracle'])}: "
            + (
                "**met**."
                if r["met"]
                else "**not met** (fails: "
                + ", ".join(k for k, ok in r.items() if not ok and k != "met")
                + ")."
            )
        )
    if not s["ranking"]:
        lines.append("- not evaluated: the run lacked one of huwo, mlp, lstm and oracle.")
    lines += ["", budget_text(s)] if budget_text(s) else []
    lines += ["", "## Fig. 4: terrain level and reward", "", "![fig4](fig4.png)", "", fig4_text(s), ""]
    lines += ["## Fig. 5: sinusoidal command", "", "![fig5](fig5.png)", "", fig5_text(s), ""]
    lines += [
        "## Fig. 6: hidden units over plane → slope → plane",
        "",
        "![fig6](fig6.png)",
        "",
        fig6_text(s),
        "",
    ]
    lines += ["## Fig. 10: ablations", "", *ablation_table(s), ""]
    return "\n".join(lines) + "\n"


def _best(values: dict[str, float | None], lower: bool = True) -> str | None:
    ok = {k: v for k, v in values.items() if v is not None and np.isfinite(v)}
    return (min if lower else max)(ok, key=ok.get) if ok else None


BLIND = ("mlp", "lstm", "window", "huwo")
"""the comparison set's policies that do not see the privileged state"""


def fig4_text(s: dict) -> str:
    levels = {m: d["final_mean_level"] for m, d in s["methods"].items()}
    blind = {m: levels[m] for m in BLIND if m in levels}
    best = _best(blind, lower=False)
    text = (
        "Seed 002 reports HuWo's terrain level and reward rising fastest of the blind policies and near the "
        f"oracle's. Here, after {s['plan']['env_steps']:,} env steps, the final mean levels are "
        + ", ".join(f"{m} {_f(v, 2)}" for m, v in levels.items())
        + ". "
    )
    if best is None or "huwo" not in blind:
        return text
    if best == "huwo":
        return text + "HuWo is the highest of the blind policies, as in the paper."
    return text + (
        f"HuWo is not the highest of the blind policies ({best} is): this does not reproduce the paper's "
        "ordering at this budget (the paper trains 4096 robots far longer)."
    )


def budget_text(s: dict) -> str:
    """Whether the methods walk at all at this budget: if none follows the command, the ranking says little."""
    errs = [v for t in s["vx_error_median"].values() for v in t.values() if v is not None and np.isfinite(v)]
    if not errs or min(errs) < 0.2:
        return ""
    return (
        f"At {s['plan']['env_steps']:,} env steps none of the methods follows the command yet: every median vx "
        f"error is {min(errs):.2f} m/s or more, against a mean command of 0.5 m/s, and the mean terrain levels "
        "stay low. The differences between methods below are small beside that, and one seed each cannot say "
        "which of them are real; the ranking needs a longer budget (`--env-steps`)."
    )


def fig5_text(s: dict) -> str:
    parts = []
    for t, v in s["vx_error_median"].items():
        best = _best(v)
        parts.append(f"{t}: lowest {best} ({_f(v.get(best))})")
    return (
        "Seed 002's Fig. 5 shows HuWo tracking the sinusoid closest on every ground. Here the lowest median vx "
        "error is, "
        + "; ".join(parts)
        + ". Where huwo is not the lowest, ours disagrees with the paper at this "
        "budget."
    )


def fig6_text(s: dict) -> str:
    c = s["fig6"]
    shift = segment_shift(c)
    if shift is None:
        return (
            "The course did not cover both flat and sloped ground (the robot fell or stopped), so the "
            "units cannot be compared between the segments."
        )
    return (
        f"Seed 002's Fig. 6 shows hidden units changing as the robot walks onto the slope. Here the six "
        f"most active units of {c['method']}'s {c['latent']} move on average {shift:.2f} standard deviations "
        "between flat and sloped ground; "
        + (
            "they do change with the ground, as in the paper."
            if shift > 0.5
            else "they barely change with the ground, unlike the paper."
        )
    )


def ablation_table(s: dict) -> list[str]:
    names = [
        m for m in ("huwo", "huwo_no_estimator", "huwo_no_regression", "huwo_no_wm") if m in s["methods"]
    ]
    if not names:
        return ["Not trained in this run (`--methods`)."]
    vx = s["vx_error_median"]
    out = [
        "| variant | final level | " + " | ".join(TERRAINS) + " |",
        "|---" * (2 + len(TERRAINS)) + "|",
    ]
    for m in names:
        cells = [_f(vx[t].get(m)) for t in TERRAINS]
        out.append(f"| {m} | {_f(s['methods'][m]['final_mean_level'], 2)} | " + " | ".join(cells) + " |")
    if len(names) < 2:  # a lone model compared with nothing is not the paper's finding
        return out + [
            "",
            f"Only {names[0]} of huwo and its ablations was trained in this run (`--methods`): no comparison.",
        ]
    mean = {m: float(np.nanmean([vx[t][m] for t in TERRAINS])) for m in names}
    best = _best(mean)
    out += [
        "",
        "Seed 002's Fig. 10 finds the full model best, both components helping each other. Here the mean vx "
        "errors over the four grounds are "
        + ", ".join(f"{m} {_f(v)}" for m, v in mean.items())
        + f": {best}'s "
        "is the lowest, "
        + ("as in the paper" if best == "huwo" else "unlike the paper")
        + f", by {sorted(mean.values())[1] - mean[best]:.3f} m/s over the next.",
    ]
    return out
