"""The paper's panel set for flights (Figs. 7, 10, 11): one PNG per panel, one line per law."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from slflc.flight import abs_z_error, euclidean_error
from slflc.response import Response
from slflc.scenario import LAW_LABELS

COLORS = {"flc": "tab:blue", "flc_i": "tab:green", "sl_flc": "tab:red", "dob_flc": "tab:purple"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _label(name: str) -> str:
    return LAW_LABELS.get(name, name)


def _color(name: str) -> str | None:
    return COLORS.get(name)


def flight_panels(
    responses: Mapping[str, Response],
    out_dir: str | Path,
    title: str = "",
    events: Sequence[float] = (),
    prefix: str = "",
) -> list[Path]:
    """Write the panel set for ``responses`` (label -> Response) into ``out_dir``.

    ``events`` are times drawn as vertical lines (payload drops, ground-effect transitions).
    """
    plt = _pyplot()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    first = next(iter(responses.values()))

    def finish(fig, name, axes=()):
        for ax in axes:
            for t in events:
                ax.axvline(t, color="magenta", lw=0.8, alpha=0.6)
            ax.grid(True, alpha=0.3)
        if title:
            fig.suptitle(title, fontsize=10)
        fig.tight_layout()
        path = out_dir / f"{prefix}{name}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)

    # (a) 3-D path
    fig = plt.figure(figsize=(6.5, 5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(first.extra["x_ref"], first.extra["y_ref"], first.extra["z_ref"], "k--", lw=1,
            label="reference")
    for name, r in responses.items():
        ax.plot(r.state("x"), r.state("y"), r.state("z"), color=_color(name), lw=1, label=_label(name))
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)")
    ax.legend(fontsize=8)
    finish(fig, "a_path_3d")

    # (b) per-axis tracking
    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    for ax, a in zip(axes, ("x", "y", "z")):
        ax.plot(first.time, first.extra[f"{a}_ref"], "k--", lw=1, label="reference")
        for name, r in responses.items():
            ax.plot(r.time, r.state(a), color=_color(name), lw=1, label=_label(name))
        ax.set_ylabel(f"{a} (m)")
    axes[0].legend(fontsize=8, ncol=5)
    axes[-1].set_xlabel("time (s)")
    finish(fig, "b_tracking", axes)

    # (c) Euclidean and |z| error
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for name, r in responses.items():
        axes[0].plot(r.time, euclidean_error(r), color=_color(name), lw=1, label=_label(name))
        axes[1].plot(r.time, abs_z_error(r), color=_color(name), lw=1, label=_label(name))
    axes[0].set_ylabel("Euclidean error (m)")
    axes[1].set_ylabel("|z error| (m)")
    axes[1].set_xlabel("time (s)")
    axes[0].legend(fontsize=8, ncol=4)
    finish(fig, "c_errors", axes)

    # (d) velocities
    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    for ax, a in zip(axes, ("x", "y", "z")):
        ax.plot(first.time, first.extra[f"v{a}_ref"], "k--", lw=1, label="reference")
        for name, r in responses.items():
            ax.plot(r.time, r.state(f"v{a}"), color=_color(name), lw=1, label=_label(name))
        ax.set_ylabel(f"v{a} (m/s)")
    axes[0].legend(fontsize=8, ncol=5)
    axes[-1].set_xlabel("time (s)")
    finish(fig, "d_velocities", axes)

    # (e, f) commanded vs actual attitude and thrust, one figure per law
    for name, r in responses.items():
        fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
        for ax, (cmd, act, unit, scale) in zip(
            axes,
            (("roll_cmd", "roll", "roll (deg)", 180 / np.pi),
             ("pitch_cmd", "pitch", "pitch (deg)", 180 / np.pi),
             ("thrust_cmd", "thrust", "thrust (N)", 1.0)),
        ):
            series = r.inputs[list(r.input_names).index(cmd)]
            ax.plot(r.time, series * scale, color="k", lw=1, label="command")
            ax.plot(r.time, r.extra[act] * scale, color=_color(name), lw=1, alpha=0.8, label="actual")
            ax.set_ylabel(unit)
        axes[0].legend(fontsize=8, ncol=2)
        axes[0].set_title(f"{_label(name)}: commands and response", fontsize=9)
        axes[-1].set_xlabel("time (s)")
        finish(fig, f"e_commands_{name}", axes)

    # (g, h) gains of the laws that learn
    learning = {n: r for n, r in responses.items()
                if n == "sl_flc" or np.ptp(r.gains, axis=1).max() > 0}
    if learning:
        fig, axes = plt.subplots(2, 3, figsize=(10, 5), sharex=True)
        for j, g in enumerate(("k_x", "k_y", "k_z", "k_u", "k_v", "k_w")):
            ax = axes.flat[j]
            for name, r in learning.items():
                ax.plot(r.time, r.gains[j], color=_color(name), lw=1, label=_label(name))
            ax.set_title(g, fontsize=9)
        axes.flat[0].legend(fontsize=8)
        for ax in axes[1]:
            ax.set_xlabel("time (s)")
        finish(fig, "g_gains", axes.flat)

    # (i) disturbance estimates
    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    for ax, j, lbl in zip(axes, range(3), (r"$\hat d_u$", r"$\hat d_v$", r"$\hat d_w$")):
        for name, r in responses.items():
            ax.plot(r.time, r.disturbance_estimate[j], color=_color(name), lw=1, label=_label(name))
        ax.set_ylabel(lbl + r" (m/s$^2$)")
    axes[0].legend(fontsize=8, ncol=4)
    axes[-1].set_xlabel("time (s)")
    finish(fig, "i_disturbance_estimates", axes)
    return paths


def box_plot(
    groups: Mapping[str, Mapping[str, Sequence[float]]],
    path: str | Path,
    title: str,
    ylabel: str = "mean Euclidean error (m)",
) -> Path:
    """Box plot of per-run values: groups is level -> law -> values."""
    plt = _pyplot()
    levels = list(groups)
    laws = list(next(iter(groups.values())))
    fig, ax = plt.subplots(figsize=(min(11, 2.2 * len(levels) + 2), 4))
    width = 0.8 / len(laws)
    for j, law in enumerate(laws):
        positions = [i + (j - (len(laws) - 1) / 2) * width for i in range(len(levels))]
        data = [groups[level][law] for level in levels]
        bp = ax.boxplot(data, positions=positions, widths=width * 0.9, patch_artist=True,
                        manage_ticks=False)
        for patch in bp["boxes"]:
            patch.set_facecolor(_color(law) or "gray")
            patch.set_alpha(0.5)
        ax.plot([], [], color=_color(law), lw=6, alpha=0.5, label=_label(law))
    ax.set_xticks(range(len(levels)), levels)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
