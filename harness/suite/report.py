"""report.md of a suite run, with its plots in plots/ beside it (matplotlib, imported here only).

Plots: ATE per system and family (every seed, and the mean with its 95 % interval), success rate (and
SPL when navigation is scored), time per frame, and top-down trajectories of the worst episodes over
their scene's floor plan (ground truth and the aligned final estimate).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from harness.atomic import write_text_atomic

PLOTS_DIR = "plots"
N_WORST = 4


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _label(g: dict) -> str:
    return f"{g['slam']}{' (oracle)' if g['oracle'] else ''}\n{g['nav']} / {g['scene']}"


def _fmt(x, digits: int = 4) -> str:
    return "-" if x is None else f"{x:.{digits}g}"


def _cell(s: dict | None, digits: int = 4) -> str:
    """mean [ci_low, ci_high] (n): the interval is left out below two values."""
    if not s or s["n"] == 0:
        return "-"
    ci = "" if s["ci_low"] is None else f" [{_fmt(s['ci_low'], 3)}, {_fmt(s['ci_high'], 3)}]"
    return f"{_fmt(s['mean'], digits)}{ci} (n={s['n']})"


def _group_values(summary: dict, g: dict, metric: str) -> list[float]:
    return [e["metrics"][metric] for e in summary["episodes"]
            if (e["slam"], e["nav"], e["scene"]) == (g["slam"], g["nav"], g["scene"])
            and e["metrics"].get(metric) is not None]


def plot_metric_per_group(path: Path, summary: dict, metrics: list[str], title: str) -> None:
    """One panel per metric: each seed's value as a dot, the group mean with its 95 % interval."""
    plt = _plt()
    groups = summary["groups"]
    fig, axes = plt.subplots(1, len(metrics), figsize=(max(6, 1.6 * len(groups)) * len(metrics) ** 0.5 + 2, 4.5),
                             squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        for i, g in enumerate(groups):
            vals = _group_values(summary, g, metric)
            jitter = np.linspace(-0.08, 0.08, len(vals)) if len(vals) > 1 else np.zeros(len(vals))
            ax.scatter(i + jitter, vals, s=14, color="0.55", zorder=2)
            s = g["metrics"].get(metric)
            if s and s["n"]:
                lo = s["ci_low"] if s["ci_low"] is not None else s["mean"]
                hi = s["ci_high"] if s["ci_high"] is not None else s["mean"]
                ax.errorbar([i], [s["mean"]], yerr=[[s["mean"] - lo], [hi - s["mean"]]], fmt="o", color="C0",
                            capsize=4, zorder=3)
            else:
                ax.text(i, 0, "no value", ha="center", va="bottom", fontsize=8, color="C3")
        ax.set_xticks(range(len(groups)), [_label(g) for g in groups], fontsize=7)
        ax.set_xlim(-0.5, len(groups) - 0.5)
        ax.set_ylabel(metric)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _worst_episodes(summary: dict) -> list[dict]:
    """Failures first, then the highest final ATE; only episodes whose trajectories exist."""
    eps = [e for e in summary["episodes"] if e["status"] != "error"]
    eps.sort(key=lambda e: (e["failure"] is None, -(e["metrics"].get("slam.ate_rmse_m") or 0.0)))
    return eps[:N_WORST]


def plot_topdown(path: Path, run_dir: Path, episode: dict) -> None:
    """Ground truth and the SE3/Sim3-aligned final estimate over the scene's free-space map (grey =
    occupied), world x-y in metres."""
    import scenes
    from harness.formats.tum import read_tum
    from harness.metrics.evaluate import EvalOptions, Poses, evaluate
    from harness.spec import EpisodeSpec

    plt = _plt()
    d = run_dir / episode["id"]
    spec = EpisodeSpec.from_yaml_file(d / "spec.yaml")
    with tempfile.TemporaryDirectory() as tmp:
        scene = scenes.generate(spec.scene, spec.seed, Path(tmp), spec.texture_density, spec.dynamic)
    fm = scene.free_map
    fig, ax = plt.subplots(figsize=(6, 6))
    h, w = fm.free.shape
    x0, y0 = fm.origin_xy
    ax.imshow(~fm.free, origin="lower", cmap="Greys", alpha=0.6, vmin=0, vmax=1.5,
              extent=(x0, x0 + w * fm.resolution_m, y0, y0 + h * fm.resolution_m))
    gt = Poses.from_trajectory(read_tum(d / "gt.tum"))
    ax.plot(gt.p[:, 0], gt.p[:, 1], color="k", lw=1.2, label="ground truth")
    note = ""
    try:
        align = "sim3" if (episode["metrics"].get("slam.scale") not in (None, 1.0)) else "se3"
        res = evaluate(gt, Poses.from_trajectory(read_tum(d / "est_final.tum")), EvalOptions(align=align))
        ax.plot(res.est_aligned.p[:, 0], res.est_aligned.p[:, 1], color="C3", lw=1.0,
                label=f"final estimate ({align}-aligned)")
    except Exception as exc:  # noqa: BLE001 - an unscorable estimate still gets its ground truth drawn
        note = f" (estimate not drawn: {type(exc).__name__})"
    ax.plot(*gt.p[0, :2], "go", label="start")
    ax.set_aspect("equal")
    ax.set_xlabel("world x (m)")
    ax.set_ylabel("world y (m)")
    ate = episode["metrics"].get("slam.ate_rmse_m")
    ax.set_title(f"{episode['id']}\n{episode['status']}{' / ' + episode['failure'] if episode['failure'] not in (None, episode['status']) else ''}"
                 f", ATE {_fmt(ate)} m{note}", fontsize=8)
    ax.legend(loc="best", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_report(run_dir: Path, summary: dict) -> Path:
    """report.md and plots/*.png in run_dir; returns the report's path."""
    plots = run_dir / PLOTS_DIR
    plots.mkdir(exist_ok=True)
    names = {k for g in summary["groups"] for k, s in g["metrics"].items() if s["n"]}
    figures: list[tuple[str, str]] = []

    def add(fname: str, caption: str, draw) -> None:
        draw(plots / fname)
        figures.append((caption, f"{PLOTS_DIR}/{fname}"))

    ate = [m for m in ("slam.ate_rmse_m", "slam.ate_online_rmse_m") if m in names] or ["slam.ate_rmse_m"]
    add("ate.png", "ATE per system and family (dots: seeds; bars: mean and 95 % bootstrap interval)",
        lambda p: plot_metric_per_group(p, summary, ate, "ATE (m)"))
    nav = ["suite.success"] + [m for m in ("nav.success", "nav.spl") if m in names]
    add("success.png", "Success rate (a fall, timeout, error or lost episode is a failure) and SPL when scored",
        lambda p: plot_metric_per_group(p, summary, nav, "success"))
    timing = [m for m in ("compute.wall_ms_per_frame", "compute.slam_ms_p50", "compute.render_ms_p50") if m in names]
    if timing:
        add("time_per_frame.png", "Time per frame (ms): whole episode wall time / frames, SLAM and render medians",
            lambda p: plot_metric_per_group(p, summary, timing, "time per frame (ms)"))
    for i, ep in enumerate(_worst_episodes(summary)):
        if (run_dir / ep["id"] / "gt.tum").is_file():
            add(f"worst_{i + 1}.png", f"Worst episode {i + 1}: {ep['id']} (top-down, floor plan)",
                lambda p, ep=ep: plot_topdown(p, run_dir, ep))
    path = run_dir / "report.md"
    recorded = [e["id"] for e in summary["episodes"] if (run_dir / e["id"] / "episode.rrd").is_file()]
    write_text_atomic(path, _markdown(summary, figures, recorded))
    return path


def _markdown(summary: dict, figures: list[tuple[str, str]], recorded: list[str] = ()) -> str:
    v = summary["versions"]
    c = summary["counts"]
    lines = [
        f"# Suite {summary['suite']}",
        "",
        summary["description"].strip(),
        "",
        f"{summary['n_episodes']} episodes: ok {c['ok']}, fell {c['fell']}, timeout {c['timeout']}, "
        f"error {c['error']}. Versions: project {v['project']}, scenes {v['scenes']}, walker {v['walker']}, "
        f"sensors {v['sensors']}. Executor {summary['run']['executor']}, {summary['run']['workers']} workers.",
        "",
        "Statistics over seeds: mean [95 % percentile-bootstrap interval of the mean, "
        f"{summary['bootstrap']['resamples']} resamples, seed {summary['bootstrap']['seed']}] (n). "
        "A fall, timeout, error or tracking lost on more than "
        f"{summary['lost_fail_frac']:g} of the frames is a failure: success counts it as 0; the other "
        "metrics average over the episodes that have a value (failed ones included), and those without "
        "one are listed in summary.csv's `excluded` column.",
        "",
        "| system | nav | family | episodes | success | ATE (m) | RPE trans (m) | lost frac | ms/frame | failures |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for g in summary["groups"]:
        m = g["metrics"]
        lines.append("| " + " | ".join([
            g["slam"] + (" (oracle)" if g["oracle"] else ""), g["nav"], g["scene"], str(g["n_episodes"]),
            _cell(m.get("suite.success"), 3), _cell(m.get("slam.ate_rmse_m")), _cell(m.get("slam.rpe_trans_rmse_m")),
            _cell(m.get("slam.tracking_lost_frac"), 3), _cell(m.get("compute.wall_ms_per_frame"), 3),
            "<br>".join(g["failures"]) or "none"]) + " |")
    lines += ["", "## Failures", ""]
    fails = [e for e in summary["episodes"] if e["failure"]]
    lines += [f"- `{e['id']}`: {e['failure']}" + (f" ({e['error']})" if e["error"] else "") for e in fails] or ["none"]
    lines += ["", "## Plots", ""]
    for caption, rel in figures:
        lines += [f"### {caption}", "", f"![{caption}]({rel})", ""]
    if recorded:  # rerun recordings: `hsb view RUN_DIR` opens the worst of them
        lines += ["## Recordings", ""] + [f"- [{i}]({i}/episode.rrd)" for i in recorded] + [""]
    return "\n".join(lines) + "\n"
