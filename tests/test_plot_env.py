"""Structure of the map pictures: legend and mission area outside the data, names placed."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from ltlsynth.envs.maps import MapEnv
from ltlsynth.envs.plot import env_figure
from ltlsynth.envs.registry import load_env


@pytest.fixture(scope="module", params=["mars-melas", "mars-coprates", "patrol", "room"])
def drawn(request: pytest.FixtureRequest) -> Any:
    import matplotlib.pyplot as plt

    env = load_env(request.param)
    fig = env_figure(env)
    fig.canvas.draw()
    yield env, fig, fig.canvas.get_renderer()
    plt.close(fig)


def _main(fig: Any) -> Any:
    return fig.axes[0]


def _labels(ax: Any) -> list[Any]:
    return [t for t in ax.texts if t.get_gid() == "region-label"]


def test_the_legend_lies_outside_the_data_area(drawn: Any) -> None:
    # Broken when the legend sat in the upper right corner: it hid region b / the goal cell.
    _, fig, renderer = drawn
    ax = _main(fig)
    legend = ax.get_legend().get_window_extent(renderer)
    assert not legend.overlaps(ax.get_window_extent(renderer))


def test_the_mission_area_is_beside_the_map_not_on_it(drawn: Any) -> None:
    # Broken when the inset covered the north wall and its tick labels met the map's.
    env, fig, renderer = drawn
    ax = _main(fig)
    insets = [a for a in ax.child_axes if a.get_gid() == "mission-area"]
    if not env.ref.startswith("mars"):
        assert insets == []
        return
    (sub,) = insets
    frame = ax.get_window_extent(renderer)
    # the tight box holds the drawn tick labels and the title
    assert not sub.get_tightbbox(renderer).overlaps(frame)
    legend = ax.get_legend().get_window_extent(renderer)
    assert not sub.get_tightbbox(renderer).overlaps(legend)


def test_every_region_is_named_once_and_no_names_collide(drawn: Any) -> None:
    # Broken when the walls had no name and Coprates' "knob" sat on the start star.
    env, fig, renderer = drawn
    if not isinstance(env, MapEnv):
        return
    labels = [t for a in [_main(fig), *_main(fig).child_axes] for t in _labels(a)]
    assert sorted(t.get_text() for t in labels) == sorted(r.name for r in env.spec.regions)
    boxes = [t.get_window_extent(renderer) for t in labels]
    for i, a in enumerate(boxes):
        for b in boxes[i + 1 :]:
            assert not a.overlaps(b)
    stars = [line for line in _main(fig).lines if line.get_gid() == "start"]
    for star in stars:
        for t, box in zip(labels, boxes, strict=True):
            assert not box.overlaps(star.get_window_extent(renderer)), t.get_text()


def test_a_wall_is_named_inside_it(drawn: Any) -> None:
    env, fig, _ = drawn
    if not env.ref.startswith("mars"):
        return
    regions = {r.name: r.region for r in env.spec.regions}
    for t in _labels(_main(fig)):
        if t.get_text().endswith("wall"):
            x, y = t.xy
            assert regions[t.get_text()].contains(np.array([[x, y]]))[0]


def test_a_height_field_shades_the_terrain() -> None:
    import matplotlib.pyplot as plt

    base = load_env("patrol")
    assert isinstance(base, MapEnv)

    class Hilly(MapEnv):
        def height_field(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
            return np.sin(x) * np.cos(y)

    env = Hilly(base.spec)
    fig = env_figure(env)
    try:
        assert len(_main(fig).images) == 1
    finally:
        plt.close(fig)
    fig = env_figure(base)
    try:
        assert len(_main(fig).images) == 0
    finally:
        plt.close(fig)
