// The tson viewer: relights a fitted sample from its maps on WebGPU with the engine's own WGSL
// (fetched from /shaders/), beside what the camera saw. Directions are picked on equal-area
// hemisphere disks (SPEC.md §1.2: r = √2 sin(θ/2)). window.tson exposes the state and a few
// actions for tests and benchmarks.

const MODEL_FILES = ['constants', 'geometry', 'torrance_sparrow', 'oren_nayar', 'lambert', 'tson', 'relight'];
const MODES = [['model', 'model (TSON relit)'], ['capture', 'nearest measured capture'], ['residual', 'residual (model − capture)']];
// viewer.wgsl's MODE values, in order.
const MODES_IN_SHADER = ['model', 'capture', 'residual', 'layer'];
const RAD = Math.PI / 180;

const $ = (id) => document.getElementById(id);
// Text set only when it changes: each change costs the page a layout.
const setText = (id, text) => { const e = $(id); if (e.textContent !== text) e.textContent = text; };

function direction(thetaDeg, phiDeg) {
  const t = thetaDeg * RAD, p = phiDeg * RAD;
  return [Math.sin(t) * Math.cos(p), Math.sin(t) * Math.sin(p), Math.max(Math.cos(t), 0)];
}

// Equal-area disk point (x right, y up, unit radius) of a direction, and back.
function project(thetaDeg, phiDeg) {
  const r = Math.SQRT2 * Math.sin(thetaDeg * RAD / 2);
  return [r * Math.cos(phiDeg * RAD), r * Math.sin(phiDeg * RAD)];
}
function unproject(x, y) {
  const r = Math.min(Math.hypot(x, y), 1);
  return { theta: 2 * Math.asin(r / Math.SQRT2) / RAD, phi: r > 0 ? Math.atan2(y, x) / RAD : 0 };
}

function angleBetween(a, b) {
  const u = direction(a.theta, a.phi), v = direction(b.theta, b.phi);
  return Math.acos(Math.min(1, Math.max(-1, u[0] * v[0] + u[1] * v[1] + u[2] * v[2])));
}

function fail(text) {
  const m = $('message');
  m.style.display = 'block';
  m.textContent = text;
}

async function fetchOk(url) {
  const r = await fetch(url, { cache: 'no-store' });
  if (!r.ok) throw new Error(`${url}: ${r.status}`);
  return r;
}

const state = {
  light: { theta: 37.4, phi: 180 },
  view: { theta: 37.4, phi: 0 },
  exposure: 2 ** 1,
  // The capture set's own geometry (distant unless its captures.json says otherwise).
  lightDistance: 0,
  cameraDistance: 0,
  mode: 'model',
  layer: null,
  info: null,
  capture: -1,
  picked: null,
};

let gpu = null;

