// The equal-area hemisphere disks that show and set the light and the view: each canvas draws its
// direction over the captures' directions, with θ rings and φ marked, the shown capture's own
// direction ringed; a drag on it picks a new direction.

import { $, crispCanvas, pixelRatio, setText } from './dom.js';
import { FONT, recordAxes } from './axes.js';
import { project, unproject } from './hemisphere.js';

// The disks' size, CSS pixels.
const SIZE = 220;
// The 90° circle's radius as a fraction of half the canvas: the rest is the φ labels' margin
// (the browser tests aim the pointer with the same factor, window.tson.diskRim).
export const RIM = 0.72;
const RINGS = [30, 60, 90];
const AZIMUTHS = [0, 90, 180, 270];

// The CSS-pixel point of a direction on a disk canvas.
function at(dir) {
  const s = SIZE / 2, [x, y] = project(dir.theta, dir.phi);
  return [s + x * s * RIM, s - y * s * RIM];
}

// Redrawn only when what it shows changed: while the light is dragged the view disk stays as it
// is (2-D canvas work shares the cores with software WebGPU).
function drawDisk(canvas, dir, marks, ringed, label) {
  const key = `${dir.theta} ${dir.phi} ${marks.length} ${ringed ? `${ringed.theta} ${ringed.phi}` : '-'} ${pixelRatio()}`;
  if (canvas.dataset.drawn === key) return;
  canvas.dataset.drawn = key;
  const g = crispCanvas(canvas, SIZE, SIZE), s = SIZE / 2;
  g.fillStyle = '#111';
  g.fillRect(0, 0, SIZE, SIZE);
  g.fillStyle = '#1d1d24';
  g.beginPath();
  g.arc(s, s, s * RIM, 0, 2 * Math.PI);
  g.fill();
  // φ = 0°–180° and 90°–270°, then the θ rings, labelled along φ = 45°.
  g.strokeStyle = '#333';
  g.beginPath();
  g.moveTo(s - s * RIM, s);
  g.lineTo(s + s * RIM, s);
  g.moveTo(s, s - s * RIM);
  g.lineTo(s, s + s * RIM);
  g.stroke();
  g.font = FONT;
  g.textAlign = 'left';
  g.textBaseline = 'bottom';
  for (const t of RINGS) {
    g.strokeStyle = t === 90 ? '#777' : '#444';
    g.beginPath();
    g.arc(s, s, s * project(t, 0)[0] * RIM, 0, 2 * Math.PI);
    g.stroke();
    const [x, y] = at({ theta: t, phi: 45 });
    g.fillStyle = '#999';
    g.fillText(`${t}°`, x + 2, y - 1);
  }
  // φ outside the rim.
  g.fillStyle = '#bbb';
  for (const p of AZIMUTHS) {
    const [x, y] = project(90, p), r = s * RIM + 4;
    g.textAlign = x > 0.5 ? 'left' : x < -0.5 ? 'right' : 'center';
    g.textBaseline = y > 0.5 ? 'bottom' : y < -0.5 ? 'top' : 'middle';
    g.fillText(p === 0 ? 'φ 0°' : `${p}°`, s + x * r, s - y * r);
  }
  g.fillStyle = '#777';
  for (const m of marks) {
    const [x, y] = at(m);
    g.fillRect(x - 1.5, y - 1.5, 3, 3);
  }
  if (ringed) {
    const [x, y] = at(ringed);
    g.strokeStyle = '#4ce';
    g.lineWidth = 2;
    g.beginPath();
    g.arc(x, y, 8, 0, 2 * Math.PI);
    g.stroke();
    g.lineWidth = 1;
  }
  const [x, y] = at(dir);
  g.fillStyle = '#fc4';
  g.strokeStyle = '#000';
  g.beginPath();
  g.arc(x, y, 5, 0, 2 * Math.PI);
  g.fill();
  g.stroke();
  recordAxes(canvas, `${label} on the equal-area hemisphere: θ rings at ${RINGS.join(', ')}°, φ marked at ${AZIMUTHS.join(', ')}°`,
    { rings: RINGS.map((t) => `${t}°`), azimuths: AZIMUTHS.map((p) => (p === 0 ? 'φ 0°' : `${p}°`)), ringed: Boolean(ringed) });
}

const angles = (d) => `θ ${d.theta.toFixed(1)}°  φ ${d.phi.toFixed(1)}°`;

// Both disks and their readouts; `captures` as /api/info lists them, `shown` the capture whose own
// directions are ringed (null for none).
export function drawDisks(light, view, captures, shown) {
  drawDisk($('light-disk'), light, captures.map((c) => c.light), shown && shown.light, 'Light');
  drawDisk($('view-disk'), view, captures.map((c) => c.view), shown && shown.view, 'View');
  const own = (d) => (d ? `\ncapture: ${angles(d)}` : '');
  setText('light-readout', `light: ${angles(light)}${own(shown && shown.light)}`);
  setText('view-readout', `view:  ${angles(view)}${own(shown && shown.view)}`);
}

// Calls `onDirection` with the direction under the pointer when it goes down on `canvas`, and
// again as it moves with a button held; `onRelease` when the button is let go.
export function followPointer(canvas, onDirection, onRelease) {
  const pick = (e) => {
    const r = canvas.getBoundingClientRect();
    const x = ((e.clientX - r.left) / r.width) * 2 - 1, y = 1 - ((e.clientY - r.top) / r.height) * 2;
    onDirection(unproject(x / RIM, y / RIM));
  };
  canvas.addEventListener('pointerdown', (e) => { canvas.setPointerCapture(e.pointerId); pick(e); });
  canvas.addEventListener('pointermove', (e) => { if (e.buttons) pick(e); });
  canvas.addEventListener('pointerup', () => onRelease());
}
