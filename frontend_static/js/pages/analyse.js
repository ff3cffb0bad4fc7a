// Analyse a bending strip: upload a video (or an angle CSV), click the strip's base and then a
// point on its fixed axis on the first frame, run the analysis job, and read the angle curve,
// the actuation and relaxation figures and the fitted photothermal model.

import uPlot from "../../vendor/uplot/uPlot.esm.js";
import { get, post, query, upload } from "../api.js";
import { clear, el, fmtNumber, notice, statusBadge } from "../dom.js";

const FINISHED = new Set(["succeeded", "failed", "cancelled", "interrupted"]);
const FIGURES = [
  ["light_on_s", "Light on", "s"], ["light_off_s", "Light off", "s"], ["total_bend_deg", "Total bend", "°"],
  ["lit_rate_deg_s", "Angular velocity while lit", "°/s"], ["relax_rate_deg_s", "Angular velocity relaxing", "°/s"],
  ["time_to_saturate_s", "Time to saturate (95 %)", "s"], ["time_to_relax_s", "Time to relax (within 5°)", "s"],
];

// a profile-likelihood interval; an open end (null) is one the curve does not bound
const interval = ([low, high]) => `${low === null ? "−∞" : fmtNumber(low, 3)} – ${high === null ? "∞" : fmtNumber(high, 3)}`;

// one relaxation time or two, and the evidence the curve gave for the second (docs/bending.md)
const relaxation = (r) => `${r.time_scales === 2 ? "two times (a fast fall, a slow tail)" : "one time"}: evidence for a second ${fmtNumber(r.evidence, 1)}, needs ${fmtNumber(r.threshold, 1)}`;

// whether the substrate pulled the strip in over its last degrees, and the curve's evidence
const snap = (r) => `${r.taken ? "taken (the substrate pulls the strip in)" : "not taken"}: evidence ${fmtNumber(r.evidence, 1)}, needs ${fmtNumber(r.threshold, 1)}`;

function resultView(result) {
  const box = el("div", { id: "analysis-result" });
  const run = result.run;
  box.append(el("h2", {}, `Analysis #${run.id} `, statusBadge(run.status)));
  if (run.error) box.append(el("p", { class: "notice", "data-kind": "error" }, run.error));
  if (!result.figures) return box;
  box.append(el("p", {}, `${result.found} of ${result.frames} frames with the strip found.`));
  const f = result.figures;
  box.append(el("div", { class: "grid2" },
    el("div", { class: "card" }, el("h2", {}, "Figures"), el("dl", { class: "facts", id: "analysis-figures" },
      FIGURES.flatMap(([key, label, unit]) => [el("dt", {}, label), el("dd", { dataset: { key } }, f[key] === null ? "never" : `${fmtNumber(f[key], 2)} ${unit}`)]))),
    result.model ? el("div", { class: "card" }, el("h2", {}, "Photothermal model"),
      el("table", { id: "analysis-model" }, el("thead", {}, el("tr", {}, ["Parameter", "Value", "95 % interval"].map((h) => el("th", {}, h)))),
        el("tbody", {}, Object.entries(result.model.intervals).map(([key, p]) => el("tr", { dataset: { key } },
          el("td", {}, key), el("td", { class: "num" }, p.determined ? fmtNumber(p.value, 3) : "not determined"),
          el("td", { class: "num" }, interval(p.ci95)))))),
      el("dl", { class: "facts" }, el("dt", {}, "RMS error"), el("dd", { id: "analysis-rms" }, `${fmtNumber(result.model.rms_deg, 2)} ° (frame noise ${fmtNumber(result.model.noise_deg, 2)} °)`),
        el("dt", {}, "Light off (model)"), el("dd", {}, `${fmtNumber(result.model.light_off_s, 2)} s`),
        result.model.relaxation ? [el("dt", {}, "Relaxation"), el("dd", { id: "analysis-relaxation" }, relaxation(result.model.relaxation))] : [],
        result.model.snap?.threshold ? [el("dt", {}, "Snap onto the substrate"), el("dd", { id: "analysis-snap" }, snap(result.model.snap))] : []),
      result.model.warnings.map((w) => el("p", { class: "notice", "data-kind": "warning" }, w))) : null));
  const chart = el("div", { class: "chart card", id: "analysis-chart" });
  box.append(chart, el("p", {}, el("a", { href: `/api/analyses/${run.id}/files/plot`, target: "_blank" }, "Plot (PNG)"), " · ",
    el("a", { href: `/api/analyses/${run.id}/files/angles` }, "Angles (CSV)")));
  const s = result.series;
  const series = [{ label: "time (s)" }, { label: "measured angle", stroke: "#1f6fd1", width: 0, points: { size: 4, fill: "#1f6fd1" } }];
  const data = [s.time_s, s.angle_deg];
  if (result.model_curve) { series.push({ label: "model", stroke: "#d04020", width: 2 }); data.push(result.model_curve); }
  requestAnimationFrame(() => new uPlot({
    title: "Bending angle", width: Math.max(320, chart.clientWidth - 30), height: 300, scales: { x: { time: false } },
    axes: [{ label: "time (s)" }, { label: "angle (°)" }], series,
  }, data, chart));
  return box;
}

