// The viewer (WebGL2): a job's maps on a plane, a sphere or a torus under a directional light the
// user drags, side by side as in the seed: classic normal map, bent normal + ao, radiosity normal
// map, shadowed normal, and the shadowed normal over relief (parallax occlusion) mapping. The
// shading is METHOD 5's, exactly as server/bake/render.cpp computes it (render::shade):
//   classic  max(0, L.N)          bent  ao max(0, L.B)
//   rnm      sum_i w_i max(0, L.b_i) (Valve's basis)        shadowed  max(0, L.c)
// with L in the texel's tangent frame (+x = increasing column, +y = up the image, +z out). On the
// plane seen from above ("compare" mode: one pixel per texel) the light's elevation and azimuth
// are the tangent frame's, as in GET /v1/jobs/{id}/render.png, and a sixth pane shows the server's
// ground truth at that light.
import { decodePng } from "./png.js";

const METHODS = [
  { key: "normal", label: "classic normal map", maps: ["normal"] },
  { key: "bent_normal", label: "bent normal + ao", maps: ["bent_normal", "ao"] },
  { key: "rnm", label: "radiosity normal map", maps: ["rnm"] },
  { key: "shadowed_normal", label: "shadowed normal", maps: ["shadowed_normal"] },
  { key: "relief", label: "shadowed normal, relief mapped", maps: ["shadowed_normal"] },
];
const MODE = { normal: 0, bent_normal: 1, rnm: 2, shadowed_normal: 3, relief: 4, ground_truth: 5 };
const VECTOR_MAPS = new Set(["normal", "shadowed_normal", "bent_normal"]);

const VERTEX = `#version 300 es
layout(location = 0) in vec3 aPos;
layout(location = 1) in vec3 aNormal;
layout(location = 2) in vec3 aTangent;
layout(location = 3) in vec2 aUV;
uniform mat4 uModel, uViewProj;
uniform vec2 uTile;
out vec3 vPos, vNormal, vTangent;
out vec2 vUV;
void main() {
  vec4 p = uModel * vec4(aPos, 1.0);
  vPos = p.xyz;
  vNormal = mat3(uModel) * aNormal;
  vTangent = mat3(uModel) * aTangent;
  vUV = aUV * uTile;
  gl_Position = uViewProj * p;
}`;

