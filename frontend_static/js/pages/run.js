// One run: its facts, live curves (server-sent events), episodes, policies and checkpoints,
// evaluations, recorded episodes, and cancel / resume / evaluate.

import { get, post, query } from "../api.js";
import { clear, el, fmtNumber, fmtRate, fmtTime, notice, statusBadge } from "../dom.js";
import { TrainingChart } from "../charts.js";
import { estimatesCard } from "../estimates.js";

const LIVE = new Set(["queued", "running"]);
const RESUMABLE = new Set(["failed", "cancelled", "interrupted"]);
const PLOT_POINTS = 2000;

const fmtCount = (n) => Number(n).toLocaleString("en-US");

function facts(run) {
  const rows = [
    ["Kind", run.kind], ["Status", statusBadge(run.status)], ["Created", fmtTime(run.created_at)],
    ["Started", fmtTime(run.started_at)], ["Finished", fmtTime(run.finished_at)],
    ["Episodes", el("span", { id: "fact-episodes" }, fmtCount(run.episode_count))],
    ["Env steps", el("span", { id: "fact-env-steps" }, fmtCount(run.last_episode?.env_steps ?? 0))],
    ["Version", `${run.package_version}${run.git_commit ? ` (${run.git_commit.slice(0, 8)})` : ""}`],
  ];
  if (run.parent_id) rows.push(["Sweep", el("a", { href: `#/sweep/${run.parent_id}` }, `#${run.parent_id}`)]);
  if (run.resumed_from_id) rows.push(["Resumed from", el("a", { href: `#/run/${run.resumed_from_id}` }, `#${run.resumed_from_id}`)]);
  if (run.error) rows.push(["Error", el("span", { class: "notice", "data-kind": "error" }, run.error)]);
  return el("dl", { class: "facts", id: "run-facts" }, rows.flatMap(([k, v]) => [el("dt", {}, k), el("dd", {}, v)]));
}

function evaluationsTable(evaluations) {
  if (!evaluations.length) return el("p", { class: "muted" }, "No evaluations yet.");
  return el("table", {}, el("thead", {}, el("tr", {}, ["Policy", "Step limit", "Episodes", "Success", "95 % interval", "Mean steps"].map((h) => el("th", {}, h)))),
    el("tbody", {}, evaluations.map((e) => el("tr", {},
      el("td", {}, e.policy_ref), el("td", { class: "num" }, e.max_steps), el("td", { class: "num" }, e.episodes),
      el("td", { class: "num" }, fmtRate(e.success_rate, 2)), el("td", { class: "num" }, `${fmtRate(e.ci_low, 2)} – ${fmtRate(e.ci_high, 2)}`),
      el("td", { class: "num" }, fmtNumber(e.mean_steps_success, 1))))));
}

function artifactsTable(artifacts) {
  if (!artifacts.length) return el("p", { class: "muted" }, "No policies or checkpoints yet.");
  return el("table", { id: "artifacts" }, el("thead", {}, el("tr", {}, ["Id", "Kind", "Role", "Saved because", "Size", "", ""].map((h) => el("th", {}, h)))),
    el("tbody", {}, artifacts.map((a) => el("tr", {},
      el("td", {}, a.id), el("td", {}, a.kind), el("td", {}, a.role), el("td", {}, a.criterion || ""),
      el("td", { class: "num" }, `${(a.size_bytes / 1024).toFixed(0)} KiB`),
      el("td", {}, el("a", { href: a.download, download: "" }, "Download")),
      el("td", {}, a.kind === "policy" ? el("a", { href: `#/evaluate?policy=${a.id}` }, "Evaluate") : "")))));
}

function episodesTable(rows) {
  return el("table", { id: "episodes" }, el("thead", {}, el("tr", {}, ["Episode", "Stage", "Reward", "Steps", "Success", "Q0", "ε"].map((h) => el("th", { class: "num" }, h)))),
    el("tbody", {}, rows.slice(-15).reverse().map((r) => el("tr", {},
      el("td", { class: "num" }, r.index), el("td", { class: "num" }, r.stage), el("td", { class: "num" }, fmtNumber(r.episode_return)),
      el("td", { class: "num" }, fmtNumber(r.length, 0)), el("td", { class: "num" }, r.success >= 1 ? "yes" : r.success > 0 ? fmtRate(r.success) : "no"),
      el("td", { class: "num" }, fmtNumber(r.q0)), el("td", { class: "num" }, fmtNumber(r.epsilon, 3))))));
}

