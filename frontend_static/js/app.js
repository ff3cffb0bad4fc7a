// The control panel's shell: page routing (#/page/args), the e-stop on every page, the rig
// badge, and the error banner where failures are shown in words.

import { api, get } from "./api.js";
import { clear, el } from "./dom.js";
import * as runs from "./pages/runs.js";
import * as run from "./pages/run.js";
import * as compare from "./pages/compare.js";
import * as launch from "./pages/launch.js";
import * as evaluate from "./pages/evaluate.js";
import * as rig from "./pages/rig.js";
import * as replay from "./pages/replay.js";
import * as analyse from "./pages/analyse.js";
import * as sweep from "./pages/sweep.js";

const PAGES = { runs, run, sweep, compare, launch, evaluate, rig, replay, analyse };
const view = document.getElementById("view");
const banner = document.getElementById("error");
let cleanup = null;

export function showError(error) {
  banner.hidden = false;
  clear(banner, el("span", {}, error.message || String(error)),
    el("button", { class: "link", "aria-label": "Dismiss", onclick: () => { banner.hidden = true; } }, "×"));
}

export function clearError() { banner.hidden = true; }

function parseRoute() {
  const [path, search = ""] = location.hash.replace(/^#\/?/, "").split("?");
  const [name, ...args] = path.split("/").filter(Boolean);
  return { name: PAGES[name] ? name : "runs", args, params: new URLSearchParams(search) };
}

async function route() {
  if (cleanup) { try { cleanup(); } catch (error) { console.error(error); } cleanup = null; }
  clearError();
  const { name, args, params } = parseRoute();
  for (const link of document.querySelectorAll("nav a")) {
    link.classList.toggle("active", link.dataset.page === name || ((name === "run" || name === "sweep") && link.dataset.page === "runs"));
  }
  document.body.dataset.page = name;
  clear(view, el("p", { class: "muted" }, "Loading…"));
  try {
    cleanup = (await PAGES[name].render(view, args, params, { showError })) || null;
  } catch (error) {
    clear(view);
    showError(error);
  }
}

// -- the e-stop and the rig badge: on every page ---------------------------------------------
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

async function pollBadge() {
  try { renderBadge(await get("/api/rig")); }
  catch (error) { if (error.status === 503) renderBadge(null); else badge.textContent = "rig: ?"; }
}

document.getElementById("logout").addEventListener("click", async () => {
  await api("DELETE", "/api/session").catch(() => null);
  location.assign("/login");
});

window.addEventListener("hashchange", route);
setInterval(pollBadge, 1500);
pollBadge();
route();
