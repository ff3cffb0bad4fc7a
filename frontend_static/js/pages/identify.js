// Identify: the robot's motion fitted from its own fires (the fire log's runs, fires by hand, or
// a lab's CSV), each leg's measured turns and advances as histograms with the fitted density and
// the thesis's beside them, the parameters with their 95 % intervals, and "Train on this model".

import { get, post } from "../api.js";
import { clear, el, fmtNumber, notice, statusBadge } from "../dom.js";

const FINISHED = new Set(["succeeded", "failed", "cancelled", "interrupted"]);
const PARTS = { pre_turn_deg: "turn before (deg)", advance: "advance (units)", post_turn_deg: "turn after (deg)" };
const LEGS = ["left", "middle", "right"];
const ROBUST_SAMPLES = 16;
// the server's curve (lcn_core/identification/curves.py): its range, and the densities over it
function histogram(values, fitted, thesis, curve, label) {
  const canvas = el("canvas", { class: "ident-hist", width: 300, height: 170, "aria-label": label });
  const ctx = canvas.getContext("2d");
  if (curve.low === null) { ctx.fillText("not measured", 110, 85); return canvas; }
  const low = curve.low, high = curve.high;
  const bins = 24, width = (high - low) / bins, counts = new Array(bins).fill(0);
  for (const v of values) counts[Math.min(bins - 1, Math.floor((v - low) / width))] += 1;
  const area = values.length * width || 1;
  const top = Math.max(...counts.map((c) => c / area), ...curve.fitted, ...curve.thesis, 1e-9);
  const X = (x) => 10 + ((x - low) / (high - low)) * 280, Y = (y) => 150 - (y / top) * 135;
  ctx.fillStyle = "#c9d6ea";
  counts.forEach((c, i) => { const y = Y(c / area); ctx.fillRect(X(low + i * width), y, (280 / bins) - 1, 150 - y); });
  const draw = (dist, densities, colour, dash) => {
    if (!dist) return;
    ctx.strokeStyle = colour; ctx.setLineDash(dash); ctx.lineWidth = 2; ctx.beginPath();
    if (dist.kind === "point") { ctx.moveTo(X(dist.value), 150); ctx.lineTo(X(dist.value), 15); }
    else densities.forEach((y, i) => (i ? ctx.lineTo(X(curve.x[i]), Y(y)) : ctx.moveTo(X(curve.x[i]), Y(y))));
    ctx.stroke(); ctx.setLineDash([]);
  };
  draw(fitted, curve.fitted, "#1c5fd1", []);
  draw(thesis, curve.thesis, "#c0392b", [5, 4]);
  const pad = (high - low) / 12;  // the labels: the measured range inside the padding
  ctx.fillStyle = "#333"; ctx.font = "11px sans-serif";
  ctx.fillText(fmtNumber(low + pad, 1), 8, 165); ctx.fillText(fmtNumber(high - pad, 1), 250, 165);
  return canvas;
}

function interval(pair, digits = 2) { return pair ? `[${fmtNumber(pair[0], digits)}, ${fmtNumber(pair[1], digits)}]` : "–"; }

function showFit(box, result) {
  const { report, model, curves } = result;
  const table = el("table", { id: "ident-table" },
    el("thead", {}, el("tr", {}, ["Leg", "Part", "Fires", "Mean", "95 % interval", "SD", "95 % interval", ""].map((h) => el("th", {}, h)))),
    el("tbody", {}, LEGS.flatMap((leg) => Object.keys(PARTS).map((part) => {
      const p = report.legs[leg][part];
      return el("tr", { "data-determined": String(p.determined) },
        el("td", {}, leg), el("td", {}, PARTS[part]), el("td", { class: "num" }, p.fires),
        el("td", { class: "num" }, fmtNumber(p.mean)), el("td", { class: "num" }, interval(p.mean_ci95)),
        el("td", { class: "num" }, fmtNumber(p.sd)), el("td", { class: "num" }, interval(p.sd_ci95)),
        el("td", {}, p.determined ? "" : "not determined"));
    }))));
  const grid = el("div", { class: "ident-grid" });
  for (const leg of LEGS) {
    for (const part of Object.keys(PARTS)) {
      const fitted = model.legs[leg][part], thesis = report.thesis ? report.thesis.legs[leg][part] : null;
      grid.append(el("figure", {}, histogram(report.measured[leg][part], fitted, thesis, curves[leg][part], `${leg} ${part}`),
        el("figcaption", {}, `${leg}: ${PARTS[part]}`)));
    }
  }
  const ll = report.heldout_loglik;
  box.append(
    el("p", {}, `${report.fires} fires. Held-out log-likelihood per fire: the fit ${fmtNumber(ll.model)}, `
      + `the thesis's model ${fmtNumber(ll.thesis)} (higher is better).`),
    el("p", { class: "muted" }, "Bars: the measured values; blue: the fitted density; red, dashed: the thesis's."),
    ...report.warnings.map((w) => el("p", { class: "notice", "data-kind": "warning" }, w)),
    grid, table);
}

