// The page's only way to the daemon: the /v1 API on this origin, with the user's token (kept in
// sessionStorage, sent as a bearer header, never put in a URL). Event streams are read with
// fetch, not EventSource, because EventSource cannot send the header.

const TOKEN_KEY = "hbake-token";

export class ApiError extends Error {
  constructor(status, code, message, field) {
    super(message);
    this.status = status;
    this.code = code;
    this.field = field || "";
  }
}

export function token() {
  return sessionStorage.getItem(TOKEN_KEY) || "";
}

export function setToken(value) {
  if (value) sessionStorage.setItem(TOKEN_KEY, value);
  else sessionStorage.removeItem(TOKEN_KEY);
}

function headers(extra = {}) {
  const h = { ...extra };
  if (token()) h.Authorization = `Bearer ${token()}`;
  return h;
}

async function failure(res) {
  let code = `http_${res.status}`, message = res.statusText || `HTTP ${res.status}`, field = "";
  try {
    const body = await res.json();
    if (body && body.error) ({ code, message, field } = body.error);
  } catch (_) { /* not JSON */ }
  return new ApiError(res.status, code, message, field);
}

// fetch with the token; an answer outside 2xx/304 throws ApiError with the API's error body.
export async function request(path, options = {}) {
  const res = await fetch(path, { ...options, headers: headers(options.headers), cache: "no-store" });
  if (!res.ok && res.status !== 304) throw await failure(res);
  return res;
}

export async function getJson(path) {
  return (await request(path)).json();
}

export async function getBytes(path, signal) {
  const res = await request(path, { signal });
  return { bytes: await res.arrayBuffer(), headers: res.headers };
}

// An object URL for an image the API serves (for <img>; revoke it when done).
export async function blobUrl(path) {
  const res = await request(path);
  return URL.createObjectURL(await res.blob());
}

// Saves what `path` answers as a file named `name` (downloads need the header too).
export async function download(path, name) {
  const url = await blobUrl(path);
  const a = document.createElement("a");
  a.href = url;
  a.download = name;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}

// Reads a text/event-stream; calls onEvent(name, data) per message until the stream ends or
// `signal` aborts. Resolves when it ends.
export async function stream(path, onEvent, signal) {
  const res = await request(path, { signal, headers: { Accept: "text/event-stream" } });
  const reader = res.body.getReader();
  const decoder = new TextDecoder();
  let buffer = "";
  for (;;) {
    const { value, done } = await reader.read();
    if (done) return;
    buffer += decoder.decode(value, { stream: true }).replace(/\r\n?/g, "\n");
    let end;
    while ((end = buffer.indexOf("\n\n")) >= 0) {
      const block = buffer.slice(0, end);
      buffer = buffer.slice(end + 2);
      let name = "message";
      const data = [];
      for (const line of block.split("\n")) {  // the SSE format: "field: value", one space dropped
        const colon = line.indexOf(":");
        if (colon <= 0) continue;  // a comment (": keepalive") or a blank
        const field = line.slice(0, colon), value = line.slice(colon + (line[colon + 1] === " " ? 2 : 1));
        if (field === "event") name = value;
        else if (field === "data") data.push(value);
      }
      if (data.length) onEvent(name, JSON.parse(data.join("\n")));
    }
  }
}

// The job counts by state of the whole store (every tenant's), from /metrics
// (hbake_jobs{state="..."} N).
export async function jobCounts() {
  const text = await (await request("/metrics")).text();
  const counts = {};
  for (const m of text.matchAll(/^hbake_jobs\{state="([a-z]+)"\} (\d+)$/gm)) counts[m[1]] = +m[2];
  return counts;
}
