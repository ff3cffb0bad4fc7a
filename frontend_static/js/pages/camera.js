// The Rig page's "Calibrate the camera" step, a hardware rig's first: lay the dot-grid plate over
// the dish, say where its reference dot lies, calibrate (the form is built from the API's schema),
// take the plate out. The rig tracks the robot by the calibration from then on, and keeps it.

import { api, get } from "../api.js";
import { el, fmtNumber } from "../dom.js";
import { schemaForm } from "../schema_form.js";

// `takeLease()` -> the lease (the page's shared one); `info` shows what happened
export async function cameraCard({ takeLease, info }) {
  const form = schemaForm(await get("/api/rig/camera/schema"));
  const status = el("p", { id: "camera-status", class: "muted" }, "");
  const run = el("button", { id: "camera-calibrate", type: "button" }, "Calibrate the camera");
  run.addEventListener("click", async () => {
    const { body, errors } = form.read();
    if (errors.length) { info.show(errors.join("; "), "error"); return; }
    run.disabled = true;
    info.show("Calibrating the camera from the grid plate…");
    try {
      const lease = await takeLease();
      const done = await api("POST", "/api/rig/camera/calibrate", body, { "X-Rig-Lease": lease.lease_id });
      status.textContent = `Calibrated: worst dot ${fmtNumber(done.worst_grid_error_mm, 4)} mm off, `
        + `reprojection ${fmtNumber(done.reprojection_error_px, 3)} px, ${fmtNumber(done.px_per_mm, 3)} px/mm (${done.file}).`;
      info.show("Camera calibrated: take the plate out; the robot is tracked by it now.", "ok");
    } catch (error) { info.error(error); } finally { run.disabled = false; }
  });
  return el("div", { class: "card", id: "camera-card" }, el("h2", {}, "Calibrate the camera"),
    el("p", { class: "hint" }, "A hardware rig's first step: lay the dot-grid plate over the dish, give where its reference dot "
      + "(first column, bottom row) lies in the workspace, calibrate, then take the plate out. Nothing moves; the laser stays off."),
    status, form.node, el("div", { class: "toolbar" }, run));
}
