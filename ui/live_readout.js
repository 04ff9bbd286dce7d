// The Train page's progress readout (metrics and a progress bar), and while the run trains its poller: every
// `period` seconds it asks the server's live feed (ui/live_feed.py) for the readout and the live charts' new
// figures, draws the readout and hands each figure to its chart (ui/live_chart.js) as a "mac-lab-live-figures"
// event. Loaded by ui/live_readout.py as an st.components.v2 module; Streamlit calls the default export again with
// new data at every run of the page's progress fragment, and the returned function when the readout goes away.

export const FIGURES_EVENT = "mac-lab-live-figures";
const FIRST_POLL_MS = 200;

function el(tag, className) {
  const e = document.createElement(tag);
  e.className = className;
  return e;
}

function build(parentElement) {
  const root = el("div", "mac-lab-readout");
  const metrics = el("div", "mac-lab-metrics");
  const progress = el("div", "mac-lab-progress");
  progress.setAttribute("role", "progressbar");
  progress.setAttribute("aria-valuemin", "0");
  progress.setAttribute("aria-valuemax", "100");
  const text = el("p", "mac-lab-progress-text");
  const track = el("div", "mac-lab-progress-track");
  const bar = el("div", "mac-lab-progress-bar");
  track.append(bar);
  progress.append(text, track);
  root.append(metrics, progress);
  parentElement.append(root);
  return { root, metrics, progress, text, bar, cells: [], generation: 0, timer: null, since: 0, changes: 0 };
}

function metricCell() {
  const cell = el("div", "mac-lab-metric");
  const label = el("div", "mac-lab-metric-label");
  const name = document.createElement("span");
  const help = el("span", "mac-lab-metric-help");
  help.textContent = "?";
  help.setAttribute("tabindex", "0");
  label.append(name, help);
  const value = el("div", "mac-lab-metric-value");
  cell.append(label, value);
  return { cell, name, help, value };
}

function render(s, readout) {
  if (!readout) return;
  const metrics = readout.metrics || [];
  while (s.cells.length < metrics.length) {
    const c = metricCell();
    s.metrics.append(c.cell);
    s.cells.push(c);
  }
  while (s.cells.length > metrics.length) s.cells.pop().cell.remove();
  let changed = false;
  metrics.forEach((m, i) => {
    const c = s.cells[i];
    if (c.name.textContent !== m.label) c.name.textContent = m.label;
    if (c.help.title !== m.help) {
      c.help.title = m.help;
      c.help.setAttribute("aria-label", m.help);
    }
    if (c.value.textContent !== m.value) {
      c.value.textContent = m.value;
      changed = true;
    }
  });
  if (s.text.textContent !== readout.text) {
    s.text.textContent = readout.text;
    changed = true;
  }
  const pct = Math.round(100 * readout.fraction * 10) / 10;
  s.bar.style.width = pct + "%";
  s.progress.setAttribute("aria-valuenow", String(pct));
  if (changed) s.root.dataset.changes = String(++s.changes);
}

export default function (component) {
  const { data, parentElement, setTriggerValue } = component;
  let s = parentElement.__macLabReadout;
  if (!s) s = parentElement.__macLabReadout = build(parentElement);
  render(s, data.readout);
  // a new run of the fragment: the poller it started before (if any) gives way to this one's
  const generation = ++s.generation;
  clearTimeout(s.timer);
  s.timer = null;
  const poll = async () => {
    if (generation !== s.generation || !parentElement.isConnected) return;
    const began = performance.now();
    let wait = 1000 * data.period;
    try {
      const r = await fetch(data.url + "&since=" + s.since, { cache: "no-store" });
      const d = await r.json();
      if (generation !== s.generation) return;
      if (d.gone) return; // Reset, or the session ended: nothing more to show
      render(s, d.readout);
      const figures = d.figures || {};
      for (const key in figures) s.since = Math.max(s.since, figures[key].stamp);
      if (Object.keys(figures).length) window.dispatchEvent(new CustomEvent(FIGURES_EVENT, { detail: figures }));
      if (!d.running) {
        // ended by itself: the page redraws its buttons; stopped by a click, the click's rerun redraws them
        if (d.ended) setTriggerValue("ended", true);
        return;
      }
      wait = 1000 * d.period;
    } catch (e) {
      console.error(e); // the server restarts, or the network is lost: try again in a while
      wait = 2000;
    }
    s.timer = setTimeout(poll, Math.max(0, wait - (performance.now() - began)));
  };
  // the first request soon (a Train's page shows the readout before the worker's first turn), then every period
  if (data.running) s.timer = setTimeout(poll, Math.min(1000 * data.period, FIRST_POLL_MS));
  return () => {
    setTimeout(() => {
      if (parentElement.isConnected || parentElement.__macLabReadout !== s) return;
      s.generation += 1;
      clearTimeout(s.timer);
      delete parentElement.__macLabReadout;
    }, 0);
  };
}
