// Evaluate: a registry policy or a baseline, on a stage's targets; the results with their 95 %
// confidence intervals and plots of the recorded episodes.

import { get, post, query } from "../api.js";
import { clear, el, fmtNumber, fmtRate, notice, statusBadge } from "../dom.js";
import { drawTrajectory } from "../plot2d.js";

const FINISHED = new Set(["succeeded", "failed", "cancelled", "interrupted"]);

async function showResult(box, runId, info) {
  for (;;) {
    const result = await get(`/api/evaluations/${runId}`);
    const run = result.run;
    clear(box, el("h2", {}, `Evaluation #${run.id} `, statusBadge(run.status)));
    if (run.error) box.append(el("p", { class: "notice", "data-kind": "error" }, run.error));
    if (!FINISHED.has(run.status)) { box.append(el("p", { class: "muted" }, "Running…")); await new Promise((r) => setTimeout(r, 1000)); continue; }
    box.append(el("table", { id: "eval-results" },
      el("thead", {}, el("tr", {}, ["Step limit", "Episodes", "Success", "95 % interval", "Mean steps (successes)", "Mean return"].map((h) => el("th", {}, h)))),
      el("tbody", {}, result.results.map((r) => el("tr", {},
        el("td", { class: "num" }, r.max_steps), el("td", { class: "num" }, r.episodes),
        el("td", { class: "num" }, fmtRate(r.success_rate, 2)), el("td", { class: "num" }, `${fmtRate(r.ci_low, 2)} – ${fmtRate(r.ci_high, 2)}`),
        el("td", { class: "num" }, fmtNumber(r.mean_steps_success, 1)), el("td", { class: "num" }, fmtNumber(r.mean_return)))))));
    const plots = el("div", { class: "traj-list" });
    box.append(el("h2", {}, "Recorded episodes"), plots);
    for (const t of result.trajectories) {
      const canvas = el("canvas", { class: "traj", width: 220, height: 220 });
      plots.append(el("figure", {}, el("a", { href: `#/replay?run=${run.id}&index=${t.index}`, title: "Replay step by step" }, canvas),
        el("figcaption", {}, `#${t.index}: ${t.outcome}, ${t.steps} steps`)));
      drawTrajectory(canvas, await get(`/api/evaluations/${run.id}/trajectories/${t.index}`));
    }
    if (!result.trajectories.length) plots.append(el("p", { class: "muted" }, "No episodes were recorded (trajectories = 0)."));
    info.show("");
    return;
  }
}

export async function render(root, _args, params) {
  const policies = await get("/api/policies");
  const source = el("select", { name: "source", id: "eval-source" },
    el("optgroup", { label: "Baselines" }, ["greedy", "random", "oracle"].map((b) => el("option", { value: `baseline:${b}` }, b))),
    el("optgroup", { label: "Policies" }, policies.map((p) => el("option", { value: `policy:${p.id}`, selected: params.get("policy") === String(p.id) },
      `policy ${p.id} (run #${p.run_id}, ${p.role})`))));
  const stage = el("select", { name: "stage" }, [1, 2, 3, 4].map((s) => el("option", { value: s, selected: s === 4 }, `stage ${s}`)));
  const episodes = el("input", { name: "episodes", type: "number", value: 1000, min: 1, max: 2000000 });
  const maxSteps = el("input", { name: "max_steps", value: "20, 50" });
  const trajectories = el("input", { name: "trajectories", type: "number", value: 3, min: 0, max: 50 });
  const seed = el("input", { name: "seed", type: "number", value: 7, min: 0 });
  const info = notice();
  const result = el("div", { class: "card", id: "eval-result", hidden: true });
  const submit = async (event) => {
    event.preventDefault();
    const [kind, value] = source.value.split(":");
    const steps = maxSteps.value.split(",").map((s) => Number(s.trim())).filter((s) => s);
    if (!steps.length || steps.some((s) => !Number.isInteger(s) || s < 1 || s > 10000)) {
      info.show("Step limits: whole numbers from 1 to 10000, separated by commas.", "error"); return;
    }
    const body = {
      stage: Number(stage.value), episodes: Number(episodes.value), max_steps: steps,
      trajectories: Number(trajectories.value), seed: Number(seed.value),
      ...(kind === "policy" ? { policy_id: Number(value) } : { baseline: value }),
    };
    try {
      const run = await post("/api/evaluations", body);
      info.show(`Evaluation #${run.id} queued.`, "ok");
      result.hidden = false;
      await showResult(result, run.id, info);
    } catch (error) { info.error(error); }
  };
  const recent = await get(`/api/evaluations${query({ limit: 10 })}`);
  root.replaceChildren(
    el("h1", {}, "Evaluate a policy or a baseline"),
    el("form", { class: "toolbar", id: "eval-form", onsubmit: submit },
      el("label", {}, "Controller", source), el("label", {}, "Stage", stage), el("label", {}, "Episodes", episodes),
      el("label", {}, "Step limits", maxSteps), el("label", {}, "Episodes to record", trajectories), el("label", {}, "Seed", seed),
      el("button", { type: "submit", class: "primary" }, "Evaluate")),
    info, result,
    el("h2", {}, "Recent evaluations"),
    recent.items.length ? el("table", {}, el("tbody", {}, recent.items.map((r) => el("tr", {},
      el("td", {}, el("a", { href: `#/run/${r.id}` }, `#${r.id}`)), el("td", {}, r.name), el("td", {}, statusBadge(r.status)),
      el("td", { class: "num" }, fmtRate(r.success_rate, 2)), el("td", {}, el("a", { href: `#/replay?run=${r.id}` }, "Replay"))))))
      : el("p", { class: "muted" }, "None yet."));
  if (params.get("show")) { result.hidden = false; await showResult(result, Number(params.get("show")), info); }
  return null;
}
