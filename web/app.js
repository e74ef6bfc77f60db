// The dashboard: jobs (paged, live over SSE), devices, submission by drag and drop with a form
// built from GET /v1/spec-schema, a page per job, and the viewer (viewer.js). Routes are the
// URL's hash: #/ (jobs), #/submit, #/jobs/<id>, #/view/<id>.
import * as api from "./api.js";
import { openViewer } from "./viewer.js";

const main = document.getElementById("main");
const PAGE = 50;
const FINAL = new Set(["succeeded", "failed", "canceled"]);
// The maps the viewer's four methods read, and the weighting its bent-normal pane expects.
export const VIEWER_OUTPUTS = ["normal", "shadowed_normal", "ao", "bent_normal", "rnm"];

let leave = () => {};  // stops the current page's timers and streams

function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") e.className = v;
    else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
    else if (v !== undefined && v !== null && v !== false) e.setAttribute(k, v === true ? "" : v);
  }
  for (const c of children.flat()) e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  return e;
}

function seconds(s) {
  if (s === null || s === undefined) return "";
  if (s < 1) return `${Math.round(s * 1000)} ms`;
  if (s < 60) return `${s.toFixed(s < 10 ? 1 : 0)} s`;
  return `${Math.floor(s / 60)} min ${Math.round(s % 60)} s`;
}

function when(iso) {
  return iso ? new Date(iso).toLocaleTimeString() : "";
}

function stateBadge(state) {
  return el("span", { class: `state ${state}` }, state);
}

function bar(fraction) {
  const inner = el("div");
  inner.style.width = `${Math.round(100 * (fraction || 0))}%`;
  return el("span", { class: "bar", role: "progressbar", "aria-valuenow": Math.round(100 * (fraction || 0)) }, inner);
}

// Sign-in: shown when the API answers 401; the page starts again once a token works.
const signIn = document.getElementById("sign-in");
function showSignIn(message) {
  leave();
  main.hidden = true;
  signIn.hidden = false;
  document.getElementById("sign-in-error").textContent = message || "";
  document.getElementById("token").focus();
}
document.getElementById("sign-in-form").addEventListener("submit", async (ev) => {
  ev.preventDefault();
  const value = document.getElementById("token").value.trim();
  api.setToken(value);
  try {
    await api.getJson("/v1/jobs?limit=1");
  } catch (e) {
    api.setToken("");
    showSignIn(e.status === 401 || e.status === 403 ? `Token refused: ${e.message}` : e.message);
    return;
  }
  document.getElementById("token").value = "";
  signIn.hidden = true;
  main.hidden = false;
  route();
});
document.getElementById("sign-out").addEventListener("click", () => {
  api.setToken("");
  route();
});

function showWho() {
  const signedIn = !!api.token();
  document.getElementById("who").textContent = signedIn ? "signed in with a token" : "";
  document.getElementById("sign-out").hidden = !signedIn;
}

function failed(e) {
  if (e instanceof api.ApiError && e.status === 401) {
    showSignIn(api.token() ? `Token refused: ${e.message}` : "");
    return true;
  }
  return false;
}

async function showCounts() {
  try {
    const c = await api.jobCounts();
    const box = document.getElementById("counts");
    box.title = "the whole store's jobs by state (every tenant's), from /metrics";
    box.replaceChildren(el("span", {}, "store:"), ...["queued", "running", "succeeded", "failed"].map(
      (s) => el("span", {}, `${s} `, el("b", {}, c[s] || 0))));
  } catch (e) { failed(e); }
}

// The header's devices, on every page: one chip each, its state and job in the title.
async function showDeviceBar() {
  try {
    const { devices: list } = await api.getJson("/v1/devices");
    document.getElementById("device-bar").replaceChildren(...list.map((d) => el("span", {
      class: `chip ${{ busy: "busy", idle: "ok", quarantined: "bad" }[d.state] || ""}`,
      "data-device": d.qualified_id || d.id,
      title: `${d.name}${d.worker ? ` (${d.worker})` : ""}: ${d.state}${d.job ? `, job ${d.job}` : ""}`,
    }, `${d.qualified_id || d.id} ${d.state}`)));
  } catch (e) { failed(e); }
}

