// A picked texel's plots, for the measured light nearest the current one: its in-plane plot (data
// and model against signed θr, the source's side marked) and its hemisphere graph (the model at
// every display pixel of the equal-area disk, the data as dots in the same colours, with a colour
// bar), with a readout of its fitted values. Both have their axes, ticks, units and labels; what
// each drew is recorded on its canvas (data-axes).

import { $, crispCanvas, pixelRatio } from './dom.js';
import { drawAxes, drawColourBar, FONT, mapColour, niceTicks, recordAxes, valueText } from './axes.js';
import { angleBetween, project, unproject } from './hemisphere.js';

const IN_PLANE = { width: 380, height: 250, box: { left: 58, top: 30, width: 306, height: 172 } };
const HEMISPHERE = { width: 350, height: 250, radius: 100, centre: [136, 134], bar: { left: 284, top: 40, width: 12, height: 184 } };
const RADIANCE = 'radiance (value / exposure)';

// σ, k and the albedo as fitted (the luminance of the RGB albedo where the fit had colour), and
// the factor that scales the model's values to the data's.
function fittedValues(f) {
  const albedo = f.albedo !== undefined ? f.albedo : 0.2126 * f['albedo.R'] + 0.7152 * f['albedo.G'] + 0.0722 * f['albedo.B'];
  return { sigma: f.sigma, k: f.k, albedo, scale: albedo / Math.max(1e-6, 1 - f.k) };
}

// The data (red dots) and the model's curve (blue) against signed θr, positive toward the source;
// the source's side shaded and the mirror direction (θr = −θi) dashed.
function drawInPlane(c, light, thetas, curve, points) {
  const { width, height, box } = IN_PLANE;
  const g = crispCanvas(c, width, height);
  g.fillStyle = '#111';
  g.fillRect(0, 0, width, height);
  const top = Math.max(1e-9, ...curve, ...points.map((d) => d.v)) * 1.1;
  const yTicks = niceTicks(0, top, 4).filter((v) => v <= top);
  const x = { min: -90, max: 90, ticks: [-90, -60, -30, 0, 30, 60, 90], text: (v) => `${v}°`.replace('-', '−'), label: 'signed θr (°): + toward the source, − away' };
  const y = { min: 0, max: top, ticks: yTicks, label: RADIANCE };
  // The source's side, under the axes.
  const X = (s) => box.left + ((s + 90) / 180) * box.width;
  g.fillStyle = '#1f1a10';
  g.fillRect(X(0), box.top, box.width / 2, box.height);
  const axes = drawAxes(g, box, x, y);
  g.save();
  g.beginPath();
  g.rect(box.left, box.top, box.width, box.height);
  g.clip();
  g.setLineDash([4, 3]);
  g.strokeStyle = '#777';
  g.beginPath();
  g.moveTo(X(-light.theta), box.top);
  g.lineTo(X(-light.theta), box.top + box.height);
  g.stroke();
  g.setLineDash([]);
  g.strokeStyle = '#48f';
  g.lineWidth = 1.5;
  g.beginPath();
  thetas.forEach((s, i) => (i ? g.lineTo(axes.X(s), axes.Y(curve[i])) : g.moveTo(axes.X(s), axes.Y(curve[i]))));
  g.stroke();
  g.fillStyle = '#f55';
  for (const d of points) {
    g.beginPath();
    g.arc(axes.X(d.s), axes.Y(d.v), 3, 0, 2 * Math.PI);
    g.fill();
  }
  g.restore();
  // The title and legend on the first row above the plot, the marks of the source's side and of
  // the mirror direction on the second: none over the data.
  g.font = FONT;
  g.textBaseline = 'alphabetic';
  g.textAlign = 'left';
  g.fillStyle = '#ccc';
  const title = `in plane, θi ${light.theta}°, φi ${light.phi}°:`;
  g.fillText(title, 4, 12);
  const after = 4 + g.measureText(title).width + 8;
  g.fillStyle = '#f55';
  g.fillText('● data', after, 12);
  g.fillStyle = '#48f';
  g.fillText('— TSON', after + g.measureText('● data').width + 8, 12);
  g.fillStyle = '#999';
  g.textAlign = 'center';
  g.fillText('mirror', X(-light.theta), box.top - 4);
  g.fillStyle = '#c96';
  g.textAlign = 'right';
  g.fillText('source side ☀', box.left + box.width, box.top - 4);
  const drawn = { x: axes.x, y: axes.y, source: 'source side ☀', mirror: -light.theta, legend: ['data', 'TSON'] };
  recordAxes(c, `In-plane plot: x ${x.label} from −90° to 90°, y ${RADIANCE} from 0 to ${valueText(top)}`, drawn);
}

// The disk's device pixels, as views: [px, py, view] for every pixel centre inside the 90° circle.
function diskPixels() {
  const ratio = pixelRatio(), { radius, centre } = HEMISPHERE;
  const r = radius * ratio, [cx, cy] = centre.map((v) => v * ratio);
  const out = [];
  for (let py = Math.floor(cy - r); py < Math.ceil(cy + r); py++) {
    for (let px = Math.floor(cx - r); px < Math.ceil(cx + r); px++) {
      const [x, y] = [(px + 0.5 - cx) / r, (cy - py - 0.5) / r];
      if (x * x + y * y <= 1) out.push([px, py, unproject(x, y)]);
    }
  }
  return out;
}