async function setup() {
  if (!navigator.gpu) {
    fail('This page needs WebGPU, which this browser does not offer. Use a recent Chrome, Edge or Safari, or Firefox Nightly; ' +
      'on Linux start Chromium with --enable-unsafe-webgpu --enable-features=Vulkan.');
    throw new Error('no WebGPU');
  }
  const adapter = await navigator.gpu.requestAdapter();
  if (!adapter) {
    fail('WebGPU is present but no adapter was found: enable hardware acceleration, or on Linux start Chromium with --enable-unsafe-webgpu --enable-features=Vulkan.');
    throw new Error('no adapter');
  }
  const device = await adapter.requestDevice();
  const model = (await Promise.all(MODEL_FILES.map(async (n) => (await fetchOk(`/shaders/${n}.wgsl`)).text()))).join('\n');
  const viewer = await (await fetchOk('/viewer.wgsl')).text();
  const module = device.createShaderModule({ code: `${model}\n${viewer}` });
  const info = await (await fetchOk('/api/info')).json();
  state.info = info;
  $('title').textContent = `${info.width} × ${info.height} texels, ${info.captures.length} captures`;

  // Shading reads the maps: in the compute pass, which writes each texel's colour for the draw
  // to read (`drawLayout`), or in the fragment stage directly.
  const maps = GPUShaderStage.COMPUTE | GPUShaderStage.FRAGMENT;
  const layout = device.createBindGroupLayout({
    entries: [
      { binding: 0, visibility: maps, buffer: { type: 'uniform' } },
      ...[1, 2, 3, 4].map((b) => ({ binding: b, visibility: maps, buffer: { type: 'read-only-storage' } })),
      { binding: 5, visibility: GPUShaderStage.COMPUTE, buffer: { type: 'storage' } },
    ],
  });
  const drawLayout = device.createBindGroupLayout({
    entries: [
      { binding: 0, visibility: GPUShaderStage.FRAGMENT, buffer: { type: 'uniform' } },
      { binding: 6, visibility: GPUShaderStage.FRAGMENT, buffer: { type: 'read-only-storage' } },
    ],
  });
  // One pipeline per display mode (viewer.wgsl's MODE) and target format, built at first use.
  const built = new Map();
  const once = (key, make) => { if (!built.has(key)) built.set(key, make()); return built.get(key); };
  const constants = (mode) => ({ MODE: MODES_IN_SHADER.indexOf(mode) });
  const pipelines = {
    shade: (mode) => once(`shade ${mode}`, () => device.createComputePipeline({
      layout: device.createPipelineLayout({ bindGroupLayouts: [layout] }),
      compute: { module, entryPoint: 'shade_texels', constants: constants(mode) },
    })),
    draw: (format) => once(`draw ${format}`, () => device.createRenderPipeline({
      layout: device.createPipelineLayout({ bindGroupLayouts: [drawLayout] }),
      vertex: { module, entryPoint: 'vs_main' },
      fragment: { module, entryPoint: 'fs_main', targets: [{ format }] },
      primitive: { topology: 'triangle-list' },
    })),
    direct: (mode, format) => once(`direct ${mode} ${format}`, () => device.createRenderPipeline({
      layout: device.createPipelineLayout({ bindGroupLayouts: [layout] }),
      vertex: { module, entryPoint: 'vs_main' },
      fragment: { module, entryPoint: 'fs_shade', targets: [{ format }], constants: constants(mode) },
      primitive: { topology: 'triangle-list' },
    })),
  };
  const canvas = $('sample');
  const context = canvas.getContext('webgpu');
  const format = navigator.gpu.getPreferredCanvasFormat();
  context.configure({ device, format, alphaMode: 'opaque' });
  const storage = (data) => {
    const b = device.createBuffer({ size: Math.max(16, data.byteLength), usage: GPUBufferUsage.STORAGE | GPUBufferUsage.COPY_DST });
    device.queue.writeBuffer(b, 0, data);
    return b;
  };
  const colormap = new Float32Array(256 * 4);
  info.colormap.forEach((c, i) => colormap.set([c[0], c[1], c[2], 1], 4 * i));
  gpu = {
    device, layout, drawLayout, pipelines, context, canvas, format,
    shaded: device.createBuffer({ size: Math.max(16, 16 * info.width * info.height), usage: GPUBufferUsage.STORAGE }),
    uniform: device.createBuffer({ size: 80, usage: GPUBufferUsage.UNIFORM | GPUBufferUsage.COPY_DST }),
    texels: storage(new Float32Array(await (await fetchOk('/api/texels')).arrayBuffer())),
    capture: storage(new Float32Array(4)),
    layer: storage(new Float32Array(4)),
    colormap: storage(colormap),
    storage,
    captures: new Map(),
    eval: null,
  };
  rebind();
}

function rebind() {
  gpu.bindGroup = gpu.device.createBindGroup({
    layout: gpu.layout,
    entries: [gpu.uniform, gpu.texels, gpu.capture, gpu.layer, gpu.colormap, gpu.shaded].map((buffer, binding) => ({ binding, resource: { buffer } })),
  });
  gpu.drawGroup = gpu.device.createBindGroup({
    layout: gpu.drawLayout,
    entries: [{ binding: 0, resource: { buffer: gpu.uniform } }, { binding: 6, resource: { buffer: gpu.shaded } }],
  });
}

function writeUniform(targetW, targetH) {
  const info = state.info;
  const u = new ArrayBuffer(80);
  const f = new Float32Array(u), w = new Uint32Array(u);
  f.set([...direction(state.light.theta, state.light.phi), state.lightDistance], 0);
  f.set([...direction(state.view.theta, state.view.phi), state.cameraDistance], 4);
  f.set(info.size_mm, 8);
  w.set([info.width, info.height], 10);
  f.set([targetW, targetH, state.exposure], 12);
  const layer = info.layers.find((l) => l.name === state.layer);
  f.set([layer ? layer.min : 0, layer ? layer.max : 1], 16);
  gpu.device.queue.writeBuffer(gpu.uniform, 0, u);
}

