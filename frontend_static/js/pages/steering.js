// The Rig page's "Calibrate the mirror" step: the form (built from the API's schema), the
// calibration (aims over what the camera sees, a short flash at each, the map fitted, saved and
// used) and each aim's residual. Set the laser to low power, or take the camera's laser filter
// out, first.

import { api, get } from "../api.js";
import { clear, el, fmtNumber } from "../dom.js";
import { schemaForm } from "../schema_form.js";

function describe(steering) {
  if (steering.kind !== "fitted") return "The mirror aims by the thesis's constants (not calibrated on this rig).";
  return `The mirror aims by a ${steering.model} fit: residual RMS ${fmtNumber(steering.rms_residual_mm, 4)} mm, `
    + `worst ${fmtNumber(steering.max_residual_mm, 4)} mm${steering.file ? ` (${steering.file})` : ""}.`;
}

function residuals(points) {
  return el("table", { id: "steering-points" },
    el("thead", {}, el("tr", {}, ["Motor x", "Motor y", "Spot x", "Spot y", "Residual"].map((h) => el("th", { class: "num" }, h)))),
    el("tbody", {}, points.map((p) => el("tr", {},
      el("td", { class: "num" }, fmtNumber(p.motor_mm[0], 4)), el("td", { class: "num" }, fmtNumber(p.motor_mm[1], 4)),
      p.spot_mm ? [el("td", { class: "num" }, fmtNumber(p.spot_mm[0], 3)), el("td", { class: "num" }, fmtNumber(p.spot_mm[1], 3)),
        el("td", { class: "num" }, `${fmtNumber(p.residual_mm, 4)} mm`)]
        : el("td", { colspan: 3, class: "muted" }, "spot not seen")))));
}

// `takeLease()` -> the lease (the page's shared one); `info` shows what happened
export async function steeringCard({ takeLease, info }) {
  const [schema, current] = await Promise.all([get("/api/rig/steering/schema"), get("/api/rig/steering").catch(() => null)]);
  const form = schemaForm(schema);
  const status = el("p", { id: "steering-status", class: "muted" }, current ? describe(current) : "");
  const result = el("div", { id: "steering-result" });
  const run = el("button", { id: "steering-calibrate", type: "button" }, "Calibrate the mirror");
  run.addEventListener("click", async () => {
    const { body, errors } = form.read();
    if (errors.length) { info.show(errors.join("; "), "error"); return; }
    run.disabled = true;
    info.show("Calibrating the mirror: aiming and flashing at each point…");
    try {
      const lease = await takeLease();
      const done = await api("POST", "/api/rig/steering/calibrate", body, { "X-Rig-Lease": lease.lease_id });
      status.textContent = describe(done.steering);
      clear(result, residuals(done.points));
      info.show(`Mirror calibrated from ${done.seen} of ${done.points.length} aims; the rig aims by it now.`, "ok");
    } catch (error) { info.error(error); } finally { run.disabled = false; }
  });
  return el("div", { class: "card", id: "steering-card" }, el("h2", {}, "Calibrate the mirror"),
    el("p", { class: "hint" }, "The rig aims over what the camera sees and flashes the laser briefly at each aim: set the laser "
      + "to low power (or take the camera's laser filter out) and keep the robot out of the way first. The rig must be armed."),
    status, form.node, el("div", { class: "toolbar" }, run), result);
}