const FRAGMENT = `#version 300 es
precision highp float;
in vec3 vPos, vNormal, vTangent;
in vec2 vUV;
uniform sampler2D uNormal, uShadowed, uAo, uBent, uRnm, uHeight, uTruth;
uniform int uMode;        // -1: no map; MODE above
uniform bool uExact;      // one fragment per texel: fetch the texel, no filtering
uniform vec3 uLight;      // unit, world
uniform vec3 uEye;        // camera position, world
uniform float uRelief;    // relief height in uv units (height range x depth)
uniform vec2 uAspect;     // uv units per width unit, per axis: (1, width / height)
out vec4 outColor;

// Valve's basis (server/bake/rnm_basis.hpp).
const vec3 B0 = vec3(0.816496580927726, 0.0, 0.577350269189626);
const vec3 B1 = vec3(-0.408248290463863, 0.707106781186548, 0.577350269189626);
const vec3 B2 = vec3(-0.408248290463863, -0.707106781186548, 0.577350269189626);

vec4 texel(sampler2D s, vec2 uv) {
  if (uExact) {
    ivec2 size = textureSize(s, 0);
    return texelFetch(s, clamp(ivec2(floor(uv * vec2(size))), ivec2(0), size - 1), 0);
  }
  return texture(s, uv);
}

// Parallax occlusion mapping: where the view ray through this fragment meets the height field
// (heights in [0, 1] x uRelief, the top at 1). vt: toward the eye, tangent space.
vec2 relief(vec2 uv, vec3 vt) {
  const int STEPS = 64;
  vec2 slope = vec2(vt.x, -vt.y) * uAspect / max(vt.z, 0.08) * uRelief;  // uv per unit of depth
  float layer = 1.0 / float(STEPS);
  float depth = 0.0;
  float prevGap = 0.0;
  vec2 at = uv;
  for (int i = 0; i < STEPS; ++i) {
    float surface = 1.0 - texture(uHeight, at).r;  // depth of the surface below the top
    float gap = surface - depth;
    if (gap <= 0.0) {
      float t = prevGap / max(prevGap - gap, 1e-6);  // between the last two layers
      return at + slope * layer * (1.0 - t);
    }
    prevGap = gap;
    depth += layer;
    at -= slope * layer;
  }
  return at;
}

void main() {
  if (uMode < 0) { outColor = vec4(0.0, 0.0, 0.0, 1.0); return; }
  vec3 n = normalize(vNormal);
  vec3 t = normalize(vTangent - n * dot(n, vTangent));
  vec3 b = cross(n, t);  // up the image
  vec3 L = vec3(dot(uLight, t), dot(uLight, b), dot(uLight, n));
  vec2 uv = vUV;
  float v = 0.0;
  if (uMode == 0) {
    v = max(0.0, dot(L, texel(uNormal, uv).xyz));
  } else if (uMode == 1) {
    v = texel(uAo, uv).r * max(0.0, dot(L, texel(uBent, uv).xyz));
  } else if (uMode == 2) {
    vec3 w = texel(uRnm, uv).xyz;
    v = w.x * max(0.0, dot(L, B0)) + w.y * max(0.0, dot(L, B1)) + w.z * max(0.0, dot(L, B2));
  } else if (uMode == 3) {
    v = max(0.0, dot(L, texel(uShadowed, uv).xyz));
  } else if (uMode == 4) {
    vec3 e = normalize(uEye - vPos);
    uv = relief(uv, vec3(dot(e, t), dot(e, b), dot(e, n)));
    v = max(0.0, dot(L, texture(uShadowed, uv).xyz));
  } else {
    v = texel(uTruth, uv).r;
  }
  v = clamp(v, 0.0, 1.0);
  outColor = vec4(v, v, v, 1.0);
}`;

// ---- small matrix helpers (column-major, as WebGL wants) --------------------------------------
const mat = {
  mul(a, b) {
    const o = new Float32Array(16);
    for (let c = 0; c < 4; ++c)
      for (let r = 0; r < 4; ++r)
        for (let k = 0; k < 4; ++k) o[c * 4 + r] += a[k * 4 + r] * b[c * 4 + k];
    return o;
  },
  identity() { const o = new Float32Array(16); o[0] = o[5] = o[10] = o[15] = 1; return o; },
  rotX(a) { const o = mat.identity(), c = Math.cos(a), s = Math.sin(a); o[5] = c; o[6] = s; o[9] = -s; o[10] = c; return o; },
  rotY(a) { const o = mat.identity(), c = Math.cos(a), s = Math.sin(a); o[0] = c; o[2] = -s; o[8] = s; o[10] = c; return o; },
  rotZ(a) { const o = mat.identity(), c = Math.cos(a), s = Math.sin(a); o[0] = c; o[1] = s; o[4] = -s; o[5] = c; return o; },
  translate(x, y, z) { const o = mat.identity(); o[12] = x; o[13] = y; o[14] = z; return o; },
  perspective(fovy, aspect, near, far) {
    const f = 1 / Math.tan(fovy / 2), o = new Float32Array(16);
    o[0] = f / aspect; o[5] = f; o[10] = (far + near) / (near - far); o[11] = -1;
    o[14] = (2 * far * near) / (near - far);
    return o;
  },
  scale(x, y, z) { const o = mat.identity(); o[0] = x; o[5] = y; o[10] = z; return o; },
};

