"""What a page prints, read from an AppTest run: every text element, metric, widget label, expander,
table header and chart text, each with the help text Streamlit shows beside it (tests/test_notation.py)."""

from __future__ import annotations

from dataclasses import dataclass

from app_charts import chart_specs, readout
from streamlit.testing.v1 import AppTest

TEXT_KINDS = ("title", "header", "subheader", "markdown", "caption", "latex", "info", "warning", "error", "success")
WIDGET_KINDS = (
    "button",
    "checkbox",
    "radio",
    "selectbox",
    "select_slider",
    "slider",
    "number_input",
    "text_area",
    "toggle",
    "multiselect",
)


@dataclass(frozen=True)
class Printed:
    kind: str
    text: str
    help: str  # the tooltip shown beside it ("" when there is none)


def _chart_texts(spec: dict) -> list[str]:
    layout = spec.get("layout", {})
    out = []

    def title(t):
        if isinstance(t, dict):
            t = t.get("text")
        if isinstance(t, str) and t:
            out.append(t)

    title(layout.get("title"))
    for key, value in layout.items():
        if key.startswith(("xaxis", "yaxis")) and isinstance(value, dict):
            title(value.get("title"))
            out += [str(t) for t in value.get("ticktext") or []]
    out += [a.get("text", "") for a in layout.get("annotations", []) if a.get("text")]
    for trace in spec.get("data", []):
        if trace.get("name") and trace.get("showlegend", True) is not False:
            out.append(str(trace["name"]))
        if trace.get("hovertemplate"):
            out.append(str(trace["hovertemplate"]))
    return out


def printed(at: AppTest) -> list[Printed]:
    """Everything the page `at` shows as text, with its help."""
    out: list[Printed] = []
    for kind in TEXT_KINDS:
        for el in getattr(at, kind):
            proto = el.proto
            body = getattr(proto, "body", None) or getattr(el, "value", "")
            out.append(Printed(kind, str(body), getattr(proto, "help", "") or ""))
    for m in at.metric:
        out.append(Printed("metric", f"{m.label}\n{m.value}", m.proto.help or ""))
    shown = readout(at)  # the Train page's progress readout (its own component)
    for m in shown["metrics"] if shown else []:
        out.append(Printed("metric", f"{m['label']}\n{m['value']}", m["help"]))
    if shown:
        out.append(Printed("progress", shown["text"], ""))
    for kind in WIDGET_KINDS:
        for w in getattr(at, kind):
            text = str(w.label)
            options = getattr(w, "options", None)
            if options:
                text += "\n" + "\n".join(map(str, options))
            out.append(Printed(kind, text, w.help or ""))
    for e in at.expander:
        out.append(Printed("expander", e.label, ""))
    for d in at.dataframe:
        out.append(Printed("dataframe", "\n".join(map(str, d.value.columns)), ""))
    for spec in chart_specs(at):  # st.plotly_chart's and the Train page's live charts
        out += [Printed("chart", t, "") for t in _chart_texts(spec)]
    return out
