// The tson viewer: relights a fitted sample from its maps on WebGPU with the engine's own WGSL
// (fetched from /shaders/), beside what the camera saw. Directions are picked on equal-area
// hemisphere disks (docs/model.md#the-equal-area-hemisphere-map: r = √2 sin(θ/2)). This module wires the page: it opens the GPU,
// fetches the maps, hooks the controls and the keys to the state (state.js) and redraws.
// window.tson exposes the state and a few actions for tests and benchmarks.

import { fetchCapture, fetchInfo, fetchLayer, fetchTexel, fetchTexels } from './api.js';
import { drawDisks, followPointer, RIM } from './disks.js';
import { $, pixelRatio, setText, showMessage, sizeCanvas } from './dom.js';
import { openDevice, pageShader, Renderer, WebGpuMissing } from './gpu.js';
import { angleBetween, project, unproject } from './hemisphere.js';
import { drawLegend } from './legend.js';
import { plotTexel } from './plots.js';
import { fileStem, saveJson, savePng, viewDescription } from './save.js';
import {
  atCapture, captureShown, countRefresh, modes, modeValue, nearestCapture, setCameraDistance, setCapture, setExposure, setInfo,
  setLight, setLightDistance, setMode, setPicked, setView, showsCapture, snapToCapture, state,
} from './state.js';

// The display modes the menu offers before the maps' layers, as (value, label).
const MODES = [['model', 'model (TSON relit)'], ['capture', 'nearest measured capture'], ['residual', 'residual (model − capture, at the capture\'s geometry)']];
// The sample's canvas, CSS pixels.
const SAMPLE_SIZE = 512;

// The Renderer once setup has opened the GPU; null until then, when there is nothing to draw.
let gpu = null;

async function setup() {
  const device = await openDevice();
  const module = await pageShader(device);
  const info = await fetchInfo();
  setInfo(info);
  $('title').textContent = `${info.sample ? `${info.sample}: ` : ''}${info.width} × ${info.height} texels, ${info.captures.length} captures`;
  sizeCanvas($('sample'), SAMPLE_SIZE, SAMPLE_SIZE);
  return new Renderer(device, module, $('sample'), info, await fetchTexels());
}

const degrees = (d) => `θ ${d.theta.toFixed(1)}° φ ${d.phi.toFixed(1)}°`;

function statusLine() {
  const mode = state.mode === 'layer' ? `layer ${state.layer}` : state.mode;
  const c = captureShown();
  if (!showsCapture() || !c) return mode;
  const at = `capture ${state.capture} (${c.file})`;
  if (atCapture()) return `${mode}, ${at} at its own light and view`;
  const off = (a, b) => ((angleBetween(a, b) * 180) / Math.PI).toFixed(1);
  return `${mode}, ${at}, taken ${off(c.light, state.light)}° from this light and ${off(c.view, state.view)}° from this view`;
}

// What the page says where the residual is not defined.
function notice() {
  const c = captureShown();
  if (state.mode !== 'residual' || !c || atCapture()) return '';
  return `The residual is defined only at a capture's own light and view: capture ${state.capture} was taken with the light at ${degrees(c.light)} `
    + `and the view at ${degrees(c.view)}${state.info.light_distance_mm || state.info.camera_distance_mm ? ', at the set\'s distances' : ''}. `
    + 'Let go of the disk, press Enter, or choose a capture to snap back.';
}

function render() {
  if (!gpu) return;
  gpu.drawCanvas(state);
  drawDisks(state.light, state.view, state.info.captures, showsCapture() ? captureShown() : null);
  setText('status', statusLine());
  const n = notice();
  setText('notice', n);
  $('notice').style.display = n ? 'block' : 'none';
  drawLegend(state);
  const select = $('capture');
  if (select.value !== String(state.capture)) select.value = String(state.capture);
}

// The capture `index` fetched and bound if it is not the one bound.
let bound = -1;
async function bindCapture(index) {
  setCapture(index);
  if (index < 0 || index === bound) return;
  const data = await fetchCapture(index);
  // A later choice may have been bound while this one was fetched.
  if (state.capture === index) {
    gpu.setCapture(data);
    bound = index;
  }
}

// Capture `index` chosen (the menu, the ←/→ keys, Enter): the light and view snap to it.
async function chooseCapture(index) {
  if (index < 0 || index >= state.info.captures.length) return;
  snapToCapture(index);
  $('light-distance').value = state.lightDistance;
  $('camera-distance').value = state.cameraDistance;
  await bindCapture(index);
  render();
}

