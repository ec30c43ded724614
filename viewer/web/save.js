// "Save image" and "Save view": the sample as it is shown, as a PNG, and the light, the view and
// what else sets the picture, as JSON (angles in degrees, distances in mm), downloaded by the
// browser. The JSON names the PNG it goes with, so that the two stay together.

// The view as it stands: enough to draw the same picture again (`tson render` takes the light,
// the view, the exposure and the distances).
export function viewDescription(state, image) {
  const c = state.info.captures[state.capture];
  const showsCapture = state.mode === 'capture' || state.mode === 'residual';
  return {
    format: 'tson-view/1',
    sample: state.info.sample,
    image,
    mode: state.mode,
    layer: state.layer,
    capture: showsCapture && c ? { index: state.capture, file: c.file, light: c.light, view: c.view } : null,
    light: { ...state.light },
    view: { ...state.view },
    exposure: state.exposure,
    light_distance_mm: state.lightDistance || null,
    camera_distance_mm: state.cameraDistance || null,
  };
}

// A file name for what is shown: the sample's name and the mode.
export function fileStem(state) {
  const what = state.mode === 'layer' ? `layer-${state.layer}` : state.mode;
  return `${state.info.sample || 'sample'}-${what}`.replace(/[^A-Za-z0-9._-]+/g, '_');
}

function download(name, blob) {
  const a = document.createElement('a');
  a.href = URL.createObjectURL(blob);
  a.download = name;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 10000);
}

// RGBA8 `pixels` of `width` × `height` as a PNG download named `name`.
export async function savePng(pixels, width, height, name) {
  const c = document.createElement('canvas');
  [c.width, c.height] = [width, height];
  c.getContext('2d').putImageData(new ImageData(new Uint8ClampedArray(pixels.buffer, pixels.byteOffset, pixels.length), width, height), 0, 0);
  const blob = await new Promise((resolve) => c.toBlob(resolve, 'image/png'));
  download(name, blob);
}

export function saveJson(object, name) {
  download(name, new Blob([`${JSON.stringify(object, null, 2)}\n`], { type: 'application/json' }));
}
