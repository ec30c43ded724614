// Axes and colour scales for the page's plots: ticks at 1, 2, 2.5 or 5 × 10ⁿ, tick marks with
// their numbers, axis labels, and colour bars with their scale. Each drawing function returns what
// it wrote (labels and tick texts); the caller records that on its canvas (`data-axes`), where
// tests and screen readers read it.

export const FONT = '11px sans-serif';
const TEXT = '#ccc', LINE = '#888';

// Tick values between `min` and `max`, about `count` of them, at a round step.
export function niceTicks(min, max, count = 5) {
  if (!(max > min)) return [min];
  const raw = (max - min) / count;
  const p = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 2.5, 5, 10].map((m) => m * p).find((s) => s >= raw * 0.999);
  const ticks = [];
  for (let i = Math.ceil(min / step - 1e-9); i * step <= max + step * 1e-9; i++) ticks.push(i * step);
  return ticks;
}

const minus = (text) => text.replace('-', '−');

// A tick's number with the decimals its step needs.
export function tickText(v, step) {
  if (v === 0) return '0';
  const a = Math.abs(v);
  if (a >= 1e5 || a < 1e-3) return minus(v.toExponential(1));
  // As many decimals as the step has (2.5 × 10⁻² needs three).
  let decimals = 0;
  while (decimals < 6 && Math.abs(Math.round(step * 10 ** decimals) - step * 10 ** decimals) > 1e-6 * 10 ** decimals) decimals++;
  return minus(v.toFixed(decimals));
}

// A value to `digits` significant figures (3 by default), as a person reads it.
export function valueText(v, digits = 3) {
  if (!Number.isFinite(v)) return String(v);
  if (v === 0) return '0';
  const a = Math.abs(v);
  if (a >= 1e6 || a < 1e-3) return minus(v.toExponential(digits - 1).replace('e+', 'e'));
  const decimals = Math.max(0, digits - 1 - Math.floor(Math.log10(a)));
  return minus(v.toFixed(decimals));
}

const step = (ticks) => (ticks.length > 1 ? ticks[1] - ticks[0] : Math.abs(ticks[0]) || 1);

// Axes on the CSS-pixel box `box` ({left, top, width, height}) for `x` and `y`, each
// {min, max, label, ticks (optional), text (optional: tick → string)}; returns the labels and the
// tick texts drawn.
export function drawAxes(g, box, x, y) {
  const X = (v) => box.left + ((v - x.min) / (x.max - x.min)) * box.width;
  const Y = (v) => box.top + box.height - ((v - y.min) / (y.max - y.min)) * box.height;
  const xt = x.ticks || niceTicks(x.min, x.max), yt = y.ticks || niceTicks(y.min, y.max);
  const xs = xt.map((v) => (x.text ? x.text(v) : tickText(v, step(xt))));
  const ys = yt.map((v) => (y.text ? y.text(v) : tickText(v, step(yt))));
  g.save();
  g.strokeStyle = LINE;
  g.fillStyle = TEXT;
  g.font = FONT;
  g.lineWidth = 1;
  g.strokeRect(box.left, box.top, box.width, box.height);
  g.textAlign = 'center';
  g.textBaseline = 'top';
  xt.forEach((v, i) => {
    g.beginPath();
    g.moveTo(X(v), box.top + box.height);
    g.lineTo(X(v), box.top + box.height + 4);
    g.stroke();
    g.fillText(xs[i], X(v), box.top + box.height + 6);
  });
  g.textAlign = 'right';
  g.textBaseline = 'middle';
  yt.forEach((v, i) => {
    g.beginPath();
    g.moveTo(box.left - 4, Y(v));
    g.lineTo(box.left, Y(v));
    g.stroke();
    g.fillText(ys[i], box.left - 6, Y(v));
  });
  g.textAlign = 'center';
  g.textBaseline = 'bottom';
  g.fillText(x.label, box.left + box.width / 2, box.top + box.height + 34);
  g.translate(box.left - 44, box.top + box.height / 2);
  g.rotate(-Math.PI / 2);
  g.textBaseline = 'top';
  g.fillText(y.label, 0, 0);
  g.restore();
  return { x: { label: x.label, ticks: xs }, y: { label: y.label, ticks: ys }, X, Y };
}

// A vertical colour bar on `box` from `min` (bottom) to `max` (top), `colour(t)` giving the CSS
// colour at t in [0, 1], its ticks to the right and `label` along its right side; returns the
// label and the tick texts.
export function drawColourBar(g, box, min, max, colour, label) {
  const n = Math.max(2, Math.round(box.height));
  for (let i = 0; i < n; i++) {
    g.fillStyle = colour(i / (n - 1));
    g.fillRect(box.left, box.top + box.height - ((i + 1) / n) * box.height, box.width, box.height / n + 0.5);
  }
  g.save();
  g.strokeStyle = LINE;
  g.strokeRect(box.left, box.top, box.width, box.height);
  g.fillStyle = TEXT;
  g.font = FONT;
  g.textAlign = 'left';
  g.textBaseline = 'middle';
  const ticks = niceTicks(min, max, 4);
  const texts = ticks.map((v) => tickText(v, step(ticks)));
  ticks.forEach((v, i) => {
    const y = box.top + box.height - ((v - min) / (max - min || 1)) * box.height;
    g.beginPath();
    g.moveTo(box.left + box.width, y);
    g.lineTo(box.left + box.width + 3, y);
    g.stroke();
    g.fillText(texts[i], box.left + box.width + 5, y);
  });
  g.translate(box.left + box.width + 42, box.top + box.height / 2);
  g.rotate(Math.PI / 2);
  g.textAlign = 'center';
  g.textBaseline = 'bottom';
  g.fillText(label, 0, 0);
  g.restore();
  return { label, ticks: texts };
}

// The colour map's CSS colour at t in [0, 1]; `map` is 256 RGB triples in [0, 1] (/api/info's).
export function mapColour(map, t) {
  const c = map[Math.round(Math.min(1, Math.max(0, t)) * (map.length - 1))];
  return `rgb(${Math.round(c[0] * 255)},${Math.round(c[1] * 255)},${Math.round(c[2] * 255)})`;
}

// What a plot drew, on its canvas for tests and screen readers.
export function recordAxes(canvas, description, axes) {
  canvas.dataset.axes = JSON.stringify(axes);
  canvas.setAttribute('aria-label', description);
}