// The model at every pixel of the disk and the data as dots, both through the colour map up to
// `white`, with θ rings, φ marked, the source's direction, and a colour bar.
function drawHemisphere(c, colormap, light, pixels, model, data) {
  const { width, height, radius, centre, bar } = HEMISPHERE;
  const g = crispCanvas(c, width, height), ratio = pixelRatio();
  g.fillStyle = '#111';
  g.fillRect(0, 0, width, height);
  // The brighter of the data and the model's 99th percentile (a highlight between the measured
  // views would otherwise leave the rest dark).
  const sorted = [...model].sort((a, b) => a - b);
  const white = Math.max(1e-9, ...data.map((p) => p.v), sorted[Math.floor(0.99 * (sorted.length - 1))] || 0);
  const image = g.getImageData(0, 0, c.width, c.height);
  const rgb = colormap.map((col) => col.map((v) => Math.round(v * 255)));
  pixels.forEach(([px, py], i) => {
    const col = rgb[Math.round(Math.min(1, Math.max(0, model[i] / white)) * 255)];
    image.data.set([col[0], col[1], col[2], 255], 4 * (py * c.width + px));
  });
  g.putImageData(image, 0, 0);
  const [cx, cy] = centre;
  const at = (d) => { const [x, y] = project(d.theta, d.phi); return [cx + x * radius, cy - y * radius]; };
  g.strokeStyle = 'rgba(255,255,255,0.35)';
  for (const t of [30, 60]) {
    g.beginPath();
    g.arc(cx, cy, radius * project(t, 0)[0], 0, 2 * Math.PI);
    g.stroke();
  }
  g.strokeStyle = '#888';
  g.beginPath();
  g.arc(cx, cy, radius, 0, 2 * Math.PI);
  g.stroke();
  g.font = FONT;
  g.fillStyle = '#ddd';
  g.textAlign = 'left';
  g.textBaseline = 'bottom';
  for (const t of [30, 60, 90]) {
    const [x, y] = at({ theta: t, phi: 45 });
    g.fillText(`${t}°`, x + 2, y - 1);
  }
  g.fillStyle = '#bbb';
  for (const p of [0, 90, 180, 270]) {
    const [x, y] = project(90, p), r = radius + 4;
    g.textAlign = x > 0.5 ? 'left' : x < -0.5 ? 'right' : 'center';
    g.textBaseline = y > 0.5 ? 'bottom' : y < -0.5 ? 'top' : 'middle';
    g.fillText(p === 0 ? 'φr 0°' : `${p}°`, cx + x * r, cy - y * r);
  }
  for (const p of data) {
    const [x, y] = at(p.view);
    g.fillStyle = mapColour(colormap, p.v / white);
    g.strokeStyle = '#fff';
    g.beginPath();
    g.arc(x, y, 3.5, 0, 2 * Math.PI);
    g.fill();
    g.stroke();
  }
  // The source's direction (seen from the sample: where the lamp is), marked on the disk.
  const [lx, ly] = at(light);
  g.fillStyle = '#fc4';
  g.textAlign = 'center';
  g.textBaseline = 'middle';
  g.fillText('☀', lx, ly);
  g.textAlign = 'left';
  g.textBaseline = 'alphabetic';
  g.fillStyle = '#ccc';
  g.fillText(`view hemisphere, θi ${light.theta}°, φi ${light.phi}°: TSON, dots data`, 4, 12);
  const scale = drawColourBar(g, bar, 0, white, (t) => mapColour(colormap, t), RADIANCE);
  recordAxes(c, `Hemisphere graph: the model and the data on the equal-area disk of views, colour bar ${RADIANCE} from 0 to ${valueText(white)}`,
    { rings: ['30°', '60°', '90°'], azimuths: ['φr 0°', '90°', '180°', '270°'], colourBar: scale, source: '☀', pixels: pixels.length, ratio });
}

// `texel` from /api/texel/X/Y; `evaluate(pairs, sigma, k)` the model at (light, view) pairs.
// Returns what the in-plane plot shows: the light, the in-plane data and the curve.
export async function plotTexel(texel, currentLight, colormap, evaluate) {
  const { sigma, k, albedo, scale } = fittedValues(texel.fitted);
  $('texel-readout').textContent = `texel (${texel.x}, ${texel.y}): σ ${valueText(sigma)} rad, k ${valueText(k)}, albedo ${valueText(albedo)}, rms ${valueText(texel.fitted.rms ?? 0)}`;
  const lights = [];
  for (const c of texel.captures) if (!lights.some((l) => angleBetween(l, c.light) < 1e-6)) lights.push(c.light);
  const light = lights.reduce((a, b) => (angleBetween(a, currentLight) <= angleBetween(b, currentLight) ? a : b), lights[0] || currentLight);
  // Signed θr of a view in the light's plane of incidence (positive on the light's side), null off it.
  const inPlane = (v) => {
    if (v.theta === 0) return 0;
    const d = ((v.phi - light.phi) % 360 + 540) % 360 - 180;
    if (Math.abs(d) < 0.5) return v.theta;
    if (Math.abs(Math.abs(d) - 180) < 0.5) return -v.theta;
    return null;
  };
  const data = texel.captures.filter((c) => c.valid && angleBetween(c.light, light) < 1e-6).map((c) => ({ s: inPlane(c.view), v: c.value, view: c.view }));
  const thetas = Array.from({ length: 179 }, (_, i) => i - 89);
  const curve = (await evaluate(thetas.map((s) => [light, { theta: Math.abs(s), phi: s >= 0 ? light.phi : light.phi + 180 }]), sigma, k)).map((v) => v * scale);
  const points = data.filter((d) => d.s !== null);
  drawInPlane($('in-plane'), light, thetas, curve, points);
  const pixels = diskPixels();
  const model = (await evaluate(pixels.map(([, , v]) => [light, v]), sigma, k)).map((v) => v * scale);
  drawHemisphere($('texel-disk'), colormap, light, pixels, model, data);
  return { light, data: points, curve: thetas.map((s, i) => [s, curve[i]]) };
}