// `value` as the mode menu has it: a mode, or `layer:NAME`; fetches what the mode draws. The
// residual mode snaps to the nearest capture, where it is defined.
async function showMode(value) {
  setMode(value);
  const layer = state.info.layers.find((l) => l.name === state.layer);
  if (layer) {
    gpu.setLayer(await fetchLayer(layer.name));
    const colours = layer.kind === 'codes' ? layer.codes.reduce((t, c) => { t[c.code] = c.colour; return t; }, []) : state.info.colormap.map((c) => c.map((v) => Math.round(v * 255)));
    gpu.setColours(colours);
  }
  if (state.mode === 'residual' && !atCapture()) await chooseCapture(nearestCapture());
  else if (state.mode === 'capture') await bindCapture(nearestCapture());
  $('mode').value = value;
  render();
}

// After the light or the view moved: the capture mode shows the nearest capture; the residual
// mode follows the nearest too, defined again once it snaps (on release, or Enter).
function redrawMoved() {
  if (showsCapture()) bindCapture(nearestCapture()).then(render);
  else render();
}

function released() {
  if (state.mode === 'residual' && !atCapture()) chooseCapture(nearestCapture());
}

// Its readout, then its plots (tests read what the in-plane plot shows from the result).
async function pickTexel(x, y) {
  const texel = await fetchTexel(x, y);
  setPicked(texel);
  return plotTexel(texel, state.light, state.info.colormap, (pairs, sigma, k) => gpu.evaluate(pairs, sigma, k));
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

// What is shown, at the canvas's own pixels: the PNG.
async function saveImage() {
  const c = gpu.canvas;
  const pixels = await gpu.readFrame(state, c.width, c.height);
  const name = `${fileStem(state)}.png`;
  await savePng(pixels, c.width, c.height, name);
  return name;
}

// The light, the view and the rest of the state: the JSON.
function saveView() {
  const name = `${fileStem(state)}.json`;
  saveJson(viewDescription(state, `${fileStem(state)}.png`), name);
  return name;
}

// The keys: ←/→ the previous or next capture, ↑/↓ the previous or next display mode, Enter the
// nearest capture, S save the image, J save the view; not while typing in a field or a menu has
// the keyboard.
function onKey(e) {
  const typing = [HTMLInputElement, HTMLSelectElement, HTMLButtonElement].some((kind) => e.target instanceof kind);
  if (typing || e.ctrlKey || e.metaKey || e.altKey) return;
  const n = state.info.captures.length;
  const step = (by) => {
    const all = modes(), at = all.indexOf(modeValue());
    showMode(all[(at + by + all.length) % all.length]);
  };
  const actions = {
    ArrowRight: () => n && chooseCapture(state.capture < 0 ? 0 : (state.capture + 1) % n),
    ArrowLeft: () => n && chooseCapture(state.capture < 0 ? n - 1 : (state.capture - 1 + n) % n),
    ArrowDown: () => step(1),
    ArrowUp: () => step(-1),
    Enter: () => n && chooseCapture(nearestCapture()),
    s: saveImage,
    j: saveView,
  };
  const action = actions[e.key.length === 1 ? e.key.toLowerCase() : e.key];
  if (action) {
    e.preventDefault();
    action();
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
  sizeCanvas(c, SAMPLE_SIZE, SAMPLE_SIZE);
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
  const captures = $('capture');
  captures.add(new Option('— none chosen —', '-1'));
  state.info.captures.forEach((c, i) => captures.add(new Option(`${i}: light ${degrees(c.light)}, view ${degrees(c.view)} (${c.file})`, String(i))));
  captures.addEventListener('change', () => chooseCapture(Number(captures.value)));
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
  followPointer($('light-disk'), (light) => { setLight(light); redrawMoved(); }, released);
  followPointer($('view-disk'), (view) => { setView(view); redrawMoved(); }, released);
  gpu.canvas.addEventListener('click', (e) => {
    const r = gpu.canvas.getBoundingClientRect();
    const x = Math.min(state.info.width - 1, Math.floor(((e.clientX - r.left) / r.width) * state.info.width));
    const y = Math.min(state.info.height - 1, Math.floor(((e.clientY - r.top) / r.height) * state.info.height));
    pickTexel(x, y).catch((err) => console.error(err.message));
  });
  $('save-image').addEventListener('click', () => saveImage().catch((err) => console.error(err.message)));
  $('save-view').addEventListener('click', saveView);
  document.addEventListener('keydown', onKey);
  // A window moved to a display of another pixel ratio redraws at its pixels.
  matchMedia(`(resolution: ${pixelRatio()}dppx)`).addEventListener('change', () => { sizeCanvas(gpu.canvas, SAMPLE_SIZE, SAMPLE_SIZE); render(); });
  showExposure();
  setInterval(refreshIfChanged, 1000);
}

// `setMode` is showMode: the state's mode set and drawn.
window.tson = {
  state, render, readPixels: (scale) => gpu.readPixels(state, scale), setMode: showMode, chooseCapture, pickTexel, saveImage, saveView,
  benchmark, project, unproject, diskRim: RIM, ready: main(),
};
window.tson.ready.catch((e) => {
  if (!$('message').textContent) showMessage(e instanceof WebGpuMissing ? e.message : `The viewer could not start: ${e.message}`);
});
