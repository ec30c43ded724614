// A picked texel's plots: its in-plane plot (data and model against signed θr, for the measured
// light nearest the current one) and its hemisphere graph (the model on the disk, the data as
// dots), with a readout of its fitted values.

import { $ } from './dom.js';
import { angleBetween, project, unproject } from './hemisphere.js';

// The hemisphere graph's model raster, cells per side.
const RASTER = 40;

// σ, k and the albedo as fitted (the luminance of the RGB albedo where the fit had colour), and
// the factor that scales the model's values to the data's.
function fittedValues(f) {
  const albedo = f.albedo !== undefined ? f.albedo : 0.2126 * f['albedo.R'] + 0.7152 * f['albedo.G'] + 0.0722 * f['albedo.B'];
  return { sigma: f.sigma, k: f.k, albedo, scale: albedo / Math.max(1e-6, 1 - f.k) };
}

// The data (red dots) and the model's curve (blue) against signed θr.
function drawInPlane(c, light, thetas, curve, points) {
  const g = c.getContext('2d');
  g.fillStyle = '#111';
  g.fillRect(0, 0, c.width, c.height);
  const top = Math.max(1e-9, ...curve, ...points.map((d) => d.v)) * 1.1;
  const X = (s) => ((s + 90) / 180) * c.width, Y = (v) => c.height - (v / top) * c.height;
  g.strokeStyle = '#48f';
  g.beginPath();
  thetas.forEach((s, i) => (i ? g.lineTo(X(s), Y(curve[i])) : g.moveTo(X(s), Y(curve[i]))));
  g.stroke();
  g.fillStyle = '#f55';
  for (const d of points) g.fillRect(X(d.s) - 2, Y(d.v) - 2, 5, 5);
  g.fillStyle = '#aaa';
  g.fillText(`in plane, θi ${light.theta}°: data (red), TSON (blue)`, 4, 12);
}

// The model on the RASTER × RASTER disk cells of `views`, the data as dots, white = the data's largest.
function drawHemisphere(d, views, model, data) {
  const n = RASTER;
  const white = Math.max(1e-9, ...data.map((p) => p.v));
  const h = d.getContext('2d'), cell = d.width / n;
  h.fillStyle = '#111';
  h.fillRect(0, 0, d.width, d.height);
  views.forEach((v, idx) => {
    const [px, py] = [(idx % n) * cell, Math.floor(idx / n) * cell];
    const [x0, y0] = [((idx % n) + 0.5) / n * 2 - 1, 1 - (Math.floor(idx / n) + 0.5) / n * 2];
    if (Math.hypot(x0, y0) > 1) return;
    const gray = Math.round(255 * Math.min(1, model[idx] / white));
    h.fillStyle = `rgb(${gray},${gray},${gray})`;
    h.fillRect(px, py, cell + 0.5, cell + 0.5);
  });
  for (const p of data) {
    const [x1, y1] = project(p.view.theta, p.view.phi);
    const gray = Math.round(255 * Math.min(1, p.v / white));
    h.fillStyle = `rgb(255,${gray},${gray})`;
    h.beginPath();
    h.arc((x1 + 1) * d.width / 2, (1 - y1) * d.height / 2, 3, 0, 2 * Math.PI);
    h.fill();
  }
}

// `texel` from /api/texel/X/Y; `evaluate(pairs, sigma, k)` the model at (light, view) pairs.
// Returns what the in-plane plot shows: the light, the in-plane data and the curve.
export async function plotTexel(texel, currentLight, evaluate) {
  const { sigma, k, albedo, scale } = fittedValues(texel.fitted);
  $('texel-readout').textContent = `texel (${texel.x}, ${texel.y}): σ ${sigma.toFixed(4)}, k ${k.toFixed(4)}, albedo ${albedo.toFixed(4)}, rms ${(texel.fitted.rms ?? 0).toExponential(2)}`;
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
  const views = [];
  for (let j = 0; j < RASTER; j++) for (let i = 0; i < RASTER; i++) views.push(unproject(((i + 0.5) / RASTER) * 2 - 1, 1 - ((j + 0.5) / RASTER) * 2));
  const model = (await evaluate(views.map((v) => [light, v]), sigma, k)).map((v) => v * scale);
  drawHemisphere($('texel-disk'), views, model, data);
  return { light, data: points, curve: thetas.map((s, i) => [s, curve[i]]) };
}
