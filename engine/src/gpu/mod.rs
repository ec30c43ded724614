//! The one owner of the GPU device, and the kernels' host side (one file per kernel, beside the
//! WGSL it runs: `eval` ↔ `shaders/eval.wgsl`, `grid` ↔ `shaders/grid.wgsl`).
//!
//! Vulkan only: lavapipe (Mesa's software Vulkan) on machines without a GPU, the vendor's driver
//! elsewhere. The device is created with the adapter's own limits (the defaults cap buffers at
//! 256 MiB), and every kernel tiles its work under `max_binding_bytes` and 65535 workgroups per
//! dispatch dimension.

pub mod adapter;
pub mod eon_fit;
pub mod eval;
pub mod fit;
pub mod ggx_fit;
pub mod grid;
pub mod peak;
pub mod per_texel;
pub mod render;
pub mod shaders;

use std::collections::HashMap;
use std::sync::{mpsc, Arc, Mutex};

use crate::{Error, Result};

/// Workgroup size of every kernel: a multiple of every subgroup width we run on (8 on lavapipe,
/// 32 or 64 on GPUs). The shaders' `@workgroup_size(64)` must match.
pub const WORKGROUP_SIZE: u32 = 64;

/// A batched kernel's input per tile on a software adapter (`GpuContext::tile_bytes`).
const HOST_TILE_BYTES: u64 = 64 << 20;

/// The message for a machine without a Vulkan driver.
pub const NO_ADAPTER_HELP: &str = "no Vulkan GPU adapter found. Install a Vulkan driver \
(on Debian/Ubuntu without a GPU: `apt-get install mesa-vulkan-drivers libvulkan1`, which provides \
the lavapipe software rasterizer), or run with `--backend cpu`";

/// How a kernel uses one buffer binding.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Binding {
    Uniform,
    Read,
    ReadWrite,
}

/// A compiled compute pipeline with its group-0 layout.
pub struct Kernel {
    pub pipeline: wgpu::ComputePipeline,
    pub bind_group_layout: wgpu::BindGroupLayout,
    /// Whether it has been run once so that the driver compiles its machine code
    /// (`CompiledFit::warm_up`).
    pub(crate) warmed_up: std::sync::atomic::AtomicBool,
}

impl Kernel {
    /// A bind group of `buffers`, binding i = buffers[i], and one dispatch of it, recorded in a new encoder.
    pub fn dispatch(
        &self,
        ctx: &GpuContext,
        buffers: &[&wgpu::Buffer],
        workgroups: (u32, u32, u32),
    ) -> wgpu::CommandEncoder {
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry { binding: i as u32, resource: b.as_entire_binding() })
            .collect();
        let bind_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &self.bind_group_layout,
            entries: &entries,
        });
        let mut encoder = ctx.device.create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &bind_group, &[]);
            pass.dispatch_workgroups(workgroups.0, workgroups.1, workgroups.2);
        }
        encoder
    }
}

pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
    /// Compiled kernels by name: drivers compile at the first dispatch, which for the unrolled
    /// fit kernels is slow, so each kernel is built once per context.
    kernels: Mutex<HashMap<String, Arc<Kernel>>>,
    /// The adapter runs on the host (lavapipe): kernel buffers are mapped directly.
    host_memory: bool,
    /// Filled buffers handed back by the tiles that used them, for the next tile to fill again.
    recycled: Mutex<Recycled>,
}

/// The buffers `buffer_filled` may fill again, kept only while a `Recycling` scope is open.
#[derive(Default)]
struct Recycled {
    scopes: usize,
    /// Each with the label it was asked for under: a tile's values, weights and per-fit
    /// constants differ in size, and each is filled again only as what it was.
    free: Vec<(String, wgpu::Buffer)>,
}

/// While it lives, the buffers that `buffer_filled` gives are handed back when dropped and filled
/// again by the next call under the same label that fits in one (`GpuContext::recycling`); the
/// last scope to close frees them, so that a long-lived context holds none between batches.
pub struct Recycling<'a>(&'a GpuContext);

impl Drop for Recycling<'_> {
    fn drop(&mut self) {
        let mut recycled = self.0.recycled.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        recycled.scopes -= 1;
        if recycled.scopes == 0 {
            recycled.free.clear();
        }
    }
}

/// A buffer that `buffer_filled` wrote: a `wgpu::Buffer` (through `Deref`), handed back to its
/// context for refilling when dropped inside a `Recycling` scope.
pub struct Filled<'a> {
    buffer: Option<wgpu::Buffer>,
    label: String,
    ctx: &'a GpuContext,
}

