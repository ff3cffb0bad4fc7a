// The e-stop button and the rig badge, on every page (the rig page uses them too).

import { api, get } from "./api.js";
import { showError } from "./banner.js";

const estopButton = document.getElementById("estop");
const badge = document.getElementById("rig-badge");

export async function emergencyStop() {
  estopButton.disabled = true;
  try {
    const reply = await api("POST", "/api/rig/estop", {});
    renderBadge(reply.state);
  } catch (error) {
    showError(new Error(`E-STOP FAILED: ${error.message}. Cut the laser's power by hand.`));
  } finally {
    estopButton.disabled = false;
  }
}
estopButton.addEventListener("click", emergencyStop);

export function renderBadge(state) {
  if (!state) { badge.textContent = "rig: none"; badge.dataset.state = "none"; return; }
  badge.dataset.state = state.interlock;
  const reason = state.reason ? ` (${state.reason})` : "";
  badge.textContent = `rig: ${state.interlock.toUpperCase()}${reason}`;
  badge.title = state.lease_holder ? `controlled by ${state.lease_holder}` : "nobody holds the lease";
}

export async function pollBadge() {
  try { renderBadge(await get("/api/rig")); }
  catch (error) { if (error.status === 503) renderBadge(null); else badge.textContent = "rig: ?"; }
}