// ---- Jobs ------------------------------------------------------------------------------------

function jobsPage() {
  const state = { filter: "", tokens: [""], page: 0, rows: new Map(), streams: new Map() };
  const filter = el("select", { id: "state-filter" },
    ["", "queued", "running", "succeeded", "failed", "canceled"].map((s) => el("option", { value: s }, s || "all states")));
  const prev = el("button", { id: "prev" }, "◀ newer");
  const next = el("button", { id: "next" }, "older ▶");
  const where = el("span", { class: "dim" });
  const body = el("tbody", { id: "jobs" });
  const devices = el("tbody", { id: "devices" });
  main.replaceChildren(
    el("section", { class: "card" }, el("h2", {}, "Devices"),
      el("table", {}, el("thead", {}, el("tr", {}, ["device", "name", "state", "job", "worker"].map((h) => el("th", {}, h)))), devices)),
    el("section", { class: "card" },
      el("div", { class: "toolbar" }, el("h2", {}, "Jobs"), filter, prev, next, where,
        el("span", { class: "spacer" }), el("a", { href: "#/submit" }, "Submit a bake…")),
      el("table", {}, el("thead", {}, el("tr", {},
        ["job", "state", "priority", "device", "progress", "stage", "ETA", "created", ""].map((h) => el("th", {}, h)))), body)));

  function row(job) {
    let r = state.rows.get(job.id);
    if (!r) {
      r = { tr: el("tr", { "data-job": job.id }) };
      state.rows.set(job.id, r);
    }
    const p = job.progress || {};
    const cancel = FINAL.has(job.state) ? "" : el("button", { class: "danger", onclick: () => cancelJob(job.id) }, "Cancel");
    r.tr.replaceChildren(
      el("td", { class: "id" }, el("a", { href: `#/jobs/${job.id}` }, job.id)),
      el("td", {}, stateBadge(job.state)),
      el("td", {}, job.priority),
      el("td", {}, job.device || ""),
      el("td", { class: "progress" }, bar(p.fraction), ` ${Math.round(100 * (p.fraction || 0))} %`),
      el("td", { class: "stage" }, p.stage || ""),
      el("td", {}, seconds(p.eta_seconds)),
      el("td", {}, when(job.created_at)),
      el("td", {}, cancel));
    return r.tr;
  }

  // Live progress of the first running jobs on this page (the rest move with the 2 s poll): a
  // browser gives an origin 6 connections, and the daemon bounds its streams.
  const MAX_STREAMS = 2;
  function follow(job) {
    if (job.state !== "running" || state.streams.has(job.id) || state.streams.size >= MAX_STREAMS) return;
    const ctl = new AbortController();
    state.streams.set(job.id, ctl);
    const current = { ...job };
    api.stream(`/v1/jobs/${job.id}/events`, (name, data) => {
      if (name === "progress") current.progress = data;
      if (name === "state") Object.assign(current, data.job || data);
      if (state.rows.has(job.id)) row(current);
    }, ctl.signal).catch(() => {}).finally(() => state.streams.delete(job.id));
  }

  async function load() {
    const q = new URLSearchParams({ limit: PAGE });
    if (state.filter) q.set("state", state.filter);
    if (state.tokens[state.page]) q.set("page_token", state.tokens[state.page]);
    try {
      const page = await api.getJson(`/v1/jobs?${q}`);
      state.tokens[state.page + 1] = page.next_page_token || null;
      const keep = new Set(page.jobs.map((j) => j.id));
      for (const id of state.rows.keys()) if (!keep.has(id)) state.rows.delete(id);
      for (const [id, ctl] of state.streams) if (!keep.has(id)) ctl.abort();  // off this page
      body.replaceChildren(...page.jobs.map(row));
      if (!page.jobs.length) body.append(el("tr", {}, el("td", { colspan: 9, class: "dim" }, "no jobs")));
      page.jobs.forEach(follow);
      prev.disabled = state.page === 0;
      next.disabled = !page.next_page_token;
      where.textContent = `page ${state.page + 1}`;
    } catch (e) { failed(e); }
  }

  async function loadDevices() {
    try {
      const { devices: list } = await api.getJson("/v1/devices");
      devices.replaceChildren(...list.map((d) => el("tr", {},
        el("td", {}, d.id), el("td", {}, d.name), el("td", {}, d.state),
        el("td", {}, d.job ? el("a", { href: `#/jobs/${d.job}` }, d.job) : ""), el("td", { class: "dim" }, d.worker))));
    } catch (e) { failed(e); }
  }

  filter.addEventListener("change", () => { state.filter = filter.value; state.tokens = [""]; state.page = 0; load(); });
  prev.addEventListener("click", () => { if (state.page > 0) { state.page--; load(); } });
  next.addEventListener("click", () => { if (state.tokens[state.page + 1]) { state.page++; load(); } });
  load();
  loadDevices();
  const timer = setInterval(() => { load(); loadDevices(); }, 2000);
  return () => { clearInterval(timer); for (const c of state.streams.values()) c.abort(); };
}

