"""Every figure keeps its titles and axis labels inside the canvas, however long the title (a
scenario's description is the panel set's title)."""

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from slflc.paper import second_order  # noqa: E402
from slflc.report import plots  # noqa: E402
from slflc.scenario.schema import Scenario  # noqa: E402
from slflc.sim import flight  # noqa: E402

LONG = ("case_I: the 8-shape (2.6 m x 1.3 m at 1.5 m, 14 s a lap) with four blocks of the "
        "payload released one after another while every law flies the same seed and noise")


@pytest.fixture
def outside(monkeypatch):
    """The texts found outside their figure's canvas in each file saved (checked on the figure as
    it was drawn into the file)."""
    found = []
    save = Figure.savefig

    def checked(fig, *args, **kwargs):
        result = save(fig, *args, **kwargs)
        renderer = fig.canvas.get_renderer()
        canvas = fig.bbox
        texts = [fig._suptitle] if fig._suptitle is not None else []
        for ax in fig.axes:
            texts += [ax.title, ax.xaxis.label, ax.yaxis.label]
        for text in texts:
            if text.get_text() and text.get_visible():
                box = text.get_window_extent(renderer)
                if box.x0 < canvas.x0 - 0.5 or box.x1 > canvas.x1 + 0.5 or box.y0 < canvas.y0 - 0.5 \
                        or box.y1 > canvas.y1 + 0.5:
                    found.append((str(args[0]), text.get_text()))
        return result

    monkeypatch.setattr(Figure, "savefig", checked)
    return found


def test_a_flights_panels_keep_a_long_title_inside(tmp_path, outside):
    responses = {"sl_flc": flight.simulate(Scenario(duration=1.0), "sl_flc")}
    paths = plots.flight_panels(responses, tmp_path, title=LONG)
    assert len(paths) == 7
    assert outside == []


def test_the_second_order_panels_keep_their_titles_inside(tmp_path, outside):
    paths = plots.second_order_panels(second_order.run_study(), tmp_path, second_order.LABELS)
    assert len(paths) == 6
    assert outside == []


def test_the_check_sees_a_title_that_runs_off_the_canvas(tmp_path, outside):
    """Without fit_texts, the same title on a narrow figure is reported."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4, 3))
    fig.suptitle(LONG, fontsize=10)
    fig.savefig(tmp_path / "clipped.png")
    plt.close(fig)
    assert outside and outside[0][1] == LONG


def test_a_laid_out_figure_is_saved_without_a_second_layout(tmp_path):
    """fit_texts leaves no layout engine on the figure: with one, savefig lays the figure out
    again in a draw of its own (a third of a panel's time); the pixels are the same."""
    import matplotlib.pyplot as plt
    import numpy as np

    def drawn(finish):
        fig, ax = plt.subplots(figsize=(5, 3))
        ax.plot(np.sin(np.linspace(0, 9, 500)))
        ax.set_title("a title")
        ax.set_ylabel("y (m)")
        finish(fig)
        fig.canvas.draw()
        pixels = np.asarray(fig.canvas.buffer_rgba()).copy()
        engine = fig.get_layout_engine()
        plt.close(fig)
        return pixels, engine

    ours, engine = drawn(plots.fit_texts)
    theirs, _ = drawn(lambda fig: fig.tight_layout())
    assert engine is None
    assert np.array_equal(ours, theirs)


def test_a_label_left_off_the_canvas_is_laid_out_and_saved_again(tmp_path, monkeypatch, outside):
    """save_fitted checks the figure it saved: an axis label off the edge (here no layout was
    done at all, and the label sits left of the canvas) makes it lay out and save once more."""
    import matplotlib.pyplot as plt

    monkeypatch.setattr(plots, "fit_texts", lambda fig: None)
    fig, ax = plt.subplots(figsize=(3, 2))
    ax.plot([0, 1], [0, 1e7])
    ax.ticklabel_format(style="plain")
    ax.set_ylabel("a label (m)")
    plots.save_fitted(fig, tmp_path / "label.png")
    assert [text for _, text in outside] == ["a label (m)"]  # the first save only
    assert plots.texts_outside(fig) == []
    plt.close(fig)
    assert (tmp_path / "label.png").stat().st_size > 0


@pytest.mark.parametrize("dpi", [100, 110, 120])
def test_a_figure_is_saved_at_its_dpi_with_its_labels_inside_the_file(tmp_path, dpi):
    """What is in the PNG: figsize x dpi pixels, and a frame of background round the edge (a
    label laid out at one resolution and drawn at another runs over it). The long labels are a
    campaign map's and tune's importances'."""
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.image import imread

    fig, ax = plt.subplots(figsize=(3.0, 2.6))
    ax.imshow(np.arange(4.0).reshape(2, 2))
    ax.set_xlabel("importance for the mean Euclidean error (PED-ANOVA)")
    ax.set_ylabel("controller.position_learning_rates[1]")
    ax.set_title("mean Euclidean error, SL-FLC", fontsize=9)
    path = plots.save_fitted(fig, tmp_path / "map.png", dpi=dpi)
    plt.close(fig)
    image = imread(path)
    assert image.shape[:2] == (round(2.6 * dpi), round(3.0 * dpi))
    frame = np.concatenate([image[0], image[-1], image[:, 0], image[:, -1]])[:, :3]
    assert frame.min() > 0.99  # white: nothing drawn over the edge
