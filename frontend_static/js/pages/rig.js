// The rig: the live viser scene, leg buttons (the thesis's set_k), a jog pad, arm / disarm,
// the state, the audit log and closed-loop runs. Keys 1 / 2 / 3 fire a leg, the arrows jog the
// laser and Space is the e-stop, unless a text field has the focus.

import { api, fieldExamples, fieldSchema, get, post, query } from "../api.js";
import { clear, el, fmtTime, notice } from "../dom.js";
import { emergencyStop, renderBadge } from "../rig_badge.js";
import { legName } from "../legs.js";
import { estimatesCard } from "../estimates.js";
import { cameraCard } from "./camera.js";
import { steeringCard } from "./steering.js";

const HOLDER = "dashboard"; // shared with the viser scene's controls: one operator
const ARROWS = { ArrowLeft: [-1, 0], ArrowRight: [1, 0], ArrowUp: [0, 1], ArrowDown: [0, -1] };

export function typingIn(target) {
  if (!target || !target.tagName) return false;
  const tag = target.tagName.toLowerCase();
  return tag === "input" || tag === "textarea" || tag === "select" || target.isContentEditable;
}

export async function render(root, _args, params = new URLSearchParams()) {
  let lease = null;
  let busy = false;
  const info = notice();
  info.id = "rig-message";
  const stateLine = el("p", { class: "state-line", id: "rig-state" }, "…");
  const poseLine = el("p", { id: "rig-pose", class: "muted" });
  const leaseLine = el("p", { id: "rig-lease", class: "muted" });
  const onTime = el("input", { id: "on-time", type: "number", value: 0.5, min: 0.05, max: 10, step: 0.05 });
  const jogStep = el("input", { id: "jog-step", type: "number", value: 1, min: 0.01, max: 10, step: 0.1 });
  const events = el("ul", { class: "log", id: "rig-events" });
  const audit = el("tbody", { id: "audit-rows" });

  const takeLease = async () => {
    lease = await post("/api/rig/lease", { holder: HOLDER, join: true }, lease ? { "X-Rig-Lease": lease.lease_id } : {});
    return lease;
  };
  // a controlling command: (re)take the shared lease, then send it; the answer is in words
  const command = async (name, body = {}, describe = null) => {
    if (busy && name !== "disarm") { info.show("Waiting for the last command to finish…"); return null; }
    busy = true;
    try {
      const needsLease = !["disarm", "stop", "estop"].includes(name);
      if (needsLease) await takeLease();
      const reply = await api("POST", `/api/rig/${name}`, body, needsLease ? { "X-Rig-Lease": lease.lease_id } : {});
      showState(reply.state);
      info.show(describe ? describe(reply) : `${name}: done`, "ok");
      return reply;
    } catch (error) {
      info.error(error);
      return null;
    } finally {
      busy = false;
      refreshAudit();
    }
  };
  const fire = (leg) => {
    info.show(`Firing the ${legName(leg)} leg…`);
    return command("fire", { leg, duration_s: Number(onTime.value) }, (r) => (r.fire.hit
      ? `Fired leg ${leg} (${legName(leg)}): the spot hit the ${r.fire.hit} leg; mirror settled in ${r.fire.settle_ms.toFixed(0)} ms.`
      : `Fired leg ${leg} (${legName(leg)}): the spot missed; nothing moved.`));
  };
  const jog = (dx, dy) => {
    const step = Number(jogStep.value);
    return command("jog", { dx_mm: dx * step, dy_mm: dy * step }, (r) => `Laser at (${r.state.spot_mm.map((v) => v.toFixed(2)).join(", ")}) mm.`);
  };

  function showState(state) {
    renderBadge(state);
    stateLine.dataset.state = state.interlock;
    stateLine.textContent = `${state.kind} rig: ${state.interlock.toUpperCase()}${state.reason ? ` — ${state.reason}` : ""}`
      + (state.interlock === "estopped" ? " (press Reset e-stop to clear)" : "");
    const pose = state.pose;
    poseLine.textContent = pose
      ? `Robot at (${pose.middle[0].toFixed(2)}, ${pose.middle[1].toFixed(2)}) mm, heading ${pose.angle_deg.toFixed(0)}°`
        + `${pose.target ? `; target (${pose.target[0].toFixed(1)}, ${pose.target[1].toFixed(1)}) mm` : ""}`
        + `; laser at ${state.spot_mm ? `(${state.spot_mm[0].toFixed(2)}, ${state.spot_mm[1].toFixed(2)}) mm` : "?"}; ${state.fires} fires.`
      : "The robot is not seen.";
    leaseLine.textContent = state.lease_holder ? `Controlled by ${state.lease_holder} (${state.lease_expires_in_s.toFixed(0)} s left unless used).` : "Nobody holds the lease: the first command takes it.";
    clear(events, state.events.slice().reverse().map((e) => el("li", {}, e)));
  }
  async function refreshAudit() {
    try {
      const rows = await get(`/api/rig/audit${query({ limit: 25 })}`);
      clear(audit, rows.map((r) => el("tr", {}, el("td", {}, fmtTime(r.at)), el("td", {}, r.actor), el("td", {}, r.command),
        el("td", {}, Object.keys(r.arguments).length ? JSON.stringify(r.arguments) : ""), el("td", {}, r.result))));
    } catch { /* shown by the state poll */ }
  }

  const legButtons = [1, 2, 3].map((k) => el("button", { class: "fire", id: `fire-${k}`, onclick: (e) => { e.currentTarget.blur(); fire(k); } },
    `Fire ${legName(k)} `, el("span", { class: "kbd" }, String(k))));
  // Press and hold a pad button (longer than HOLD_AFTER_MS): the spot moves until the button is
  // released (or the area's edge, a stop, an e-stop); the server stops it by itself when the
  // renewals stop coming (a closed tab). A short click is one jog step, as before.
  const HOLD_AFTER_MS = 300;
  const holdSpeed = el("input", { id: "hold-speed", type: "number", value: 1, min: 0.1, max: 2, step: 0.1 });
  const held = { id: null, timer: null, renew: null, started: false };
  const endHold = async (why = "") => { // why: the server's word for a hold that ended by itself
    clearTimeout(held.timer); clearInterval(held.renew);
    const id = held.id; held.id = null; held.timer = held.renew = null;
    if (!id) return;
    try { await api("DELETE", `/api/rig/jog/hold/${id}`); } catch { /* it ended by itself */ }
    try { const state = await get("/api/rig"); showState(state); info.show(`${why}Laser at (${state.spot_mm.map((v) => v.toFixed(2)).join(", ")}) mm.`, "ok"); } catch { /* the poll shows it */ }
  };
  const startHold = (dx, dy) => {
    held.started = false;
    held.timer = setTimeout(async () => {
      held.started = true;
      try {
        await takeLease();
        const reply = await api("POST", "/api/rig/jog/hold", { dx, dy, speed_mm_s: Number(holdSpeed.value) }, { "X-Rig-Lease": lease.lease_id });
        held.id = reply.hold_id;
        info.show("Moving the spot while pressed…");
        held.renew = setInterval(() => {
          if (held.id) api("POST", `/api/rig/jog/hold/${held.id}`, {}).catch((error) => endHold(`${error.message}. `));
        }, (reply.renew_within_s * 1000) / 3);
      } catch (error) { info.error(error); }
    }, HOLD_AFTER_MS);
  };
  const padButton = (id, title, dx, dy, label) => el("button", {
    id, title,
    onpointerdown: () => startHold(dx, dy),
    onpointerup: () => endHold(), onpointerleave: () => endHold(), onpointercancel: () => endHold(),
    onclick: () => { if (held.started) { held.started = false; return; } clearTimeout(held.timer); jog(dx, dy); },
  }, label);
  window.addEventListener("blur", () => endHold());
  const pad = el("div", { class: "jog-pad" },
    el("span"), padButton("jog-up", "Arrow up (hold to keep moving)", 0, 1, "↑"), el("span"),
    padButton("jog-left", "Arrow left (hold to keep moving)", -1, 0, "←"),
    padButton("jog-down", "Arrow down (hold to keep moving)", 0, -1, "↓"),
    padButton("jog-right", "Arrow right (hold to keep moving)", 1, 0, "→"));
  const gotoX = el("input", { type: "number", id: "goto-x", min: 0, max: 100, step: 0.1, value: 45 });
  const gotoY = el("input", { type: "number", id: "goto-y", min: 0, max: 100, step: 0.1, value: 35 });
  // what may choose the legs: the controllers the deploy schema names, and every trained policy
  const [controllers, onTimeSetting, policies, models] = await Promise.all([
    fieldExamples("DeployLaunch", "baseline"), fieldSchema("DeployLaunch", "fire_duration_s"), get("/api/policies"),
    get(`/api/runs${query({ kind: "identify", status: "succeeded" })}`)]);
  const loopSource = el("select", { id: "loop-source" },
    el("optgroup", { label: "Controllers" }, controllers.map((c) => el("option", { value: `baseline|${c}` }, c))),
    el("optgroup", { label: "Trained policies" }, policies.map((p) => el("option", { value: `policy|${p.id}` },
      `policy ${p.id} (run #${p.run_id}, ${p.role})`))));
  // the robot the oracle plans for: the rig's stage, or a model identified from its fires
  const loopModel = el("select", { id: "loop-model" }, el("option", { value: "" }, "the rig's stage"),
    models.items.map((r) => el("option", { value: r.id }, `identified, run #${r.id}`)));
  // handed over by another page: #/rig?policy=ID (a trained policy), ?controller=oracle&model=RUN
  if (params.get("policy")) loopSource.value = `policy|${params.get("policy")}`;
  else if (params.get("controller")) loopSource.value = `baseline|${params.get("controller")}`;
  if (params.get("model")) loopModel.value = params.get("model");
  const loopEpisodes = el("input", { id: "loop-episodes", type: "number", value: 3, min: 1, max: 500 });
  const loopSteps = el("input", { id: "loop-steps", type: "number", value: 20, min: 1, max: 500 });
  // the laser's on-time for each fire of the loop, with the server's default and range
  const loopOnTime = el("input", { id: "loop-on-time", type: "number", value: onTimeSetting.default,
    min: 0.01, max: onTimeSetting.maximum, step: 0.01, title: onTimeSetting.description });
  // as training draws them: a twin's result then compares with the simulator's (else the marker)
  const loopRandom = el("input", { id: "loop-random-targets", type: "checkbox" });
  // the oracle only: estimate the robot from every fire, re-plan when it changes (docs/adaptation.md)
  const loopAdaptive = el("input", { id: "loop-adaptive", type: "checkbox" });
  const scene = el("iframe", { id: "viser-frame", src: "/viser/", title: "The rig in the viser scene" });

  const loopRuns = el("div", { id: "loop-runs" });
  let estimates = null; // an adaptive run's estimate card, polled while the page is open
  const startLoop = async () => {
    try {
      await takeLease();
      const [kind, value] = loopSource.value.split("|");
      const body = { episodes: Number(loopEpisodes.value), max_steps: Number(loopSteps.value),
        fire_duration_s: Number(loopOnTime.value),
        ...(kind === "policy" ? { policy_id: Number(value) } : { baseline: value }),
        ...(loopModel.value ? { model_run: Number(loopModel.value) } : {}),
        ...(loopRandom.checked ? { random_targets: true } : {}),
        ...(loopAdaptive.checked ? { adaptive: true } : {}) };
      const run = await api("POST", "/api/rig/runs", body, { "X-Rig-Lease": lease.lease_id });
      info.show(`Closed-loop run #${run.id} started.`, "ok");
      clear(loopRuns, el("a", { href: `#/run/${run.id}` }, `Follow run #${run.id}`));
      if (estimates) estimates.stop();
      estimates = loopAdaptive.checked ? estimatesCard(run.id) : null; // the robot's estimate, live
      if (estimates) { loopRuns.append(estimates.card); estimates.start(); }
    } catch (error) { info.error(error); }
  };
  const aimed = (r) => `Laser at (${r.state.spot_mm.map((v) => v.toFixed(2)).join(", ")}) mm.`;
  root.replaceChildren(
    el("div", { class: "rig-scene" }, scene,
      el("p", { class: "hint" }, "The viser scene: drag to pan, scroll to zoom, click to aim the laser there. Its side panel "
        + "has the same controls plus a curriculum launcher, training curves and replay. Keys: ", el("span", { class: "kbd" }, "1"), " ",
        el("span", { class: "kbd" }, "2"), " ", el("span", { class: "kbd" }, "3"), " fire a leg, arrows jog the laser, ",
        el("span", { class: "kbd" }, "Space"), " is the e-stop.")),
    el("div", { class: "rig-controls" },
      el("div", { class: "card" }, el("h2", {}, "State"), stateLine, poseLine, leaseLine, info,
        el("div", { class: "toolbar" },
          el("button", { id: "arm", onclick: () => command("arm", {}, () => "Armed: the legs can be fired.") }, "Arm"),
          el("button", { id: "disarm", onclick: () => command("disarm", {}, () => "Disarmed: the laser cannot fire.") }, "Disarm"),
          el("button", { id: "reset", onclick: () => command("reset", {}, () => "E-stop cleared; the rig is disarmed.") }, "Reset e-stop"))),
      el("div", { class: "card" }, el("h2", {}, "Fire a leg (set_k)"),
        el("div", { class: "legs" }, legButtons), el("label", { class: "inline" }, "On-time (s)", onTime),
        el("h2", {}, "Laser"),
        el("div", { class: "jog" }, pad, el("label", {}, "Jog step (mm)", jogStep), el("label", {}, "Held speed (mm/s)", holdSpeed)),
        el("div", { class: "toolbar" }, el("label", {}, "x (mm)", gotoX), el("label", {}, "y (mm)", gotoY),
          el("button", { id: "goto", onclick: () => command("goto", { x_mm: Number(gotoX.value), y_mm: Number(gotoY.value) }, aimed) }, "Aim here")),
        el("div", { class: "toolbar" },
          el("button", { id: "home", onclick: () => command("home", {}, () => "Axes homed.") }, "Home axes"),
          el("button", { id: "robot-reset", onclick: () => command("robot/reset", {}, () => "The simulated robot is back at its start.") }, "Put robot back"))),
      el("div", { class: "card" }, el("h2", {}, "Closed-loop run"),
        el("div", { class: "toolbar" }, el("label", {}, "Controller", loopSource), el("label", {}, "Robot model", loopModel),
          el("label", {}, "Episodes", loopEpisodes),
          el("label", {}, "Step limit", loopSteps),
          el("label", {}, "On-time (s)", loopOnTime),
          el("label", { class: "inline", title: "a target drawn for each episode as stage-4 training draws them" },
            loopRandom, "random targets"),
          el("label", { class: "inline", title: "the oracle: re-plan on the estimate when the robot changes" },
            loopAdaptive, "re-plan when the robot changes"),
          el("button", { id: "loop-start", class: "primary", onclick: startLoop }, "Start")),
        loopRuns,
        el("h2", {}, "Rig events"), events)),
    await cameraCard({ takeLease, info }),
    await steeringCard({ takeLease, info }),
    el("div", { class: "card" }, el("h2", {}, "Audit log"), el("div", { class: "log" }, el("table", {}, el("tbody", {}, audit)))));

  const onKey = (event) => {
    if (event.ctrlKey || event.metaKey || event.altKey || typingIn(event.target)) return;
    if (event.key === " " || event.code === "Space") { event.preventDefault(); event.stopPropagation(); emergencyStop(); return; }
    if (["1", "2", "3"].includes(event.key)) { event.preventDefault(); event.stopPropagation(); if (!event.repeat) fire(Number(event.key)); return; }
    if (ARROWS[event.key]) { event.preventDefault(); event.stopPropagation(); jog(...ARROWS[event.key]); }
  };
  document.addEventListener("keydown", onKey, true);
  // keys pressed while the scene has the focus: caught before viser's own camera keys
  const hookFrame = () => { try { scene.contentWindow.addEventListener("keydown", onKey, true); } catch { /* not loaded */ } };
  scene.addEventListener("load", hookFrame);

  const poll = async () => {
    try { showState(await get("/api/rig")); }
    catch (error) { stateLine.textContent = error.status === 503 ? error.message : `Rig state unavailable: ${error.message}`; stateLine.dataset.state = "fault"; }
  };
  await poll();
  await refreshAudit();
  const timers = [setInterval(poll, 700), setInterval(refreshAudit, 4000)];
  return () => {
    timers.forEach(clearInterval);
    if (estimates) estimates.stop();
    document.removeEventListener("keydown", onKey, true);
    try { scene.contentWindow.removeEventListener("keydown", onKey, true); } catch { /* gone */ }
  };
}