// The same upload and spec as a new job (GET /v1/jobs/{id}/input, then POST /v1/jobs); its page.
async function resubmitJob(job) {
  try {
    const blob = await (await api.request(`/v1/jobs/${job.id}/input`)).blob();
    const body = new FormData();
    body.append("spec", JSON.stringify(job.spec));
    body.append("height", blob, job.input.filename);
    const fresh = await (await api.request("/v1/jobs", { method: "POST", body })).json();
    location.hash = `#/jobs/${fresh.id}`;
  } catch (e) {
    if (!failed(e)) alert(e.message);
  }
}

// A finished job and its files, gone (DELETE ?purge=true), after the artist confirms.
async function purgeJob(id) {
  if (!confirm(`Remove job ${id} and its maps from the server? This cannot be undone.`)) return;
  try {
    await api.request(`/v1/jobs/${id}?purge=true`, { method: "DELETE" });
    location.hash = "#/";
  } catch (e) {
    if (!failed(e)) alert(e.message);
  }
}

async function cancelJob(id) {
  try {
    await api.request(`/v1/jobs/${id}`, { method: "DELETE" });
  } catch (e) {
    if (!failed(e)) alert(e.message);
  }
}

// ---- Submit: a form from the spec's JSON Schema ----------------------------------------------

// One input per schema property; returns read() -> the spec (only what differs from defaults)
// and mark(field) to point at a refused field.
function specForm(schema, root) {
  const readers = [];
  const inputs = new Map();
  function add(path, prop, into) {
    const label = path.join(".");
    const wrap = el("div", { class: "field" }, el("label", { title: prop.description || "" }, path[path.length - 1]));
    let input;
    if (label === "outputs") {
      const box = el("div", { class: "outputs", "data-path": label });
      for (const name of prop.items.enum)
        box.append(el("label", {}, el("input", { type: "checkbox", value: name, checked: prop.default.includes(name) }), ` ${name}`));
      readers.push((spec) => {
        const on = [...box.querySelectorAll("input:checked")].map((i) => i.value);
        if (JSON.stringify(on) !== JSON.stringify(prop.default)) spec.outputs = on;
      });
      input = box;
    } else if (prop.enum) {
      input = el("select", { "data-path": label }, (prop.default === undefined ? [""] : []).concat(prop.enum).map(
        (v) => el("option", { value: v, selected: v === prop.default }, v === "" ? "(default)" : v)));
      readers.push((spec) => { if (input.value !== "" && input.value !== prop.default) set(spec, path, input.value); });
    } else if (prop.type === "boolean") {
      input = el("input", { type: "checkbox", "data-path": label, checked: !!prop.default });
      readers.push((spec) => { if (input.checked !== !!prop.default) set(spec, path, input.checked); });
    } else if (prop.type === "integer" || prop.type === "number" || (Array.isArray(prop.type) && prop.type.includes("number"))) {
      input = el("input", { type: "number", "data-path": label, min: prop.minimum, max: prop.maximum,
        step: prop.type === "integer" ? 1 : "any", placeholder: prop.default === null ? "unlimited" : prop.default });
      readers.push((spec) => { if (input.value !== "") set(spec, path, Number(input.value)); });
    } else if (prop.type === "object" && prop.properties) {
      const fs = el("fieldset", {}, el("legend", { title: prop.description || "" }, label));
      for (const [k, p] of Object.entries(prop.properties)) add(path.concat(k), p, fs);
      into.append(el("details", {}, el("summary", {}, label), fs));
      return;
    } else if (prop.oneOf) {  // the scene: JSON text
      input = el("textarea", { rows: 4, "data-path": label, placeholder: '{"lights": [{"type": "directional", "elevation": [20, 60]}]}' });
      readers.push((spec) => {
        if (input.value.trim() === "") return;
        try { set(spec, path, JSON.parse(input.value)); } catch (e) { throw new api.ApiError(0, "invalid_json", `${label}: ${e.message}`, label); }
      });
    } else {
      input = el("input", { type: "text", "data-path": label, placeholder: prop.default ?? "" });
      readers.push((spec) => { if (input.value !== "") set(spec, path, input.value); });
    }
    inputs.set(label, input);
    wrap.append(input);
    into.append(wrap);
  }
  function set(spec, path, value) {
    let o = spec;
    for (const k of path.slice(0, -1)) o = o[k] = o[k] || {};
    o[path[path.length - 1]] = value;
  }
  for (const [k, p] of Object.entries(schema.properties)) add([k], p, root);
  return {
    read() { const spec = {}; for (const r of readers) r(spec); return spec; },
    mark(field) {
      for (const i of inputs.values()) i.classList.remove("bad");
      const key = (field || "").replace(/\[\d+\]/g, "");
      for (let k = key; k; k = k.includes(".") ? k.slice(0, k.lastIndexOf(".")) : "") {
        const input = inputs.get(k);
        if (input) { input.classList.add("bad"); input.focus(); return; }
      }
    },
    viewerPreset() {
      for (const i of root.querySelectorAll('[data-path="outputs"] input')) i.checked = VIEWER_OUTPUTS.includes(i.value);
      const w = inputs.get("bent_normal.weighting");
      if (w) w.value = "uniform";
    },
  };
}

