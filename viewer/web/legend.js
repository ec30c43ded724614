// The legend under the sample, for what the display mode draws: the grey scale of radiance for the
// model and the captures, the diverging scale of the residual, the colour map of a layer with its
// range and unit, or a coded layer's colours with the codes' names (as the server names them) and
// a mark for the texels where the layer is undefined. The legend is DOM, so that it reads as text;
// `data-mode` says which mode it is for.

import { $, crispCanvas } from './dom.js';
import { mapColour, niceTicks, tickText, valueText } from './axes.js';

const BAR = { width: 260, height: 14 };
// What viewer.wgsl draws where a value is undefined or a capture's pixel is masked.
export const UNDEFINED_GREY = 'rgb(128,128,128)';

// IEC 61966-2-1's encoding, as relight.wgsl's display().
const srgb = (c) => (c <= 0.0031308 ? 12.92 * c : 1.055 * c ** (1 / 2.4) - 0.055);
const grey = (t) => { const g = Math.round(255 * srgb(Math.min(1, Math.max(0, t)))); return `rgb(${g},${g},${g})`; };
// viewer.wgsl's residual colours: blue (model darker) through white to red (model brighter).
export function residualColour(t) {
  const u = Math.min(1, Math.max(-1, t));
  const [r, g, b] = u >= 0 ? [1, 1 - u, 1 - u] : [1 + u, 1 + u, 1];
  return `rgb(${Math.round(r * 255)},${Math.round(g * 255)},${Math.round(b * 255)})`;
}

function element(tag, className, text) {
  const e = document.createElement(tag);
  if (className) e.className = className;
  if (text !== undefined) e.textContent = text;
  return e;
}

// A horizontal bar from `min` to `max` with `colour(t)`, its ticks (and their texts) under it.
function bar(min, max, colour, ticks, text) {
  const wrap = element('div', 'legend-scale');
  const c = element('canvas', 'legend-bar');
  const g = crispCanvas(c, BAR.width, BAR.height);
  for (let x = 0; x < BAR.width; x++) {
    g.fillStyle = colour(x / (BAR.width - 1));
    g.fillRect(x, 0, 1.5, BAR.height);
  }
  wrap.append(c);
  const row = element('div', 'legend-ticks');
  row.style.width = `${BAR.width}px`;
  const values = ticks || niceTicks(min, max, 4);
  const step = values.length > 1 ? Math.abs(values[1] - values[0]) : 1;
  for (const v of values) {
    const tick = element('span', 'tick', text ? text(v) : tickText(v, step));
    tick.style.left = `${(100 * (v - min)) / (max - min || 1)}%`;
    row.append(tick);
  }
  wrap.append(row);
  return wrap;
}

function swatch(colour, text) {
  const li = element('li');
  const s = element('span', 'swatch');
  s.style.background = colour;
  li.append(s, element('span', 'name', text));
  return li;
}

const rgb = (c) => `rgb(${c[0]},${c[1]},${c[2]})`;

// Each part of the legend for the state's mode, as [title, body elements, notes].
function parts(state) {
  const info = state.info, white = 1 / state.exposure;
  if (state.mode === 'model' || state.mode === 'capture') {
    const title = state.mode === 'model'
      ? 'TSON model relit: radiance for unit head-on irradiance'
      : `capture ${state.capture} as the camera saw it: radiance for unit head-on irradiance`;
    return [title, [bar(0, white, (t) => grey(t))],
      [`exposure ×${valueText(state.exposure)}: ${valueText(white)} and above is white`,
        state.mode === 'model' ? 'black: texels whose fit failed' : 'black: pixels masked in the capture (saturated or unlit)']];
  }
  if (state.mode === 'residual') {
    const s = 0.1 / state.exposure;
    return [`residual: model − capture ${state.capture}, radiance for unit head-on irradiance`,
      [bar(-s, s, (t) => residualColour(2 * t - 1), [-s, -s / 2, 0, s / 2, s], (v) => valueText(v, 2))],
      ['red: the model brighter than the capture, blue: darker; full colour at a tenth of the exposure\'s white',
        'grey: masked in the capture']];
  }
  const layer = info.layers.find((l) => l.name === state.layer);
  if (!layer) return ['', [], []];
  const undefinedNote = layer.undefined > 0
    ? [swatch(UNDEFINED_GREY, `undefined${layer.negative_undefined ? ' (−1)' : ''}: ${layer.undefined} of ${layer.texels} texels`)] : [];
  if (layer.kind === 'codes') {
    const list = element('ul', 'legend-codes');
    for (const c of layer.codes) list.append(swatch(rgb(c.colour), `${c.code} ${c.name}: ${c.texels} texels`));
    list.append(...undefinedNote);
    return [`${layer.name}: ${layer.title}`, [list], []];
  }
  if (layer.min === null) {
    const list = element('ul', 'legend-codes');
    list.append(...undefinedNote);
    return [`${layer.name}: ${layer.title}`, [list], [`undefined at every texel${layer.negative_undefined ? ' (−1: not fitted, on a bound, or undetermined)' : ''}`]];
  }
  const list = element('ul', 'legend-codes');
  list.append(...undefinedNote);
  return [`${layer.name}: ${layer.title}`, [bar(layer.min, layer.max, (t) => mapColour(info.colormap, t)), list],
    [`${valueText(layer.min)} to ${valueText(layer.max)}`]];
}

// Redrawn when what it shows changed.
export function drawLegend(state) {
  const legend = $('legend');
  const key = [state.mode, state.layer, state.capture, state.exposure, state.info.version].join(' ');
  if (legend.dataset.key === key) return;
  legend.dataset.key = key;
  legend.dataset.mode = state.mode === 'layer' ? `layer:${state.layer}` : state.mode;
  const [title, body, notes] = parts(state);
  legend.replaceChildren(element('div', 'legend-title', title), ...body, ...notes.map((n) => element('div', 'legend-note', n)));
}