// The frame into `view`: shaded per pixel where each texel covers at most one pixel, else per
// texel by the compute pass and then drawn.
function encodePass(view, format, width, height) {
  writeUniform(width, height);
  const encoder = gpu.device.createCommandEncoder();
  const direct = width <= state.info.width && height <= state.info.height;
  if (!direct) {
    const shade = encoder.beginComputePass();
    shade.setPipeline(gpu.pipelines.shade(state.mode));
    shade.setBindGroup(0, gpu.bindGroup);
    shade.dispatchWorkgroups(Math.ceil((state.info.width * state.info.height) / 64));
    shade.end();
  }
  const pass = encoder.beginRenderPass({ colorAttachments: [{ view, loadOp: 'clear', storeOp: 'store', clearValue: { r: 0, g: 0, b: 0, a: 1 } }] });
  pass.setPipeline(direct ? gpu.pipelines.direct(state.mode, format) : gpu.pipelines.draw(format));
  pass.setBindGroup(0, direct ? gpu.bindGroup : gpu.drawGroup);
  pass.draw(3);
  pass.end();
  return encoder;
}

function render() {
  if (!gpu) return;
  const c = gpu.canvas;
  gpu.device.queue.submit([encodePass(gpu.context.getCurrentTexture().createView(), gpu.format, c.width, c.height).finish()]);
  drawDisks();
  setText('status', `${state.mode === 'layer' ? `layer ${state.layer}` : state.mode}` +
    (state.capture >= 0 && state.mode !== 'model' && state.mode !== 'layer' ? `, capture ${state.capture} (${state.info.captures[state.capture].file})` : ''));
}

// The sample as RGBA8 at `scale` × `scale` pixels per texel, drawn by the canvas's own passes
// (for tests: 1 shades per pixel, more goes through the compute pass and the draw).
async function readPixels(scale = 1) {
  const [width, height] = [state.info.width * scale, state.info.height * scale];
  const texture = gpu.device.createTexture({ size: [width, height], format: 'rgba8unorm', usage: GPUTextureUsage.RENDER_ATTACHMENT | GPUTextureUsage.COPY_SRC });
  const bytesPerRow = Math.ceil(width * 4 / 256) * 256;
  const buffer = gpu.device.createBuffer({ size: bytesPerRow * height, usage: GPUBufferUsage.COPY_DST | GPUBufferUsage.MAP_READ });
  const encoder = encodePass(texture.createView(), 'rgba8unorm', width, height);
  encoder.copyTextureToBuffer({ texture }, { buffer, bytesPerRow }, [width, height]);
  gpu.device.queue.submit([encoder.finish()]);
  await buffer.mapAsync(GPUMapMode.READ);
  const mapped = new Uint8Array(buffer.getMappedRange());
  const out = new Uint8Array(width * height * 4);
  for (let y = 0; y < height; y++) out.set(mapped.subarray(y * bytesPerRow, y * bytesPerRow + width * 4), y * width * 4);
  buffer.unmap();
  texture.destroy();
  return out;
}

async function showCapture() {
  const caps = state.info.captures;
  if (caps.length === 0) {
    state.capture = -1;
    return;
  }
  let best = 0, bestCost = Infinity;
  caps.forEach((c, i) => {
    const cost = angleBetween(c.light, state.light) + angleBetween(c.view, state.view);
    if (cost < bestCost) [best, bestCost] = [i, cost];
  });
  if (best === state.capture) return;
  state.capture = best;
  if (!gpu.captures.has(best)) gpu.captures.set(best, new Float32Array(await (await fetchOk(`/api/capture/${best}`)).arrayBuffer()));
  gpu.capture.destroy();
  gpu.capture = gpu.storage(gpu.captures.get(best));
  rebind();
}

