// Training curves with the vendored uPlot: the episode reward (raw, faint and hidden by default
// on long runs), its rolling mean, the rolling success rate and Q0 (the thesis's Figure 27), with
// a smoothing control (a rolling mean over N episodes, as TensorBoard's slider) and a choice of
// episodes or env steps on the x axis; live-appendable; and overlays for comparing runs.

import uPlot from "../vendor/uplot/uPlot.esm.js";
import { el } from "./dom.js";

export const DEFAULT_SMOOTHING = 50; // episodes in the rolling mean
export const SMOOTHING_STEPS = [1, 5, 10, 20, 50, 100, 200, 500, 1000, 2000];
const RAW_SHOWN_UP_TO = 2000; // more raw points than this draw a solid band: hidden (the legend shows them)
const PALETTE = ["#1f6fd1", "#d04020", "#1c8a45", "#8e44ad", "#c77700", "#00838f", "#6d4c41", "#c2185b"];
const X_LABELS = { episodes: "episode", env_steps: "env steps" };

function width(container) { return Math.max(320, container.clientWidth || 600); }

function numberAxis(label, extra = {}) {
  return { label, stroke: "#555", grid: { stroke: "#eceff2" }, ...extra };
}

// The rolling mean of `values` over the last `window` episodes; each point stands for `weights[i]`
// episodes (a bucket of the API's averaged series), so a window means the same on any run length.
export function rollingMean(values, weights, window) {
  if (window <= 1) return values.slice(); // no smoothing: each point is its own (a bucket's) mean
  const out = new Array(values.length);
  const weight = (i) => (values[i] == null ? 0 : weights[i] ?? 1);
  let sum = 0; let count = 0; let start = 0;
  for (let i = 0; i < values.length; i++) {
    if (weight(i)) { sum += values[i] * weight(i); count += weight(i); }
    while (start < i && count - weight(start) >= window) {
      if (weight(start)) { sum -= values[start] * weight(start); count -= weight(start); }
      start++;
    }
    out[i] = count > 0 ? sum / count : null;
  }
  return out;
}

// The smoothing and x-axis controls; `onChange({window, x})` on every change.
export function curveControls(onChange, state = { window: DEFAULT_SMOOTHING, x: "episodes" }, idPrefix = "curves") {
  const shown = el("output", { id: `${idPrefix}-smoothing-value` });
  const slider = el("input", {
    type: "range", id: `${idPrefix}-smoothing`, min: 0, max: SMOOTHING_STEPS.length - 1, step: 1,
    value: Math.max(0, SMOOTHING_STEPS.indexOf(state.window)), "aria-label": "smoothing (episodes in the rolling mean)",
  });
  const axis = el("select", { id: `${idPrefix}-x`, "aria-label": "x axis" },
    Object.entries(X_LABELS).map(([value, label]) => el("option", { value, selected: value === state.x ? "" : null }, label)));
  const label = () => { shown.textContent = state.window === 1 ? "none" : `${state.window} episodes`; };
  slider.addEventListener("input", () => { state.window = SMOOTHING_STEPS[Number(slider.value)]; label(); onChange(state); });
  axis.addEventListener("change", () => { state.x = axis.value; onChange(state); });
  label();
  return el("div", { class: "toolbar chart-controls" },
    el("label", {}, "Smoothing ", slider, " ", shown), el("label", {}, "x axis ", axis));
}

export class TrainingChart {
  constructor(container, title = "Training") {
    this.container = container;
    this.title = title;
    this.state = { window: DEFAULT_SMOOTHING, x: "episodes" };
    this.rows = { index: [], env_steps: [], reward: [], success: [], q0: [], weight: [] };
    this.lastIndex = -1; // the newest episode's index (a bucket's last)
    this.controls = curveControls(() => this.redraw(true), this.state);
    this.box = el("div", {});
    container.replaceChildren(this.controls, this.box);
    this.plot = null;
    this.redraw(true);
    this.resize = () => this.plot && this.plot.setSize({ width: width(container), height: 280 });
    window.addEventListener("resize", this.resize);
    container.trainingChart = this; // for the tests: what is drawn
  }

