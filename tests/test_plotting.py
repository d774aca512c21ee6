"""Map figures: what is drawn, the zoomed view, atomic PNG writes, RGB frames, and bad input."""

from __future__ import annotations

import ast
import math
import os
import subprocess
import sys
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
import torch
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

import uav_rl.env
from uav_rl.env import MapSpec, load_map
from uav_rl.plotting import SAVE_DPI, plot_map, render_rgb, save_png

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PURE_RED = (255, 0, 0)  # the paths' colour; the goal area's tab:red is (214, 39, 40)


def _read_rgb(path: Path) -> np.ndarray:
    """A saved PNG as [H, W, 3] uint8, checked opaque."""
    image = matplotlib.image.imread(path)
    assert image.dtype == np.float32 and image.shape[-1] == 4 and (image[..., 3] == 1.0).all()
    return np.round(image[..., :3] * 255).astype(np.uint8)


def _assert_saved_tight_at_save_dpi(figure: Figure, rgb: np.ndarray) -> None:
    # save_png writes bbox_inches="tight": the figure's tight bounding box, padded by savefig.pad_inches,
    # at SAVE_DPI dots per inch (matplotlib truncates to whole pixels).
    figure.set_dpi(SAVE_DPI)
    box = figure.get_tightbbox(figure.canvas.get_renderer()).padded(matplotlib.rcParams["savefig.pad_inches"])
    height, width = rgb.shape[:2]
    assert abs(width - box.width * SAVE_DPI) <= 1 and abs(height - box.height * SAVE_DPI) <= 1, (rgb.shape, box)


def _assert_obstacles_are_black(figure: Figure, spec: MapSpec, rgb: np.ndarray) -> None:
    """As many pure black pixels as the obstacles' area in pixels (plus a little black text)."""
    figure.set_dpi(SAVE_DPI)
    (x0, y0), (x1, y1) = figure.axes[0].transData.transform([[0.0, 0.0], [1.0, 1.0]])  # pixels per metre
    area_m2 = sum(math.pi * r**2 for _, _, r in spec.circles) + sum(
        (x_hi - x_lo) * (y_hi - y_lo) for x_lo, y_lo, x_hi, y_hi in spec.rectangles)
    obstacles_px = area_m2 * (x1 - x0) * (y1 - y0)
    black = int((rgb == 0).all(-1).sum())
    text_px = 0.01 * rgb.shape[0] * rgb.shape[1]  # tick labels, title and frame: about 0.2 % on an empty map
    assert 0.95 * obstacles_px <= black <= obstacles_px + text_px, (black, obstacles_px)


def _colour_count(rgb: np.ndarray) -> int:
    return len(np.unique(rgb.reshape(-1, 3), axis=0))


def _count(rgb: np.ndarray, colour: tuple[int, int, int]) -> int:
    return int((rgb == np.array(colour, dtype=np.uint8)).all(-1).sum())


def _patches(figure: Figure, kind: type) -> list:
    return [p for p in figure.axes[0].patches if type(p) is kind]


def _dashed_lines(figure: Figure) -> list:
    return [line for line in figure.axes[0].get_lines() if line.get_linestyle() == "--"]


def test_layout_elements_are_all_drawn():
    spec = load_map("mixed")  # 3 circles, 4 rectangles
    figure = plot_map(spec)
    circles = _patches(figure, Circle)
    rectangles = _patches(figure, Rectangle)
    assert len(circles) == 3 + 1  # obstacles + the goal area
    assert len(rectangles) == 4 + 1  # obstacles + the bounds frame
    goal = [c for c in circles if c.center == (250.0, 250.0)]
    assert len(goal) == 1 and goal[0].radius == 12.0
    frame = [r for r in rectangles if not r.get_fill()]
    assert len(frame) == 1 and (frame[0].get_x(), frame[0].get_width()) == (-300.0, 1100.0)
    obstacles = [p for p in circles + rectangles if p.get_fill() and p is not goal[0]]
    assert all(tuple(p.get_facecolor()[:3]) == (0.0, 0.0, 0.0) for p in obstacles)  # black
    assert figure.axes[0].get_title() == "mixed"
    assert figure.axes[0].get_aspect() == 1.0


def test_view_zooms_to_the_content_not_the_bounds():
    spec = load_map("mixed")
    axes = plot_map(spec).axes[0]
    (x_lo, x_hi), (y_lo, y_hi) = axes.get_xlim(), axes.get_ylim()
    # content: x from -40 (rectangle) to 262 (goal + radius), y from 0 (start) to 262
    assert x_lo < -40 and x_hi > 262 and y_lo < 0 and y_hi > 262
    assert x_hi - x_lo < 400 and y_hi - y_lo < 400  # far tighter than the 1100 m bounds


def test_view_grows_to_contain_the_paths():
    path = np.array([[0.0, 0.0], [-150.0, -20.0], [-200.0, 400.0]])
    axes = plot_map("simple", [path]).axes[0]
    assert axes.get_xlim()[0] < -200 and axes.get_ylim()[1] > 400
    lines = _dashed_lines(axes.figure)
    assert len(lines) == 1 and lines[0].get_color() == "red"
    np.testing.assert_array_equal(np.asarray(lines[0].get_xydata()), path)


def test_tensors_batches_and_failures():
    paths = torch.tensor([[[0.0, 0.0], [15.0, 0.0]], [[0.0, 0.0], [0.0, 15.0]], [[0.0, 0.0], [-15.0, 0.0]]])
    figure = plot_map("dense", paths, successes=[True, False, True])
    colors = [line.get_color() for line in _dashed_lines(figure)]
    assert colors.count("red") == 2 and len(colors) == 3
    legend = [text.get_text() for text in figure.axes[0].get_legend().get_texts()]
    assert "success (2/3)" in legend and "failure (1/3)" in legend
    assert len(_dashed_lines(plot_map("dense", list(paths)))) == 3  # a list of [T, 2] tensors too
    assert len(_dashed_lines(plot_map("dense", paths[0]))) == 1  # one [T, 2] path