function submitPage() {
  let file = null;
  const drop = el("div", { class: "drop", id: "drop", tabindex: 0 }, "Drop a height map here (PNG, EXR, TIFF), or click to choose one");
  const picker = el("input", { type: "file", id: "file", accept: "image/*,.exr,.tif,.tiff", hidden: true });
  const formBox = el("div", { id: "spec-form" }, el("p", { class: "dim" }, "loading the spec's schema…"));
  const message = el("p", { class: "error", id: "submit-error", role: "alert" });
  const planBox = el("pre", { id: "plan", hidden: true });
  const submit = el("button", { id: "submit", disabled: true }, "Submit");
  const plan = el("button", { id: "plan-button", disabled: true }, "Plan (cost, no bake)");
  const preset = el("button", { id: "viewer-preset" }, "Maps for the viewer");
  main.replaceChildren(el("section", { class: "card" }, el("h2", {}, "Submit a bake"),
    el("div", { class: "grid2" },
      el("div", {}, drop, picker, el("p", { class: "toolbar" }, submit, plan, preset), message, planBox),
      formBox)));
  const choose = (f) => {
    file = f;
    drop.textContent = `${f.name} (${(f.size / 1024).toFixed(1)} KiB)`;
    submit.disabled = plan.disabled = false;
  };
  drop.addEventListener("click", () => picker.click());
  picker.addEventListener("change", () => picker.files[0] && choose(picker.files[0]));
  drop.addEventListener("dragover", (e) => { e.preventDefault(); drop.classList.add("over"); });
  drop.addEventListener("dragleave", () => drop.classList.remove("over"));
  drop.addEventListener("drop", (e) => {
    e.preventDefault();
    drop.classList.remove("over");
    if (e.dataTransfer.files[0]) choose(e.dataTransfer.files[0]);
  });
  let form = null;
  api.getJson("/v1/spec-schema").then((schema) => {
    formBox.replaceChildren(el("h2", {}, "Spec"), el("p", { class: "dim" }, schema.description));
    form = specForm(schema, formBox);
  }).catch((e) => { if (!failed(e)) formBox.textContent = e.message; });
  preset.addEventListener("click", () => form && form.viewerPreset());
  async function send(path) {
    message.textContent = "";
    let spec;
    try { spec = form.read(); } catch (e) { message.textContent = e.message; form.mark(e.field); return null; }
    const body = new FormData();
    body.append("spec", JSON.stringify(spec));
    body.append("height", file, file.name);
    try {
      return await (await api.request(path, { method: "POST", body })).json();
    } catch (e) {
      if (!failed(e)) { message.textContent = `${e.code}: ${e.message}`; form.mark(e.field); }
      return null;
    }
  }
  submit.addEventListener("click", async () => {
    submit.disabled = true;
    const job = await send("/v1/jobs");
    submit.disabled = false;
    if (job) location.hash = `#/jobs/${job.id}`;
  });
  plan.addEventListener("click", async () => {
    const p = await send("/v1/plans");
    if (p) { planBox.hidden = false; planBox.textContent = planText(p); }
  });
  return () => {};
}

