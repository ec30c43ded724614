// The tson viewer: relights a fitted sample from its maps on WebGPU with the engine's own WGSL
// (fetched from /shaders/), beside what the camera saw. Directions are picked on equal-area
// hemisphere disks (docs/model.md#the-equal-area-hemisphere-map: r = √2 sin(θ/2)). This module wires the page: it opens the GPU,
// fetches the maps, hooks the controls to the state (state.js) and redraws. window.tson exposes
// the state and a few actions for tests and benchmarks.

import { fetchCapture, fetchInfo, fetchLayer, fetchTexel, fetchTexels } from './api.js';
import { drawDisks, followPointer } from './disks.js';
import { $, setText, showMessage } from './dom.js';
import { openDevice, pageShader, Renderer, WebGpuMissing } from './gpu.js';
import { project, unproject } from './hemisphere.js';
import { drawLegend } from './legend.js';
import { plotTexel } from './plots.js';
import {
  countRefresh, nearestCapture, setCameraDistance, setCapture, setExposure, setInfo, setLight, setLightDistance, setMode,
  setPicked, setView, showsCapture, state,
} from './state.js';

// The display modes the menu offers before the maps' layers, as (value, label).
const MODES = [['model', 'model (TSON relit)'], ['capture', 'nearest measured capture'], ['residual', 'residual (model − capture)']];

// The Renderer once setup has opened the GPU; null until then, when there is nothing to draw.
let gpu = null;

async function setup() {
  const device = await openDevice();
  const module = await pageShader(device);
  const info = await fetchInfo();
  setInfo(info);
  $('title').textContent = `${info.width} × ${info.height} texels, ${info.captures.length} captures`;
  return new Renderer(device, module, $('sample'), info, await fetchTexels());
}

function statusLine() {
  const mode = state.mode === 'layer' ? `layer ${state.layer}` : state.mode;
  const capture = state.capture >= 0 && state.mode !== 'model' && state.mode !== 'layer'
    ? `, capture ${state.capture} (${state.info.captures[state.capture].file})` : '';
  return mode + capture;
}

function render() {
  if (!gpu) return;
  gpu.drawCanvas(state);
  drawDisks(state.light, state.view, state.info.captures);
  setText('status', statusLine());
}

// The capture nearest the current light and view, fetched and bound if it is not the one drawn.
async function showNearestCapture() {
  const index = nearestCapture();
  if (index === state.capture) return;
  setCapture(index);
  if (index < 0) return;
  gpu.setCapture(await fetchCapture(index));
}

// `value` as the mode menu has it: a mode, or `layer:NAME`; fetches what the mode draws.
async function showMode(value) {
  setMode(value);
  if (state.layer !== null) gpu.setLayer(await fetchLayer(state.layer));
  drawLegend(state.info, state.layer);
  if (showsCapture()) await showNearestCapture();
  $('mode').value = value;
  render();
}

// After the light or the view moved.
function redrawMoved() {
  if (showsCapture()) showNearestCapture().then(render);
  else render();
}

// Its readout, then its plots (tests read what the in-plane plot shows from the result).
async function pickTexel(x, y) {
  const texel = await fetchTexel(x, y);
  setPicked(texel);
  return plotTexel(texel, state.light, (pairs, sigma, k) => gpu.evaluate(pairs, sigma, k));
}

async function refreshIfChanged() {
  try {
    const info = await fetchInfo();
    if (info.version !== state.info.version) {
      // The new version is recorded first, so that the next poll does not read the maps again.
      setInfo(info);
      gpu.setMaps(info, await fetchTexels());
      if (state.mode === 'layer') await showMode(`layer:${state.layer}`);
      render();
      countRefresh();
    }
  } catch (e) {
    console.warn(`refresh: ${e.message}`);
  }
}

// Frames per second at SIZE × SIZE over FRAMES frames, every one of them finished.
async function benchmark(size, frames) {
  const c = gpu.canvas;
  const [w, h, light] = [c.width, c.height, { ...state.light }];
  c.width = c.height = size;
  c.style.width = c.style.height = `${size}px`;
  render();
  await gpu.workDone();
  // Two frames in flight, as a browser's frame loop keeps them: each frame is submitted before
  // the one before it is waited for.
  const start = performance.now();
  let previous = Promise.resolve();
  for (let i = 0; i < frames; i++) {
    setLight({ ...state.light, phi: (state.light.phi + 3) % 360 });
    render();
    const done = gpu.workDone();
    await previous;
    previous = done;
  }
  await previous;
  const fps = frames / ((performance.now() - start) / 1000);
  c.width = w;
  c.height = h;
  c.style.width = c.style.height = '';
  setLight(light);
  render();
  return fps;
}

async function main() {
  gpu = await setup();
  const select = $('mode');
  for (const [value, text] of MODES) select.add(new Option(text, value));
  for (const l of state.info.layers) select.add(new Option(`map: ${l.name}`, `layer:${l.name}`));
  select.addEventListener('change', () => showMode(select.value));
  const exposure = $('exposure');
  const showExposure = () => {
    setExposure(2 ** Number(exposure.value));
    $('exposure-value').textContent = `×${state.exposure.toFixed(2)}`;
    render();
  };
  exposure.addEventListener('input', showExposure);
  for (const [id, setDistance] of [['light-distance', setLightDistance], ['camera-distance', setCameraDistance]]) {
    $(id).addEventListener('change', (e) => { setDistance(Math.max(0, Number(e.target.value) || 0)); render(); });
  }
  setLightDistance(state.info.light_distance_mm || 0);
  setCameraDistance(state.info.camera_distance_mm || 0);
  $('light-distance').value = state.lightDistance;
  $('camera-distance').value = state.cameraDistance;
  followPointer($('light-disk'), (light) => { setLight(light); redrawMoved(); });
  followPointer($('view-disk'), (view) => { setView(view); redrawMoved(); });
  gpu.canvas.addEventListener('click', (e) => {
    const r = gpu.canvas.getBoundingClientRect();
    const x = Math.min(state.info.width - 1, Math.floor(((e.clientX - r.left) / r.width) * state.info.width));
    const y = Math.min(state.info.height - 1, Math.floor(((e.clientY - r.top) / r.height) * state.info.height));
    pickTexel(x, y).catch((err) => console.error(err.message));
  });
  showExposure();
  setInterval(refreshIfChanged, 1000);
}

// `setMode` is showMode: the state's mode set and drawn.
window.tson = { state, render, readPixels: (scale) => gpu.readPixels(state, scale), setMode: showMode, pickTexel, benchmark, project, unproject, ready: main() };
window.tson.ready.catch((e) => {
  if (!$('message').textContent) showMessage(e instanceof WebGpuMissing ? e.message : `The viewer could not start: ${e.message}`);
});