async function setMode(mode) {
  if (mode.startsWith('layer:')) {
    state.mode = 'layer';
    state.layer = mode.slice(6);
    const data = new Float32Array(await (await fetchOk(`/api/layer/${encodeURIComponent(state.layer)}`)).arrayBuffer());
    gpu.layer.destroy();
    gpu.layer = gpu.storage(data);
    rebind();
    drawLegend();
  } else {
    state.mode = mode;
    state.layer = null;
    drawLegend();
  }
  if (state.mode === 'capture' || state.mode === 'residual') await showCapture();
  $('mode').value = mode;
  render();
}

function drawLegend() {
  const c = $('legend'), g = c.getContext('2d');
  g.clearRect(0, 0, c.width, c.height);
  const layer = state.info.layers.find((l) => l.name === state.layer);
  if (!layer) {
    $('legend-readout').textContent = '';
    return;
  }
  state.info.colormap.forEach((col, i) => {
    g.fillStyle = `rgb(${col.map((v) => Math.round(v * 255)).join(',')})`;
    g.fillRect(i * c.width / 256, 0, c.width / 256 + 1, c.height);
  });
  $('legend-readout').textContent = `${layer.name}: ${layer.min.toPrecision(4)} … ${layer.max.toPrecision(4)}`;
}

// Redrawn only when its direction moved: while the light is dragged the view disk stays as it is
// (2-D canvas work shares the cores with software WebGPU).
function drawDisk(canvas, dir, marks) {
  const key = `${dir.theta} ${dir.phi} ${marks.length}`;
  if (canvas.dataset.drawn === key) return;
  canvas.dataset.drawn = key;
  const g = canvas.getContext('2d'), s = canvas.width / 2;
  g.fillStyle = '#111';
  g.fillRect(0, 0, canvas.width, canvas.height);
  g.strokeStyle = '#555';
  for (const t of [30, 60, 90]) {
    g.beginPath();
    g.arc(s, s, s * project(t, 0)[0] * 0.98, 0, 2 * Math.PI);
    g.stroke();
  }
  g.fillStyle = '#777';
  for (const m of marks) {
    const [x, y] = project(m.theta, m.phi);
    g.fillRect(s + x * s * 0.98 - 1, s - y * s * 0.98 - 1, 3, 3);
  }
  const [x, y] = project(dir.theta, dir.phi);
  g.fillStyle = '#fc4';
  g.beginPath();
  g.arc(s + x * s * 0.98, s - y * s * 0.98, 6, 0, 2 * Math.PI);
  g.fill();
}

function drawDisks() {
  const caps = state.info.captures;
  drawDisk($('light-disk'), state.light, caps.map((c) => c.light));
  drawDisk($('view-disk'), state.view, caps.map((c) => c.view));
  setText('light-readout', `θi ${state.light.theta.toFixed(1)}°  φi ${state.light.phi.toFixed(1)}°`);
  setText('view-readout', `θr ${state.view.theta.toFixed(1)}°  φr ${state.view.phi.toFixed(1)}°`);
}

function diskControl(canvas, key) {
  const set = (e) => {
    const r = canvas.getBoundingClientRect();
    const x = ((e.clientX - r.left) / r.width) * 2 - 1, y = 1 - ((e.clientY - r.top) / r.height) * 2;
    state[key] = unproject(x / 0.98, y / 0.98);
    if (state.mode === 'capture' || state.mode === 'residual') showCapture().then(render);
    else render();
  };
  canvas.addEventListener('pointerdown', (e) => { canvas.setPointerCapture(e.pointerId); set(e); });
  canvas.addEventListener('pointermove', (e) => { if (e.buttons) set(e); });
}

