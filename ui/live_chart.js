// A plotly figure kept mounted: each new figure (plotly's JSON) goes to Plotly.react on the same node.
// Loaded by ui/live_chart.py as an st.components.v2 module; Streamlit calls the default export again
// with the new data whenever the figure changes, and the returned function when the chart goes away.
// While the run trains, new figures also come from the page's live feed (ui/live_readout.js), as a window
// event carrying {element key: {figure, stamp}}; a figure older than the one drawn is never drawn.

const FIGURES_EVENT = "mac-lab-live-figures"; // as ui/live_readout.js sends it

function loadPlotly(url) {
  if (window.Plotly) return Promise.resolve(window.Plotly);
  if (!window.__macLabPlotly) {
    window.__macLabPlotly = new Promise((resolve, reject) => {
      const script = document.createElement("script");
      script.src = url;
      script.async = true;
      script.onload = () => resolve(window.Plotly);
      script.onerror = () => {
        window.__macLabPlotly = null;
        reject(new Error("plotly.js could not be loaded from " + url));
      };
      document.head.appendChild(script);
    });
  }
  return window.__macLabPlotly;
}

// Streamlit's own plotly theme (what st.plotly_chart applies), from the page's theme variables; its type sizes
// (12 / 14 / 16 px for a figure's 14 px font) grow with the figure's font, so projector mode's larger type
// reaches the ticks, axis titles and legends too
function themeLayout(node, base) {
  const css = getComputedStyle(node);
  const v = (name, fallback) => (css.getPropertyValue(name) || "").trim() || fallback;
  const text = v("--st-text-color", "#31333F");
  const faded = "rgba(49, 51, 63, 0.7)";
  const faint = "rgba(49, 51, 63, 0.05)";
  const bg = v("--st-background-color", "#FFFFFF");
  const font = v("--st-font", '"Source Sans", sans-serif');
  const heading = v("--st-heading-font", font);
  const px = (size) => Math.round((size * base) / 14 * 10) / 10;
  const axis = (x) => ({
    zerolinecolor: faint, gridcolor: faint, tickcolor: faint, automargin: true, minor: {gridcolor: faint},
    tickfont: {color: faded, size: px(12)}, title: {font: {color: faded, size: px(14)}, standoff: x ? 20 : 24},
    ...(x ? {showgrid: false, zeroline: false} : {ticklabelposition: "outside"}),
  });
  return {
    font: {color: faded, family: font, size: px(12)},
    title: {font: {family: heading, size: px(16), color: text}, xanchor: "left", x: 0, pad: {l: 4}},
    legend: {font: {size: px(12), color: text}, bordercolor: "rgba(0,0,0,0)", borderwidth: 0, valign: "top",
             title: {font: {size: px(12), color: faded}, side: "top"}},
    paper_bgcolor: bg, plot_bgcolor: bg, xaxis: axis(true), yaxis: axis(false),
    margin: {pad: 8, r: 0, l: 0},
    hoverlabel: {bgcolor: bg, bordercolor: faded, font: {color: faded, family: font, size: px(12)}},
    coloraxis: {colorbar: {thickness: 16, outlinewidth: 0, tickfont: {color: faded, size: px(12)},
                           title: {font: {color: faded, size: px(14)}}}},
  };
}

