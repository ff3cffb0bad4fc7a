// Runs: the registry's table with filters; tick two or more to compare them.

import { get, query, queryChoices } from "../api.js";
import { clear, el, fmtRate, fmtTime, notice, statusBadge } from "../dom.js";

const PAGE = 25;

export async function render(root, _args, params) {
  const [STATUSES, KINDS] = (await Promise.all([queryChoices("/api/runs", "status"), queryChoices("/api/runs", "kind")]))
    .map((choices) => ["", ...choices]);
  const filters = {
    status: params.get("status") || "", kind: params.get("kind") || "", q: params.get("q") || "",
    tag: params.get("tag") || "", offset: Number(params.get("offset") || 0),
  };
  const selected = new Set();
  const status = el("select", { name: "status" }, STATUSES.map((s) => el("option", { value: s, selected: s === filters.status }, s || "any")));
  const kind = el("select", { name: "kind" }, KINDS.map((k) => el("option", { value: k, selected: k === filters.kind }, k || "any")));
  const text = el("input", { name: "q", value: filters.q, placeholder: "part of the name" });
  const tag = el("input", { name: "tag", value: filters.tag, placeholder: "tag" });
  const compare = el("button", { type: "button", class: "primary", disabled: true, onclick: () => {
    location.hash = `#/compare?ids=${[...selected].join(",")}`;
  } }, "Compare selected");
  const body = el("tbody");
  const info = notice();
  const pager = el("div", { class: "pager" });
  const apply = () => {
    const next = { status: status.value, kind: kind.value, q: text.value.trim(), tag: tag.value.trim() };
    location.hash = `#/runs${query(next)}`;
  };
  root.replaceChildren(
    el("h1", {}, "Runs"),
    el("form", { class: "toolbar", onsubmit: (e) => { e.preventDefault(); apply(); } },
      el("label", {}, "Status", status), el("label", {}, "Kind", kind), el("label", {}, "Name", text),
      el("label", {}, "Tag", tag), el("button", { type: "submit" }, "Filter"), compare),
    el("table", { id: "runs-table" },
      el("thead", {}, el("tr", {}, el("th", {}, ""), el("th", {}, "Run"), el("th", {}, "Name"), el("th", {}, "Kind"),
        el("th", {}, "Status"), el("th", { class: "num" }, "Stage"), el("th", { class: "num" }, "Success"), el("th", {}, "Created"))),
      body),
    info, pager);
  status.addEventListener("change", apply);
  kind.addEventListener("change", apply);

  const load = async () => {
    const page = await get(`/api/runs${query({ ...filters, limit: PAGE })}`);
    clear(body, page.items.map((run) => {
      const box = el("input", { type: "checkbox", "aria-label": `select run ${run.id}`, checked: selected.has(run.id),
        onchange: (e) => { e.target.checked ? selected.add(run.id) : selected.delete(run.id); compare.disabled = selected.size < 2; } });
      return el("tr", { dataset: { run: run.id } },
        el("td", {}, box),
        el("td", {}, el("a", { href: run.kind === "sweep" ? `#/sweep/${run.id}` : `#/run/${run.id}` }, `#${run.id}`)),
        el("td", {}, run.name, run.parent_id ? el("a", { class: "muted", href: `#/sweep/${run.parent_id}` }, `  in sweep #${run.parent_id}`) : null,
          run.tags.length ? el("span", { class: "muted" }, `  ${run.tags.join(", ")}`) : null),
        el("td", {}, run.kind), el("td", {}, statusBadge(run.status)),
        el("td", { class: "num" }, run.stage ?? "–"), el("td", { class: "num" }, run.success_rate == null && run.fires != null ? `${run.fires} fires` : fmtRate(run.success_rate)),
        el("td", {}, fmtTime(run.created_at)));
    }));
    if (!page.items.length) info.show("No runs match. Launch one from the Launch page.");
    else info.show(`${page.offset + 1}–${page.offset + page.items.length} of ${page.total} runs`);
    const link = (offset, textLabel) => el("a", { href: `#/runs${query({ ...filters, offset })}` }, textLabel);
    clear(pager, filters.offset > 0 ? link(Math.max(0, filters.offset - PAGE), "← newer") : null,
      filters.offset + PAGE < page.total ? link(filters.offset + PAGE, "older →") : null);
  };
  await load();
  const timer = setInterval(() => load().catch(() => null), 3000);
  return () => clearInterval(timer);
}
