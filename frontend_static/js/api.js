// The documented HTTP API, as the panel uses it: the session cookie, the CSRF header on
// changes, and errors turned into words (the service's one format: status, error, message, fields).

export class ApiError extends Error {
  constructor(status, body) {
    super(describeBody(status, body));
    this.status = status;
    this.body = body;
  }
}

function describeBody(status, body) {
  const fields = (body && body.fields) || [];
  if (fields.length) {
    const details = fields.map((f) => `${f.field}: ${f.message}${f.allowed ? ` (allowed: ${f.allowed})` : ""}`);
    return `Not accepted: ${details.join("; ")}`;
  }
  return body && body.message ? body.message : `the server answered HTTP ${status}`;
}

export function csrfToken() {
  const match = document.cookie.match(/(?:^|;\s*)lcn_csrf=([^;]+)/);
  return match ? decodeURIComponent(match[1]) : "";
}

export function loginUrl() {
  const here = location.pathname + location.search + location.hash;
  return "/login?next=" + encodeURIComponent(here);
}

export async function api(method, path, body = undefined, extraHeaders = {}) {
  const headers = { Accept: "application/json", ...extraHeaders };
  if (method !== "GET") headers["X-CSRF-Token"] = csrfToken();
  const raw = body instanceof Blob; // a file: sent as it is
  if (body !== undefined) headers["Content-Type"] = raw ? "application/octet-stream" : "application/json";
  let reply;
  try {
    reply = await fetch(path, {
      method, headers, credentials: "same-origin",
      body: body === undefined || raw ? body : JSON.stringify(body),
    });
  } catch (error) {
    throw new ApiError(0, { message: `the server cannot be reached (${error.message})` });
  }
  if (reply.status === 401) {
    location.assign(loginUrl());
    throw new ApiError(401, { message: "not logged in" });
  }
  if (reply.status === 204) return null;
  const text = await reply.text();
  let data = null;
  try { data = text ? JSON.parse(text) : null; } catch { data = { message: text.slice(0, 300) }; }
  if (!reply.ok) throw new ApiError(reply.status, data);
  return data;
}

// A file as the request body, with progress: onProgress(sent, total) while the bytes go up, then
// onProgress(total, total, true) while the server reads the file (a large one takes a while).
export function upload(path, file, onProgress = () => {}) {
  return new Promise((resolve, reject) => {
    const request = new XMLHttpRequest();
    request.open("POST", path);
    request.setRequestHeader("Accept", "application/json");
    request.setRequestHeader("Content-Type", "application/octet-stream");
    request.setRequestHeader("X-CSRF-Token", csrfToken());
    request.upload.onprogress = (event) => onProgress(event.loaded, event.total || file.size, false);
    request.upload.onload = () => onProgress(file.size, file.size, true);
    request.onerror = () => reject(new ApiError(0, { message: "the server cannot be reached" }));
    request.onload = () => {
      if (request.status === 401) { location.assign(loginUrl()); reject(new ApiError(401, { message: "not logged in" })); return; }
      let data = null;
      try { data = request.responseText ? JSON.parse(request.responseText) : null; } catch { data = { message: request.responseText.slice(0, 300) }; }
      if (request.status < 200 || request.status >= 300) reject(new ApiError(request.status, data)); else resolve(data);
    };
    request.send(file);
  });
}

export const get = (path) => api("GET", path);
export const post = (path, body, headers) => api("POST", path, body === undefined ? {} : body, headers);

export function query(params) {
  const search = new URLSearchParams();
  for (const [key, value] of Object.entries(params)) {
    if (value !== undefined && value !== null && value !== "") search.set(key, value);
  }
  const text = search.toString();
  return text ? `?${text}` : "";
}

// The server's own description of its API (/openapi.json), fetched once: the choices a page
// offers (run kinds and statuses, closed-loop controllers) come from it, never a copied list.
let openapi = null;
const described = () => (openapi = openapi || get("/openapi.json"));
const enumOf = (schema) => (schema.enum ? schema.enum : (schema.anyOf || []).flatMap(enumOf));

export async function queryChoices(path, name) {
  const parameter = (await described()).paths[path].get.parameters.find((p) => p.name === name);
  return enumOf(parameter.schema);
}

export async function fieldSchema(model, field) {
  return (await described()).components.schemas[model].properties[field];
}

export async function fieldExamples(model, field) {
  const schema = await fieldSchema(model, field);
  return [schema, ...(schema.anyOf || [])].flatMap((s) => s.examples || []);
}