async function follow(box, runId, info) {
  for (;;) {
    const result = await get(`/api/identifications/${runId}`);
    const run = result.run;
    clear(box, el("h2", {}, `Identification #${run.id} `, statusBadge(run.status)));
    if (run.error) box.append(el("p", { class: "notice", "data-kind": "error" }, run.error));
    if (!FINISHED.has(run.status)) { box.append(el("p", { class: "muted" }, "Fitting…")); await new Promise((r) => setTimeout(r, 800)); continue; }
    if (run.status !== "succeeded") return;
    const train = el("button", { type: "button", id: "ident-train" }, "Train on this model");
    // robust: each episode moves by one of 16 robots drawn from the fit's intervals
    const robust = el("input", { type: "checkbox", id: "ident-robust" });
    const episodes = el("input", { type: "number", id: "ident-train-episodes", min: 10, step: 10, placeholder: "the preset's" });
    train.addEventListener("click", async () => {
      train.disabled = true;
      // "thorough" fits more per sample: it is what an identified robot's noisier turns need
      const body = { preset: "thorough", model_run: run.id, name: `thorough on identification ${run.id}` };
      // a budget: the thorough curriculum's one stage (stage 4, random targets) for that many episodes
      if (episodes.value) Object.assign(body, { stage: 4, episodes: Number(episodes.value) });
      if (robust.checked) Object.assign(body, { model_samples: ROBUST_SAMPLES, name: `${body.name}, robust` });
      try {
        const launched = await post("/api/runs", body);
        location.hash = `#/run/${launched.id}`;
      } catch (error) { info.show(error.message, "error"); train.disabled = false; }
    });
    box.append(el("p", { class: "toolbar" }, el("label", {}, "Episodes", episodes), train,
      el("a", { href: `#/rig?controller=oracle&model=${run.id}`, id: "ident-oracle" }, "Deploy the oracle on this model"),
      el("label", { class: "inline" }, robust, `robust: train on ${ROBUST_SAMPLES} plausible robots drawn from the intervals`)));
    showFit(box, result);
    info.show("");
    return;
  }
}

// as fires come in (an explore run still collecting them): how wide each part's interval is now,
// and whether every leg has the fires the README's figures call enough to train on
function widthsCard() {
  const box = el("div", { class: "card", id: "ident-widths", hidden: true });
  const show = (w) => {
    const fewest = Math.min(...LEGS.map((leg) => w.legs[leg].advance.fires));
    const cell = (p) => el("td", { class: "num" }, p.half_width === null ? "–" : `±${fmtNumber(p.half_width, 2)}`);
    clear(box, el("h2", {}, `The fires so far: ${w.fires} fires`),
      el("table", {}, el("thead", {}, el("tr", {}, ["Leg", "Fires", ...Object.values(PARTS)].map((h) => el("th", {}, h)))),
        el("tbody", {}, LEGS.map((leg) => el("tr", {}, el("td", {}, leg), el("td", { class: "num" }, w.legs[leg].advance.fires),
          ...Object.keys(PARTS).map((part) => cell(w.legs[leg][part])))))),
      el("p", { class: w.ready ? "notice" : "muted", "data-kind": w.ready ? "ok" : "" }, w.ready
        ? `Every leg has ${w.enough_per_leg} fires or more: enough to train on.`
        : `${fmtNumber(fewest, 0)} fires on the leg with fewest; ${w.enough_per_leg} a leg is enough to train on `
          + "(or train sooner with robust, on robots drawn from the intervals as wide as they are)."));
    box.hidden = false;
  };
  return { box, show };
}

