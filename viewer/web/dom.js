// The page's elements by id, the message box for what stops the viewer, and canvases drawn at the
// display's own resolution.

export const $ = (id) => document.getElementById(id);

// Text set only when it changes: each change costs the page a layout.
export function setText(id, text) {
  const e = $(id);
  if (e.textContent !== text) e.textContent = text;
}

export function showMessage(text) {
  const m = $('message');
  m.style.display = 'block';
  m.textContent = text;
}

// The display's pixels per CSS pixel.
export const pixelRatio = () => window.devicePixelRatio || 1;

// `canvas` shown at `cssWidth` × `cssHeight` CSS pixels with a backing store of as many device
// pixels (crisp at any device-pixel ratio); no context is taken, so that it serves WebGPU too.
export function sizeCanvas(canvas, cssWidth, cssHeight) {
  const ratio = pixelRatio();
  const [w, h] = [Math.round(cssWidth * ratio), Math.round(cssHeight * ratio)];
  if (canvas.width !== w || canvas.height !== h) [canvas.width, canvas.height] = [w, h];
  canvas.style.width = `${cssWidth}px`;
  canvas.style.height = `${cssHeight}px`;
  return ratio;
}

// `canvas` sized as sizeCanvas does, and its 2-D context scaled so that drawing is in CSS pixels.
export function crispCanvas(canvas, cssWidth, cssHeight) {
  const ratio = sizeCanvas(canvas, cssWidth, cssHeight);
  const g = canvas.getContext('2d');
  g.setTransform(ratio, 0, 0, ratio, 0, 0);
  return g;
}
