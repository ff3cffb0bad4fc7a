// Launch: a training curriculum, from a form built from the API's JSON schema. The form checks
// every bound before sending; "Check" also asks the server to resolve the run's full settings.

import { get, post } from "../api.js";
import { el, notice } from "../dom.js";
import { schemaForm } from "../schema_form.js";

export async function render(root) {
  const [schema, curricula] = await Promise.all([get("/api/runs/schema"), get("/api/curricula")]);
  const form = schemaForm(schema, {
    advanced: ["dqn", "curriculum_spec", "eval_every", "eval_episodes", "final_eval_episodes", "checkpoint_every", "steps"],
    overrides: ["stage_overrides"],
  });
  const info = notice();
  const resolved = el("pre", { class: "json", id: "resolved", hidden: true });
  const read = () => {
    const { body, errors } = form.read();
    if (errors.length) { info.show(`Not sent: ${errors.join("; ")}`, "error"); return null; }
    return body;
  };
  const check = async () => {
    const body = read(); if (!body) return;
    try {
      const reply = await post("/api/runs/validate", body);
      resolved.hidden = false; resolved.textContent = JSON.stringify(reply.resolved, null, 2);
      info.show("Valid: these are the settings the run would use.", "ok");
    } catch (error) { info.error(error); }
  };
  const launch = async (event) => {
    event.preventDefault();
    const body = read(); if (!body) return;
    try {
      const run = await post("/api/runs", body);
      location.hash = `#/run/${run.id}`;
    } catch (error) { info.error(error); }
  };
  // a sweep: the form above as its base, and the settings to vary (every combination)
  const grid = el("textarea", { id: "sweep-grid", class: "grid-spec", name: "grid", spellcheck: "false",
    placeholder: '{"seed": [0, 1, 2], "reward": ["thesis-code", "thesis-text"]}' });
  const sweep = async () => {
    const body = read(); if (!body) return;
    let values;
    try { values = JSON.parse(grid.value || "{}"); } catch (error) { info.show(`Not sent: grid: not JSON (${error.message})`, "error"); return; }
    const { name, tags, ...base } = body;
    try {
      const reply = await post("/api/sweeps", { name, tags, base, grid: values });
      location.hash = `#/sweep/${reply.run.id}`;
    } catch (error) { info.error(error); }
  };
  root.replaceChildren(
    el("h1", {}, "Launch a curriculum"),
    el("p", { class: "muted" }, "Empty fields take the preset's values. A preset's curriculum runs its stages in turn; "
      + "override a stage to shorten it (for a quick check: stage index 0, episodes 50)."),
    el("form", { id: "launch-form", onsubmit: launch, novalidate: true }, form.node,
      el("div", { class: "toolbar" }, el("button", { type: "button", onclick: check }, "Check"),
        el("button", { type: "submit", class: "primary" }, "Launch"))),
    info, resolved,
    el("h2", {}, "Or a sweep of it"),
    el("p", { class: "muted" }, "One child run per combination of the values below, each from the settings above; "
      + "dots reach inside a setting (dqn.lr, stage_overrides.0.episodes). The sweep page ranks the children."),
    el("label", {}, "Grid (JSON)", grid),
    el("div", { class: "toolbar" }, el("button", { type: "button", onclick: sweep }, "Launch sweep")),
    el("h2", {}, "Curricula"),
    el("table", {}, el("tbody", {}, curricula.map((c) => el("tr", {}, el("td", {}, c.name),
      el("td", {}, c.stages.map((s, i) => `${i}: ${s.name || `stage ${s.stage}`} (${s.episodes ? `${s.episodes} episodes` : `${s.env_steps} steps`})`).join(" · ")))))));
  return null;
}