// the robot as the newest adaptive closed loop saw it (docs/adaptation.md): a place to start from
// instead of from scratch: train on it at once, or identify again from that run's fires
async function latestCard(runsInput, info) {
  let latest;
  try { latest = await get("/api/estimates/latest"); } catch { return null; } // none kept yet: no card
  const cell = (p) => el("td", { class: "num" }, p.mean === null ? "–"
    : `${fmtNumber(p.mean, 2)}${p.mean_ci95 ? ` ±${fmtNumber((p.mean_ci95[1] - p.mean_ci95[0]) / 2, 2)}` : ""}`);
  const episodes = el("input", { type: "number", id: "ident-latest-episodes", min: 10, step: 10, placeholder: "the preset's" });
  const train = el("button", { type: "button", id: "ident-latest-train" }, "Train on this estimate");
  train.addEventListener("click", async () => {
    train.disabled = true;
    const body = { preset: "thorough", model: latest.model, name: `thorough on ${latest.model.name}` };
    if (episodes.value) Object.assign(body, { stage: 4, episodes: Number(episodes.value) });
    try { location.hash = `#/run/${(await post("/api/runs", body)).id}`; }
    catch (error) { info.show(error.message, "error"); train.disabled = false; }
  });
  const again = el("button", { type: "button", id: "ident-latest-fires", onclick: () => { runsInput.value = String(latest.run_id); } },
    `Identify from run #${latest.run_id}'s fires`);
  return el("div", { class: "card", id: "ident-latest" },
    el("h2", {}, "Start from the robot's latest estimate"),
    el("p", {}, `Deploy run #${latest.run_id} kept it at fire ${latest.fires} (plan ${latest.plan} in use), `
      + `${new Date(latest.at).toLocaleString()}. Each part: the estimate's mean ±95 %; a part too few fires measured is the model in use's.`),
    el("table", {}, el("thead", {}, el("tr", {}, ["Leg", ...Object.values(PARTS)].map((h) => el("th", {}, h)))),
      el("tbody", {}, LEGS.map((leg) => el("tr", {}, el("td", {}, leg), ...Object.keys(PARTS).map((part) => cell(latest.legs[leg][part])))))),
    el("p", { class: "toolbar" }, el("label", {}, "Episodes", episodes), train, again));
}

export async function render(root, args, params = new URLSearchParams()) {
  const runs = el("input", { name: "runs", id: "ident-runs", placeholder: "e.g. 12, 15" });
  const byHand = el("input", { type: "checkbox", name: "by_hand", id: "ident-by-hand" });
  const file = el("input", { type: "file", accept: ".csv,text/csv", id: "ident-csv" });
  const info = notice();
  const result = el("div", { class: "card", id: "ident-result", hidden: true });
  const submit = async (event) => {
    event.preventDefault();
    const ids = runs.value.split(",").map((s) => s.trim()).filter(Boolean).map(Number);
    if (ids.some((n) => !Number.isInteger(n) || n < 1)) { info.show("Runs: run ids (whole numbers), separated by commas.", "error"); return; }
    let fires = [];
    if (file.files.length) {
      // read by the server's one parser: a bad row comes back named with its line and column
      try { ({ fires } = await post("/api/identifications/fires-csv", { name: file.files[0].name, text: await file.files[0].text() })); }
      catch (error) { info.show(error.message, "error"); return; }
    }
    try {
      const run = await post("/api/identifications", { runs: ids, by_hand: byHand.checked, fires });
      result.hidden = false;
      info.show("Queued.");
      await follow(result, run.id, info);
    } catch (error) { info.show(error.message, "error"); }
  };
  const form = el("form", { class: "card", id: "ident-form" },
    el("h2", {}, "Identify the robot from its fires"),
    el("p", { class: "muted" }, "Every fire on the rig is kept with the pose before and after. Choose closed-loop runs "
      + "(an explore run collects fires safely), the fires fired by hand, or a CSV "
      + "(leg,x0,y0,a0,x1,y1,a1[,on_time_s,power_w]; simulator units and degrees)."),
    el("div", { class: "toolbar" },
      el("label", {}, "Runs", runs), el("label", { class: "inline" }, byHand, "and the fires fired by hand"),
      el("label", {}, "CSV", file), el("button", { type: "submit" }, "Identify")),
    info);
  form.addEventListener("submit", submit);
  const live = widthsCard();
  let stopped = false;
  const poll = async () => {
    await new Promise((r) => setTimeout(r, 0));  // once the card is on the page
    while (!stopped && live.box.isConnected) {  // until the page is left
      const ids = runs.value.split(",").map((v) => v.trim()).filter(Boolean).map(Number);
      if ((ids.length && ids.every((n) => Number.isInteger(n) && n > 0)) || byHand.checked) {
        const search = new URLSearchParams(ids.map((id) => ["runs", String(id)]));
        search.set("by_hand", String(byHand.checked));
        try { live.show(await get(`/api/identifications/widths?${search}`)); }
        catch { live.box.hidden = true; }
      } else live.box.hidden = true;
      await new Promise((r) => setTimeout(r, 2000));
    }
  };
  if (args.length === 0 && params.get("runs")) runs.value = params.get("runs");
  const latest = args.length === 0 ? await latestCard(runs, info) : null;
  clear(root, form, latest, live.box, result);
  poll();
  if (args[0]) { result.hidden = false; await follow(result, Number(args[0]), info); }
  return () => { stopped = true; };
}
