// Training curves with the vendored uPlot: episode reward, the average of the last 5 episodes
// and Q0 (the thesis's Figure 27), live-appendable; and overlays for comparing runs.

import uPlot from "../vendor/uplot/uPlot.esm.js";

export const AVERAGE_OF = 5;
const PALETTE = ["#1f6fd1", "#d04020", "#1c8a45", "#8e44ad", "#c77700", "#00838f", "#6d4c41", "#c2185b"];

function width(container) { return Math.max(320, container.clientWidth || 600); }

function numberAxis(label) {
  return { label, stroke: "#555", grid: { stroke: "#eceff2" } };
}

export class TrainingChart {
  constructor(container, title = "Training") {
    this.container = container;
    this.x = []; this.reward = []; this.average = []; this.q0 = [];
    this.window = [];
    this.plot = new uPlot({
      title, width: width(container), height: 280,
      scales: { x: { time: false } },
      axes: [numberAxis("episode"), numberAxis("reward / Q0")],
      series: [
        { label: "episode" },
        { label: "reward", stroke: "rgba(31,111,209,.45)", width: 1 },
        { label: `average of last ${AVERAGE_OF}`, stroke: "#d04020", width: 2 },
        { label: "Q0", stroke: "#1c8a45", width: 2 },
      ],
    }, [[], [], [], []], container);
    this.resize = () => this.plot.setSize({ width: width(container), height: 280 });
    window.addEventListener("resize", this.resize);
  }

  // rows: API episodes (index, episode_return, q0, ...); bucketed rows are fine too
  append(rows) {
    for (const row of rows) {
      const value = row.episode_return ?? null;
      this.window.push(value ?? 0);
      if (this.window.length > AVERAGE_OF) this.window.shift();
      this.x.push(row.index);
      this.reward.push(value);
      this.average.push(this.window.reduce((a, b) => a + b, 0) / this.window.length);
      this.q0.push(row.q0 ?? null);
    }
    this.plot.setData([this.x, this.reward, this.average, this.q0]);
  }

  get points() { return this.x.length; }

  destroy() { window.removeEventListener("resize", this.resize); this.plot.destroy(); }
}

// One series per run: the average of the last 5 episode rewards (or success), on a shared x.
export function compareChart(container, runs, key = "episode_return", title = "Average of last 5 rewards") {
  const xs = new Set();
  const smoothed = runs.map(({ episodes }) => {
    const values = new Map(); const window = [];
    for (const row of episodes) {
      window.push(row[key] ?? 0); if (window.length > AVERAGE_OF) window.shift();
      values.set(row.index, window.reduce((a, b) => a + b, 0) / window.length);
      xs.add(row.index);
    }
    return values;
  });
  const x = [...xs].sort((a, b) => a - b);
  const data = [x, ...smoothed.map((values) => x.map((i) => (values.has(i) ? values.get(i) : null)))];
  const plot = new uPlot({
    title, width: width(container), height: 280,
    scales: { x: { time: false } },
    axes: [numberAxis("episode"), numberAxis(key === "success" ? "success" : "reward")],
    series: [{ label: "episode" }, ...runs.map((r, i) => ({
      label: `run ${r.id}`, stroke: PALETTE[i % PALETTE.length], width: 2, spanGaps: true,
    }))],
  }, data, container);
  return plot;
}
