// The error banner every page shares: failures shown in words.

import { clear, el } from "./dom.js";

const banner = document.getElementById("error");

export function showError(error) {
  banner.hidden = false;
  clear(banner, el("span", {}, error.message || String(error)),
    el("button", { class: "link", "aria-label": "Dismiss", onclick: () => { banner.hidden = true; } }, "×"));
}

export function clearError() { banner.hidden = true; }
