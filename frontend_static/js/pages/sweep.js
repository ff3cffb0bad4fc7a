// One sweep: its children ranked by the final policy's success (with the 95 % interval drawn as
// a bar), the settings pooled over seeds, cancel, and a link that compares the children.

import { get, post } from "../api.js";
import { clear, el, fmtNumber, fmtRate, notice, statusBadge } from "../dom.js";

const LIVE = new Set(["queued", "running"]);

// The success rate as a dot on its interval, on a 0-100 % track.
function intervalBar(row) {
  if (row.success_rate === null) return el("span", { class: "muted" }, "not evaluated");
  const pct = (v) => `${(100 * v).toFixed(2)}%`;
  return el("div", { class: "ci-track", title: `${fmtRate(row.ci_low, 2)} – ${fmtRate(row.ci_high, 2)}` },
    el("div", { class: "ci-span", style: `left:${pct(row.ci_low)};width:${pct(Math.max(row.ci_high - row.ci_low, 0.002))}` }),
    el("div", { class: "ci-dot", style: `left:${pct(row.success_rate)}` }));
}

function childrenTable(children) {
  return el("table", { id: "sweep-children" },
    el("thead", {}, el("tr", {}, ["Rank", "Run", "Child", "Status", "Success@20", "95 % interval", "", "Best policy", "Env steps", "Wall"].map((h) => el("th", {}, h)))),
    el("tbody", {}, children.map((row) => el("tr", { dataset: { run: row.id }, class: row.tied_with_best ? "tied" : "" },
      el("td", { class: "num" }, row.rank ?? "–"),
      el("td", {}, el("a", { href: `#/run/${row.id}` }, `#${row.id}`)),
      el("td", {}, row.label, row.error ? el("div", { class: "notice", "data-kind": "error" }, row.error) : null),
      el("td", {}, statusBadge(row.status)),
      el("td", { class: "num" }, fmtRate(row.success_rate, 2)),
      el("td", { class: "num" }, row.ci_low === null ? "–" : `${fmtRate(row.ci_low, 2)} – ${fmtRate(row.ci_high, 2)}`),
      el("td", {}, intervalBar(row)),
      el("td", { class: "num", title: "the run's best periodic policy, re-measured on the same episodes" }, fmtRate(row.best_success_rate, 2)),
      el("td", { class: "num" }, row.env_steps),
      el("td", { class: "num" }, row.wall_s === null ? "–" : `${fmtNumber(row.wall_s, 1)} s`)))));
}

function groupsTable(groups) {
  if (!groups.some((g) => g.runs.length > 1)) return null;
  return el("div", { class: "card" }, el("h2", {}, "Settings over seeds"),
    el("table", { id: "sweep-groups" },
      el("thead", {}, el("tr", {}, ["Setting", "Seeds evaluated", "Mean success", "95 % t interval", "Runs"].map((h) => el("th", {}, h)))),
      el("tbody", {}, groups.map((g) => el("tr", {},
        el("td", {}, g.label), el("td", { class: "num" }, g.evaluated), el("td", { class: "num" }, fmtRate(g.mean_success, 2)),
        el("td", { class: "num" }, g.evaluated >= 2 ? `${fmtRate(g.ci_low, 2)} – ${fmtRate(g.ci_high, 2)}` : "–"),
        el("td", {}, g.runs.map((id) => el("a", { href: `#/run/${id}` }, `#${id} `))))))));
}

export async function render(root, args) {
  const sweepId = Number(args[0]);
  if (!Number.isInteger(sweepId) || sweepId < 1) throw new Error(`"${args[0]}" is not a sweep number`);
  const info = notice();
  const header = el("div", {});
  const body = el("div", {});
  root.replaceChildren(header, info, body);
  let timer = null;
  const refresh = async () => {
    const sweep = await get(`/api/sweeps/${sweepId}`);
    const ids = sweep.children.map((c) => c.id).sort((a, b) => a - b);
    const counts = Object.entries(sweep.counts).filter(([, n]) => n).map(([s, n]) => `${n} ${s}`).join(", ");
    const cancel = el("button", { class: "danger", onclick: async () => {
      try { await post(`/api/runs/${sweepId}/cancel`); info.show(`Sweep ${sweepId}: cancelling its children.`, "ok"); await refresh(); }
      catch (error) { info.error(error); }
    } }, "Cancel sweep");
    clear(header, el("h1", {}, `Sweep #${sweepId}: ${sweep.run.name} `, statusBadge(sweep.run.status)),
      el("p", { id: "sweep-counts" }, `${ids.length} children: ${counts}`, sweep.run.error ? ` — ${sweep.run.error}` : ""),
      el("div", { class: "toolbar" }, LIVE.has(sweep.run.status) ? cancel : null,
        ids.length >= 2 ? el("a", { href: `#/compare?ids=${ids.join(",")}` }, "Compare the children's curves") : null));
    clear(body,
      el("div", { class: "card" }, el("h2", {}, "Children, best first"),
        el("p", { class: "muted" }, "Success of each child's final policy at 20 steps. Highlighted rows: the interval overlaps the best child's, so the evaluation cannot tell them apart."),
        childrenTable(sweep.children)),
      groupsTable(sweep.groups),
      el("div", { class: "card" }, el("h2", {}, "Spec"), el("pre", { class: "json" }, JSON.stringify(sweep.spec, null, 2))));
    if (!LIVE.has(sweep.run.status) && timer) { clearInterval(timer); timer = null; }
  };
  await refresh();
  timer = setInterval(() => refresh().catch((e) => info.error(e)), 2000);
  return () => { if (timer) clearInterval(timer); };
}
