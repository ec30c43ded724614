// The equal-area hemisphere disks that show and set the light and the view: each canvas draws its
// direction over the captures' directions, and a drag on it picks a new one.

import { $, setText } from './dom.js';
import { project, unproject } from './hemisphere.js';

// The disk's radius on its canvas, as a fraction of half the canvas: keeps the 90° circle inside
// the canvas (the browser tests aim the pointer with the same factor).
const RIM = 0.98;

// Redrawn only when its direction moved: while the light is dragged the view disk stays as it is
// (2-D canvas work shares the cores with software WebGPU).
function drawDisk(canvas, dir, marks) {
  const key = `${dir.theta} ${dir.phi} ${marks.length}`;
  if (canvas.dataset.drawn === key) return;
  canvas.dataset.drawn = key;
  const g = canvas.getContext('2d'), s = canvas.width / 2;
  g.fillStyle = '#111';
  g.fillRect(0, 0, canvas.width, canvas.height);
  g.strokeStyle = '#555';
  for (const t of [30, 60, 90]) {
    g.beginPath();
    g.arc(s, s, s * project(t, 0)[0] * RIM, 0, 2 * Math.PI);
    g.stroke();
  }
  g.fillStyle = '#777';
  for (const m of marks) {
    const [x, y] = project(m.theta, m.phi);
    g.fillRect(s + x * s * RIM - 1, s - y * s * RIM - 1, 3, 3);
  }
  const [x, y] = project(dir.theta, dir.phi);
  g.fillStyle = '#fc4';
  g.beginPath();
  g.arc(s + x * s * RIM, s - y * s * RIM, 6, 0, 2 * Math.PI);
  g.fill();
}

// Both disks and their readouts; `captures` as /api/info lists them.
export function drawDisks(light, view, captures) {
  drawDisk($('light-disk'), light, captures.map((c) => c.light));
  drawDisk($('view-disk'), view, captures.map((c) => c.view));
  setText('light-readout', `θi ${light.theta.toFixed(1)}°  φi ${light.phi.toFixed(1)}°`);
  setText('view-readout', `θr ${view.theta.toFixed(1)}°  φr ${view.phi.toFixed(1)}°`);
}

// Calls `onDirection` with the direction under the pointer when it goes down on `canvas`, and
// again as it moves with a button held.
export function followPointer(canvas, onDirection) {
  const pick = (e) => {
    const r = canvas.getBoundingClientRect();
    const x = ((e.clientX - r.left) / r.width) * 2 - 1, y = 1 - ((e.clientY - r.top) / r.height) * 2;
    onDirection(unproject(x / RIM, y / RIM));
  };
  canvas.addEventListener('pointerdown', (e) => { canvas.setPointerCapture(e.pointerId); pick(e); });
  canvas.addEventListener('pointermove', (e) => { if (e.buttons) pick(e); });
}
