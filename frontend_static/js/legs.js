// The legs' names by the thesis's k (1, 2, 3), as the server's simulator owns them
// (GET /api/rig/legs): never typed again here.

import { get } from "./api.js";

let names = {};
try {
  names = await get("/api/rig/legs");
} catch (error) {
  console.error("leg names unavailable; showing numbers", error);
}

export function legName(k) { return names[k] || `leg ${k}`; }

// A simulator action (0, 1, 2) is the leg k = action + 1.
export function actionLegName(action) { return legName(action + 1); }
