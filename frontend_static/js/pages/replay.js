// Replay: step through any recorded episode (an evaluation's, a deploy run's, a training run's
// last) with a slider, the arrow buttons or Play.

import { get, query } from "../api.js";
import { clear, el, notice } from "../dom.js";
import { describeStep, drawTrajectory } from "../plot2d.js";

export async function render(root, _args, params) {
  const [evaluations, deploys, trains] = await Promise.all(["evaluate", "deploy", "train"].map((kind) => get(`/api/runs${query({ kind, limit: 20 })}`)));
  const runs = [...evaluations.items, ...deploys.items, ...trains.items].sort((a, b) => b.id - a.id);
  const wanted = Number(params.get("run") || 0);
  if (wanted && !runs.some((r) => r.id === wanted)) runs.unshift({ id: wanted, kind: "run", name: "" });
  const runSelect = el("select", { id: "replay-run", name: "run" }, el("option", { value: "" }, "(pick a run)"),
    runs.map((r) => el("option", { value: r.id, selected: r.id === wanted }, `#${r.id} ${r.kind}: ${r.name}`)));
  const episodeSelect = el("select", { id: "replay-episode", name: "episode" });
  const slider = el("input", { id: "replay-step", type: "range", min: 0, max: 0, value: 0, "aria-label": "Step" });
  const stepLabel = el("output", { id: "replay-step-label" }, "–");
  const canvas = el("canvas", { class: "traj", id: "replay-canvas", width: 520, height: 520 });
  const info = notice();
  const stepInfo = el("p", { id: "replay-step-info", class: "state-line" });
  let trajectory = null;
  let mission = null; // a mission run's course, from its config
  let timer = null;
  const show = () => {
    if (!trajectory) return;
    const step = Number(slider.value);
    drawTrajectory(canvas, trajectory, step, mission);
    stepLabel.textContent = `step ${step} of ${trajectory.poses.length - 1}`;
    stepInfo.textContent = describeStep(trajectory.poses[step]);
  };
  const stop = () => { if (timer) clearInterval(timer); timer = null; play.textContent = "Play"; };
  const move = (delta) => { stop(); slider.value = Math.max(0, Math.min(Number(slider.max), Number(slider.value) + delta)); show(); };
  const play = el("button", { id: "replay-play", type: "button", onclick: () => {
    if (timer) { stop(); return; }
    if (Number(slider.value) >= Number(slider.max)) slider.value = 0;
    play.textContent = "Pause";
    timer = setInterval(() => {
      if (Number(slider.value) >= Number(slider.max)) { stop(); return; }
      slider.value = Number(slider.value) + 1; show();
    }, 400);
  } }, "Play");
  const loadEpisode = async () => {
    stop();
    const runId = Number(runSelect.value); const index = Number(episodeSelect.value);
    if (!runId || Number.isNaN(index) || episodeSelect.value === "") return;
    try {
      trajectory = await get(`/api/runs/${runId}/trajectories/${index}`);
      slider.max = Math.max(0, trajectory.poses.length - 1); slider.value = 0;
      const aim = mission ? `mission "${mission.name}", ${mission.waypoints.length} waypoints` : `target ${trajectory.target.map((v) => v.toFixed(0)).join(", ")}`;
      info.show(`Run #${runId}, episode ${index}: ${trajectory.outcome} after ${trajectory.steps} steps (stage ${trajectory.stage}, ${aim}).`);
      show();
    } catch (error) { info.error(error); }
  };
  const loadRun = async () => {
    stop(); trajectory = null; mission = null; clear(episodeSelect);
    const runId = Number(runSelect.value);
    if (!runId) return;
    try {
      const detail = await get(`/api/runs/${runId}`);
      mission = detail.config?.mission ?? null;
      if (!detail.trajectories.length) { info.show(`Run #${runId} recorded no episodes to replay.`, "error"); return; }
      const wantedIndex = params.get("index") || "0";
      clear(episodeSelect, detail.trajectories.map((t) => el("option", { value: t.index, selected: String(t.index) === wantedIndex },
        `episode ${t.index}: ${t.outcome} (${t.steps} steps)`)));
      await loadEpisode();
    } catch (error) { info.error(error); }
  };
  runSelect.addEventListener("change", loadRun);
  episodeSelect.addEventListener("change", loadEpisode);
  slider.addEventListener("input", () => { stop(); show(); });
  root.replaceChildren(
    el("h1", {}, "Replay a recorded episode"),
    el("div", { class: "toolbar" }, el("label", {}, "Run", runSelect), el("label", {}, "Episode", episodeSelect)),
    info,
    el("div", { class: "grid2" },
      el("div", {}, canvas),
      el("div", { class: "card" },
        el("div", { class: "toolbar" },
          el("button", { id: "replay-prev", type: "button", onclick: () => move(-1) }, "◀ Step back"),
          play,
          el("button", { id: "replay-next", type: "button", onclick: () => move(1) }, "Step ▶")),
        el("label", {}, "Step", slider, stepLabel), stepInfo,
        el("p", { class: "hint" }, "Grey: the whole path; magenta: travelled so far; dots: the leg fired at each step "
          + "(blue left, green middle, red right); green disc: the target's arrival radius (a mission's: each "
          + "waypoint's tolerance, numbered in order; red: its keep-out zones)."))));
  if (runSelect.value) await loadRun();
  return stop;
}