export default function (component) {
  const { data, parentElement } = component;
  let state = parentElement.__macLabChart;
  if (!state) {
    const gd = document.createElement("div");
    gd.className = "mac-lab-live-chart";
    gd.style.width = "100%";
    const error = document.createElement("div");
    error.className = "mac-lab-live-chart-error";
    parentElement.append(gd, error);
    state = parentElement.__macLabChart = { gd, error, busy: false, next: null, redraws: 0, observer: null, stamp: -1 };
    state.observer = new ResizeObserver(() => {
      // (not while the chart is hidden or leaving the page: plotly refuses to size a plot it cannot see)
      if (state.drawn && window.Plotly && gd.isConnected && gd.offsetParent !== null) {
        Promise.resolve(window.Plotly.Plots.resize(gd)).catch(() => {});
      }
    });
    state.observer.observe(gd);
    state.onFigures = (e) => {
      const f = e.detail[state.name];
      if (f && state.last && f.stamp > state.stamp) {
        state.next = { ...state.last, figure: f.figure, stamp: f.stamp };
        state.draw();
      }
    };
    window.addEventListener(FIGURES_EVENT, state.onFigures);
    gd.addEventListener("pointerenter", () => {
      if (state.isStatic && state.last && !(state.last.config || {}).staticPlot) {
        state.next = { ...state.last, figure: state.shown, stamp: state.stamp, hover: true };
        state.draw();
      }
    });
  }
  state.name = data.name;
  state.last = data;
  if (!state.drawn || (data.stamp || 0) >= state.stamp) state.next = data;
  else if (JSON.stringify(data.config || {}) !== state.config) state.next = { ...data, figure: state.shown, stamp: state.stamp };
  const draw = async () => {
    if (state.busy) return; // the newest figure is drawn when the current draw ends
    state.busy = true;
    try {
      while (state.next) {
        const d = state.next;
        state.next = null;
        const Plotly = await loadPlotly(d.plotly);
        let cfg = d.config || {};
        // a static chart asked for hover (the run paused or ended) stays static until the pointer first enters
        // it: making a chart interactive is a fresh plot, 100-400 ms of the browser's CPU per chart at every Pause
        if (!cfg.staticPlot && state.drawn && state.isStatic && !d.hover) cfg = { ...cfg, staticPlot: true };
        const config = JSON.stringify(cfg);
        // a rerun of the page sends every chart again: one whose figure and config did not change is left as is,
        // and so is an interactive one asked to turn static (Train after Pause): its next figure is drawn static
        if (state.drawn && d.figure === state.figure && (config === state.config || (cfg.staticPlot && !state.isStatic))) continue;
        const fig = JSON.parse(d.figure);
        const layout = fig.layout || {};
        if (layout.title && typeof layout.title.text === "string" && !layout.title.text.startsWith("<b>")) {
          layout.title.text = "<b>" + layout.title.text + "</b>"; // as st.plotly_chart shows a title
        }
        const base = (layout.font && layout.font.size) || 14;
        layout.template = { layout: themeLayout(parentElement, base), data: (layout.template || {}).data || {} };
        state.gd.style.height = (layout.height || 450) + "px";
        // a new config (hover on or off) is a fresh plot on the same node; Plotly.react's config change
        // leaves a hover handler behind that fails on the next relayout
        const plot = state.drawn && config === state.config ? Plotly.react : Plotly.newPlot;
        state.config = config;
        state.figure = null;
        await plot(state.gd, fig.data || [], layout, cfg);
        state.isStatic = !!cfg.staticPlot;
        state.error.textContent = "";
        state.figure = d.figure;
        state.stamp = Math.max(state.stamp, d.stamp || 0);
        state.shown = d.figure;
        state.drawn = true;
        state.redraws += 1;
        state.gd.dataset.redraws = String(state.redraws);
      }
    } catch (e) {
      console.error(e);
      state.error.textContent = "This chart could not be drawn: " + e;
    } finally {
      state.busy = false;
    }
  };
  state.draw = draw;
  draw();
  // Streamlit runs this cleanup when the chart goes away, and also at once for a call overtaken by newer data
  // (its module import was still pending): only a chart no longer on the page is taken down
  return () => {
    setTimeout(() => {
      if (parentElement.isConnected || parentElement.__macLabChart !== state) return;
      state.observer.disconnect();
      window.removeEventListener(FIGURES_EVENT, state.onFigures);
      if (window.Plotly) window.Plotly.purge(state.gd);
      delete parentElement.__macLabChart;
    }, 0);
  };
}
