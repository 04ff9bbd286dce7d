"""The charts an AppTest run drew, as plotly figure dicts: those of `st.plotly_chart` and the live charts of
`ui.live_chart.chart` (the Train page's), which carry the same plotly JSON."""

from __future__ import annotations

import json

LIVE_COMPONENT = "mac_lab_live_plotly"


def live_charts(at) -> dict[str, dict]:
    """{element key: figure dict} of the live charts drawn."""
    out = {}
    for el in at.get("bidi_component"):
        if el.proto.component_name == LIVE_COMPONENT:
            out[el.key] = json.loads(json.loads(el.proto.json)["figure"])
    return out


def chart_specs(at) -> list[dict]:
    """Every chart's figure dict, `st.plotly_chart`'s and the live ones."""
    return [json.loads(el.proto.spec) for el in at.get("plotly_chart")] + list(live_charts(at).values())


READOUT_COMPONENT = "mac_lab_live_readout"


def readout(at) -> dict | None:
    """The Train page's progress readout as the run drew it ({"metrics": [{label, value, help}], "fraction",
    "text"}), or None if the page shows none."""
    for el in at.get("bidi_component"):
        if el.proto.component_name == READOUT_COMPONENT:
            return json.loads(el.proto.json)["readout"]
    return None
