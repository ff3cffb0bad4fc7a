// A form built from a JSON schema (pydantic's), with the same bounds checked in the browser
// before anything is sent: each field says what it accepts, and a bad value is named with its
// allowed range. Fields left empty are omitted (the server's defaults apply).

import { el } from "./dom.js";

function resolve(schema, root) {
  if (schema && schema.$ref) return resolve(root.$defs[schema.$ref.split("/").pop()], root);
  return schema;
}

// {anyOf: [X, {type: null}]} -> X, nullable
function unwrap(schema, root) {
  schema = resolve(schema, root);
  if (schema.anyOf) {
    const options = schema.anyOf.map((s) => resolve(s, root)).filter((s) => s.type !== "null");
    const nullable = options.length < schema.anyOf.length;
    if (options.length === 1) return { ...schema, ...options[0], anyOf: undefined, nullable };
    return { ...schema, options, nullable };
  }
  return { ...schema, nullable: false };
}

function label(name, schema) { return schema.title || name.replace(/_/g, " "); }

export function allowedText(s) {
  if (s.enum) return s.enum.map(String).join(", ");
  const parts = [];
  if (s.minimum !== undefined) parts.push(`≥ ${s.minimum}`);
  if (s.exclusiveMinimum !== undefined) parts.push(`> ${s.exclusiveMinimum}`);
  if (s.maximum !== undefined) parts.push(`≤ ${s.maximum}`);
  if (s.exclusiveMaximum !== undefined) parts.push(`< ${s.exclusiveMaximum}`);
  if (s.minLength > 1) parts.push(`at least ${s.minLength} characters`);
  if (s.maxLength) parts.push(`at most ${s.maxLength} characters`);
  return parts.join(", ");
}

function checkScalar(s, text) {
  if (s.enum) {
    const value = s.type === "integer" ? Number(text) : text;
    return s.enum.includes(value) ? [value, null] : [null, `must be one of ${allowedText(s)}`];
  }
  if (s.type === "integer" || s.type === "number") {
    const value = Number(text);
    if (!Number.isFinite(value)) return [null, "must be a number"];
    if (s.type === "integer" && !Number.isInteger(value)) return [null, "must be a whole number"];
    const range = allowedText(s);
    if (s.minimum !== undefined && value < s.minimum) return [null, `must be ${range}`];
    if (s.exclusiveMinimum !== undefined && value <= s.exclusiveMinimum) return [null, `must be ${range}`];
    if (s.maximum !== undefined && value > s.maximum) return [null, `must be ${range}`];
    if (s.exclusiveMaximum !== undefined && value >= s.exclusiveMaximum) return [null, `must be ${range}`];
    return [value, null];
  }
  if (s.minLength && text.length < s.minLength) return [null, `must have ${allowedText(s)}`];
  if (s.maxLength && text.length > s.maxLength) return [null, `must have ${allowedText(s)}`];
  if (s.pattern && !new RegExp(s.pattern).test(text)) return [null, `must match ${s.pattern}`];
  return [text, null];
}

// Some of a settings record's fields (the DQN's, its network's): each its own input with the
// record's limits and help; only those filled in are sent.
function groupField(name, s, root) {
  const fields = Object.entries(s.properties).map(([key, sub]) => field(key, sub, root));
  const node = el("fieldset", { dataset: { field: name }, class: "settings-group" },
    el("legend", {}, name.replace(/_/g, " ")), el("div", { class: "hint" }, s.description || ""),
    el("div", { class: "form-grid" }, fields.map((f) => f.node)));
  return {
    name, node, fields,
    read() {
      const out = {}; const errors = [];
      for (const f of fields) {
        const r = f.read();
        if (r.error) errors.push(`${name}.${r.error}`); else if (!r.omitted) out[f.name] = r.value;
      }
      if (errors.length) return { error: errors.join("; ") };
      return Object.keys(out).length ? { value: out } : { omitted: true };
    },
    set(value) { for (const f of fields) if (value && f.name in value) f.set(value[f.name]); },
  };
}

