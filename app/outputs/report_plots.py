"""The gait report's figures (PNG, matplotlib) and its README with the tables."""

from __future__ import annotations

import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: no display, no GUI toolkit
import matplotlib.pyplot as plt
import numpy as np

LABELS = {
    "inl": "INL (instruction)",
    "mimic": "IML: mimic reward",
    "bc_curriculum": "IML: BC + curriculum (seed 001)",
    "inl_fixed_start": "INL, seed 001's fixed-command start",
}
COLORS = {
    "inl": "tab:blue",
    "mimic": "tab:orange",
    "bc_curriculum": "tab:green",
    "inl_fixed_start": "tab:purple",
}


def _band(ax, x, ys, method):
    ys = np.array(ys, dtype=float)
    with warnings.catch_warnings():  # a column with no finite value (no episode ended yet) is drawn as a gap
        warnings.simplefilter("ignore", RuntimeWarning)
        mean, spread = np.nanmean(ys, axis=0), np.nanstd(ys, axis=0)
    n = ys.shape[0]
    ax.plot(x, mean, color=COLORS[method], label=f"{LABELS[method]} (n={n})")
    ax.fill_between(x, mean - spread, mean + spread, color=COLORS[method], alpha=0.2)


def learning_curves(summary: dict, progress: dict, path: Path) -> None:
    """Reward, vx error and contact match over env steps on trot, mean ± std over seeds per method: the
    speed target alone can be met without the gait, so the gait's own measure sits beside it."""
    fig, (ax_r, ax_v, ax_c) = plt.subplots(1, 3, figsize=(17, 4.5))
    for m in summary["plan"]["methods"]:
        names = [n for n in summary["curves"] if n.startswith(f"{m}_trot_s")]
        rows = [progress[n] for n in names if progress.get(n)]
        if rows:
            k = min(len(r["env_steps"]) for r in rows)
            _band(ax_r, rows[0]["env_steps"][:k], [r["mean_reward"][:k] for r in rows], m)
        curves = [summary["curves"][n] for n in names if summary["curves"][n]]
        if curves:
            k = min(len(c) for c in curves)
            x = [p["env_steps"] for p in curves[0][:k]]
            for ax, key in ((ax_v, "vx_error"), (ax_c, "contact_match")):
                ys = [[np.nan if p.get(key) is None else p[key] for p in c[:k]] for c in curves]
                _band(ax, x, ys, m)
    gt = summary.get("gait_target", {})
    ax_v.axhline(summary["target"]["vx_error"], color="k", ls="--", lw=1, label="target 0.1 m/s")
    ax_c.axhline(gt.get("contact_match", 0.8), color="k", ls="--", lw=1, label="target 0.8")
    ax_r.set(
        xlabel="env steps", ylabel="mean episode reward (each method's own reward)", title="trot: reward"
    )
    ax_v.set(xlabel="env steps", ylabel="|vx − 0.5| [m/s]", title="trot: vx error at 0.5 m/s", ylim=(0, None))
    ax_c.set(
        xlabel="env steps",
        ylabel="fraction of steps with every foot as scheduled",
        title="trot: contact match with the instructed gait",
        ylim=(0, 1),
    )
    for ax in (ax_r, ax_v, ax_c):
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    _save(fig, path)


def adaption_heatmap(summary: dict, path: Path) -> None:
    table = summary["adaption"]
    gaits = list(table)
    cols = list(next(iter(table.values()))) if table else []
    fig, axes = plt.subplots(1, 2, figsize=(13, 1.2 + 0.6 * max(len(gaits), 1)))
    for ax, key in zip(axes, ("survival", "contact_match"), strict=True):
        data = (
            np.array([[_num(table[g][c][key]) for c in cols] for g in gaits]) if gaits else np.zeros((0, 0))
        )
        ax.imshow(data, vmin=0, vmax=1, cmap="RdYlGn", aspect="auto")
        ax.set_xticks(range(len(cols)), cols, rotation=35, ha="right", fontsize=8)
        ax.set_yticks(range(len(gaits)), gaits)
        for i in range(data.shape[0]):
            for j in range(data.shape[1]):
                ax.text(
                    j,
                    i,
                    "–" if np.isnan(data[i, j]) else f"{data[i, j]:.2f}",
                    ha="center",
                    va="center",
                    fontsize=8,
                )
        ax.set_title(f"motion adaption: {key.replace('_', ' ')}")
    _save(fig, path)


