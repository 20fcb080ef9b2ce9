"""Every figure: the paper's panel set of flights (Figs. 7, 10, 11), one PNG per panel and one line
per law; Fig. 2 of the second-order example; the statistics' box plots."""

from __future__ import annotations

import re
import textwrap
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from slflc import _core
from slflc.sim.flight import abs_z_error, euclidean_error
from slflc.sim.response import Response
from slflc.scenario.schema import LAW_LABELS
from slflc.core.storage import save_figure

#: each law's colour, as the core's law registry declares it
COLORS = {key: law["colour"] for key, law in _core.laws.items()}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _label(name: str) -> str:
    return LAW_LABELS.get(name, name)


def _color(name: str) -> str | None:
    return COLORS.get(name)


def tight_layout(fig) -> None:
    """``fig.tight_layout()``, then without the placeholder layout engine it leaves behind: with
    one, savefig lays the finished figure out again in a draw of its own (a third of its time)."""
    from matplotlib.layout_engine import PlaceHolderLayoutEngine

    fig.tight_layout()
    if isinstance(fig.get_layout_engine(), PlaceHolderLayoutEngine):
        fig._layout_engine = None  # no public way back to "none" once an engine was set


def _lines(text: str, width: int) -> str:
    """``text`` on lines of about ``width`` characters: at spaces, or (a scenario key such as
    controller.position_learning_rates[1], which has none) after its dots."""
    if " " in text or "." not in text:
        return textwrap.fill(text, width)
    lines = [""]
    for part in re.split(r"(?<=\.)", text):
        if lines[-1] and len(lines[-1]) + len(part) > width:
            lines.append("")
        lines[-1] += part
    return "\n".join(lines)


def _wrap_to(text, room: float, renderer, along: str = "width") -> bool:
    """Wrap ``text`` onto more lines until its extent ``along`` ("width", or "height" for a
    vertical axis label) is at most ``room`` pixels; whether it was wrapped."""
    original = text.get_text()
    width, wrapped = len(original), False
    while getattr(text.get_window_extent(renderer), along) > room and width > 12:
        width = int(width * 0.85)
        text.set_text(_lines(original, width))
        wrapped = True
    return wrapped


def fit_texts(fig) -> None:
    """Lay ``fig`` out tightly with every title and axis label inside the canvas: a text longer
    than the room it has is wrapped onto more lines. The figure's title and the axis labels
    first, against the canvas; after the layout, an axes' title against the axes and its labels
    against the room either side of the axes' middle (where they are centred), and where one
    was wrapped the layout is done again. :func:`save_fitted` checks the result."""
    renderer = fig.canvas.get_renderer()
    canvas = fig.bbox
    suptitle = getattr(fig, "_suptitle", None)
    if suptitle is not None and suptitle.get_text():
        _wrap_to(suptitle, 0.96 * canvas.width, renderer)
    for ax in fig.axes:
        for label, room, along in ((ax.xaxis.label, canvas.width, "width"),
                                   (ax.yaxis.label, canvas.height, "height")):
            if label.get_text():
                _wrap_to(label, 0.96 * room, renderer, along)
    tight_layout(fig)
    wrapped = False
    for ax in fig.axes:
        box = ax.get_window_extent(renderer)
        middle_x, middle_y = (box.x0 + box.x1) / 2, (box.y0 + box.y1) / 2
        for text, room, along in (
                (ax.title, box.width, "width"),
                (ax.xaxis.label, 2 * min(middle_x - canvas.x0, canvas.x1 - middle_x), "width"),
                (ax.yaxis.label, 2 * min(middle_y - canvas.y0, canvas.y1 - middle_y), "height")):
            if text.get_text():
                wrapped |= _wrap_to(text, 0.96 * room, renderer, along)
    if wrapped:
        tight_layout(fig)


def texts_outside(fig) -> list[str]:
    """The titles and axis labels of ``fig`` that run off its canvas, as last drawn."""
    renderer = fig.canvas.get_renderer()
    canvas = fig.bbox
    texts = [fig._suptitle] if getattr(fig, "_suptitle", None) is not None else []
    for ax in fig.axes:
        texts += [ax.title, ax.xaxis.label, ax.yaxis.label]
    outside = []
    for text in texts:
        if text.get_text() and text.get_visible():
            box = text.get_window_extent(renderer)
            if box.x0 < canvas.x0 - 0.5 or box.x1 > canvas.x1 + 0.5 or box.y0 < canvas.y0 - 0.5 \
                    or box.y1 > canvas.y1 + 0.5:
                outside.append(text.get_text())
    return outside