function planText(p) {
  const lines = [`${seconds(p.seconds)} estimated, ${(p.bytes / 2 ** 20).toFixed(0)} MiB`];
  for (const e of p.effects || []) lines.push(`effect ${e.name}: ${e.detail}`);
  for (const s of p.stages || []) lines.push(`${s.runs ? "runs " : "skips"} ${s.name} ${seconds(s.seconds)} — ${s.reason}`);
  return lines.join("\n");
}

// ---- One job --------------------------------------------------------------------------------

function jobPage(id) {
  const urls = [];
  const ctl = new AbortController();
  const head = el("div", { class: "toolbar" });
  const progress = el("div", { class: "toolbar", id: "job-progress" });
  const maps = el("div", { class: "maps", id: "maps" });
  const details = el("div");
  main.replaceChildren(el("section", { class: "card" }, head, progress),
    el("section", { class: "card" }, el("h2", {}, "Maps"), maps), details);
  let shown = null;

  function showProgress(job) {
    const p = job.progress || {};
    progress.replaceChildren(stateBadge(job.state), bar(p.fraction),
      el("span", { id: "percent" }, `${Math.round(100 * (p.fraction || 0))} %`),
      el("span", { class: "dim" }, p.stage || ""), el("span", {}, p.eta_seconds != null ? `ETA ${seconds(p.eta_seconds)}` : ""),
      el("span", { class: "dim" }, job.device ? `on ${job.device} (${job.worker || ""})` : ""));
  }

  function manifestCard() {
    const pre = el("pre", { id: "manifest" }, "loading…");
    const box = el("details", { id: "manifest-box" }, el("summary", {}, "Manifest (device, lanes, plan, stage times, SHA-256 of every file) ",
      el("button", { class: "link", onclick: () => api.download(`/v1/jobs/${id}/outputs/manifest.json`, "manifest.json") }, "download")), pre);
    box.addEventListener("toggle", () => {
      if (box.open && pre.textContent === "loading…")
        api.getJson(`/v1/jobs/${id}/outputs/manifest.json`).then((m) => { pre.textContent = JSON.stringify(m, null, 1); })
          .catch((e) => { pre.textContent = e.message; });
    });
    return el("section", { class: "card" }, box);
  }

  function show(job) {
    shown = job;
    const cancel = el("button", { class: "danger", id: "cancel", onclick: () => cancelJob(id), disabled: FINAL.has(job.state) }, "Cancel");
    const purge = el("button", { class: "danger", id: "purge", title: "remove the job and its maps from the server",
      onclick: () => purgeJob(id), disabled: !FINAL.has(job.state) }, "Purge");
    const albedo = !!(job.input && job.input.albedo);
    const resubmit = el("button", { id: "resubmit", onclick: () => resubmitJob(job), disabled: albedo || !job.input,
      title: albedo ? "a job with an albedo image is resubmitted from the Submit page" : "the same height map and spec as a new job" }, "Resubmit");
    const input = job.input ? `${job.input.filename}, ${job.input.width}×${job.input.height}` +
      (job.input.channel ? `, channel ${job.input.channel}` : "") : "";
    head.replaceChildren(el("h2", {}, `Job ${id}`), el("span", { class: "dim", id: "job-input" }, input),
      el("span", { class: "spacer" }), resubmit, cancel, purge,
      job.state === "succeeded" ? el("a", { href: `#/view/${id}`, id: "open-viewer" }, "Open the viewer") : "");
    showProgress(job);
    const stages = (job.stages || []).map((s) => `${s.name.padEnd(20)} ${seconds(s.seconds)}`).join("\n");
    const warnings = job.warnings || [];
    details.replaceChildren(
      job.error ? el("section", { class: "card error" }, `${job.error.code}: ${job.error.message}`) : "",
      warnings.length ? el("section", { class: "card warn", id: "warnings" }, el("h2", {}, "Warnings"),
        el("ul", {}, ...warnings.map((w) => el("li", {}, w)))) : "",
      el("section", { class: "card" }, el("h2", {}, "Stages"), el("pre", {}, stages || "not run yet")),
      el("section", { class: "card" }, el("h2", {}, "Plan"), el("pre", { id: "job-plan" }, job.plan ? planText(job.plan) : "")),
      el("section", { class: "card" }, el("details", {}, el("summary", {}, "Record (spec, input, outputs)"), el("pre", { id: "record" }, JSON.stringify(job, null, 1)))),
      job.state === "succeeded" ? manifestCard() : "");
    maps.replaceChildren();
    if (job.state !== "succeeded") { maps.append(el("p", { class: "dim" }, "maps appear when the job succeeds")); return; }
    for (const o of job.outputs || []) {
      const fig = el("figure", { "data-map": o.map });
      const preview = o.file === "preview.png";
      const links = ["exr", "png", "tif"].flatMap((ext) => [" ", el("button", { class: "link", title: `download ${o.map}.${ext}`, onclick: () => api.download(`/v1/jobs/${id}/outputs/${o.map}.${ext}`, `${o.map}.${ext}`) }, ext)]);
      const img = el("img", { alt: o.map });
      api.blobUrl(preview ? o.url : `/v1/jobs/${id}/previews/${o.map}.png`)
        .then((u) => { urls.push(u); img.src = u; })
        .catch((e) => { img.alt = `${o.map}: ${e.message}`; });
      fig.append(img, el("figcaption", {}, `${o.map} `, preview ? "" : links,
        el("span", { class: "dim" }, ` ${(o.bytes / 1024).toFixed(0)} KiB`)));
      maps.append(fig);
    }
  }

  async function watch() {
    try {
      show(await api.getJson(`/v1/jobs/${id}`));
      if (FINAL.has(shown.state)) return;
      await api.stream(`/v1/jobs/${id}/events`, (name, data) => {
        if (name === "progress") { shown.progress = data; showProgress(shown); }
        if (name === "state") Object.assign(shown, data.job || data);
      }, ctl.signal);
      show(await api.getJson(`/v1/jobs/${id}`));
    } catch (e) {
      if (ctl.signal.aborted || failed(e)) return;
      head.replaceChildren(el("p", { class: "error" }, e.message));
    }
  }
  watch();
  return () => { ctl.abort(); urls.forEach((u) => URL.revokeObjectURL(u)); };
}

// ---- Routing --------------------------------------------------------------------------------

function route() {
  leave();
  leave = () => {};
  showWho();
  signIn.hidden = true;
  main.hidden = false;
  const h = location.hash.replace(/^#/, "") || "/";
  let m;
  if ((m = h.match(/^\/jobs\/([0-9a-zA-Z_-]+)$/))) leave = jobPage(m[1]);
  else if ((m = h.match(/^\/view\/([0-9a-zA-Z_-]+)$/))) leave = openViewer(main, m[1], { el, failed, api });
  else if (h === "/submit") leave = submitPage();
  else leave = jobsPage();
  showCounts();
  showDeviceBar();
}

window.addEventListener("hashchange", route);
route();
// The header's counts and devices, on every page.
setInterval(() => { if (!main.hidden) { showCounts(); showDeviceBar(); } }, 2000);