export async function render(root, args) {
  const runId = Number(args[0]);
  if (!Number.isInteger(runId) || runId < 1) throw new Error(`"${args[0]}" is not a run number`);
  let run = await get(`/api/runs/${runId}`);
  if (run.kind === "sweep") { location.replace(`#/sweep/${runId}`); return null; }
  const info = notice();
  const chartBox = el("div", { class: "chart", id: "curves" });
  const episodesBox = el("div", {});
  const header = el("div", {});
  const details = el("div", {});
  const live = el("span", { id: "live-count", class: "muted" });
  root.replaceChildren(header, info, el("div", { class: "card" }, el("h2", {}, "Curves ", live), chartBox), details,
    el("h2", {}, "Latest episodes"), episodesBox);

  const actions = () => {
    const cancel = el("button", { class: "danger", onclick: async () => {
      try { const r = await post(`/api/runs/${runId}/cancel`); info.show(`Run ${runId}: ${r.status}.`, "ok"); await refresh(); }
      catch (error) { info.error(error); }
    } }, "Cancel");
    const resume = el("button", { onclick: async () => {
      try { const r = await post(`/api/runs/${runId}/resume`); location.hash = `#/run/${r.id}`; }
      catch (error) { info.error(error); }
    } }, "Resume from checkpoint");
    // the rehearsal's next step, a click from this one's result (docs/hardware.md, README "Identifying your robot")
    const identify = el("button", { id: "run-identify", onclick: async () => {
      try {
        const launched = await post("/api/identifications", { runs: [runId], name: `the robot of explore run #${runId}` });
        location.hash = `#/identify/${launched.id}`;
      } catch (error) { info.error(error); }
    } }, "Identify the robot from these fires");
    const explored = run.kind === "deploy" && run.config.baseline === "explore" && run.status === "succeeded";
    const final = (run.artifacts || []).find((a) => a.kind === "policy" && a.role === "final");
    return el("div", { class: "toolbar" },
      LIVE.has(run.status) ? cancel : null,
      explored ? identify : null,
      run.kind === "train" && final ? el("a", { href: `#/rig?policy=${final.id}`, id: "run-deploy" }, "Deploy this policy on the rig") : null,
      el("a", { href: `/api/runs/${runId}/report`, target: "_blank", id: "run-report" }, "Report for the lab notebook"),
      run.kind === "train" && RESUMABLE.has(run.status) ? resume : null,
      run.kind === "evaluate" || run.kind === "deploy" ? el("a", { href: `#/replay?run=${runId}` }, "Replay its episodes") : null,
      run.kind === "analysis" ? el("a", { href: `#/analyse/${runId}` }, "The angle curve and the model fit") : null);
  };
  const refresh = async () => {
    run = await get(`/api/runs/${runId}`);
    clear(header, el("h1", {}, `Run #${run.id}: ${run.name} `, statusBadge(run.status)), actions());
    const config = run.config.resolved || run.config;
    clear(details, el("div", { class: "grid2" },
      el("div", { class: "card" }, el("h2", {}, "Run"), facts(run),
        run.stages.length ? el("div", {}, el("h2", {}, "Stages"), el("table", {}, el("tbody", {}, run.stages.map((s) =>
          el("tr", {}, el("td", {}, `${s.index}: ${s.name}`), el("td", {}, `stage ${s.stage}`), el("td", { class: "num" }, `${s.episodes} episodes`), el("td", {}, s.reason || "")))))) : null),
      el("div", { class: "card" }, el("h2", {}, "Configuration"), el("pre", { class: "json" }, JSON.stringify(config, null, 2)))),
    el("div", { class: "card" }, el("h2", {}, "Evaluations"), evaluationsTable(run.evaluations)),
    el("div", { class: "card" }, el("h2", {}, "Policies and checkpoints"), artifactsTable(run.artifacts)));
  };
  await refresh();

  // curves: what exists now (averaged if long), then every new episode over server-sent events
  const series = await get(`/api/runs/${runId}/episodes${query({ max_points: PLOT_POINTS })}`);
  const chart = new TrainingChart(chartBox, series.bucket > 1 ? `Training (first ${fmtCount(series.total)} episodes ${series.bucket} to a point)` : "Training");
  chart.append(series.episodes, series.bucket);
  let recent = series.episodes.slice(-15);
  clear(episodesBox, episodesTable(recent));
  // the counts the page shows, live while the run is (the card's and the chart's are the same)
  const counts = () => {
    const episodes = Math.max(chart.episodes, run.episode_count);
    live.textContent = `${fmtCount(episodes)} episodes${LIVE.has(run.status) ? " (live)" : ""}`;
    const shown = document.getElementById("fact-episodes");
    if (shown) shown.textContent = fmtCount(episodes);
    const steps = document.getElementById("fact-env-steps");
    if (steps && chart.envSteps) steps.textContent = fmtCount(Math.max(chart.envSteps, run.last_episode?.env_steps ?? 0));
  };
  const refreshAll = () => refresh().then(counts).catch((e) => info.error(e));
  counts();
  let source = null;
  if (LIVE.has(run.status) || series.total === 0) {
    source = new EventSource(`/api/runs/${runId}/events${query({ since: series.end })}`);
    let pending = [];
    source.addEventListener("episode", (event) => { pending.push(JSON.parse(event.data)); });
    source.addEventListener("status", refreshAll);
    source.addEventListener("end", () => { source.close(); refreshAll(); });
    source.onerror = () => info.show("Live updates interrupted; reconnecting…");
    const flush = setInterval(() => {
      if (!pending.length) return;
      chart.append(pending);
      recent = recent.concat(pending).slice(-15);
      pending = [];
      clear(episodesBox, episodesTable(recent));
      counts();
    }, 250);
    source.flushTimer = flush;
  }
  // an adaptive closed loop: its estimate of the robot over the fires (polled while it is live)
  const estimates = run.kind === "deploy" && run.config.adaptive ? estimatesCard(runId) : null;
  if (estimates) {
    details.before(estimates.card);
    if (LIVE.has(run.status)) estimates.start(); else estimates.refresh().catch((e) => info.error(e));
  }
  return () => {
    if (source) { source.close(); clearInterval(source.flushTimer); }
    chart.destroy();
    if (estimates) estimates.stop();
  };
}
