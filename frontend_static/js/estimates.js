// An adaptive closed loop's estimate of its robot (docs/adaptation.md): for each leg's moving
// part, the estimate's mean with its 95 % band against the model in use, over the fires, and the
// plan in use at each snapshot (a step in it is a re-plan); from GET /api/runs/{id}/estimates,
// polled while the run is live.

import uPlot from "../vendor/uplot/uPlot.esm.js";
import { get } from "./api.js";
import { el } from "./dom.js";

const POLL_MS = 2000;
const moving = (row) => row.in_use.mean !== 0 || row.in_use.sd !== 0; // a part the model moves

function partPlot(container, title) {
  return new uPlot({
    title, width: Math.max(280, Math.min(420, container.clientWidth || 360)), height: 200,
    scales: { x: { time: false } },
    axes: [{ label: "fire", stroke: "#555" }, { stroke: "#555" }],
    series: [
      { label: "fire" },
      { label: "estimate", stroke: "#1f6fd1", width: 2 },
      { label: "95 % low", stroke: "rgba(31,111,209,.35)", width: 1 },
      { label: "95 % high", stroke: "rgba(31,111,209,.35)", width: 1 },
      { label: "model in use", stroke: "#d04020", width: 2, dash: [6, 4] },
      { label: "plan", stroke: "#1c8a45", width: 1, show: false },
    ],
  }, [[], [], [], [], [], []], container);
}

// The card; `refresh()` draws what the registry has, `start()` polls it, `stop()` stops.
export function estimatesCard(runId) {
  const note = el("p", { class: "muted", id: "estimates-note" }, "No estimate kept yet: it comes every 25 fires.");
  const box = el("div", { class: "estimates grid2" });
  const card = el("div", { class: "card", id: "estimates" },
    el("h2", {}, `The robot's estimate, run #${runId}`), note, box);
  const plots = new Map();
  let timer = null;

  const draw = (rows) => {
    const byPart = new Map();
    for (const row of rows) {
      if (!moving(row)) continue;
      const key = `${row.leg} ${row.part}`;
      if (!byPart.has(key)) byPart.set(key, []);
      byPart.get(key).push(row);
    }
    if (!byPart.size) return;
    const fires = Math.max(...rows.map((r) => r.fire));
    const plans = Math.max(...rows.map((r) => r.plan));
    note.textContent = `${fires} fires seen; ${plans} re-plan${plans === 1 ? "" : "s"} so far `
      + "(a re-plan puts the estimate in use: the dashed line follows it).";
    card.dataset.fires = fires;
    card.dataset.plans = plans;
    for (const [key, list] of byPart) {
      const data = [list.map((r) => r.fire), list.map((r) => r.mean), list.map((r) => r.ci_low),
        list.map((r) => r.ci_high), list.map((r) => r.in_use.mean), list.map((r) => r.plan)];
      if (!plots.has(key)) {
        const holder = el("div", { class: "estimate-part", "data-part": key });
        box.append(holder);
        plots.set(key, partPlot(holder, key));
      }
      plots.get(key).setData(data);
    }
  };
  const refresh = async () => draw((await get(`/api/runs/${runId}/estimates`)).estimates);
  return {
    card,
    refresh,
    start() { refresh().catch(() => {}); timer = setInterval(() => refresh().catch(() => {}), POLL_MS); },
    stop() { clearInterval(timer); plots.forEach((p) => p.destroy()); },
  };
}