// The model at (light, view) pairs by shaders/eval.wgsl, the engine's own evaluation kernel.
async function evaluate(pairs, sigma, k) {
  if (!gpu.eval) {
    const model = (await Promise.all(MODEL_FILES.slice(0, 6).map(async (n) => (await fetchOk(`/shaders/${n}.wgsl`)).text()))).join('\n');
    const kernel = await (await fetchOk('/shaders/eval.wgsl')).text();
    const module = gpu.device.createShaderModule({ code: `${model}\n${kernel}` });
    gpu.eval = gpu.device.createComputePipeline({ layout: 'auto', compute: { module, entryPoint: 'eval_rows' } });
  }
  const n = pairs.length;
  const rows = new Float32Array(8 * n);
  pairs.forEach(([l, v], i) => rows.set([...direction(l.theta, l.phi), sigma, ...direction(v.theta, v.phi), k], 8 * i));
  const dev = gpu.device;
  const params = dev.createBuffer({ size: 16, usage: GPUBufferUsage.UNIFORM | GPUBufferUsage.COPY_DST });
  dev.queue.writeBuffer(params, 0, new Uint32Array([0, 0, n, 65535 * 64]));
  const rowsBuf = gpu.storage(rows);
  const out = dev.createBuffer({ size: Math.max(16, 4 * n), usage: GPUBufferUsage.STORAGE | GPUBufferUsage.COPY_SRC });
  const read = dev.createBuffer({ size: Math.max(16, 4 * n), usage: GPUBufferUsage.COPY_DST | GPUBufferUsage.MAP_READ });
  const bind = dev.createBindGroup({ layout: gpu.eval.getBindGroupLayout(0), entries: [params, rowsBuf, out].map((buffer, binding) => ({ binding, resource: { buffer } })) });
  const enc = dev.createCommandEncoder();
  const pass = enc.beginComputePass();
  pass.setPipeline(gpu.eval);
  pass.setBindGroup(0, bind);
  pass.dispatchWorkgroups(Math.ceil(n / 64));
  pass.end();
  enc.copyBufferToBuffer(out, 0, read, 0, Math.max(16, 4 * n));
  dev.queue.submit([enc.finish()]);
  await read.mapAsync(GPUMapMode.READ);
  const values = Array.from(new Float32Array(read.getMappedRange()).slice(0, n));
  read.unmap();
  return values;
}

// A texel's in-plane plot (data and model, against signed θr, for the light nearest the current
// one) and its hemisphere density graph (the model on the disk, the data as dots).
async function pickTexel(x, y) {
  const t = await (await fetchOk(`/api/texel/${x}/${y}`)).json();
  state.picked = t;
  const f = t.fitted;
  const sigma = f.sigma, k = f.k;
  const albedo = f.albedo !== undefined ? f.albedo : 0.2126 * f['albedo.R'] + 0.7152 * f['albedo.G'] + 0.0722 * f['albedo.B'];
  const scale = albedo / Math.max(1e-6, 1 - k);
  $('texel-readout').textContent = `texel (${x}, ${y}): σ ${sigma.toFixed(4)}, k ${k.toFixed(4)}, albedo ${albedo.toFixed(4)}, rms ${(f.rms ?? 0).toExponential(2)}`;
  const lights = [];
  for (const c of t.captures) if (!lights.some((l) => angleBetween(l, c.light) < 1e-6)) lights.push(c.light);
  const light = lights.reduce((a, b) => (angleBetween(a, state.light) <= angleBetween(b, state.light) ? a : b), lights[0] || state.light);
  const inPlane = (v) => {
    if (v.theta === 0) return 0;
    const d = ((v.phi - light.phi) % 360 + 540) % 360 - 180;
    if (Math.abs(d) < 0.5) return v.theta;
    if (Math.abs(Math.abs(d) - 180) < 0.5) return -v.theta;
    return null;
  };
  const data = t.captures.filter((c) => c.valid && angleBetween(c.light, light) < 1e-6).map((c) => ({ s: inPlane(c.view), v: c.value, view: c.view }));
  const thetas = Array.from({ length: 179 }, (_, i) => i - 89);
  const curve = (await evaluate(thetas.map((s) => [light, { theta: Math.abs(s), phi: s >= 0 ? light.phi : light.phi + 180 }]), sigma, k)).map((v) => v * scale);
  const c = $('in-plane'), g = c.getContext('2d');
  g.fillStyle = '#111';
  g.fillRect(0, 0, c.width, c.height);
  const pts = data.filter((d) => d.s !== null);
  const top = Math.max(1e-9, ...curve, ...pts.map((d) => d.v)) * 1.1;
  const X = (s) => ((s + 90) / 180) * c.width, Y = (v) => c.height - (v / top) * c.height;
  g.strokeStyle = '#48f';
  g.beginPath();
  thetas.forEach((s, i) => (i ? g.lineTo(X(s), Y(curve[i])) : g.moveTo(X(s), Y(curve[i]))));
  g.stroke();
  g.fillStyle = '#f55';
  for (const d of pts) g.fillRect(X(d.s) - 2, Y(d.v) - 2, 5, 5);
  g.fillStyle = '#aaa';
  g.fillText(`in plane, θi ${light.theta}°: data (red), TSON (blue)`, 4, 12);
  // The hemisphere: the model on a 40 × 40 raster, the data as dots, white = the largest.
  const n = 40, views = [];
  for (let j = 0; j < n; j++) for (let i = 0; i < n; i++) views.push(unproject(((i + 0.5) / n) * 2 - 1, 1 - ((j + 0.5) / n) * 2));
  const model = (await evaluate(views.map((v) => [light, v]), sigma, k)).map((v) => v * scale);
  const white = Math.max(1e-9, ...data.map((d) => d.v));
  const d = $('texel-disk'), h = d.getContext('2d'), cell = d.width / n;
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
  return { light, data: pts, curve: thetas.map((s, i) => [s, curve[i]]) };
}

