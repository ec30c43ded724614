// The colour map's legend under the controls, with the shown layer's range; blank outside the
// layer mode.

import { $ } from './dom.js';

// `info` from /api/info; `layerName` the layer shown, or null.
export function drawLegend(info, layerName) {
  const c = $('legend'), g = c.getContext('2d');
  g.clearRect(0, 0, c.width, c.height);
  const layer = info.layers.find((l) => l.name === layerName);
  if (!layer) {
    $('legend-readout').textContent = '';
    return;
  }
  info.colormap.forEach((col, i) => {
    g.fillStyle = `rgb(${col.map((v) => Math.round(v * 255)).join(',')})`;
    g.fillRect(i * c.width / 256, 0, c.width / 256 + 1, c.height);
  });
  $('legend-readout').textContent = `${layer.name}: ${layer.min.toPrecision(4)} … ${layer.max.toPrecision(4)}`;
}