// ---- meshes: position, normal, tangent (increasing u), uv (t = 0 at the image's top row) ------
function plane(aspect) {  // width 2, height 2 / aspect, facing +z; world +y = the image's top
  const h = 1 / aspect;
  const v = [
    -1, h, 0, 0, 0, 1, 1, 0, 0, 0, 0, /**/ 1, h, 0, 0, 0, 1, 1, 0, 0, 1, 0,
    -1, -h, 0, 0, 0, 1, 1, 0, 0, 0, 1, /**/ 1, -h, 0, 0, 0, 1, 1, 0, 0, 1, 1];
  return { vertices: new Float32Array(v), indices: new Uint32Array([0, 2, 1, 1, 2, 3]) };
}

function grid(columns, rows, at) {
  const v = [], idx = [];
  for (let j = 0; j <= rows; ++j)
    for (let i = 0; i <= columns; ++i) v.push(...at(i / columns, j / rows));
  for (let j = 0; j < rows; ++j)
    for (let i = 0; i < columns; ++i) {
      const a = j * (columns + 1) + i, b = a + 1, c = a + columns + 1, d = c + 1;
      idx.push(a, c, b, b, c, d);
    }
  return { vertices: new Float32Array(v), indices: new Uint32Array(idx) };
}

function sphere() {  // u: longitude (toward +x at the front), t: from the north pole
  return grid(128, 64, (u, t) => {
    const th = Math.PI * t, ph = 2 * Math.PI * u, s = Math.sin(th);
    const n = [s * Math.sin(ph), Math.cos(th), s * Math.cos(ph)];
    return [...n, ...n, Math.cos(ph), 0, -Math.sin(ph), u, t];
  });
}

function torus() {  // u around the axis, t around the tube (t grows downward on the outside)
  const R = 0.72, r = 0.36;
  return grid(160, 64, (u, t) => {
    const ph = 2 * Math.PI * u, ps = -2 * Math.PI * t;
    const n = [Math.cos(ps) * Math.sin(ph), Math.sin(ps), Math.cos(ps) * Math.cos(ph)];
    const c = [R * Math.sin(ph), 0, R * Math.cos(ph)];
    return [c[0] + r * n[0], c[1] + r * n[1], c[2] + r * n[2], ...n, Math.cos(ph), 0, -Math.sin(ph), u, t];
  });
}

function compile(gl, type, source) {
  const s = gl.createShader(type);
  gl.shaderSource(s, source);
  gl.compileShader(s);
  if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
  return s;
}

// The light from its readouts: elevation above the screen plane, azimuth counter-clockwise from
// the screen's +x (for the plane seen from above: the tangent frame's).
export function lightDirection(elevationDeg, azimuthDeg) {
  const e = (elevationDeg * Math.PI) / 180, a = (azimuthDeg * Math.PI) / 180;
  return [Math.cos(e) * Math.cos(a), Math.cos(e) * Math.sin(a), Math.sin(e)];
}

