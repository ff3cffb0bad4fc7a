// The control panel's shell: page routing (#/page/args), the e-stop on every page, the rig
// badge, and the error banner where failures are shown in words.

import { api } from "./api.js";
import { clearError, showError } from "./banner.js";
import { clear, el } from "./dom.js";
import { pollBadge } from "./rig_badge.js";
import * as runs from "./pages/runs.js";
import * as run from "./pages/run.js";
import * as compare from "./pages/compare.js";
import * as launch from "./pages/launch.js";
import * as evaluate from "./pages/evaluate.js";
import * as rig from "./pages/rig.js";
import * as replay from "./pages/replay.js";
import * as analyse from "./pages/analyse.js";
import * as sweep from "./pages/sweep.js";
import * as identify from "./pages/identify.js";

const PAGES = { runs, run, sweep, compare, launch, evaluate, rig, replay, analyse, identify };
const view = document.getElementById("view");
let cleanup = null;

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

document.getElementById("logout").addEventListener("click", async () => {
  await api("DELETE", "/api/session").catch(() => null);
  location.assign("/login");
});

window.addEventListener("hashchange", route);
setInterval(pollBadge, 1500);
pollBadge();
route();