def save_fitted(fig, path, dpi: int = 100) -> Path:
    """Save ``fig`` as ``path`` (at ``dpi``) laid out by :func:`fit_texts`, with every title and
    axis label inside the canvas: where the saved figure has one off the edge (the ticks the
    layout measured changed once the axes moved), it is laid out and saved again."""
    fig.set_dpi(dpi)  # laid out, drawn and checked at the resolution it is saved at
    fit_texts(fig)
    save_figure(fig, path, dpi=dpi)  # (not dpi="figure": that is the dpi the figure was made at)
    if texts_outside(fig):
        tight_layout(fig)
        save_figure(fig, path, dpi=dpi)
    return Path(path)


class _PanelFiles:
    """Where a panel set goes, and how each figure is finished and saved."""

    def __init__(self, plt, out_dir: Path, title: str = "", events: Sequence[float] = (),
                 prefix: str = "", dpi: int = 100):
        self.plt, self.out_dir, self.title, self.events = plt, Path(out_dir), title, events
        self.prefix, self.dpi = prefix, dpi
        self.paths: list[Path] = []
        self.out_dir.mkdir(parents=True, exist_ok=True)

    def save(self, name: str, fig, axes=()) -> None:
        """Event lines and grid on ``axes``, the title, a tight layout; then the PNG."""
        for ax in axes:
            for t in self.events:
                ax.axvline(t, color="magenta", lw=0.8, alpha=0.6)
            ax.grid(True, alpha=0.3)
        if self.title:
            fig.suptitle(self.title, fontsize=10)
        path = save_fitted(fig, self.out_dir / f"{self.prefix}{name}", self.dpi)
        self.plt.close(fig)
        self.paths.append(path)


def flight_panels(
    responses: Mapping[str, Response],
    out_dir: str | Path,
    title: str = "",
    events: Sequence[float] = (),
    prefix: str = "",
) -> list[Path]:
    """Write the paper's panel set of flights (Figs. 7, 10, 11), one PNG per panel.

    Parameters
    ----------
    responses : mapping of str to Response
        The flights by label (a law's name gets its colour and label), one line each.
    out_dir : str or pathlib.Path
        The folder for the PNG files (made if missing).
    title : str
        Each figure's title.
    events : sequence of float
        Times drawn as vertical lines (payload drops, ground-effect transitions).
    prefix : str
        Prepended to each file name.

    Returns
    -------
    list of pathlib.Path
        The files written: a_path_3d, b_tracking, c_errors, d_velocities, e_commands_LAW per
        flight, g_gains (when a law learns), i_disturbance_estimates.
    """
    plt = _pyplot()
    files = _PanelFiles(plt, Path(out_dir), title, events, prefix)
    first = next(iter(responses.values()))
    files.save("a_path_3d.png", _path_3d(plt, responses, first))
    files.save("b_tracking.png", *_reference_and_states(plt, responses, first, "", "m"))
    files.save("c_errors.png", *_tracking_errors(plt, responses))
    files.save("d_velocities.png", *_reference_and_states(plt, responses, first, "v", "m/s"))
    for name, r in responses.items():
        files.save(f"e_commands_{name}.png", *_commands(plt, name, r))
    learning = {n: r for n, r in responses.items()
                if n == "sl_flc" or np.ptp(r.gains, axis=1).max() > 0}
    if learning:
        files.save("g_gains.png", *_gains(plt, learning))
    files.save("i_disturbance_estimates.png", *_disturbance_estimates(plt, responses))
    return files.paths


