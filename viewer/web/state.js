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

export function setPicked(texel) {
  state.picked = texel;
}

export function countRefresh() {
  state.refreshes += 1;
}

export const showsCapture = () => state.mode === 'capture' || state.mode === 'residual';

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
