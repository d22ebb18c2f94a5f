// The stretchcap viewer: the reconstructed sensor mesh coloured by each cell's measured area
// stretch, predicted (and labeled mocap) markers, the flat layout's cells, frame rate,
// latency and, in a replay, the timeline. Frames arrive on /ws (format: actors/src/viewer/frame.rs).
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

const $ = (id) => document.getElementById(id);
const scene = await (await fetch("/api/scene")).json();
$("title").textContent = `stretchcap ${scene.mode}: ${scene.name}`;

// Area ratio → colour: blue (0.6) – white (1) – red (1.6).
function stretchColour(a, out, o) {
  const t = Math.max(-1, Math.min(1, (a - 1) / 0.6));
  const [r, g, b] = t < 0 ? [1 + t * 0.83, 1 + t * 0.64, 1] : [1, 1 - t * 0.81, 1 - t * 0.81];
  out[o] = r; out[o + 1] = g; out[o + 2] = b;
}

// Each vertex takes the cell of a triangle it belongs to (−1: between cells).
const nv = scene.rest.length / 3;
const vertexCell = new Int32Array(nv).fill(-1);
scene.triangle_cell.forEach((c, t) => {
  if (c < 0) return;
  for (let k = 0; k < 3; k++) vertexCell[scene.triangles[3 * t + k]] = c;
});

const canvas = $("view3d");
const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(1);
const world = new THREE.Scene();
world.background = new THREE.Color(0x15181d);
const camera = new THREE.PerspectiveCamera(40, 1, 1, 5000);
const controls = new OrbitControls(camera, canvas);
world.add(new THREE.HemisphereLight(0xffffff, 0x404050, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.4);
sun.position.set(300, 500, 400);
world.add(sun);

const geometry = new THREE.BufferGeometry();
const positions = new Float32Array(scene.rest);
const colours = new Float32Array(nv * 3).fill(0.85);
geometry.setAttribute("position", new THREE.BufferAttribute(positions, 3));
geometry.setAttribute("color", new THREE.BufferAttribute(colours, 3));
geometry.setIndex(scene.triangles);
geometry.computeVertexNormals();
const mesh = new THREE.Mesh(geometry, new THREE.MeshStandardMaterial({
  vertexColors: true, side: THREE.DoubleSide, roughness: 0.8, metalness: 0.0,
}));
world.add(mesh);
world.add(new THREE.LineSegments(new THREE.WireframeGeometry(geometry),
  new THREE.LineBasicMaterial({ color: 0x000000, transparent: true, opacity: 0.08 })));

function markerCloud(colour) {
  const g = new THREE.BufferGeometry();
  g.setAttribute("position", new THREE.BufferAttribute(new Float32Array(0), 3));
  const p = new THREE.Points(g, new THREE.PointsMaterial({ color: colour, size: 7, sizeAttenuation: false }));
  world.add(p);
  return p;
}
const predicted = markerCloud(0xffd34d);
const mocap = markerCloud(0x3ddc84);
function setCloud(cloud, flat) {
  cloud.geometry.setAttribute("position", new THREE.BufferAttribute(flat, 3));
  cloud.geometry.computeBoundingSphere();
}

// Frame the rest mesh.
geometry.computeBoundingSphere();
const { center, radius } = geometry.boundingSphere;
camera.position.set(center.x + radius * 2.2, center.y - radius * 2.6, center.z + radius * 1.6);
camera.up.set(0, 0, 1);
controls.target.copy(center);
controls.update();

function resize() {
  const w = canvas.clientWidth, h = canvas.clientHeight;
  renderer.setSize(w, h, false);
  camera.aspect = w / Math.max(1, h);
  camera.updateProjectionMatrix();
}
window.addEventListener("resize", resize);
resize();

// The flat layout: cell triangles coloured by their cell's stretch.
const ctx2d = $("layout2d").getContext("2d");
let fx0 = Infinity, fx1 = -Infinity, fy0 = Infinity, fy1 = -Infinity;
for (let i = 0; i < nv; i++) {
  fx0 = Math.min(fx0, scene.flat[2 * i]); fx1 = Math.max(fx1, scene.flat[2 * i]);
  fy0 = Math.min(fy0, scene.flat[2 * i + 1]); fy1 = Math.max(fy1, scene.flat[2 * i + 1]);
}
function drawLayout(area) {
  const W = ctx2d.canvas.width, H = ctx2d.canvas.height, pad = 12;
  const s = Math.min((W - 2 * pad) / (fx1 - fx0), (H - 2 * pad) / (fy1 - fy0));
  const X = (i) => pad + (scene.flat[2 * i] - fx0) * s, Y = (i) => H - pad - (scene.flat[2 * i + 1] - fy0) * s;
  ctx2d.fillStyle = "#111"; ctx2d.fillRect(0, 0, W, H);
  const c = [0, 0, 0];
  scene.triangle_cell.forEach((cell, t) => {
    const [a, b, d] = [scene.triangles[3 * t], scene.triangles[3 * t + 1], scene.triangles[3 * t + 2]];
    if (cell < 0) { ctx2d.fillStyle = "#2a2e36"; } else {
      stretchColour(area && area.length > cell ? area[cell] : 1, c, 0);
      ctx2d.fillStyle = `rgb(${255 * c[0] | 0},${255 * c[1] | 0},${255 * c[2] | 0})`;
    }
    ctx2d.beginPath(); ctx2d.moveTo(X(a), Y(a)); ctx2d.lineTo(X(b), Y(b)); ctx2d.lineTo(X(d), Y(d)); ctx2d.fill();
  });
}
drawLayout(null);

// Frames.
function decode(buf) {
  const view = new DataView(buf);
  const len = view.getUint32(0, true);
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, len)));
  const start = 4 + len + ((4 - ((4 + len) % 4)) % 4);
  const floats = new Float32Array(buf.slice(start));
  const nvx = 3 * header.n_vertices, nc = header.n_cells;
  return { header, vertices: floats.subarray(0, nvx), area: floats.subarray(nvx, nvx + nc),
           markers: floats.subarray(nvx + nc) };
}