def test_draws_into_given_axes_with_a_title():
    figure = Figure()
    ax = figure.add_subplot()
    assert plot_map({"goal": [100, 100]}, ax=ax, title="custom title") is figure
    assert ax.get_title() == "custom title"


def test_saves_a_png_atomically(tmp_path):
    target = tmp_path / "figures" / "mixed.png"
    figure = plot_map("mixed", [np.array([[0.0, 0.0], [30.0, 5.0]])], path=target)
    assert target.read_bytes()[:8] == PNG_SIGNATURE
    assert os.listdir(target.parent) == ["mixed.png"]  # no temporary file left behind
    rgb = _read_rgb(target)
    _assert_saved_tight_at_save_dpi(figure, rgb)
    assert tuple(figure.get_size_inches()) == (6.0, 6.0)
    assert rgb.shape[0] < 900 and rgb.shape[1] < 900  # the tight crop trims the 6 in x 150 dpi canvas
    assert _colour_count(rgb) > 50  # not blank: white, black, greys, greens, reds and their antialiasing
    _assert_obstacles_are_black(figure, load_map("mixed"), rgb)
    # The path is the only pure red: absent from the same map saved without it.
    without = tmp_path / "without.png"
    plot_map("mixed", path=without)
    assert _count(rgb, PURE_RED) > 20 and _count(_read_rgb(without), PURE_RED) == 0


def test_a_failed_save_keeps_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "plot.png"
    target.write_bytes(b"previous figure")
    figure = plot_map("simple")

    def broken_savefig(*args, **kwargs):
        with open(args[0], "wb") as handle:  # half-written, then the failure
            handle.write(b"\x89PNG partial")
        raise OSError("disk full")

    monkeypatch.setattr(figure, "savefig", broken_savefig)
    with pytest.raises(OSError, match="disk full"):
        save_png(figure, target)
    assert target.read_bytes() == b"previous figure"
    assert os.listdir(tmp_path) == ["plot.png"]


def test_render_rgb_frame():
    frame = render_rgb("mixed", [np.array([[0.0, 0.0], [-60.0, -60.0], [-120.0, 0.0]])])
    assert frame.dtype == np.uint8 and frame.shape == (400, 400, 3)
    black = (frame < 30).all(-1).sum()
    green = (frame[..., 1] > 120) & (frame[..., 0] < 100) & (frame[..., 2] < 100)
    red = (frame[..., 0] > 200) & (frame[..., 1] < 60) & (frame[..., 2] < 60)
    assert black > 2000 and green.sum() > 20 and red.sum() > 50
    # deterministic, and the path adds red
    assert np.array_equal(frame, render_rgb("mixed", [np.array([[0.0, 0.0], [-60.0, -60.0], [-120.0, 0.0]])]))
    without = render_rgb("mixed", None)
    red_without = (without[..., 0] > 200) & (without[..., 1] < 60) & (without[..., 2] < 60)
    assert red.sum() > red_without.sum()


def test_env_layouts_plot(tmp_path):
    from uav_rl.env import UAVEnv

    env = UAVEnv("random", num_envs=2, seed=0)
    env.reset()
    layout = env.layout(1)
    assert isinstance(layout, MapSpec)
    figure = plot_map(layout, path=tmp_path / "random.png")
    assert len(_patches(figure, Circle)) == len(layout.circles) + 1
    assert figure.axes[0].get_title() == "random[1]"
    rgb = _read_rgb(tmp_path / "random.png")
    _assert_saved_tight_at_save_dpi(figure, rgb)
    assert _colour_count(rgb) > 50
    assert layout.circles  # obstacles to find in black
    _assert_obstacles_are_black(figure, layout, rgb)
    assert _count(rgb, PURE_RED) == 0  # no path drawn


@pytest.mark.parametrize(
    ("call", "pattern"),
    [
        (lambda: plot_map("random"), r"random map is a generator"),
        (lambda: plot_map("mixed", [np.zeros((5, 3))]), r"trajectories\[0\]: shape \(5, 3\), expected \[T, 2\]"),
        (lambda: plot_map("mixed", [np.zeros((5, 2))], successes=[True, False]), r"2 flags for 1 trajectories"),
        (lambda: plot_map({"goal_radius": -1}), r"map\.goal_radius=-1\.0"),
    ],
)
def test_bad_input_is_a_value_error(call, pattern):
    with pytest.raises(ValueError, match=pattern):
        call()


def test_env_modules_import_plotting_only_lazily():
    # Module-level imports of every file under uav_rl/env, its subpackages included: the env never draws
    # (the gymnasium adapter, uav_rl.gym, renders from above it).
    env_dir = Path(uav_rl.env.__file__).parent
    for source in sorted(env_dir.rglob("*.py")):
        for node in ast.parse(source.read_text()).body:
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            for name in names:
                assert not name.startswith(("matplotlib", "uav_rl.plotting")), f"{source.name} imports {name}"


@pytest.mark.slow
def test_env_code_does_not_import_plotting_or_matplotlib():
    code = (
        "import sys, uav_rl\n"
        "from uav_rl.env import UAVEnv\n"
        "UAVEnv('mixed', num_envs=2, seed=0).rollout(3)\n"
        "print(sorted(m for m in sys.modules if m == 'uav_rl.plotting' or m.startswith('matplotlib')))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"
