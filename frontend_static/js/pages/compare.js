// Two or more runs side by side: their curves on one chart, their results, and only the
// settings that differ between them.

import { get, query } from "../api.js";
import { el, fmtRate, statusBadge } from "../dom.js";
import { CompareChart } from "../charts.js";

export function flatten(value, prefix = "", out = {}) {
  if (value && typeof value === "object" && !Array.isArray(value)) {
    for (const [key, inner] of Object.entries(value)) flatten(inner, prefix ? `${prefix}.${key}` : key, out);
  } else if (Array.isArray(value) && value.some((v) => v && typeof v === "object")) {
    value.forEach((inner, i) => flatten(inner, `${prefix}[${i}]`, out));
  } else {
    out[prefix] = value;
  }
  return out;
}

export async function render(root, _args, params) {
  const ids = (params.get("ids") || "").split(",").map(Number).filter((n) => Number.isInteger(n) && n > 0);
  if (ids.length < 2) {
    root.replaceChildren(el("h1", {}, "Compare runs"), el("p", {}, "Tick two or more runs on the ", el("a", { href: "#/runs" }, "Runs"), " page, then press Compare."));
    return null;
  }
  const runs = await Promise.all(ids.map(async (id) => {
    const [detail, series] = await Promise.all([get(`/api/runs/${id}`), get(`/api/runs/${id}/episodes${query({ max_points: 1000 })}`)]);
    return { ...detail, episodes: series.episodes, bucket: series.bucket };
  }));
  const flat = runs.map((r) => flatten(r.config));
  const keys = [...new Set(flat.flatMap((f) => Object.keys(f)))].sort();
  const differing = keys.filter((k) => new Set(flat.map((f) => JSON.stringify(f[k]))).size > 1);
  const chartBox = el("div", { class: "chart", id: "compare-chart" });
  const successBox = el("div", { class: "chart" });
  root.replaceChildren(
    el("h1", {}, `Compare runs ${ids.map((i) => `#${i}`).join(", ")}`),
    el("table", { id: "compare-summary" },
      el("thead", {}, el("tr", {}, el("th", {}, ""), runs.map((r) => el("th", {}, el("a", { href: `#/run/${r.id}` }, `#${r.id}`))))),
      el("tbody", {},
        el("tr", {}, el("td", {}, "Name"), runs.map((r) => el("td", {}, r.name))),
        el("tr", {}, el("td", {}, "Status"), runs.map((r) => el("td", {}, statusBadge(r.status)))),
        el("tr", {}, el("td", {}, "Episodes"), runs.map((r) => el("td", {}, r.episode_count))),
        el("tr", {}, el("td", {}, "Final success"), runs.map((r) => el("td", {}, r.evaluations.length ? fmtRate(r.evaluations[0].success_rate, 2) : "–"))))),
    el("div", { class: "card" }, chartBox),
    el("div", { class: "card" }, successBox),
    el("h2", {}, `Settings that differ (${differing.length} of ${keys.length})`),
    differing.length
      ? el("table", { id: "compare-diff", class: "diff" },
        el("thead", {}, el("tr", {}, el("th", {}, "Setting"), runs.map((r) => el("th", {}, `#${r.id}`)))),
        el("tbody", {}, differing.map((k) => el("tr", {}, el("td", {}, k), flat.map((f) => el("td", { class: "changed" }, JSON.stringify(f[k]) ?? "–"))))))
      : el("p", {}, "The runs have the same settings."));
  const plots = [
    new CompareChart(chartBox, runs, "episode_return", "Reward (rolling mean)", "compare-reward"),
    new CompareChart(successBox, runs, "success", "Success rate (rolling)", "compare-success"),
  ];
  return () => plots.forEach((p) => p.destroy());
}
