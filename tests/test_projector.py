"""Projector mode: every chart on every page in the Okabe–Ito palette with type ≥ 1.5× and thick lines; the
toggle is global (drawn by app.py) and kept in the URL."""

import re

import pytest
from app_charts import chart_specs
from streamlit.testing.v1 import AppTest

from mac_core.presentation import figures
from mac_core.presentation.figures import OKABE_ITO, projector_color, projector_figure

PAGES = ["home", "lessons", "grid_builder", "train", "mlmc", "mixing", "theory"]
ALLOWED = {c.upper() for c in OKABE_ITO}


def _colors(node, key=""):
    """Every colour string in a figure's dict (rgba reduced to its hex rgb)."""
    if isinstance(node, dict):
        for k, v in node.items():
            if k == "colorscale" and isinstance(v, list):
                yield from (c for _, c in v)
            else:
                yield from _colors(v, k)
    elif isinstance(node, list):
        for v in node:
            yield from _colors(v, key)
    elif isinstance(node, str) and "color" in key.lower():
        yield node


def _hex(c: str) -> str | None:
    m = re.match(r"^#([0-9a-fA-F]{6})$", c)
    if m:
        return "#" + m.group(1).upper()
    m = re.match(r"^rgba?\((\d+),\s*(\d+),\s*(\d+)", c)
    return "#{:02X}{:02X}{:02X}".format(*map(int, m.groups())) if m else None


def _off_palette(spec: dict) -> list[str]:
    out = []
    for c in _colors(spec):
        h = _hex(c)
        if h is None:
            continue  # a named scale (Viridis, RdBu: colour-blind safe) or colour
        rgb = [int(h[i : i + 2], 16) for i in (1, 3, 5)]
        if max(rgb) - min(rgb) >= 24 and h not in ALLOWED:
            out.append(c)
    return out


def _font_sizes(node, parent=""):
    if isinstance(node, dict):
        for k, v in node.items():
            if k == "size" and parent.endswith("font"):
                yield v
            else:
                yield from _font_sizes(v, k)
    elif isinstance(node, list):
        for v in node:
            yield from _font_sizes(v, parent)


def _open(app_path, page, projector):
    at = AppTest.from_file(app_path, default_timeout=120)
    if projector:
        at.query_params["projector"] = "1"
    at.run()
    if page != "home":
        at.switch_page(f"app_pages/{page}.py").run()
    if page == "train":
        next(b for b in at.button if b.key == "train_step").click().run()
    if page == "mlmc":
        next(b for b in at.button if b.key == "lab_run_button").click().run()
    assert not at.exception, at.exception
    return at


def _charts(at) -> list[dict]:
    return chart_specs(at)


@pytest.mark.parametrize("page", PAGES)
def test_every_chart_on_every_page_is_restyled(app_path, page):
    at = _open(app_path, page, projector=True)
    assert at.toggle(key="projector").value is True
    assert any("font-size: 24px" in el.proto.body for el in at.get("html"))  # the page's type: 1.5 × 16 px
    specs = _charts(at)
    if page == "train":  # its live charts: J, the panels, the rollouts, a grid per method
        assert len(specs) >= 5, len(specs)
    for spec in specs:
        assert _off_palette(spec) == [], (page, spec["layout"].get("title"))
        assert spec["layout"]["font"]["size"] >= 1.5 * 14
        sizes = list(_font_sizes(spec))
        assert sizes and min(sizes) >= 1.5 * 10, (page, sorted(sizes)[:3])
        widths = [t["line"]["width"] for t in spec["data"] if "lines" in t.get("mode", "") and "width" in t["line"]]
        assert all(w >= 3 or w == 0 for w in widths), (page, widths)


def test_without_projector_mode_some_charts_are_off_the_palette(app_path):
    # the check above can fail: the builder's grid (start, goal, trap colours) is not Okabe–Ito by default
    at = _open(app_path, "grid_builder", projector=False)
    assert at.toggle(key="projector").value is False
    assert any(_off_palette(spec) for spec in _charts(at))
    assert not any("font-size: 24px" in el.proto.body for el in at.get("html"))


def test_the_toggle_is_kept_in_the_url_on_every_page(app_path):
    at = AppTest.from_file(app_path, default_timeout=120)
    at.run()
    assert "projector" not in at.query_params
    at.toggle(key="projector").set_value(True).run()
    assert at.toggle(key="projector").help
    for page in ("train", "mixing", "home"):  # the Train page rewrites the query parameters
        at.switch_page(f"app_pages/{page}.py").run()
        assert at.query_params["projector"] in ("1", ["1"]), page
        assert at.toggle(key="projector").value is True
    at.toggle(key="projector").set_value(False).run()
    assert "projector" not in at.query_params


def test_projector_colors_map_to_the_palette():
    assert projector_color("#D55E00") == "#D55E00"
    assert projector_color("#3A7BD5") == "#0072B2"  # the start cell: chosen counterpart
    assert projector_color("#2ca02c") in OKABE_ITO  # anything else: the nearest
    assert projector_color("rgba(213,94,0,0.18)") == "rgba(213,94,0,0.18)"  # alpha kept
    assert projector_color("rgba(44,160,44,0.3)").endswith(",0.3)")
    assert projector_color("#F3F1EA") == "#F3F1EA" and projector_color("#333333") == "#333333"  # greys stay
    assert projector_color("Viridis") == "Viridis"


def test_projector_figure_is_valid_wraps_long_titles_and_scales_type():
    import plotly.graph_objects as go

    from mac_core.presentation import grid_figures as gridviz

    fig = gridviz.line_figure([("a", [0, 1], [1, 2])], "Mixing time as the policy sharpens, a long title", "x", "y")
    out = projector_figure(fig)
    go.Figure(out.to_dict())  # valid
    assert "<br>" in out.layout.title.text
    assert out.layout.font.size >= 1.5 * fig.layout.font.size
    assert all(t.line.width >= 3 for t in out.data)
    assert figures.projector_figure(go.Figure()).layout.font.size >= 1.5 * 12