def _path_3d(plt, responses: Mapping[str, Response], first: Response):
    """(a) The 3-D path of each flight and the reference."""
    fig = plt.figure(figsize=(6.5, 5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(first.signal("x_ref"), first.signal("y_ref"), first.signal("z_ref"), "k--", lw=1,
            label="reference")
    for name, r in responses.items():
        ax.plot(r.state("x"), r.state("y"), r.state("z"), color=_color(name), lw=1, label=_label(name))
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)")
    ax.legend(loc="best", fontsize=8)
    return fig


def _reference_and_states(plt, responses: Mapping[str, Response], first: Response, prefix: str,
                          unit: str):
    """(b) Position or (d) velocity (``prefix`` "v") per axis against the reference."""
    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    for ax, a in zip(axes, ("x", "y", "z")):
        ax.plot(first.time, first.signal(f"{prefix}{a}_ref"), "k--", lw=1, label="reference")
        for name, r in responses.items():
            ax.plot(r.time, r.state(f"{prefix}{a}"), color=_color(name), lw=1, label=_label(name))
        ax.set_ylabel(f"{prefix}{a} ({unit})")
    axes[0].legend(loc="best", fontsize=8, ncol=5)
    axes[-1].set_xlabel("time (s)")
    return fig, axes


def _tracking_errors(plt, responses: Mapping[str, Response]):
    """(c) Euclidean and |z| error over time."""
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for name, r in responses.items():
        axes[0].plot(r.time, euclidean_error(r), color=_color(name), lw=1, label=_label(name))
        axes[1].plot(r.time, abs_z_error(r), color=_color(name), lw=1, label=_label(name))
    axes[0].set_ylabel("Euclidean error (m)")
    axes[1].set_ylabel("|z error| (m)")
    axes[1].set_xlabel("time (s)")
    axes[0].legend(loc="best", fontsize=8, ncol=4)
    return fig, axes


def _commands(plt, name: str, r: Response):
    """(e, f) Commanded against actual roll, pitch and thrust of one flight."""
    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    for ax, (cmd, act, unit, scale) in zip(
        axes,
        (("roll_cmd", "roll", "roll (deg)", 180 / np.pi),
         ("pitch_cmd", "pitch", "pitch (deg)", 180 / np.pi),
         ("thrust_cmd", "thrust", "thrust (N)", 1.0)),
    ):
        series = r.inputs[list(r.input_names).index(cmd)]
        ax.plot(r.time, series * scale, color="k", lw=1, label="command")
        ax.plot(r.time, r.signal(act) * scale, color=_color(name), lw=1, alpha=0.8, label="actual")
        ax.set_ylabel(unit)
    axes[0].legend(loc="best", fontsize=8, ncol=2)
    axes[0].set_title(f"{_label(name)}: commands and response", fontsize=9)
    axes[-1].set_xlabel("time (s)")
    return fig, axes


def _gains(plt, learning: Mapping[str, Response]):
    """(g, h) The six gains of the laws that learn."""
    fig, axes = plt.subplots(2, 3, figsize=(10, 5), sharex=True)
    for j, g in enumerate(("k_x", "k_y", "k_z", "k_u", "k_v", "k_w")):
        ax = axes.flat[j]
        for name, r in learning.items():
            ax.plot(r.time, r.gains[j], color=_color(name), lw=1, label=_label(name))
        ax.set_title(g, fontsize=9)
    axes.flat[0].legend(loc="best", fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel("time (s)")
    return fig, axes.flat


def _disturbance_estimates(plt, responses: Mapping[str, Response]):
    """(i) The disturbance estimates of the three axes."""
    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    for ax, j, lbl in zip(axes, range(3), (r"$\hat d_u$", r"$\hat d_v$", r"$\hat d_w$")):
        for name, r in responses.items():
            ax.plot(r.time, r.disturbance_estimate[j], color=_color(name), lw=1, label=_label(name))
        ax.set_ylabel(lbl + r" (m/s$^2$)")
    axes[0].legend(loc="best", fontsize=8, ncol=4)
    axes[-1].set_xlabel("time (s)")
    return fig, axes


# ---- Section IV: the second-order example (Fig. 2) -------------------------------------------

SECOND_ORDER_COLORS = {"ncp": "black", **COLORS}


def second_order_panels(responses: Mapping[str, Response], out_dir: str | Path,
                        labels: Mapping[str, str]) -> list[Path]:
    """Write the six panels of Fig. 2 (the second-order example of Section IV) as PNG files.

    Parameters
    ----------
    responses : mapping of str to Response
        The study's runs by controller ('ncp', 'flc', 'flc_i', 'sl_flc'); 'sl_flc' is required.
    out_dir : str or pathlib.Path
        The folder for the PNG files (made if missing).
    labels : mapping of str to str
        Each controller's name in the legends (the study's own, ``'ncp'`` included).

    Returns
    -------
    list of pathlib.Path
        fig2a_e1, fig2b_e2, fig2c_abs_errors, fig2d_phase_portrait, fig2e_gains and
        fig2f_control_input, in that order.
    """
    plt = _pyplot()
    files = _PanelFiles(plt, Path(out_dir), dpi=110)
    for panel, index, symbol in (("a", 0, "e_1"), ("b", 1, "e_2")):
        files.save(f"fig2{panel}_{symbol.replace('_', '')}.png",
                   _fig2_error(plt, responses, labels, panel, index, symbol))
    files.save("fig2c_abs_errors.png", _fig2_abs_errors(plt, responses, labels))
    files.save("fig2d_phase_portrait.png", _fig2_phase_portrait(plt, responses, labels))
    files.save("fig2e_gains.png", _fig2_gains(plt, responses["sl_flc"]))
    files.save("fig2f_control_input.png", _fig2_control_input(plt, responses, labels))
    return files.paths


def _tracking_error_states(r: Response):
    """e1, e2 of the second-order example (the reference is 0, so e = -x)."""
    return -r.state("x1"), -r.state("x2")


def _fig2_error(plt, responses: Mapping[str, Response], labels: Mapping[str, str], panel: str,
                index: int, symbol: str):
    """Fig. 2a or 2b: e1 or e2 over time."""
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for name, r in responses.items():
        ax.plot(r.time, _tracking_error_states(r)[index], color=SECOND_ORDER_COLORS[name],
                label=labels[name])
    ax.set(xlabel="time (s)", ylabel=f"${symbol}$", title=f"Fig. 2{panel}: ${symbol}$")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    return fig


def _fig2_abs_errors(plt, responses: Mapping[str, Response], labels: Mapping[str, str]):
    """Fig. 2c: |e1| and |e2| on a log scale."""
    fig, axes = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
    for name, r in responses.items():
        e1, e2 = _tracking_error_states(r)
        color, label = SECOND_ORDER_COLORS[name], labels[name]
        axes[0].semilogy(r.time, np.abs(e1) + 1e-12, color=color, label=label)
        axes[1].semilogy(r.time, np.abs(e2) + 1e-12, color=color, label=label)
    axes[0].set(ylabel="$|e_1|$", title="Fig. 2c: absolute errors")
    axes[1].set(ylabel="$|e_2|$", xlabel="time (s)")
    for ax in axes:
        ax.set_ylim(1e-4, 20)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best")
    return fig


def _fig2_phase_portrait(plt, responses: Mapping[str, Response], labels: Mapping[str, str]):
    """Fig. 2d: e2 against e1."""
    fig, ax = plt.subplots(figsize=(5, 4.5))
    for name, r in responses.items():
        e1, e2 = _tracking_error_states(r)
        ax.plot(e1, e2, color=SECOND_ORDER_COLORS[name], label=labels[name])
    ax.set(xlabel="$e_1$", ylabel="$e_2$", title="Fig. 2d: phase portrait")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    return fig


def _fig2_gains(plt, sl: Response):
    """Fig. 2e: SL-FLC's learnt gains and disturbance estimate against the true d = 5."""
    fig, ax = plt.subplots(figsize=(6, 3.6))
    ax.plot(sl.time, sl.gains[0], label="$k_1$")
    ax.plot(sl.time, sl.gains[1], label="$k_2$")
    ax.plot(sl.time, sl.disturbance_estimate[0], label=r"$\hat d$")
    ax.axhline(5.0, color="gray", ls=":", lw=1, label="d = 5")
    ax.set(xlabel="time (s)", title=r"Fig. 2e: SL-FLC gains and $\hat d$")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="center right")
    return fig


def _fig2_control_input(plt, responses: Mapping[str, Response], labels: Mapping[str, str]):
    """Fig. 2f: the control input u, its axis cut to the 0.5-99.5 percentiles."""
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for name, r in responses.items():
        ax.plot(r.time, r.inputs[0], color=SECOND_ORDER_COLORS[name], label=labels[name])
    ax.set(xlabel="time (s)", ylabel="u", title="Fig. 2f: control input")
    ax.set_ylim(np.percentile(np.concatenate([r.inputs[0] for r in responses.values()]), [0.5, 99.5]))
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    return fig


def box_plot(
    groups: Mapping[str, Mapping[str, Sequence[float]]],
    path: str | Path,
    title: str,
    ylabel: str = "mean Euclidean error (m)",
) -> Path:
    """Box plot of per-run values, one box per level and law.

    Parameters
    ----------
    groups : mapping
        level -> law -> per-run values; every level names the laws of the first.
    path : str or pathlib.Path
        The PNG file to write (its folder made if missing).
    title, ylabel : str
        The figure's title and the y axis' label.

    Returns
    -------
    pathlib.Path
        The file written.
    """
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
    ax.legend(loc="best", fontsize=8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_fitted(fig, path, dpi=100)
    plt.close(fig)
    return path


def _save(plt, fig, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_fitted(fig, path, dpi=100)
    plt.close(fig)
    return path


def remark_12(sweep: Sequence[Mapping], boundaries: Mapping[str, float], path: str | Path,
              paper_rate: float | None = None) -> Path:
    """Case III's error against alpha_d, with each check's stability boundary marked.

    Parameters
    ----------
    sweep : sequence of mapping
        Rows of :func:`slflc.paper.learning.alpha_d_sweep`.
    boundaries : mapping
        :func:`slflc.paper.learning.boundaries` (inf where a check finds none).
    path : str or pathlib.Path
        The PNG to write.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4))
    a = [row["alpha_d"] for row in sweep]
    ax.semilogy(a, [row["mean_euclidean_error_m"] for row in sweep], "o-", color=_color("sl_flc"),
                label="SL-FLC, Case III (all axes)")
    ended = [row for row in sweep if row["status"] != "completed"]
    if ended:
        ax.semilogy([row["alpha_d"] for row in ended], [row["mean_euclidean_error_m"] for row in ended],
                    "kx", ms=10, label="flight ended early (diverged or crashed)")
    if paper_rate is not None:
        ax.axvline(paper_rate, color="gray", lw=0.8, label=f"the paper's rate: {paper_rate:g}")
    marks = {"sampled_with_response": ("sampled loop with the vehicle's identified response", "tab:orange"),
             "sampled": ("sampled loop, no lag", "tab:green"),
             "eq30": ("eq. 30", "tab:blue"), "observed": ("trajectory lost in simulation", "black")}
    for key, (label, color) in marks.items():
        value = boundaries.get(key)
        value = np.inf if value is None else value
        if np.isfinite(value) and value <= max(a) * 1.5:
            ax.axvline(value, color=color, ls="--", lw=1.2, label=f"{label}: {value:.2f}")
        elif np.isfinite(value):
            ax.plot([], [], color=color, ls="--", label=f"{label}: {value:.4g} (off the plot)")
        else:
            ax.plot([], [], color=color, ls="--", label=f"{label}: none")
    ax.set_xscale("log")
    ax.set_xlabel("disturbance learning rate alpha_d (all axes)")
    ax.set_ylabel("mean Euclidean error (m)")
    ax.set_title("Remark 12: alpha_d against the stability checks", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize=7)
    return _save(plt, fig, path)


def gain_growth_with_noise(rows: Sequence[Mapping], path: str | Path) -> Path:
    """Case I: how far SL-FLC's gains move over the flight against motion-capture noise."""
    plt = _pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(9, 3.6))
    noise_mm = [1000 * row["position_noise_m"] for row in rows]
    for name in ("k_x", "k_y", "k_z", "k_u", "k_v", "k_w"):
        left.plot(noise_mm, [row[f"growth_{name}"] for row in rows], "o-", label=name)
    left.set_xlabel("position noise (mm, 1 sigma)")
    left.set_ylabel("k(end) - k(0)")
    left.legend(loc="best", fontsize=7, ncol=2)
    right.plot(noise_mm, [row["mean_euclidean_error_m"] for row in rows], "o-", color=_color("sl_flc"))
    right.set_xlabel("position noise (mm, 1 sigma)")
    right.set_ylabel("mean Euclidean error (m)")
    for ax in (left, right):
        ax.grid(True, alpha=0.3)
    fig.suptitle("Case I: the gains are driven by measurement noise", fontsize=10)
    return _save(plt, fig, path)


def long_flight_gains(responses: Mapping[str, Response], path: str | Path) -> Path:
    """The velocity gains over a long flight with the paper's learning and the robust preset."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 3.8))
    styles = {"paper": "-", "robust": "--"}
    for name, r in responses.items():
        for row, gain in enumerate(r.gain_names):
            if gain in ("k_u", "k_v", "k_w"):
                ax.plot(r.time / 60, r.gains[row], styles.get(name, "-"), lw=1, label=f"{gain} ({name})")
    ax.set_xlabel("time (min)")
    ax.set_ylabel("velocity gain k2 (1/s)")
    ax.set_title("Case III for an hour: the paper's learning drifts, the robust preset holds", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=7, ncol=2)
    return _save(plt, fig, path)