let frames = 0, rendered = 0, lastHostNs = 0, fps = 0, mocapShown = 0;
function show(f) {
  const h = f.header;
  if (f.vertices.length === positions.length) {
    positions.set(f.vertices);
    geometry.attributes.position.needsUpdate = true;
    geometry.computeVertexNormals();
  }
  for (let i = 0; i < nv; i++) {
    const c = vertexCell[i];
    if (c >= 0 && c < f.area.length) stretchColour(f.area[c], colours, 3 * i);
  }
  geometry.attributes.color.needsUpdate = true;
  setCloud(predicted, new Float32Array(f.markers));
  setCloud(mocap, new Float32Array(h.mocap.flat()));
  mocapShown = h.mocap.length;
  drawLayout(f.area);
  // The take's round rate, from the rounds' host times (a page that lags does not lower it).
  const dt = (h.host_time_ns - lastHostNs) * 1e-9;
  if (lastHostNs > 0 && dt > 0) fps = fps > 0 ? 0.8 * fps + 0.2 / dt : 1 / dt;
  lastHostNs = h.host_time_ns;
  $("fps").textContent = `${fps.toFixed(1)} Hz`;
  $("latency").textContent =
    `${h.latency_ms.toFixed(1)} ms (model ${h.predict_ms.toFixed(1)}, mesh ${h.deform_ms.toFixed(1)})`;
  $("round").textContent = `${h.round_seq}` + (h.dropped ? ` (${h.dropped} frames skipped)` : "") +
    (h.mocap_round != null ? `, mocap labeled to round ${h.mocap_round}` : "");
  if (scene.timeline) {
    const t = scene.timeline, u = (h.host_time_ns - t.start_ns) / Math.max(1, t.end_ns - t.start_ns);
    $("timeline").style.display = "block";
    $("timeline").firstElementChild.style.width = `${Math.max(0, Math.min(1, u)) * 100}%`;
  }
}

const ws = new WebSocket(`ws://${location.host}/ws`);
ws.binaryType = "arraybuffer";
ws.onopen = () => { $("status").textContent = "connected, waiting for frames"; };
ws.onclose = () => { $("status").textContent = `disconnected after ${frames} frames`; };
ws.onmessage = (e) => {
  frames++;
  show(decode(e.data));
  $("status").textContent = `receiving (${frames} frames)`;
};

// "Hold still, re-zero": the next seconds of rounds become each cell's rest reading. The
// server answers when they are in; the session records it.
let rezeroing = false;
window.addEventListener("keydown", async (e) => {
  if (e.key !== "z" || rezeroing) return;
  rezeroing = true;
  $("rezero").textContent = "hold still…";
  try {
    const r = await fetch("/api/rezero", { method: "POST" });
    const body = await r.json();
    $("rezero").textContent = r.ok
      ? `re-zeroed at round ${body.round_seq} from ${body.rounds} rounds (gains ${body.gain_min.toFixed(3)}–${body.gain_max.toFixed(3)})`
      : `not re-zeroed: ${body.error}`;
  } catch (err) {
    $("rezero").textContent = `not re-zeroed: ${err}`;
  }
  rezeroing = false;
});

// Non-background pixels of the 3D view: what the page tells /api/report.
function drawnPixels() {
  const gl = renderer.getContext();
  const w = gl.drawingBufferWidth, h = gl.drawingBufferHeight, px = new Uint8Array(w * h * 4);
  gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
  let n = 0;
  for (let i = 0; i < px.length; i += 4) {
    if (Math.abs(px[i] - 0x15) + Math.abs(px[i + 1] - 0x18) + Math.abs(px[i + 2] - 0x1d) > 24) n++;
  }
  return { n, w, h };
}
setInterval(() => {
  const d = drawnPixels();
  fetch("/api/report", { method: "POST", headers: { "content-type": "application/json" },
    body: JSON.stringify({ frames, rendered, drawn_pixels: d.n, width: d.w, height: d.h, fps,
                          mocap_markers: mocapShown }) });
}, 1000);

renderer.setAnimationLoop(() => {
  controls.update();
  renderer.render(world, camera);
  rendered++;
});
