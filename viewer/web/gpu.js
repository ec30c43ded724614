// The page's WebGPU side: the device, the shader built from the engine's own WGSL, the pipelines,
// the buffers (maps, capture, layer, colour map), a frame drawn or read back, and the engine's
// evaluation kernel for the texel plots. What to draw comes in as the viewer's state, read afresh
// on every frame.

import { fetchPageShader, fetchShader } from './api.js';
import { direction } from './hemisphere.js';
import { atCapture, residualScale } from './state.js';

// The model's files of shaders/ (the engine's gpu::shaders::MODEL_FILES).
const MODEL_FILES = ['constants', 'geometry', 'torrance_sparrow', 'oren_nayar', 'lambert', 'tson'];
// The model relit per texel, which viewer.wgsl calls.
const RELIGHT_FILE = 'relight';
// viewer.wgsl's MODE values, in order.
const MODES_IN_SHADER = ['model', 'capture', 'residual', 'layer'];

// Thrown where the browser cannot run the page: its message, shown as it stands, says what to do.
export class WebGpuMissing extends Error {}

export async function openDevice() {
  // Browsers offer WebGPU to secure contexts only, which plain HTTP to another machine (tson view
  // --bind) is not.
  if (!navigator.gpu && !window.isSecureContext) {
    throw new WebGpuMissing(`Browsers offer WebGPU only to secure pages, and ${location.origin} is plain HTTP to another machine. ` +
      'Reach the viewer through an SSH tunnel instead (tson view without --bind there, ssh -L 8765:127.0.0.1:8765 HOST here, then http://localhost:8765/), ' +
      `or start Chromium with --unsafely-treat-insecure-origin-as-secure=${location.origin}.`);
  }
  if (!navigator.gpu) {
    throw new WebGpuMissing('This page needs WebGPU, which this browser does not offer. Use a recent Chrome, Edge or Safari, or Firefox Nightly; ' +
      'on Linux start Chromium with --enable-unsafe-webgpu --enable-features=Vulkan.');
  }
  const adapter = await navigator.gpu.requestAdapter();
  if (!adapter) {
    throw new WebGpuMissing('WebGPU is present but no adapter was found: enable hardware acceleration, or on Linux start Chromium with --enable-unsafe-webgpu --enable-features=Vulkan.');
  }
  return adapter.requestDevice();
}

const sources = async (names) => (await Promise.all(names.map(fetchShader))).join('\n');

// viewer.wgsl after the model and relight.wgsl, as the server has them.
export async function pageShader(device) {
  const model = await sources([...MODEL_FILES, RELIGHT_FILE]);
  const viewer = await fetchPageShader();
  return device.createShaderModule({ code: `${model}\n${viewer}` });
}

export class Renderer {
  // `module` from pageShader; `texels` from /api/texels for `info`'s maps.
  constructor(device, module, canvas, info, texels) {
    this.device = device;
    // Shading reads the maps: in the compute pass, which writes each texel's colour for the draw
    // to read (`drawLayout`), or in the fragment stage directly.
    const maps = GPUShaderStage.COMPUTE | GPUShaderStage.FRAGMENT;
    this.layout = device.createBindGroupLayout({
      entries: [
        { binding: 0, visibility: maps, buffer: { type: 'uniform' } },
        ...[1, 2, 3, 4].map((b) => ({ binding: b, visibility: maps, buffer: { type: 'read-only-storage' } })),
        { binding: 5, visibility: GPUShaderStage.COMPUTE, buffer: { type: 'storage' } },
      ],
    });
    this.drawLayout = device.createBindGroupLayout({
      entries: [
        { binding: 0, visibility: GPUShaderStage.FRAGMENT, buffer: { type: 'uniform' } },
        { binding: 6, visibility: GPUShaderStage.FRAGMENT, buffer: { type: 'read-only-storage' } },
      ],
    });
    this.pipelines = this.#pipelines(module);
    this.canvas = canvas;
    this.context = canvas.getContext('webgpu');
    this.format = navigator.gpu.getPreferredCanvasFormat();
    this.context.configure({ device, format: this.format, alphaMode: 'opaque' });
    [this.width, this.height] = [info.width, info.height];
    this.shaded = this.#shadedBuffer();
    this.uniform = device.createBuffer({ size: 80, usage: GPUBufferUsage.UNIFORM | GPUBufferUsage.COPY_DST });
    this.texels = this.#storage(texels);
    this.capture = this.#storage(new Float32Array(4));
    this.layer = this.#storage(new Float32Array(4));
    this.colormap = this.#storage(new Float32Array(256 * 4));
    this.setColours(info.colormap.map((c) => c.map((v) => Math.round(v * 255))));
    // The evaluation kernel's pipeline, built when a texel is first picked.
    this.evalPipeline = null;
    this.#rebind();
  }

