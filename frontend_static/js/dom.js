// Small DOM helpers: build elements without innerHTML (API text is never parsed as HTML).

export function el(tag, attributes = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attributes)) {
    if (value === undefined || value === null || value === false) continue;
    if (key.startsWith("on") && typeof value === "function") node.addEventListener(key.slice(2), value);
    else if (key === "class") node.className = value;
    else if (key === "dataset") Object.assign(node.dataset, value);
    else if (value === true) node.setAttribute(key, "");
    else node.setAttribute(key, value);
  }
  for (const child of children.flat()) {
    if (child === undefined || child === null || child === false) continue;
    node.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return node;
}

export function clear(node, ...children) {
  node.replaceChildren(...children.flat().filter((c) => c !== undefined && c !== null && c !== false));
  return node;
}

export function fmtTime(iso) {
  if (!iso) return "–";
  const moment = new Date(iso);
  return moment.toLocaleString(undefined, { dateStyle: "short", timeStyle: "medium" });
}

export function fmtRate(rate, digits = 1) {
  return rate === null || rate === undefined ? "–" : `${(100 * rate).toFixed(digits)} %`;
}

export function fmtNumber(value, digits = 2) {
  return value === null || value === undefined || Number.isNaN(value) ? "–" : Number(value).toFixed(digits);
}

export function statusBadge(status) {
  return el("span", { class: `badge status-${status}` }, status);
}

// An element that shows one line of state in words: "busy…", an error, or nothing.
export function notice() {
  const node = el("p", { class: "notice", role: "status" });
  node.show = (text, kind = "info") => { node.textContent = text; node.dataset.kind = kind; };
  node.error = (error) => node.show(error.message || String(error), "error");
  return node;
}