  build() {
    if (this.plot) this.plot.destroy();
    const many = this.rows.index.length > RAW_SHOWN_UP_TO;
    this.plot = new uPlot({
      title: this.title, width: width(this.container), height: 280,
      scales: { x: { time: false }, rate: { range: [0, 1] } },
      axes: [numberAxis(X_LABELS[this.state.x]), numberAxis("reward / Q0"),
        numberAxis("success rate", { scale: "rate", side: 1, grid: { show: false } })],
      series: [
        { label: X_LABELS[this.state.x] },
        { label: "reward", stroke: "rgba(31,111,209,.35)", width: 1, show: !many },
        { label: "reward (rolling mean)", stroke: "#1f6fd1", width: 2 },
        { label: "success rate (rolling)", stroke: "#d04020", width: 2, scale: "rate" },
        { label: "Q0 (rolling mean)", stroke: "#1c8a45", width: 2 },
      ],
    }, this.data(), this.box);
    this.rawShown = !many;
  }

  data() {
    const r = this.rows; const w = this.state.window;
    const x = this.state.x === "env_steps" ? r.env_steps : r.index;
    return [x, r.reward, rollingMean(r.reward, r.weight, w), rollingMean(r.success, r.weight, w), rollingMean(r.q0, r.weight, w)];
  }

  redraw(rebuild = false) {
    if (rebuild || !this.plot || (this.rawShown && this.rows.index.length > RAW_SHOWN_UP_TO)) this.build();
    else this.plot.setData(this.data());
  }

  // rows: API episodes (index, episode_return, success, q0, env_steps); `bucket`: episodes per row
  append(rows, bucket = 1) {
    const r = this.rows;
    for (const row of rows) {
      r.index.push(row.index); r.env_steps.push(row.env_steps ?? null);
      r.reward.push(row.episode_return ?? null); r.success.push(row.success ?? null); r.q0.push(row.q0 ?? null);
      r.weight.push(bucket);
      this.lastIndex = Math.max(this.lastIndex, row.index + bucket - 1);
    }
    if (rows.length) this.redraw();
  }

  get points() { return this.rows.index.length; }
  get episodes() { return this.lastIndex + 1; } // episodes plotted so far
  get envSteps() { return this.rows.env_steps.at(-1) ?? 0; }

  destroy() { window.removeEventListener("resize", this.resize); if (this.plot) this.plot.destroy(); }
}

// One series per run, smoothed as the controls say, on a shared x (episodes or env steps).
export class CompareChart {
  constructor(container, runs, key = "episode_return", title = "Reward (rolling mean)", idPrefix = "compare") {
    Object.assign(this, { container, runs, key, title });
    this.state = { window: DEFAULT_SMOOTHING, x: "episodes" };
    this.box = el("div", {});
    container.replaceChildren(curveControls(() => this.build(), this.state, idPrefix), this.box);
    this.plot = null;
    this.build();
    container.compareChart = this;
  }

  build() {
    if (this.plot) this.plot.destroy();
    const xKey = this.state.x === "env_steps" ? "env_steps" : "index";
    const xs = new Set();
    const smoothed = this.runs.map(({ episodes, bucket = 1 }) => {
      const values = rollingMean(episodes.map((row) => row[this.key] ?? null), episodes.map(() => bucket), this.state.window);
      const byX = new Map();
      episodes.forEach((row, i) => { byX.set(row[xKey], values[i]); xs.add(row[xKey]); });
      return byX;
    });
    const x = [...xs].filter((v) => v != null).sort((a, b) => a - b);
    const data = [x, ...smoothed.map((values) => x.map((i) => (values.has(i) ? values.get(i) : null)))];
    this.plot = new uPlot({
      title: this.title, width: width(this.container), height: 280,
      scales: { x: { time: false } },
      axes: [numberAxis(X_LABELS[this.state.x]), numberAxis(this.key === "success" ? "success rate" : "reward")],
      series: [{ label: X_LABELS[this.state.x] }, ...this.runs.map((r, i) => ({
        label: `run ${r.id}`, stroke: PALETTE[i % PALETTE.length], width: 2, spanGaps: true,
      }))],
    }, data, this.box);
    this.data = data;
  }

  destroy() { if (this.plot) this.plot.destroy(); }
}
