// The replay page's script (rrl/view/page.py writes it into the page with the run's data).
// three.js draws; this script builds the scene from the data and moves it in time.
// Units: metres and radians in the scene, mm and N in the data's rows (as the log).
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

const data = JSON.parse(document.getElementById("rrl-data").textContent);
const rows = data.rows;
const frames = data.frames;
const nRows = rows.t.length;
const duration = Math.max(data.robot_time_s, nRows ? rows.t[nRows - 1] : 0);

// ---------------------------------------------------------------- time lookups

// Index of the last element of the sorted array a that is <= x (0 when x is before all).
function lastAtOrBefore(a, x) {
  let lo = 0;
  let hi = a.length - 1;
  if (hi < 0 || x <= a[0]) return 0;
  if (x >= a[hi]) return hi;
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if (a[mid] <= x) lo = mid; else hi = mid;
  }
  return lo;
}

// Joint angles (rad) at time t: linear between the two frames around t, held before the
// first frame and after the last (the decimation rule of docs/view.md).
function jointAnglesAt(t) {
  const ft = frames.t;
  const i = lastAtOrBefore(ft, t);
  if (i + 1 >= ft.length || t <= ft[0]) return frames.q[i].slice();
  const w = (t - ft[i]) / (ft[i + 1] - ft[i]);
  return frames.q[i].map((a, k) => a + w * (frames.q[i + 1][k] - a));
}

// The log row shown at time t: the last row at or before t.
function rowAt(t) {
  return lastAtOrBefore(rows.t, t);
}

// ---------------------------------------------------------------- colour scale

const scale = data.scale;

function forceColour(force, contact) {
  if (!contact) return scale.no_contact.slice();
  const stops = scale.stops;
  const u = Math.min(Math.max(force / scale.force_top_n, 0), 1) * (stops.length - 1);
  const i = Math.min(Math.floor(u), stops.length - 2);
  const w = u - i;
  return [0, 1, 2].map((k) => stops[i][k] + w * (stops[i + 1][k] - stops[i][k]));
}

// ---------------------------------------------------------------- the scene

const container = document.getElementById("view3d");
let renderer = null;
try {
  renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
} catch (error) {
  document.getElementById("nogl").style.display = "flex";
}
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xdfe3e8);
const camera = new THREE.PerspectiveCamera(40, 1, 0.01, 50);
camera.up.set(0, 0, 1); // the robot's base frame: z up
camera.position.set(1.5, -1.3, 1.0);
let controls = null;
if (renderer) {
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.domElement.id = "scene";
  container.appendChild(renderer.domElement);
  controls = new OrbitControls(camera, renderer.domElement);
  controls.target.set(0.42, 0.0, 0.32); // between the arm and the default workpiece
  controls.addEventListener("change", () => render());
  controls.update();
}