async function refreshIfChanged() {
  try {
    const info = await (await fetchOk('/api/info')).json();
    if (info.version !== state.info.version) {
      const resized = info.width !== state.info.width || info.height !== state.info.height;
      state.info = info;
      if (resized) {
        gpu.shaded.destroy();
        gpu.shaded = gpu.device.createBuffer({ size: Math.max(16, 16 * info.width * info.height), usage: GPUBufferUsage.STORAGE });
      }
      gpu.texels.destroy();
      gpu.texels = gpu.storage(new Float32Array(await (await fetchOk('/api/texels')).arrayBuffer()));
      rebind();
      if (state.mode === 'layer') await setMode(`layer:${state.layer}`);
      render();
      state.refreshes = (state.refreshes || 0) + 1;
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
  await gpu.device.queue.onSubmittedWorkDone();
  // Two frames in flight, as a browser's frame loop keeps them: each frame is submitted before
  // the one before it is waited for.
  const start = performance.now();
  let previous = Promise.resolve();
  for (let i = 0; i < frames; i++) {
    state.light.phi = (state.light.phi + 3) % 360;
    render();
    const done = gpu.device.queue.onSubmittedWorkDone();
    await previous;
    previous = done;
  }
  await previous;
  const fps = frames / ((performance.now() - start) / 1000);
  c.width = w;
  c.height = h;
  c.style.width = c.style.height = '';
  state.light = light;
  render();
  return fps;
}

async function main() {
  await setup();
  const select = $('mode');
  for (const [value, text] of MODES) select.add(new Option(text, value));
  for (const l of state.info.layers) select.add(new Option(`map: ${l.name}`, `layer:${l.name}`));
  select.addEventListener('change', () => setMode(select.value));
  const exposure = $('exposure');
  const setExposure = () => {
    state.exposure = 2 ** Number(exposure.value);
    $('exposure-value').textContent = `×${state.exposure.toFixed(2)}`;
    render();
  };
  exposure.addEventListener('input', setExposure);
  for (const [id, key] of [['light-distance', 'lightDistance'], ['camera-distance', 'cameraDistance']]) {
    $(id).addEventListener('change', (e) => { state[key] = Math.max(0, Number(e.target.value) || 0); render(); });
  }
  $('light-distance').value = state.lightDistance = state.info.light_distance_mm || 0;
  $('camera-distance').value = state.cameraDistance = state.info.camera_distance_mm || 0;
  diskControl($('light-disk'), 'light');
  diskControl($('view-disk'), 'view');
  gpu.canvas.addEventListener('click', (e) => {
    const r = gpu.canvas.getBoundingClientRect();
    const x = Math.min(state.info.width - 1, Math.floor(((e.clientX - r.left) / r.width) * state.info.width));
    const y = Math.min(state.info.height - 1, Math.floor(((e.clientY - r.top) / r.height) * state.info.height));
    pickTexel(x, y).catch((err) => console.error(err.message));
  });
  setExposure();
  setInterval(refreshIfChanged, 1000);
}

window.tson = { state, render, readPixels, setMode, pickTexel, benchmark, project, unproject, ready: main() };
window.tson.ready.catch((e) => { if (!$('message').textContent) fail(`The viewer could not start: ${e.message}`); });