def terrain_bars(summary: dict, path: Path) -> None:
    table = summary["terrain"]
    policies = list(table)
    terrains = list(summary["terrains"])
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
    width = 0.8 / max(len(terrains), 1)
    for ax, key, title in (
        (axes[0], "task_reward_per_step", "velocity-task reward per step (the same terms for every policy)"),
        (axes[1], "reward_per_step", "each policy's own training reward per step"),
    ):
        for j, t in enumerate(terrains):
            vals = [_num(table[p][t][key]) for p in policies]
            ax.bar(np.arange(len(policies)) + j * width, vals, width, label=t)
        ax.set_xticks(
            np.arange(len(policies)) + 0.4 - width / 2, policies, rotation=30, ha="right", fontsize=8
        )
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=8)
    _save(fig, path)


def _save(fig, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_plots(summary: dict, progress: dict, out: Path) -> None:
    learning_curves(summary, progress, out / "learning_curves.png")
    adaption_heatmap(summary, out / "adaption.png")
    terrain_bars(summary, out / "terrains.png")


def _num(v) -> float:
    return np.nan if v is None else float(v)


def _fmt(v, digits: int = 3, budget: float | None = None) -> str:
    if v is None:
        return f"> {budget / 1e6:.2f} M (budget)" if budget else "–"
    if isinstance(v, float) and abs(v) >= 1e4:
        return f"{v / 1e6:.2f} M"
    return f"{v:.{digits}f}" if isinstance(v, float) else str(v)


def _gait_overrides() -> str:
    """The per-gait settings a run trains with today (the defaults of `EnvCfg`)."""
    from ...core.config import EnvCfg

    cfg = EnvCfg()
    weights = "; ".join(
        f"{g} " + ", ".join(f"{k} {v:g}" for k, v in w.items()) for g, w in cfg.rewards.gait_weights.items()
    )
    periods = ", ".join(f"{g} {t:g} s" for g, t in cfg.action.gait_periods.items())
    leads = ", ".join(f"{g} {x:g}" for g, x in cfg.action.gait_phase_leads.items())
    base = cfg.rewards.weights.get("gait_contact", 0.0)
    return (
        f" Per-gait reward weights (`RewardCfg.gait_weights`, trot keeps gait_contact {base:g}): {weights}."
        f" Nominal periods: {cfg.action.period:g} s, except {periods} (`ActionCfg.gait_periods`)."
        f" Feedforward lead: {cfg.action.phase_lead:g} cycle, except {leads} (`ActionCfg.gait_phase_leads`)."
    )


def _steps_rows(summary: dict, key: str, also: str | None = None) -> list[str]:
    """Table rows of steps to a target on trot per method (`key`: steps_to_target or steps_to_gait_target),
    a baseline that never got there shown against its budget; `also` adds the other target's mean."""
    rows = []
    for m, gs in summary[f"{key}_per_seed"].items():
        if "trot" not in gs:
            continue
        budget = summary["plan"]["budget_steps"][m]  # ReportPlan.budget_of
        per = ", ".join(_fmt(None if x is None else float(x), budget=budget) for x in gs["trot"])
        row = f"| {m} | {_fmt(summary[key][m]['trot'], budget=budget)} | {per} |"
        rows.append(row + (f" {_fmt(summary[also][m]['trot'], budget=budget)} |" if also else ""))
    return rows


def _ratio_lines(c: dict) -> list[str]:
    """The README's sentence on one `inl_vs_iml*` comparison."""
    lines: list[str] = []
    if c.get("note"):
        lines += ["", f"Ratio: not measured, {c['note']}."]
    if c.get("ratio") is not None:
        bound = (
            " (a lower bound: the baseline never reached the target, counted as the full budget)"
            if c["ratio_is_lower_bound"]
            else ""
        )
        verdict = "met" if c["met"] else "**not met**"
        lines += [
            "",
            f"Ratio, better IML baseline ({c['best_iml']}) / INL: **{c['ratio']}×**{bound}. Target ≥ 3×: {verdict}.",
        ]
        if "ratio_vs_inl_fixed_start" in c:
            reached = (
                ""
                if c["inl_fixed_start_reached_every_seed"]
                else " (a seed that never got there counts as the full budget)"
            )
            lines += [
                "",
                f"Control: INL under seed 001's fixed-command start needed {_fmt(c['inl_fixed_start_steps'])} steps (mean)"
                f"{reached}; the better IML baseline / this INL: **{c['ratio_vs_inl_fixed_start']}×**.",
            ]
    return lines


def write_readme(summary: dict, out: Path) -> None:
    p, c = summary["plan"], summary["inl_vs_iml"]
    lines = [
        "# Gaits, motion adaption, INL vs IML (seeds 000 and 001)",
        "",
        f"Made by `{summary['command']}` on {summary['cores']} CPU cores"
        + (
            f" (physics limit {summary['limit_sps'] / 1e3:.1f}k env steps/s, `leglab bench`'s `limit_sps`)"
            if summary.get("limit_sps")
            else ""
        )
        + "; its last invocation trained"
        f" {summary.get('trained_now', '?')} run(s) and took {summary['wall_s'] / 60:.1f} min"
        + (" (**quick**: a smoke-sized budget, not a result)." if summary["quick"] else ".")
        + (
            f" Training took {summary['train_wall_s'] / 60:.1f} min in all, summed over the runs"
            " (runs finished by an earlier invocation are reused, not retrained)."
            if "train_wall_s" in summary
            else ""
        ),
        f"Each run: {p['iterations']} PPO iterations × {p['num_envs']} worlds = {p['steps_per_run'] / 1e6:.2f} M env steps;"
        f" {p['seeds']} seed(s) per method on trot"
        + (f" ({p['iml_seeds']} per IML baseline)" if p.get("iml_seeds") else "")
        + ", seed 0 for the other gaits."
        + (
            f" The IML baselines train {p['iml_factor']}× as long ({p['iml_factor'] * p['steps_per_run'] / 1e6:.2f} M env steps)."
            if p.get("iml_factor", 1) > 1
            else ""
        )
        + (
            f" The other gaits train {p['gait_factor']}× as long ({p['gait_factor'] * p['steps_per_run'] / 1e6:.2f} M"
            " env steps)."
            if p.get("gait_factor", 1) > 1 and len(p["gaits"]) > 1
            else ""
        )
        + _gait_overrides(),
        "",
        "## INL vs IML on trot",
        "",
        "Env steps until the policy's vx error at a 0.5 m/s command falls to ≤ 0.1 m/s (checkpoints evaluated"
        f" every {p['save_interval']} iterations; > budget = not reached within it).",
        "",
        "| method | steps to target (mean) | per seed |",
        "|---|---|---|",
    ]
    lines += _steps_rows(summary, "steps_to_target")
    lines += _ratio_lines(c)
    g = summary.get("inl_vs_iml_gait")
    if g is not None:
        gt = summary["gait_target"]
        lines += [
            "",
            "## INL vs IML on the gait target",
            "",
            f"Seed 000's claim is about learning the instructed motion: env steps until vx error ≤ {gt['vx_error']:g}"
            f" m/s **and** contact match ≥ {gt['contact_match']:g} (every foot on the trot schedule), survival ≥"
            f" {gt['survival']:g}, at the same checkpoints. > budget = not reached within the run's budget.",
            "",
            "| method | steps to gait target (mean) | per seed | steps to speed target (mean) |",
            "|---|---|---|---|",
        ]
        lines += _steps_rows(summary, "steps_to_gait_target", also="steps_to_target")
        lines += _ratio_lines(g)
        if not g.get("met"):
            lines += [
                "",
                f"INL is not ≥ 3× faster under the gait target. {summary.get('gait_target_why', '')}".rstrip(),
            ]
    lines += ["", "![learning curves](learning_curves.png)", "", "## The gait set (INL, seed 0)", ""]
    lines += [
        "Under the gait's target command (0.5 m/s; step at 0 m/s). Targets: contact match ≥ 0.8, survival ≥ 0.95."
        " Steps to target: until vx error ≤ 0.1 under that command; at 0 m/s a robot that stands meets it at once,"
        " so step's figure says nothing about its gait.",
        "",
    ]
    lines += [
        "| gait | contact match | survival | vx error | steps to target | targets |",
        "|---|---|---|---|---|---|",
    ]
    for g, r in summary["gaits"].items():
        ok = (r["contact_match"] or 0) >= 0.8 and (r["survival"] or 0) >= 0.95
        stt = summary["steps_to_target"].get("inl", {}).get(g)
        lines.append(
            f"| {g} | {_fmt(r['contact_match'])} | {_fmt(r['survival'])} | {_fmt(r['vx_error'])} | {_fmt(stt)} |"
            + (" met |" if ok else " **short** |")
        )
    if summary.get("gait_conditioned"):
        k = p.get("conditioned_factor", 1)
        lines += [
            "",
            "## One gait-conditioned policy",
            "",
            f"One policy for every gait ({k * p['steps_per_run'] / 1e6:.2f} M env steps): each world draws its gait"
            " at a reset and changes it at random times (every 2-8 s), each change blended over one cycle;"
            " evaluated with every world held at one gait, same commands and targets as above.",
            "",
            "| gait | contact match | survival | vx error | targets |",
            "|---|---|---|---|---|",
        ]
        for g, r in summary["gait_conditioned"].items():
            ok = (r["contact_match"] or 0) >= 0.8 and (r["survival"] or 0) >= 0.95
            lines.append(
                f"| {g} | {_fmt(r['contact_match'])} | {_fmt(r['survival'])} | {_fmt(r['vx_error'])} |"
                + (" met |" if ok else " **short** |")
            )
        if summary.get("switch_survival") is not None:
            sw = summary["switch_survival"]
            lines += [
                "",
                f"Changing every world's gait every {summary.get('switch_every_s', 2.0):g} s through the set "
                f"(each change blended over one cycle, `leglab eval --gait-switch-every`): survival "
                f"**{_fmt(sw)}** (target ≥ 0.95: {'met' if sw >= 0.95 else '**short**'}).",
            ]
    lines += ["", "## Motion adaption (seed 000's factors)", ""]
    lines += [
        "Survival / contact match / vx error; target: survival ≥ 0.9 at period ×0.88, ×1.26 and amplitude ×0.88.",
        "",
    ]
    cols = list(next(iter(summary["adaption"].values()))) if summary["adaption"] else []
    lines += ["| gait | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for g, row in summary["adaption"].items():
        cells = [
            f"{_fmt(row[k]['survival'], 2)} / {_fmt(row[k]['contact_match'], 2)} / {_fmt(row[k]['vx_error'], 2)}"
            for k in cols
        ]
        lines.append(f"| {g} | " + " | ".join(cells) + " |")
    lines += ["", "![motion adaption](adaption.png)", "", "## Test terrains (seed 001)", ""]
    lines += ["| terrain | friction μ | roughness [cm] |", "|---|---|---|"]
    for t, v in summary["terrains"].items():
        lines.append(
            f"| {t} | {'randomised 0.4–1.25' if v['friction'] is None else v['friction']} | {v['roughness_cm']} |"
        )
    lines += ["", "Velocity-task reward per step (survival) of each policy on each terrain:", ""]
    terrains = list(summary["terrains"])
    lines += ["| policy | " + " | ".join(terrains) + " |", "|---" * (len(terrains) + 1) + "|"]
    for pol, row in summary["terrain"].items():
        lines.append(
            f"| {pol} | "
            + " | ".join(
                f"{_fmt(row[t]['task_reward_per_step'], 4)} ({_fmt(row[t]['survival'], 2)})" for t in terrains
            )
            + " |"
        )
    cur = summary["curriculum"]
    lines += [
        "",
        "![terrains](terrains.png)",
        "",
        "## How the baselines are set up",
        "",
        "- INL: action q0 + a_ff(φ) + 0.3·tanh(u), the velocity-tracking rewards (seed 003 Table III + gait contact).",
        "- Mimic: action q0 + 0.25·u, reward = seed 000's mimic kernels (joint position and velocity, feet, root pose, root velocity = the command).",
        f"- BC + curriculum: action q0 + 0.25·u, seed 001's five terms; stages of {', '.join(f'{s / 1e6:.0f} M' for s in cur['seed_stage_steps'])}"
        f" env steps scaled by {cur['scale']:.4f} (1/{1 / cur['scale']:.0f}) start at {', '.join(str(s) for s in cur['stage_starts'])}.",
        "",
        "`summary.json` holds every number above, with the learning curves (`curves`).",
    ]
    (out / "README.md").write_text("\n".join(lines) + "\n")