scene.add(new THREE.HemisphereLight(0xffffff, 0x666666, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 1.8);
sun.position.set(2, -1.5, 3);
scene.add(sun);
const grid = new THREE.GridHelper(2, 20, 0x888888, 0xbbbbbb); // 0.1 m squares
grid.rotation.x = Math.PI / 2;
scene.add(grid);
scene.add(new THREE.AxesHelper(0.15));

function matrixOf(rowsOf4) {
  const m = new THREE.Matrix4();
  m.set(...rowsOf4.flat());
  return m;
}

function placed(object, rowsOf4) {
  object.matrixAutoUpdate = false;
  object.matrix.copy(matrixOf(rowsOf4));
  return object;
}

// The arm: per joint a fixed placement in its parent joint's frame, then the joint's
// rotation; visuals hang on the joint frame they move with (Pinocchio's convention).
const jointFrames = [scene];
const jointMotions = [];
for (const joint of data.robot.joints) {
  const placement = placed(new THREE.Group(), joint.placement);
  jointFrames[joint.parent].add(placement);
  const motion = new THREE.Group();
  placement.add(motion);
  jointFrames.push(motion);
  jointMotions.push({ group: motion, axis: new THREE.Vector3(...joint.axis) });
}
for (const v of data.robot.visuals) {
  let geometry;
  if (v.shape === "cylinder") {
    geometry = new THREE.CylinderGeometry(v.radius, v.radius, v.length, 32);
    geometry.rotateX(Math.PI / 2); // three's cylinder runs along y, the URDF's along z
  } else {
    geometry = new THREE.BoxGeometry(...v.size);
  }
  const material = new THREE.MeshStandardMaterial({
    color: new THREE.Color(v.rgba[0], v.rgba[1], v.rgba[2]), roughness: 0.6, metalness: 0.1,
  });
  const mesh = placed(new THREE.Mesh(geometry, material), v.placement);
  mesh.name = v.name;
  jointFrames[v.joint].add(mesh);
}
const flange = placed(new THREE.Object3D(), data.robot.flange.placement);
jointFrames[data.robot.flange.joint].add(flange);

// The workpiece: its surface mesh, in the base frame.
{
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute("position", new THREE.Float32BufferAttribute(data.workpiece.vertices.flat(), 3));
  geometry.setIndex(data.workpiece.faces.flat());
  geometry.computeVertexNormals();
  // Half transparent: the TCP sits inside the surface by the contact's compression (70 mm at
  // 70 N on 1 N/mm), and its path must show there.
  const material = new THREE.MeshStandardMaterial({
    color: 0x8c9aa8, roughness: 0.8, side: THREE.DoubleSide, transparent: true, opacity: 0.55, depthWrite: false,
  });
  const workpiece = new THREE.Mesh(geometry, material);
  workpiece.name = "workpiece";
  scene.add(workpiece);
}

// The TCP's path, one vertex per log row, coloured by the contact force.
const pathColours = [];
if (nRows > 1) {
  const positions = [];
  const colours = [];
  for (let i = 0; i < nRows; i++) {
    positions.push(rows.tcp_mm[0][i] / 1000, rows.tcp_mm[1][i] / 1000, rows.tcp_mm[2][i] / 1000);
    const c = forceColour(rows.f_contact[i], rows.contact[i]);
    pathColours.push(c);
    colours.push(...c);
  }
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute("position", new THREE.Float32BufferAttribute(positions, 3));
  geometry.setAttribute("color", new THREE.Float32BufferAttribute(colours, 3));
  const path = new THREE.Line(geometry, new THREE.LineBasicMaterial({ vertexColors: true }));
  path.name = "tcp-path";
  scene.add(path);
  // WebGL draws lines one pixel wide: dots of 4 pixels make the colour readable.
  const dots = new THREE.Points(geometry, new THREE.PointsMaterial({ vertexColors: true, size: 4, sizeAttenuation: false }));
  dots.name = "tcp-path-dots";
  scene.add(dots);
}
const tcpMarker = new THREE.Mesh(new THREE.SphereGeometry(0.006, 16, 12), new THREE.MeshBasicMaterial({ color: 0xd62728 }));
scene.add(tcpMarker);
const arrow = new THREE.ArrowHelper(new THREE.Vector3(0, 0, -1), new THREE.Vector3(), 0.1, 0xd62728, 0.03, 0.015);
scene.add(arrow);

// ---------------------------------------------------------------- the legend and the plot

{
  const bar = document.getElementById("legendbar");
  const g = bar.getContext("2d");
  for (let x = 0; x < bar.width; x++) {
    const c = forceColour((x / (bar.width - 1)) * scale.force_top_n, 1);
    g.fillStyle = `rgb(${c.map((v) => Math.round(255 * v)).join(",")})`;
    g.fillRect(x, 0, 1, bar.height);
  }
  document.getElementById("legendhi").textContent = `${scale.force_top_n} N`;
  document.getElementById("arrowscale").textContent = `${Math.round(scale.arrow_m_per_n * 1000)} mm per N`;
  document.getElementById("title").textContent = data.program;
  document.getElementById("subtitle").textContent = `cell ${data.cell} · robot time ${data.robot_time_s.toFixed(3)} s`;
  document.getElementById("faults").textContent = data.faults.join("; ");
}
const cursor = document.getElementById("cursor");
const plot = data.plot;
if (plot) {
  cursor.style.top = `${100 * plot.top}%`;
  cursor.style.height = `${100 * (plot.bottom - plot.top)}%`;
} else {
  document.getElementById("plotbox").style.display = "none";
}

// Where the plot's cursor stands for time t, as a fraction of the image's width.
function cursorFraction(t) {
  if (!plot) return null;
  return plot.x0 + ((t - plot.t0) / (plot.t1 - plot.t0)) * (plot.x1 - plot.x0);
}

// ---------------------------------------------------------------- moving in time

const slider = document.getElementById("slider");
const clock = document.getElementById("clock");
const readout = document.getElementById("readout");
const playButton = document.getElementById("play");
const speed = document.getElementById("speed");
slider.max = String(duration);
let time = 0;
let playing = false;
let lastWall = null;
let q = jointAnglesAt(0);

function render() {
  if (!renderer) return;
  const w = container.clientWidth;
  const h = container.clientHeight;
  if (renderer.domElement.width !== Math.floor(w * renderer.getPixelRatio()) || camera.aspect !== w / h) {
    renderer.setSize(w, h, false);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
  }
  renderer.render(scene, camera);
}

function fmt(v, d) {
  return (v >= 0 ? " " : "") + v.toFixed(d);
}

function show(t) {
  time = Math.min(Math.max(t, 0), duration);
  q = jointAnglesAt(time);
  jointMotions.forEach((m, k) => m.group.quaternion.setFromAxisAngle(m.axis, q[k]));
  slider.value = String(time);
  clock.textContent = `${time.toFixed(2)} / ${duration.toFixed(2)} s`;
  if (nRows) {
    const i = rowAt(time);
    const p = rows.tcp_mm.map((c) => c[i] / 1000);
    tcpMarker.position.set(...p);
    const f = new THREE.Vector3(rows.force_base_n[0][i], rows.force_base_n[1][i], rows.force_base_n[2][i]);
    const magnitude = f.length();
    arrow.visible = magnitude >= scale.arrow_min_n;
    if (arrow.visible) {
      arrow.position.set(...p);
      arrow.setDirection(f.clone().normalize());
      const length = magnitude * scale.arrow_m_per_n;
      arrow.setLength(length, Math.min(0.03, 0.3 * length), Math.min(0.015, 0.15 * length));
    }
    const lines = [
      `t ${rows.t[i].toFixed(2)} s   line ${rows.line[i]}   ${rows.contact[i] ? "contact" : "no contact"}`,
      `TCP ${rows.tcp_mm.map((c) => fmt(c[i], 1)).join(" ")} mm`,
      `contact force ${rows.f_contact[i].toFixed(1)} N`,
      Object.entries(rows.channels).map(([name, v]) => `${name} ${fmt(v[i], name[0] === "f" ? 2 : 4)}`).join("  "),
      `joints ${q.map((v) => fmt((v * 180) / Math.PI, 1)).join(" ")} deg`,
    ];
    readout.textContent = lines.join("\n");
  }
  if (plot) cursor.style.left = `${100 * cursorFraction(time)}%`;
  render();
}

// The address names the moment shown when it is paused: FILE#t=SECONDS can be shared.
// While playing the address is left alone (no update 60 times a second).
function rememberTime() {
  history.replaceState(null, "", `#t=${time.toFixed(2)}`);
}

function timeFromHash() {
  const m = /^#t=([0-9]+(?:\.[0-9]*)?)$/.exec(location.hash);
  return m ? Number(m[1]) : null;
}

function tick(wall) {
  if (!playing) return;
  if (lastWall !== null) show(time + ((wall - lastWall) / 1000) * Number(speed.value));
  lastWall = wall;
  if (time >= duration) {
    pause();
    return;
  }
  requestAnimationFrame(tick);
}

function play() {
  if (playing) return;
  if (time >= duration) show(0);
  playing = true;
  lastWall = null;
  playButton.textContent = "Pause";
  requestAnimationFrame(tick);
}

function pause() {
  playing = false;
  playButton.textContent = "Play";
  rememberTime();
}

playButton.addEventListener("click", () => (playing ? pause() : play()));
slider.addEventListener("input", () => {
  show(Number(slider.value));
  if (!playing) rememberTime();
});
window.addEventListener("hashchange", () => {
  const t = timeFromHash();
  if (t !== null && Math.abs(t - time) > 1e-9) show(t);
});
window.addEventListener("resize", () => render());
document.getElementById("plot").addEventListener("click", (event) => {
  if (!plot) return;
  const box = event.currentTarget.getBoundingClientRect();
  const u = (event.clientX - box.left) / box.width;
  show(plot.t0 + ((u - plot.x0) / (plot.x1 - plot.x0)) * (plot.t1 - plot.t0));
  if (!playing) rememberTime();
});

show(timeFromHash() ?? 0);

// What the page shows, for tests and scripts (docs/view.md).
window.rrlReplay = {
  ready: true,
  webgl: renderer !== null,
  duration,
  time: () => time,
  setTime: (t) => show(t),
  play,
  pause,
  playing: () => playing,
  jointAngles: () => q.slice(),
  jointAnglesAt,
  flangePosition: () => {
    scene.updateMatrixWorld(true);
    return flange.getWorldPosition(new THREE.Vector3()).toArray();
  },
  tcpPosition: () => tcpMarker.position.toArray(),
  row: () => rowAt(time),
  pathColour: (i) => pathColours[i].slice(),
  cursorFraction: () => cursorFraction(time),
};