async function follow(box, runId, info) {
  for (;;) {
    const result = await get(`/api/analyses/${runId}`);
    clear(box, resultView(result));
    if (FINISHED.has(result.run.status)) { info.show(""); return result; }
    await new Promise((resolve) => setTimeout(resolve, 800));
  }
}

export async function render(root, args) {
  const info = notice();
  const resultBox = el("div", {});
  const file = el("input", { id: "bend-file", type: "file", accept: ".avi,.mp4,.mov,.mkv,.webm,.csv" });
  const baseX = el("input", { id: "bend-base-x", type: "number", step: 1, min: 0 });
  const baseY = el("input", { id: "bend-base-y", type: "number", step: 1, min: 0 });
  const axis = el("input", { id: "bend-axis", type: "number", step: 0.1, min: 0, max: 359.9, value: 90 });
  const fps = el("input", { id: "bend-fps", type: "number", step: "any", min: 0, placeholder: "the video's" });
  const lightOn = el("input", { id: "bend-on", type: "number", step: "any", min: 0, placeholder: "found" });
  const lightOff = el("input", { id: "bend-off", type: "number", step: "any", min: 0, placeholder: "found" });
  const fit = el("input", { id: "bend-fit", type: "checkbox", checked: true });
  const contact = el("input", { id: "bend-contact", type: "checkbox" });
  const frame = el("canvas", { id: "bend-frame", class: "traj", width: 480, height: 360, hidden: true });
  const frameHint = el("p", { class: "hint", id: "bend-frame-hint" });
  let uploaded = null;
  let clicks = [];
  let picture = null;

  const drawFrame = () => {
    if (!picture) return;
    const ctx = frame.getContext("2d");
    ctx.drawImage(picture, 0, 0);
    ctx.lineWidth = 2;
    if (clicks.length >= 1) { ctx.fillStyle = "#e53935"; ctx.beginPath(); ctx.arc(clicks[0][0], clicks[0][1], 5, 0, 2 * Math.PI); ctx.fill(); }
    if (clicks.length === 2) {
      ctx.strokeStyle = "#1f6fd1"; ctx.beginPath(); ctx.moveTo(...clicks[0]); ctx.lineTo(...clicks[1]); ctx.stroke();
    }
  };
  frame.addEventListener("click", (event) => {
    const box = frame.getBoundingClientRect();
    // image pixels: inside the border, scaled if the canvas is shown smaller than the frame
    const point = [(event.clientX - box.left - frame.clientLeft) * (frame.width / frame.clientWidth),
      (event.clientY - box.top - frame.clientTop) * (frame.height / frame.clientHeight)];
    clicks = clicks.length >= 2 ? [point] : [...clicks, point];
    if (clicks.length === 1) {
      baseX.value = Math.round(point[0]); baseY.value = Math.round(point[1]);
      frameHint.textContent = "Base set. Now click a point along the fixed axis (where the straight strip points).";
    } else {
      const [[x0, y0], [x1, y1]] = clicks;
      axis.value = (((Math.atan2(-(y1 - y0), x1 - x0) * 180) / Math.PI + 360) % 360).toFixed(1);
      frameHint.textContent = `Axis set to ${axis.value}° (0 = right, 90 = up). Click again to start over.`;
    }
    drawFrame();
  });
  file.addEventListener("change", async () => {
    uploaded = null; picture = null; clicks = []; frame.hidden = true; frameHint.textContent = "";
    if (!file.files.length) return;
    const chosen = file.files[0];
    const kib = (bytes) => `${(bytes / 1024).toFixed(0)} KiB`;
    info.show(`Uploading ${chosen.name} (${kib(chosen.size)})…`);
    const progress = (sent, total, reading) => info.show(reading
      ? `Uploaded ${chosen.name} (${kib(total)}); reading it…`
      : `Uploading ${chosen.name}: ${kib(sent)} of ${kib(total)} (${Math.floor((100 * sent) / Math.max(total, 1))} %)…`);
    try {
      uploaded = await upload(`/api/analyses/uploads${query({ filename: chosen.name })}`, chosen, progress);
    } catch (error) { info.error(error); return; }
    if (uploaded.kind === "csv") { info.show(`${uploaded.filename}: ${uploaded.frames} angles, ready to analyse.`, "ok"); return; }
    info.show(`${uploaded.filename}: ${uploaded.width} x ${uploaded.height}${uploaded.fps ? `, ${uploaded.fps} frames/s` : ""}. Click the strip's base on the first frame.`, "ok");
    picture = new Image();
    picture.onload = () => { frame.width = picture.width; frame.height = picture.height; frame.hidden = false; drawFrame(); };
    picture.src = `/api/analyses/uploads/${uploaded.upload_id}/first-frame.png`;
    frameHint.textContent = "Click the strip's fixed base.";
  });
  const number = (input) => (input.value === "" ? null : Number(input.value));
  const launch = async (event) => {
    event.preventDefault();
    if (!uploaded) { info.show("Choose a video or an angle CSV first.", "error"); return; }
    const body = { upload_id: uploaded.upload_id, axis_deg: Number(axis.value), fps: number(fps),
      light_on_s: number(lightOn), light_off_s: number(lightOff), fit: fit.checked, contact: contact.checked };
    if (uploaded.kind === "video") {
      if (baseX.value === "" || baseY.value === "") { info.show("Base: click the strip's base on the first frame (or type x and y).", "error"); return; }
      body.base = [Number(baseX.value), Number(baseY.value)];
    }
    try {
      const run = await post("/api/analyses", body);
      info.show(`Analysis #${run.id} queued.`, "ok");
      history.replaceState(null, "", `#/analyse/${run.id}`);
      await follow(resultBox, run.id, info);
    } catch (error) { info.error(error); }
  };
  const recent = await get(`/api/runs${query({ kind: "analysis", limit: 10 })}`);
  root.replaceChildren(
    el("h1", {}, "Analyse a bending strip"),
    el("p", { class: "muted" }, "The angle is measured counter-clockwise from the fixed axis to the line from the base to the strip's tip, "
      + "frame by frame; frames where the strip is not found are marked, not guessed."),
    el("form", { id: "bend-form", onsubmit: launch, novalidate: true },
      el("div", { class: "toolbar" }, el("label", {}, "Video or angle CSV", file)),
      frame, frameHint,
      el("div", { class: "toolbar" },
        el("label", {}, "Base x (px)", baseX), el("label", {}, "Base y (px)", baseY), el("label", {}, "Fixed axis (°)", axis),
        el("label", {}, "Frames/s", fps), el("label", {}, "Light on (s)", lightOn), el("label", {}, "Light off (s)", lightOff),
        el("label", { class: "inline" }, fit, "Fit the model"), el("label", { class: "inline" }, contact, "Substrate contact"),
        el("button", { type: "submit", class: "primary" }, "Analyse"))),
    info, resultBox,
    el("h2", {}, "Recent analyses"),
    recent.items.length ? el("table", {}, el("tbody", {}, recent.items.map((r) => el("tr", {},
      el("td", {}, el("a", { href: `#/analyse/${r.id}` }, `#${r.id}`)), el("td", {}, r.name), el("td", {}, statusBadge(r.status))))))
      : el("p", { class: "muted" }, "None yet."));
  if (args[0]) await follow(resultBox, Number(args[0]), info);
  return null;
}
