// Launch: a training curriculum, from a form built from the API's JSON schema. The form checks
// every bound before sending; "Check" also asks the server to resolve the run's full settings.

import { get, post } from "../api.js";
import { el, notice } from "../dom.js";
import { schemaForm } from "../schema_form.js";

export async function render(root) {
  const [schema, curricula] = await Promise.all([get("/api/curricula/schema"), get("/api/curricula")]);
  const form = schemaForm(schema, {
    advanced: ["dqn", "curriculum_spec", "eval_every", "eval_episodes", "checkpoint_every", "steps"],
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
      const reply = await post("/api/curricula/validate", body);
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
  root.replaceChildren(
    el("h1", {}, "Launch a curriculum"),
    el("p", { class: "muted" }, "Empty fields take the preset's values. A preset's curriculum runs its stages in turn; "
      + "override a stage to shorten it (for a quick check: stage index 0, episodes 50)."),
    el("form", { id: "launch-form", onsubmit: launch, novalidate: true }, form.node,
      el("div", { class: "toolbar" }, el("button", { type: "button", onclick: check }, "Check"),
        el("button", { type: "submit", class: "primary" }, "Launch"))),
    info, resolved,
    el("h2", {}, "Curricula"),
    el("table", {}, el("tbody", {}, curricula.map((c) => el("tr", {}, el("td", {}, c.name),
      el("td", {}, c.stages.map((s, i) => `${i}: ${s.name || `stage ${s.stage}`} (${s.episodes ? `${s.episodes} episodes` : `${s.env_steps} steps`})`).join(" · ")))))));
  return null;
}