export function openViewer(main, id, { el, failed, api }) {
  const state = { shape: "plane", elevation: 35, azimuth: 135, tilt: 35, spin: 0, compare: false,
    animate: false, frames: 0, fpsSince: performance.now(), fps: 0, alive: true, dirty: true };
  const canvas = el("canvas", { id: "viewer-canvas" });
  const status = el("p", { class: "dim", id: "viewer-status" }, "loading the maps…");
  const labels = el("div", { class: "panes" });
  const shape = el("select", { id: "shape" }, ["plane", "sphere", "torus"].map((s) => el("option", { value: s }, s)));
  const elevation = el("input", { type: "number", id: "elevation", min: 0, max: 90, step: 1, value: state.elevation });
  const azimuth = el("input", { type: "number", id: "azimuth", step: 1, value: state.azimuth });
  const tilt = el("input", { type: "range", id: "tilt", min: 0, max: 70, value: state.tilt });
  const compare = el("input", { type: "checkbox", id: "compare" });
  const animate = el("input", { type: "checkbox", id: "animate" });
  const readout = el("span", { class: "readout", id: "readout" });
  const fps = el("span", { class: "readout", id: "fps" });
  main.replaceChildren(el("section", { class: "card viewer" },
    el("div", { class: "toolbar" }, el("h2", {}, el("a", { href: `#/jobs/${id}` }, `Job ${id}`), " — viewer"),
      el("label", {}, "shape ", shape), el("label", {}, "elevation° ", elevation), el("label", {}, "azimuth° ", azimuth),
      el("label", {}, "view tilt ", tilt), el("label", {}, compare, " compare with ground truth (plane, from above)"),
      el("label", {}, animate, " spin"), readout, fps),
    el("p", { class: "dim" }, "Drag on the picture to move the light (left-right: azimuth, up-down: elevation)."),
    status, labels, canvas));

  const gl = canvas.getContext("webgl2", { antialias: false, preserveDrawingBuffer: false });
  const viewer = { ready: null };
  window.hbakeViewer = viewer;
  if (!gl) {
    status.className = "error";
    status.textContent = "This browser has no WebGL2 (or it is turned off), so the viewer cannot run here. The maps are on the job's page.";
    viewer.ready = Promise.reject(new Error("no WebGL2"));
    viewer.ready.catch(() => {});
    return () => {};
  }

  const program = gl.createProgram();
  gl.attachShader(program, compile(gl, gl.VERTEX_SHADER, VERTEX));
  gl.attachShader(program, compile(gl, gl.FRAGMENT_SHADER, FRAGMENT));
  gl.linkProgram(program);
  if (!gl.getProgramParameter(program, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(program));
  gl.useProgram(program);
  const U = {};
  for (const n of ["uModel", "uViewProj", "uTile", "uNormal", "uShadowed", "uAo", "uBent", "uRnm", "uHeight", "uTruth",
    "uMode", "uExact", "uLight", "uEye", "uRelief", "uAspect"]) U[n] = gl.getUniformLocation(program, n);
  const units = { normal: 0, shadowed_normal: 1, ao: 2, bent_normal: 3, rnm: 4, height: 5, truth: 6 };
  gl.uniform1i(U.uNormal, 0); gl.uniform1i(U.uShadowed, 1); gl.uniform1i(U.uAo, 2); gl.uniform1i(U.uBent, 3);
  gl.uniform1i(U.uRnm, 4); gl.uniform1i(U.uHeight, 5); gl.uniform1i(U.uTruth, 6);

  const textures = {};
  function texture(unit, image) {  // image: {width, height, channels (1 or 3), data: Float32Array}
    const tex = gl.createTexture();
    gl.activeTexture(gl.TEXTURE0 + unit);
    gl.bindTexture(gl.TEXTURE_2D, tex);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    const one = image.channels === 1;
    gl.texImage2D(gl.TEXTURE_2D, 0, one ? gl.R16F : gl.RGB16F, image.width, image.height, 0,
      one ? gl.RED : gl.RGB, gl.FLOAT, image.data);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.REPEAT);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.REPEAT);
    return tex;
  }

  const meshes = {};
  function mesh(m) {
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    const vb = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, vb);
    gl.bufferData(gl.ARRAY_BUFFER, m.vertices, gl.STATIC_DRAW);
    const stride = 11 * 4;
    [[0, 3, 0], [1, 3, 3], [2, 3, 6], [3, 2, 9]].forEach(([loc, size, off]) => {
      gl.enableVertexAttribArray(loc);
      gl.vertexAttribPointer(loc, size, gl.FLOAT, false, stride, off * 4);
    });
    const ib = gl.createBuffer();
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ib);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, m.indices, gl.STATIC_DRAW);
    gl.bindVertexArray(null);
    return { vao, count: m.indices.length };
  }

  let job = null, size = { width: 1, height: 1 }, relief = 0;
  const have = new Set();

  function panes() {
    const list = METHODS.map((m) => ({ ...m, ok: m.maps.every((k) => have.has(k)) && (m.key !== "relief" || have.has("height")) }));
    if (state.compare) list.push({ key: "ground_truth", label: "ground truth (server)", ok: have.has("truth") });
    return list;
  }

  function paneSize() {
    if (state.compare) {  // one pixel per texel, up to 512 on the longer side
      const s = Math.min(1, 512 / Math.max(size.width, size.height));
      return [Math.max(1, Math.round(size.width * s)), Math.max(1, Math.round(size.height * s))];
    }
    return [300, 300];
  }

  function layout() {
    const [w, h] = paneSize();
    const list = panes();
    if (canvas.width !== w * list.length || canvas.height !== h) {
      canvas.width = w * list.length;
      canvas.height = h;
      canvas.style.width = `${canvas.width}px`;
    }
    labels.replaceChildren(...list.map((p) => {
      const s = el("span", {}, p.label + (p.ok ? "" : " — not baked"));
      s.style.width = `${w}px`;
      return s;
    }));
  }

  function drawPane(pane, index) {
    const [w, h] = paneSize();
    gl.viewport(index * w, 0, w, h);
    gl.scissor(index * w, 0, w, h);
    gl.clearColor(0.05, 0.05, 0.06, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    const exact = state.compare;
    const shapeName = exact ? "plane" : state.shape;
    const aspect = size.width / size.height;
    let model, viewProj, eye;
    if (exact) {  // the plane fills the pane: clip space = plane coordinates
      model = mat.identity();
      viewProj = mat.scale(1, aspect, -1);
      eye = [0, 0, 1e6];
    } else {
      const spin = (state.spin * Math.PI) / 180, t = (state.tilt * Math.PI) / 180;
      model = shapeName === "plane" ? mat.mul(mat.rotX(-t), mat.rotZ(spin)) : mat.mul(mat.rotX(t * 0.5), mat.rotY(spin));
      const distance = shapeName === "plane" ? 4.3 : 3.6;
      viewProj = mat.mul(mat.perspective(0.72, w / h, 0.1, 20), mat.translate(0, 0, -distance));
      eye = [0, 0, distance];
    }
    gl.uniformMatrix4fv(U.uModel, false, model);
    gl.uniformMatrix4fv(U.uViewProj, false, viewProj);
    gl.uniform2f(U.uTile, shapeName === "sphere" ? 2 : shapeName === "torus" ? 3 : 1, 1);
    gl.uniform1i(U.uMode, pane.ok ? MODE[pane.key] : -1);
    gl.uniform1i(U.uExact, exact ? 1 : 0);
    gl.uniform3fv(U.uLight, lightDirection(state.elevation, state.azimuth));
    gl.uniform3fv(U.uEye, eye);
    gl.uniform1f(U.uRelief, relief);
    gl.uniform2f(U.uAspect, 1, aspect);
    const m = meshes[shapeName];
    gl.bindVertexArray(m.vao);
    gl.drawElements(gl.TRIANGLES, m.count, gl.UNSIGNED_INT, 0);
  }

  function draw() {
    layout();
    gl.enable(gl.SCISSOR_TEST);
    gl.enable(gl.DEPTH_TEST);
    panes().forEach(drawPane);
    readout.textContent = `L: elevation ${state.elevation.toFixed(1)}°, azimuth ${(((state.azimuth % 360) + 360) % 360).toFixed(1)}°`;
  }

  function frame(now) {
    if (!state.alive) return;
    if (state.animate) { state.spin = (state.spin + 0.5) % 360; state.dirty = true; }
    if (state.dirty && job) {
      draw();
      state.dirty = false;
      ++state.frames;
    }
    if (now - state.fpsSince >= 1000) {
      state.fps = (state.frames * 1000) / (now - state.fpsSince);
      fps.textContent = state.animate ? `${state.fps.toFixed(0)} fps` : "";
      state.frames = 0;
      state.fpsSince = now;
    }
    requestAnimationFrame(frame);
  }

  // The server's ground truth at the current light (compare mode), fetched once the light rests;
  // a newer light aborts the fetch in flight (the server makes at most two renders at once).
  let truthTimer = 0, truthFor = "", truthFetch = null;
  function wantTruth() {
    if (!state.compare) return;
    clearTimeout(truthTimer);
    truthTimer = setTimeout(loadTruth, 250);
  }
  async function loadTruth() {
    const key = `${state.elevation},${state.azimuth}`;
    if (key === truthFor) return;
    truthFor = key;
    have.delete("truth");
    status.textContent = "rendering the ground truth on the server…";
    if (truthFetch) truthFetch.abort();
    const ctl = truthFetch = new AbortController();
    try {
      const { bytes } = await api.getBytes(`/v1/jobs/${id}/render.png?method=ground_truth&elevation=${state.elevation}&azimuth=${state.azimuth}`, ctl.signal);
      if (truthFor !== key) return;
      const img = await decodePng(bytes);
      textures.truth = texture(units.truth, { ...img, channels: 1, data: firstChannel(img) });
      have.add("truth");
      status.textContent = `ground truth at elevation ${state.elevation}°, azimuth ${state.azimuth}°`;
    } catch (e) {
      if (ctl.signal.aborted) return;
      if (e.status === 503) {  // the server is busy rendering: try again shortly
        truthFor = "";
        truthTimer = setTimeout(loadTruth, 1000);
      } else if (!failed(e)) {
        status.textContent = `ground truth: ${e.message}`;
      }
    }
    state.dirty = true;
  }

  function firstChannel(img) {
    if (img.channels === 1) return img.data;
    const out = new Float32Array(img.width * img.height);
    for (let i = 0; i < out.length; ++i) out[i] = img.data[i * img.channels];
    return out;
  }

  function setLight(e, a) {
    state.elevation = Math.min(90, Math.max(0, e));
    state.azimuth = a;
    elevation.value = Math.round(state.elevation * 10) / 10;
    azimuth.value = Math.round(state.azimuth * 10) / 10;
    state.dirty = true;
    wantTruth();
  }

  let drag = null;
  canvas.addEventListener("pointerdown", (e) => { drag = { x: e.clientX, y: e.clientY, e: state.elevation, a: state.azimuth }; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    setLight(drag.e - (e.clientY - drag.y) * 0.3, drag.a - (e.clientX - drag.x) * 0.5);
  });
  canvas.addEventListener("pointerup", () => { drag = null; });
  elevation.addEventListener("input", () => setLight(Number(elevation.value), state.azimuth));
  azimuth.addEventListener("input", () => setLight(state.elevation, Number(azimuth.value)));
  shape.addEventListener("change", () => { state.shape = shape.value; state.dirty = true; });
  tilt.addEventListener("input", () => { state.tilt = Number(tilt.value); state.dirty = true; });
  compare.addEventListener("change", () => { state.compare = compare.checked; state.dirty = true; truthFor = ""; wantTruth(); });
  animate.addEventListener("change", () => { state.animate = animate.checked; });

  async function load() {
    job = null;
    const record = await api.getJson(`/v1/jobs/${id}`);
    if (record.state !== "succeeded") throw new Error(`job ${id} is ${record.state}: the viewer shows a succeeded job's maps`);
    const flipY = ((record.spec || {}).format || {}).normal_y === "-Y";
    const baked = new Set((record.outputs || []).map((o) => o.map));
    const wanted = ["normal", "shadowed_normal", "ao", "bent_normal", "rnm"].filter((m) => baked.has(m));
    const loads = wanted.map(async (name) => {
      const img = await decodePng((await api.getBytes(`/v1/jobs/${id}/outputs/${name}.png`)).bytes);
      const data = name === "ao" ? firstChannel(img) : new Float32Array(img.width * img.height * 3);
      if (name !== "ao")
        for (let i = 0; i < img.width * img.height; ++i)
          for (let c = 0; c < 3; ++c) {
            let v = img.data[i * img.channels + c];
            if (VECTOR_MAPS.has(name)) v = 2 * v - 1;  // the 16-bit file's 0.5 v + 0.5
            if (VECTOR_MAPS.has(name) && c === 1 && flipY) v = -v;  // back to +Y
            // -Y mirrors the basis: b1 and b2 trade places (as read_map_file undoes it).
            const at = name === "rnm" && flipY && c > 0 ? 3 - c : c;
            data[i * 3 + at] = v;
          }
      textures[name] = texture(units[name], { width: img.width, height: img.height, channels: name === "ao" ? 1 : 3, data });
      size = { width: img.width, height: img.height };
      have.add(name);
    });
    loads.push((async () => {
      const { bytes, headers } = await api.getBytes(`/v1/jobs/${id}/height.png`);
      const img = await decodePng(bytes);
      const [lo, hi] = (headers.get("X-Hbake-Height-Range") || "0 1").split(" ").map(Number);
      textures.height = texture(units.height, { ...img, channels: 1, data: firstChannel(img) });
      relief = (hi - lo) * (record.spec.depth || 0.05);
      have.add("height");
    })());
    await Promise.all(loads);
    const missing = METHODS.filter((m) => !m.maps.every((k) => have.has(k))).map((m) => m.label);
    status.textContent = `${size.width}×${size.height}` + (missing.length
      ? ` — not baked for: ${missing.join(", ")} (submit with the "Maps for the viewer" preset: ${["normal", "shadowed_normal", "ao", "bent_normal", "rnm"].join(", ")}, bent_normal.weighting uniform)`
      : "");
    if (baked.has("bent_normal") && ((record.spec.bent_normal || {}).weighting !== "uniform"))
      status.textContent += " — bent normals were baked with cosine weighting; METHOD 5's bent-normal method uses uniform";
    job = record;
    state.dirty = true;
  }

  // For tests and scripts: set the light, switch modes, read a pane back (image rows, top first,
  // gray values 0-255).
  Object.assign(viewer, {
    setLight(e, a) { setLight(e, a); },
    setShape(s) { state.shape = shape.value = s; state.dirty = true; },
    setCompare(on) { state.compare = compare.checked = on; truthFor = ""; state.dirty = true; wantTruth(); },
    truthReady() { return have.has("truth") && truthFor === `${state.elevation},${state.azimuth}`; },
    readPane(key) {
      const list = panes();
      const index = list.findIndex((p) => p.key === key);
      if (index < 0) throw new Error(`no pane ${key}`);
      draw();
      const [w, h] = paneSize();
      const px = new Uint8Array(w * h * 4);
      gl.readPixels(index * w, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
      const gray = new Array(w * h);
      for (let y = 0; y < h; ++y)
        for (let x = 0; x < w; ++x) gray[(h - 1 - y) * w + x] = px[(y * w + x) * 4];
      return { width: w, height: h, ok: list[index].ok, pixels: gray };
    },
    fps() { return state.fps; },
    setAnimate(on) { state.animate = animate.checked = on; },
  });

  meshes.sphere = mesh(sphere());
  meshes.torus = mesh(torus());
  viewer.ready = load().then(() => {
    meshes.plane = mesh(plane(size.width / size.height));
    requestAnimationFrame(frame);
  }).catch((e) => {
    if (!failed(e)) { status.className = "error"; status.textContent = e.message; }
    throw e;
  });
  viewer.ready.catch(() => {});
  return () => {
    state.alive = false;
    clearTimeout(truthTimer);
    if (truthFetch) truthFetch.abort();
    delete window.hbakeViewer;
  };
}
