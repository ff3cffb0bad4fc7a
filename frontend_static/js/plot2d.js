// A recorded episode drawn from above in simulator units (the thesis's Figure 25 view): the
// boundary circle, the target and its arrival radius, the path, and the robot at one step; a
// mission's flight also its keep-out zones and its numbered waypoints (docs/missions.md).

import { actionLegName } from "./legs.js";

const CIRCLE = { cx: 250, cy: 250, r: 250 };
const ARRIVAL = 30;
const LEG_COLOURS = ["#2866e6", "#1c8a45", "#dc3232"];

export function drawTrajectory(canvas, trajectory, step = null, mission = null) {
  const ctx = canvas.getContext("2d");
  const size = Math.min(canvas.width, canvas.height);
  const margin = 10;
  const scale = (size - 2 * margin) / (2 * CIRCLE.r);
  const px = (x, y) => [margin + (x - CIRCLE.cx + CIRCLE.r) * scale, size - margin - (y - CIRCLE.cy + CIRCLE.r) * scale];
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  ctx.lineWidth = 2; ctx.strokeStyle = "#1e5ac8";
  ctx.beginPath(); ctx.arc(...px(CIRCLE.cx, CIRCLE.cy), CIRCLE.r * scale, 0, 2 * Math.PI); ctx.stroke();
  if (mission) drawMission(ctx, px, scale, mission);
  else {
    const [tx, ty] = px(...trajectory.target);
    ctx.fillStyle = "rgba(20,170,60,.15)"; ctx.strokeStyle = "#14aa3c";
    ctx.beginPath(); ctx.arc(tx, ty, ARRIVAL * scale, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
    ctx.beginPath(); ctx.arc(tx, ty, 3, 0, 2 * Math.PI); ctx.fillStyle = "#14aa3c"; ctx.fill();
  }
  const poses = trajectory.poses;
  if (!poses.length) return;
  const last = step === null ? poses.length - 1 : Math.max(0, Math.min(step, poses.length - 1));
  ctx.lineWidth = 1.5; ctx.strokeStyle = "#b0b6bd";
  ctx.beginPath(); poses.forEach((p, i) => (i ? ctx.lineTo(...px(p.x, p.y)) : ctx.moveTo(...px(p.x, p.y)))); ctx.stroke();
  ctx.strokeStyle = "#c828c8"; ctx.lineWidth = 2.5;
  ctx.beginPath(); poses.slice(0, last + 1).forEach((p, i) => (i ? ctx.lineTo(...px(p.x, p.y)) : ctx.moveTo(...px(p.x, p.y)))); ctx.stroke();
  for (const p of poses.slice(0, last + 1)) {
    if (p.action === null || p.action === undefined) continue;
    ctx.fillStyle = LEG_COLOURS[p.action];
    ctx.beginPath(); ctx.arc(...px(p.x, p.y), 2.5, 0, 2 * Math.PI); ctx.fill();
  }
  drawRobot(ctx, px, poses[last], scale);
}

function drawMission(ctx, px, scale, mission) {
  ctx.fillStyle = "rgba(200,40,40,.2)"; ctx.strokeStyle = "#c82828"; ctx.lineWidth = 1.5;
  for (const zone of mission.zones || []) {
    ctx.beginPath();
    if (zone.circle) { const [x, y, r] = zone.circle; ctx.arc(...px(x, y), r * scale, 0, 2 * Math.PI); }
    else zone.polygon.forEach(([x, y], i) => (i ? ctx.lineTo(...px(x, y)) : ctx.moveTo(...px(x, y))));
    ctx.closePath(); ctx.fill(); ctx.stroke();
  }
  ctx.font = "bold 12px sans-serif"; ctx.textAlign = "center";
  (mission.waypoints || []).forEach((w, i) => {
    const [x, y] = px(w.x, w.y);
    ctx.fillStyle = "rgba(20,170,60,.15)"; ctx.strokeStyle = "#14aa3c";
    ctx.beginPath(); ctx.arc(x, y, w.tolerance * scale, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
    ctx.fillStyle = "#0c6a26"; ctx.fillText(String(i + 1), x, y + 4);
  });
}

function drawRobot(ctx, px, pose, scale) {
  const [x, y] = px(pose.x, pose.y);
  const a = (pose.a * Math.PI) / 180;
  const w = Math.max(6, 12.5 * scale), h = Math.max(4, 8.3 * scale), nose = 2.5 * h;
  const local = [[-w, -h], [w, -h], [w, h], [0, nose], [-w, h]];
  ctx.save(); ctx.translate(x, y); ctx.rotate(-a);
  ctx.beginPath(); local.forEach(([lx, ly], i) => (i ? ctx.lineTo(lx, -ly) : ctx.moveTo(lx, -ly))); ctx.closePath();
  ctx.fillStyle = "#f5961e"; ctx.strokeStyle = "#7a4a0a"; ctx.lineWidth = 1; ctx.fill(); ctx.stroke();
  ctx.restore();
}

export function describeStep(pose) {
  if (!pose) return "";
  const leg = pose.action === null || pose.action === undefined ? "none" : actionLegName(pose.action);
  return `x ${pose.x.toFixed(1)}, y ${pose.y.toFixed(1)}, heading ${pose.a.toFixed(0)}°, leg ${leg}, reward ${pose.reward.toFixed(2)}`;
}