  // One pipeline per display mode (viewer.wgsl's MODE) and target format, built at first use.
  #pipelines(module) {
    const device = this.device;
    const built = new Map();
    const once = (key, make) => { if (!built.has(key)) built.set(key, make()); return built.get(key); };
    const constants = (mode) => ({ MODE: MODES_IN_SHADER.indexOf(mode) });
    return {
      shade: (mode) => once(`shade ${mode}`, () => device.createComputePipeline({
        layout: device.createPipelineLayout({ bindGroupLayouts: [this.layout] }),
        compute: { module, entryPoint: 'shade_texels', constants: constants(mode) },
      })),
      draw: (format) => once(`draw ${format}`, () => device.createRenderPipeline({
        layout: device.createPipelineLayout({ bindGroupLayouts: [this.drawLayout] }),
        vertex: { module, entryPoint: 'vs_main' },
        fragment: { module, entryPoint: 'fs_main', targets: [{ format }] },
        primitive: { topology: 'triangle-list' },
      })),
      direct: (mode, format) => once(`direct ${mode} ${format}`, () => device.createRenderPipeline({
        layout: device.createPipelineLayout({ bindGroupLayouts: [this.layout] }),
        vertex: { module, entryPoint: 'vs_main' },
        fragment: { module, entryPoint: 'fs_shade', targets: [{ format }], constants: constants(mode) },
        primitive: { topology: 'triangle-list' },
      })),
    };
  }

  #storage(data) {
    const b = this.device.createBuffer({ size: Math.max(16, data.byteLength), usage: GPUBufferUsage.STORAGE | GPUBufferUsage.COPY_DST });
    this.device.queue.writeBuffer(b, 0, data);
    return b;
  }

  // Each texel's colour, written by the compute pass for the draw.
  #shadedBuffer() {
    return this.device.createBuffer({ size: Math.max(16, 16 * this.width * this.height), usage: GPUBufferUsage.STORAGE });
  }

  // Again after any buffer is replaced: a bind group holds the buffers it was made with.
  #rebind() {
    this.bindGroup = this.device.createBindGroup({
      layout: this.layout,
      entries: [this.uniform, this.texels, this.capture, this.layer, this.colormap, this.shaded].map((buffer, binding) => ({ binding, resource: { buffer } })),
    });
    this.drawGroup = this.device.createBindGroup({
      layout: this.drawLayout,
      entries: [{ binding: 0, resource: { buffer: this.uniform } }, { binding: 6, resource: { buffer: this.shaded } }],
    });
  }

  // The maps refitted: `info` and `texels` as the server has them now.
  setMaps(info, texels) {
    if (info.width !== this.width || info.height !== this.height) {
      [this.width, this.height] = [info.width, info.height];
      this.shaded.destroy();
      this.shaded = this.#shadedBuffer();
    }
    this.texels.destroy();
    this.texels = this.#storage(texels);
    this.#rebind();
  }

  // A capture from /api/capture/N, for the capture and residual modes.
  setCapture(data) {
    this.capture.destroy();
    this.capture = this.#storage(data);
    this.#rebind();
  }

  // The layer mode's 256 colours, RGB in 0–255: the colour map, or a coded layer's colours by code.
  setColours(colours) {
    const table = new Float32Array(256 * 4);
    for (let i = 0; i < 256; i++) {
      const c = colours[i] || [128, 128, 128];
      table.set([c[0] / 255, c[1] / 255, c[2] / 255, 1], 4 * i);
    }
    this.device.queue.writeBuffer(this.colormap, 0, table);
  }

  // A map's layer from /api/layer/NAME, for the layer mode.
  setLayer(data) {
    this.layer.destroy();
    this.layer = this.#storage(data);
    this.#rebind();
  }

  // viewer.wgsl's ViewParams.
  #writeUniform(state, targetW, targetH) {
    const info = state.info;
    const u = new ArrayBuffer(80);
    const f = new Float32Array(u), w = new Uint32Array(u);
    f.set([...direction(state.light.theta, state.light.phi), state.lightDistance], 0);
    f.set([...direction(state.view.theta, state.view.phi), state.cameraDistance], 4);
    f.set(info.size_mm, 8);
    w.set([info.width, info.height], 10);
    f.set([targetW, targetH, state.exposure], 12);
    const layer = info.layers.find((l) => l.name === state.layer);
    const flags = (atCapture() ? 1 : 0) | (layer && layer.negative_undefined ? 2 : 0) | (layer && layer.kind === 'codes' ? 4 : 0);
    w.set([flags], 15);
    f.set([layer && layer.min !== null ? layer.min : 0, layer && layer.max !== null ? layer.max : 1, residualScale()], 16);
    this.device.queue.writeBuffer(this.uniform, 0, u);
  }

  // The frame into `view`: shaded per pixel where each texel covers at most one pixel, else per
  // texel by the compute pass and then drawn.
  #encodeFrame(state, view, format, width, height) {
    this.#writeUniform(state, width, height);
    const encoder = this.device.createCommandEncoder();
    const direct = width <= state.info.width && height <= state.info.height;
    if (!direct) {
      const shade = encoder.beginComputePass();
      shade.setPipeline(this.pipelines.shade(state.mode));
      shade.setBindGroup(0, this.bindGroup);
      shade.dispatchWorkgroups(Math.ceil((state.info.width * state.info.height) / 64));
      shade.end();
    }
    const pass = encoder.beginRenderPass({ colorAttachments: [{ view, loadOp: 'clear', storeOp: 'store', clearValue: { r: 0, g: 0, b: 0, a: 1 } }] });
    pass.setPipeline(direct ? this.pipelines.direct(state.mode, format) : this.pipelines.draw(format));
    pass.setBindGroup(0, direct ? this.bindGroup : this.drawGroup);
    pass.draw(3);
    pass.end();
    return encoder;
  }

  drawCanvas(state) {
    const c = this.canvas;
    this.device.queue.submit([this.#encodeFrame(state, this.context.getCurrentTexture().createView(), this.format, c.width, c.height).finish()]);
  }

  // The sample as RGBA8 at `scale` × `scale` pixels per texel, drawn by the canvas's own passes
  // (for tests: 1 shades per pixel, more goes through the compute pass and the draw).
  readPixels(state, scale = 1) {
    return this.readFrame(state, state.info.width * scale, state.info.height * scale);
  }

  // The sample as RGBA8 at `width` × `height` pixels, drawn as the canvas is.
  async readFrame(state, width, height) {
    const texture = this.device.createTexture({ size: [width, height], format: 'rgba8unorm', usage: GPUTextureUsage.RENDER_ATTACHMENT | GPUTextureUsage.COPY_SRC });
    const bytesPerRow = Math.ceil(width * 4 / 256) * 256;
    const buffer = this.device.createBuffer({ size: bytesPerRow * height, usage: GPUBufferUsage.COPY_DST | GPUBufferUsage.MAP_READ });
    const encoder = this.#encodeFrame(state, texture.createView(), 'rgba8unorm', width, height);
    encoder.copyTextureToBuffer({ texture }, { buffer, bytesPerRow }, [width, height]);
    this.device.queue.submit([encoder.finish()]);
    await buffer.mapAsync(GPUMapMode.READ);
    const mapped = new Uint8Array(buffer.getMappedRange());
    const out = new Uint8Array(width * height * 4);
    for (let y = 0; y < height; y++) out.set(mapped.subarray(y * bytesPerRow, y * bytesPerRow + width * 4), y * width * 4);
    buffer.unmap();
    texture.destroy();
    return out;
  }

  // Resolves when the GPU has finished everything submitted so far.
  workDone() {
    return this.device.queue.onSubmittedWorkDone();
  }

  // The model at (light, view) pairs by shaders/eval.wgsl, the engine's own evaluation kernel.
  async evaluate(pairs, sigma, k) {
    const dev = this.device;
    if (!this.evalPipeline) {
      const model = await sources(MODEL_FILES);
      const kernel = await fetchShader('eval');
      const module = dev.createShaderModule({ code: `${model}\n${kernel}` });
      this.evalPipeline = dev.createComputePipeline({ layout: 'auto', compute: { module, entryPoint: 'eval_rows' } });
    }
    const n = pairs.length;
    const rows = new Float32Array(8 * n);
    pairs.forEach(([l, v], i) => rows.set([...direction(l.theta, l.phi), sigma, ...direction(v.theta, v.phi), k], 8 * i));
    const params = dev.createBuffer({ size: 16, usage: GPUBufferUsage.UNIFORM | GPUBufferUsage.COPY_DST });
    dev.queue.writeBuffer(params, 0, new Uint32Array([0, 0, n, 65535 * 64]));
    const rowsBuf = this.#storage(rows);
    const out = dev.createBuffer({ size: Math.max(16, 4 * n), usage: GPUBufferUsage.STORAGE | GPUBufferUsage.COPY_SRC });
    const read = dev.createBuffer({ size: Math.max(16, 4 * n), usage: GPUBufferUsage.COPY_DST | GPUBufferUsage.MAP_READ });
    const bind = dev.createBindGroup({ layout: this.evalPipeline.getBindGroupLayout(0), entries: [params, rowsBuf, out].map((buffer, binding) => ({ binding, resource: { buffer } })) });
    const enc = dev.createCommandEncoder();
    const pass = enc.beginComputePass();
    pass.setPipeline(this.evalPipeline);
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
}
