// The viewer's state, and the one place that changes it. Tests and benchmarks read it, and set
// its fields, through window.tson.state: it stays one plain object that every draw reads afresh.

import { angleBetween } from './hemisphere.js';

export const state = {
  light: { theta: 37.4, phi: 180 },
  view: { theta: 37.4, phi: 0 },
  exposure: 2 ** 1,
  // The capture set's own geometry (distant unless its captures.json says otherwise).
  lightDistance: 0,
  cameraDistance: 0,
  // 'model', 'capture', 'residual' or 'layer' (then `layer` names the map's layer, else null).
  mode: 'model',
  layer: null,
  // /api/info: the maps' size, layers, captures, colour map and version.
  info: null,
  // The capture drawn in the capture and residual modes, -1 before the first.
  capture: -1,
  // /api/texel/X/Y of the texel last picked.
  picked: null,
  // How many times the maps were refitted and read again while the page was open.
  refreshes: 0,
};

// The display modes in the order the menu and the ↑/↓ keys step through them, as the menu's
// values: the three views of the sample, then `layer:NAME` for each layer of the maps.
export function modes() {
  return ['model', 'capture', 'residual', ...state.info.layers.map((l) => `layer:${l.name}`)];
}

export const modeValue = () => (state.mode === 'layer' ? `layer:${state.layer}` : state.mode);

export function setInfo(info) {
  state.info = info;
}

export function setLight(direction) {
  state.light = direction;
}

export function setView(direction) {
  state.view = direction;
}

export function setExposure(factor) {
  state.exposure = factor;
}

// In millimetres, 0 = distant.
export function setLightDistance(mm) {
  state.lightDistance = mm;
}

export function setCameraDistance(mm) {
  state.cameraDistance = mm;
}

// `value` as the mode menu has it: a mode, or `layer:NAME` for a map's layer.
export function setMode(value) {
  if (value.startsWith('layer:')) {
    state.mode = 'layer';
    state.layer = value.slice(6);
  } else {
    state.mode = value;
    state.layer = null;
  }
}

export function setCapture(index) {
  state.capture = index;
}

// Capture `index` chosen: the light and the view snap to its own directions, and the lamp and
// camera to the capture set's distances, so that the model is relit where the capture was taken.
export function snapToCapture(index) {
  const c = state.info.captures[index];
  if (!c) return;
  state.capture = index;
  state.light = { theta: c.light.theta, phi: c.light.phi };
  state.view = { theta: c.view.theta, phi: c.view.phi };
  state.lightDistance = state.info.light_distance_mm || 0;
  state.cameraDistance = state.info.camera_distance_mm || 0;
}

// Where the chosen capture was taken, or null without one.
export const captureShown = () => state.info.captures[state.capture] || null;

// Whether the light, the view and the distances are the chosen capture's own: only there is a
// residual between the model and the capture defined.
export function atCapture() {
  const c = captureShown();
  if (!c) return false;
  const same = (a, b) => angleBetween(a, b) < 1e-6;
  return same(c.light, state.light) && same(c.view, state.view)
    && state.lightDistance === (state.info.light_distance_mm || 0)
    && state.cameraDistance === (state.info.camera_distance_mm || 0);
}

export function setPicked(texel) {
  state.picked = texel;
}

export function countRefresh() {
  state.refreshes += 1;
}

export const showsCapture = () => state.mode === 'capture' || state.mode === 'residual';

// The residual's full colour, in radiance: a tenth of what the exposure shows as white.
export const residualScale = () => 0.1 / state.exposure;

// The capture whose light and view are nearest the current ones (the sum of the two angles), -1
// where the set has none.
export function nearestCapture() {
  const captures = state.info.captures;
  if (captures.length === 0) return -1;
  let best = 0, bestCost = Infinity;
  captures.forEach((c, i) => {
    const cost = angleBetween(c.light, state.light) + angleBetween(c.view, state.view);
    if (cost < bestCost) [best, bestCost] = [i, cost];
  });
  return best;
}