impl std::ops::Deref for Filled<'_> {
    type Target = wgpu::Buffer;
    fn deref(&self) -> &wgpu::Buffer {
        self.buffer.as_ref().expect("held until dropped")
    }
}

impl Drop for Filled<'_> {
    fn drop(&mut self) {
        let buffer = self.buffer.take().expect("held until dropped");
        let mut recycled = self.ctx.recycled.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if recycled.scopes > 0 && buffer.usage().contains(wgpu::BufferUsages::MAP_WRITE) {
            recycled.free.push((std::mem::take(&mut self.label), buffer));
        }
    }
}

impl GpuContext {
    /// Opens the Vulkan adapter `adapter::open` chooses (a discrete GPU first, or `TSON_ADAPTER`'s).
    pub fn new() -> Result<Self> {
        pollster::block_on(Self::new_async())
    }

    async fn new_async() -> Result<Self> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = wgpu::Backends::VULKAN;
        let instance = wgpu::Instance::new(desc);
        let adapter = adapter::open(&instance).await?;
        let limits = adapter.limits();
        let info = adapter.get_info();
        // A software adapter's "device memory" is host memory: buffers the kernels read can be
        // mapped and written in place, saving wgpu's staging copy (and its zeroing) per upload.
        let host_memory = info.device_type == wgpu::DeviceType::Cpu
            && adapter.features().contains(wgpu::Features::MAPPABLE_PRIMARY_BUFFERS);
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("tson"),
                required_features: if host_memory {
                    wgpu::Features::MAPPABLE_PRIMARY_BUFFERS
                } else {
                    wgpu::Features::empty()
                },
                required_limits: limits.clone(),
                experimental_features: wgpu::ExperimentalFeatures::disabled(),
                memory_hints: wgpu::MemoryHints::Performance,
                trace: wgpu::Trace::Off,
            })
            .await
            .map_err(|e| Error::Gpu(format!("cannot open the device: {e}")))?;
        Ok(GpuContext {
            device,
            queue,
            info,
            limits,
            host_memory,
            kernels: Mutex::default(),
            recycled: Mutex::default(),
        })
    }

    /// One line naming the adapter, for `--verbose` and reports.
    pub fn describe(&self) -> String {
        let i = &self.info;
        format!(
            "{} ({:?}, {:?}, driver {} {}; max storage binding {} MiB)",
            i.name,
            i.device_type,
            i.backend,
            i.driver,
            i.driver_info,
            self.max_binding_bytes() >> 20
        )
    }

    /// Whether the adapter runs on the host and its buffers are mapped in place (a software
    /// adapter such as lavapipe).
    pub fn host_memory(&self) -> bool {
        self.host_memory
    }

    /// The largest storage buffer one binding may hold.
    pub fn max_binding_bytes(&self) -> u64 {
        self.limits.max_storage_buffer_binding_size.min(self.limits.max_buffer_size)
    }

    /// The most bytes of input one tile of a batched kernel holds: a binding's worth on a GPU, so
    /// that each dispatch fills it; on a software adapter, whose buffers are host memory that each
    /// tile fills again (`recycling`), `HOST_TILE_BYTES`, which its cores fill as well, so that
    /// less memory is held and first touched.
    pub fn tile_bytes(&self) -> u64 {
        if self.host_memory {
            self.max_binding_bytes().min(HOST_TILE_BYTES)
        } else {
            self.max_binding_bytes()
        }
    }

    /// A dispatch of at least `invocations` in 2-D, under the per-dimension workgroup limit.
    /// Returns (x, y, row_stride); the shader's linear index is `id.x + id.y * row_stride`.
    pub fn dispatch_2d(&self, invocations: u32) -> (u32, u32, u32) {
        let groups = invocations.div_ceil(WORKGROUP_SIZE).max(1);
        let max = self.limits.max_compute_workgroups_per_dimension.max(1);
        if groups <= max {
            return (groups, 1, groups * WORKGROUP_SIZE);
        }
        let y = groups.div_ceil(max);
        let x = groups.div_ceil(y);
        (x, y, x * WORKGROUP_SIZE)
    }

    /// The kernel `name`, compiled from `source()` on first use and cached for the context's life.
    pub fn kernel(
        &self,
        name: &str,
        source: impl FnOnce() -> String,
        entry_point: &str,
        bindings: &[Binding],
    ) -> Result<Arc<Kernel>> {
        if let Some(k) = self.kernels.lock().unwrap().get(name) {
            return Ok(k.clone());
        }
        let kernel = Arc::new(self.compute_pipeline(name, &source(), entry_point, bindings)?);
        self.kernels.lock().unwrap().insert(name.to_string(), kernel.clone());
        Ok(kernel)
    }

    /// Compiles `source` and builds a compute pipeline whose group 0 has `bindings` (binding i is
    /// `bindings[i]`), turning validation errors into `Error::Gpu`. The layout is explicit: an
    /// automatic one silently drops bindings the compiler finds unused, and the bind group then fails.
    pub fn compute_pipeline(
        &self,
        label: &str,
        source: &str,
        entry_point: &str,
        bindings: &[Binding],
    ) -> Result<Kernel> {
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = self.device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(label),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let entries: Vec<wgpu::BindGroupLayoutEntry> = bindings
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupLayoutEntry {
                binding: i as u32,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: match b {
                        Binding::Uniform => wgpu::BufferBindingType::Uniform,
                        Binding::Read => wgpu::BufferBindingType::Storage { read_only: true },
                        Binding::ReadWrite => wgpu::BufferBindingType::Storage { read_only: false },
                    },
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            })
            .collect();
        let bind_group_layout = self
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some(label), entries: &entries });
        let layout = self.device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(label),
            bind_group_layouts: &[Some(&bind_group_layout)],
            immediate_size: 0,
        });
        let pipeline = self.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(label),
            layout: Some(&layout),
            module: &module,
            entry_point: Some(entry_point),
            compilation_options: Default::default(),
            cache: None,
        });
        match pollster::block_on(scope.pop()) {
            Some(e) => Err(Error::Gpu(format!("{label}: {e}"))),
            None => Ok(Kernel { pipeline, bind_group_layout, warmed_up: Default::default() }),
        }
    }

    /// Copies `size` bytes of `buffer` (an `output_buffer`) back to the host.
    pub fn read_buffer(&self, encoder: wgpu::CommandEncoder, buffer: &wgpu::Buffer, size: u64) -> Result<Vec<u8>> {
        self.read_output(encoder, buffer, size, |bytes| bytes.to_vec())
    }

    /// A buffer to read results back through.
    pub fn staging_buffer(&self, size: u64) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// Submits `encoder` plus a copy of `size` bytes of `buffer` into `staging`, waits, and hands
    /// the mapped bytes to `f` without copying them again.
    pub fn read_with<R>(
        &self,
        mut encoder: wgpu::CommandEncoder,
        buffer: &wgpu::Buffer,
        staging: &wgpu::Buffer,
        size: u64,
        f: impl FnOnce(&[u8]) -> R,
    ) -> Result<R> {
        encoder.copy_buffer_to_buffer(buffer, 0, staging, 0, size);
        self.submit_and_map(encoder, staging, size, f)
    }

    /// A storage buffer that a kernel writes and the host reads back (`read_output`): on a
    /// software adapter mappable itself, so that no staging copy is made.
    pub fn output_buffer(&self, label: &str, size: u64) -> wgpu::Buffer {
        let usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST;
        let usage = if self.host_memory { usage | wgpu::BufferUsages::MAP_READ } else { usage };
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage,
            mapped_at_creation: false,
        })
    }

    /// Submits `encoder`, waits, and hands the first `size` bytes of `buffer` (an `output_buffer`)
    /// to `f`: mapped in place where the buffer is mappable, else through a staging copy.
    pub fn read_output<R>(
        &self,
        encoder: wgpu::CommandEncoder,
        buffer: &wgpu::Buffer,
        size: u64,
        f: impl FnOnce(&[u8]) -> R,
    ) -> Result<R> {
        if buffer.usage().contains(wgpu::BufferUsages::MAP_READ) {
            return self.submit_and_map(encoder, buffer, size, f);
        }
        self.read_with(encoder, buffer, &self.staging_buffer(size), size, f)
    }

    fn submit_and_map<R>(
        &self,
        encoder: wgpu::CommandEncoder,
        mappable: &wgpu::Buffer,
        size: u64,
        f: impl FnOnce(&[u8]) -> R,
    ) -> Result<R> {
        self.queue.submit([encoder.finish()]);
        let slice = mappable.slice(..size);
        let (tx, rx) = mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Gpu(format!("waiting for the device: {e}")))?;
        rx.recv()
            .map_err(|_| Error::Gpu("readback never completed".into()))?
            .map_err(|e| Error::Gpu(format!("mapping the readback buffer: {e}")))?;
        let result = {
            let view = slice.get_mapped_range().map_err(|e| Error::Gpu(format!("{e}")))?;
            f(&view)
        };
        mappable.unmap();
        Ok(result)
    }

    pub fn storage_buffer(&self, label: &str, size: u64) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// A buffer of `size` bytes (at least) whose first `size` bytes `fill` writes while it is
    /// mapped, one piece at a time: one copy of the data, where `buffer_with` takes two (into a
    /// staging area, then into the buffer). `fill` must write every one of them. Inside a
    /// `recycling` scope on a software adapter, a buffer handed back by an earlier tile under the
    /// same label is mapped and filled again where one is large enough: a new one is zeroed by
    /// wgpu, which faults it in page by page, a used one is neither.
    pub fn buffer_filled(
        &self,
        label: &str,
        size: u64,
        usage: wgpu::BufferUsages,
        fill: impl FnOnce(&mut wgpu::BufferViewMut),
    ) -> Filled<'_> {
        let size = size.max(4).next_multiple_of(wgpu::COPY_BUFFER_ALIGNMENT);
        let usage = if self.host_memory { usage | wgpu::BufferUsages::MAP_WRITE } else { usage };
        let buffer = self.recycled_mapped(label, size, usage).unwrap_or_else(|| {
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage,
                mapped_at_creation: true,
            })
        });
        {
            let mut view = buffer.slice(..size).get_mapped_range_mut().expect("mapped");
            fill(&mut view);
        }
        buffer.unmap();
        Filled { buffer: Some(buffer), label: label.to_string(), ctx: self }
    }

    /// The smallest buffer handed back under `label`, of `usage` and at least `size` bytes, its
    /// first `size` bytes mapped for writing; None where there is none, those under `label` then
    /// freed (too small: a batch's first tile is its largest).
    fn recycled_mapped(&self, label: &str, size: u64, usage: wgpu::BufferUsages) -> Option<wgpu::Buffer> {
        let buffer = {
            let mut recycled = self.recycled.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            let free = &mut recycled.free;
            let fits = |(l, b): &(String, wgpu::Buffer)| l == label && b.usage() == usage && b.size() >= size;
            match (0..free.len()).filter(|&i| fits(&free[i])).min_by_key(|&i| free[i].1.size()) {
                Some(i) => free.swap_remove(i).1,
                None => {
                    free.retain(|(l, _)| l != label);
                    return None;
                }
            }
        };
        let (tx, rx) = mpsc::channel();
        buffer.slice(..size).map_async(wgpu::MapMode::Write, move |r| {
            let _ = tx.send(r);
        });
        // The tile that used it has been read back: nothing waits on it but the mapping.
        let polled = self.device.poll(wgpu::PollType::wait_indefinitely()).is_ok();
        (polled && rx.recv().is_ok_and(|r| r.is_ok())).then_some(buffer)
    }

    /// A scope in which the buffers `buffer_filled` gives are filled again once dropped (a
    /// batch's tiles, one after another); nested scopes share one pool.
    pub fn recycling(&self) -> Recycling<'_> {
        self.recycled.lock().unwrap_or_else(std::sync::PoisonError::into_inner).scopes += 1;
        Recycling(self)
    }

    pub fn buffer_with(&self, label: &str, contents: &[u8], usage: wgpu::BufferUsages) -> wgpu::Buffer {
        use wgpu::util::DeviceExt;
        self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some(label), contents, usage })
    }
}

/// One row of a mapped view, for a thread to fill.
pub(crate) struct MappedRow<'a>(pub wgpu::WriteOnly<'a, [u8]>);

// SAFETY: a `WriteOnly<[u8]>` is an exclusive pointer to bytes, as `&mut [u8]` is, which is
// Send; wgpu-types 30 only implements Send for sized targets (`impl<T: Send>`), an oversight
// for slices. The rows of `write_rows` are disjoint and live no longer than the mapping.
unsafe impl Send for MappedRow<'_> {}

/// The first `rows` rows of `row_bytes` bytes of a mapped view, as disjoint slices that threads
/// can fill at once.
pub(crate) fn write_rows<'a>(view: &'a mut wgpu::BufferViewMut, row_bytes: usize, rows: usize) -> Vec<MappedRow<'a>> {
    let mut rest = view.slice(..row_bytes * rows);
    let mut out = Vec::with_capacity(rows);
    for _ in 0..rows {
        let (row, tail) = rest.split_at(row_bytes);
        out.push(MappedRow(row));
        rest = tail;
    }
    out
}