// One field: {node, read() -> {value, error, omitted}}
function field(name, raw, root) {
  const s = unwrap(raw, root);
  const asJson = raw["x-input"] === "json" || s["x-input"] === "json"; // a whole file's content (a motion model)
  if (s.type === "object" && s.properties && !asJson) return groupField(name, s, root);
  const id = `f-${name}-${Math.random().toString(36).slice(2, 7)}`;
  const error = el("span", { class: "field-error", id: `${id}-error` });
  const hint = el("span", { class: "hint" }, [s.description, allowedText(s) && !s.enum ? `(${allowedText(s)})` : ""].filter(Boolean).join(" "));
  let input;
  let parse;
  const defaultText = s.default === undefined || s.default === null ? "" : String(s.default);
  if (s.enum) {
    input = el("select", { id, name },
      s.nullable || s.default === undefined ? el("option", { value: "" }, "(default)") : null,
      s.enum.map((v) => el("option", { value: String(v), selected: String(v) === defaultText }, String(v))));
    parse = (text) => checkScalar(s, text);
  } else if (s.type === "boolean") {
    input = el("select", { id, name }, el("option", { value: "" }, "(default)"),
      el("option", { value: "true" }, "yes"), el("option", { value: "false" }, "no"));
    parse = (text) => [text === "true", null];
  } else if (s.type === "array" && s.items && s.items.type === "string") {
    input = el("input", { id, name, placeholder: "comma separated" });
    parse = (text) => {
      const items = text.split(",").map((t) => t.trim()).filter(Boolean);
      for (const item of items) { const [, bad] = checkScalar(s.items, item); if (bad) return [null, `"${item}" ${bad}`]; }
      if (s.maxItems && items.length > s.maxItems) return [null, `at most ${s.maxItems} items`];
      return [items, null];
    };
  } else if (s.type === "object" || s.options || asJson) {
    input = el("textarea", { id, name, rows: 2, placeholder: s.options ? "a value or JSON" : "JSON object" });
    parse = (text) => {
      if (s.options && !asJson) {
        const choice = s.options.find((o) => o.enum && o.enum.includes(text));
        if (choice) return [text, null];
      }
      try { return [JSON.parse(text), null]; } catch (e) { return [null, `must be JSON (${e.message})`]; }
    };
  } else {
    const numeric = s.type === "integer" || s.type === "number";
    input = el("input", {
      id, name, type: numeric ? "number" : "text", value: defaultText,
      min: s.minimum, max: s.maximum, step: s.type === "integer" ? 1 : "any", placeholder: s.nullable ? "(default)" : undefined,
    });
    parse = (text) => checkScalar(s, text);
  }
  input.setAttribute("aria-describedby", `${id}-error`);
  const node = el("label", { for: id, dataset: { field: name } }, label(name, s), input, hint, error);
  return {
    name, node, input,
    read() {
      const text = input.value.trim();
      error.textContent = ""; input.removeAttribute("aria-invalid");
      if (text === "" || (text === defaultText && input.tagName !== "SELECT" && s.default !== undefined)) return { omitted: true };
      const [value, problem] = parse(text);
      if (problem) { error.textContent = problem; input.setAttribute("aria-invalid", "true"); return { error: `${label(name, s)}: ${problem}` }; }
      return { value };
    },
    set(value) { input.value = value === null || value === undefined ? "" : String(value); },
  };
}

// Per-stage overrides: rows of (stage index, StageSpec fields)
function overridesField(name, raw, root) {
  const s = unwrap(raw, root);
  const spec = resolve(Object.values(s.patternProperties)[0], root);
  const rows = [];
  const list = el("div", {});
  const add = () => {
    const index = field("index", { type: "integer", minimum: 0, maximum: 19, title: "Stage index", description: "0 is the first stage." }, root);
    const fields = Object.entries(spec.properties).filter(([key]) => key !== "name").map(([key, sub]) => field(key, sub, root));
    const row = { index, fields };
    const remove = el("button", { type: "button", onclick: () => { rows.splice(rows.indexOf(row), 1); box.remove(); } }, "Remove");
    const box = el("fieldset", {}, el("legend", {}, "Stage override"), el("div", { class: "form-grid" }, index.node, fields.map((f) => f.node)), remove);
    rows.push(row); list.append(box);
    return row;
  };
  const node = el("div", { dataset: { field: name } },
    el("div", { class: "hint" }, s.description || ""), list,
    el("button", { type: "button", onclick: add }, "+ Override a stage"));
  return {
    name, node, add,
    read() {
      const out = {}; const errors = [];
      for (const row of rows) {
        const index = row.index.read();
        if (index.error) errors.push(index.error);
        if (index.omitted) { errors.push("Stage override: give the stage index"); continue; }
        const settings = {};
        for (const f of row.fields) { const r = f.read(); if (r.error) errors.push(r.error); else if (!r.omitted) settings[f.name] = r.value; }
        out[String(index.value)] = settings;
      }
      if (errors.length) return { error: errors.join("; ") };
      return rows.length ? { value: out } : { omitted: true };
    },
  };
}

export function schemaForm(schema, { advanced = [], overrides = [] } = {}) {
  const fields = Object.entries(schema.properties).map(([name, sub]) => (
    overrides.includes(name) ? overridesField(name, sub, schema) : field(name, sub, schema)));
  const main = fields.filter((f) => !advanced.includes(f.name) && !overrides.includes(f.name));
  const extra = fields.filter((f) => advanced.includes(f.name));
  const node = el("div", {},
    el("div", { class: "form-grid" }, main.map((f) => f.node)),
    fields.filter((f) => overrides.includes(f.name)).map((f) => el("fieldset", {}, el("legend", {}, label(f.name, schema.properties[f.name])), f.node)),
    extra.length ? el("details", {}, el("summary", {}, "Advanced"), el("div", { class: "form-grid" }, extra.map((f) => f.node))) : null);
  return {
    node, fields,
    byName: (name) => fields.find((f) => f.name === name),
    read() {
      const body = {}; const errors = [];
      for (const f of fields) {
        const r = f.read();
        if (r.error) errors.push(r.error); else if (!r.omitted) body[f.name] = r.value;
      }
      return { body, errors };
    },
  };
}
