//! The ray-reordering measurement (`neelab bench --ceiling`; docs/benchmarks.md, "Ray
//! reordering"): one wave of incoherent rays — the first bounce of `samples` samples per pixel,
//! made as the integrator makes them — traced in the integrator's order and after a counting
//! sort by a coherence key, the sort's own cost measured beside them
//! (shaders/reorder_bench.comp.glsl). A measurement of the device, not part of rendering:
//! nothing here touches the accumulation.
use super::{RenderError, Renderer};
use crate::gpu_types::{
    GpuCounters, GpuPassConstants, GpuQueuedRay, GpuReorderArgs, REORDER_KEY_BITS, REORDER_KEY_DIRECTION_FIRST,
    REORDER_KEY_ORIGIN_FIRST,
};
use crate::render::settings::{RenderSettings, TraceBackend};
use crate::render::variants::VariantKey;
use crate::vk::{Buffer, BufferUsage, MemoryLocation};
use glam::Vec3;
use std::time::Duration;

const ENTRY: &str = "reorder_bench.comp.glsl";
/// The fewest key bits: the prefix sum gives each of its 64 invocations a run of bins.
pub const MIN_KEY_BITS: u32 = 6;
/// Width of the launches of the one-ray-per-invocation kernels (histogram, scatter).
const LINEAR_WIDTH: u32 = 1024;

/// What the rays are sorted by (shaders/reorder_bench.comp.glsl, `coherence_key`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoherenceKey {
    /// Direction octant, direction within it (6 bits), then the origin's Morton code (7 bits).
    DirectionFirst,
    /// The origin's Morton code (12 bits), then octant and one bit of direction.
    OriginFirst,
}

impl CoherenceKey {
    pub const ALL: [CoherenceKey; 2] = [CoherenceKey::DirectionFirst, CoherenceKey::OriginFirst];

    pub fn name(self) -> &'static str {
        match self {
            CoherenceKey::DirectionFirst => "direction-first",
            CoherenceKey::OriginFirst => "origin-first",
        }
    }

    fn gpu_value(self) -> u32 {
        match self {
            CoherenceKey::DirectionFirst => REORDER_KEY_DIRECTION_FIRST,
            CoherenceKey::OriginFirst => REORDER_KEY_ORIGIN_FIRST,
        }
    }
}

/// One wave, each phase the fastest of the repeats (device time where there are timestamps).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReorderMeasurement {
    /// Rays in the wave (pixels × samples), and those traced (the rest had no camera hit).
    pub wave: u64,
    pub rays: u64,
    /// Tracing the wave in the integrator's order.
    pub ordered: Duration,
    /// Tracing the sorted wave.
    pub sorted: Duration,
    /// The sort: bins cleared, histogram, prefix sum, scatter.
    pub sort: Duration,
}

impl ReorderMeasurement {
    fn rate(&self, seconds: f64) -> f64 {
        self.rays as f64 / seconds.max(1e-12)
    }
    pub fn ordered_rays_per_second(&self) -> f64 {
        self.rate(self.ordered.as_secs_f64())
    }
    pub fn sorted_rays_per_second(&self) -> f64 {
        self.rate(self.sorted.as_secs_f64())
    }
    /// Sorted, the sort's cost included.
    pub fn net_rays_per_second(&self) -> f64 {
        self.rate(self.sorted.as_secs_f64() + self.sort.as_secs_f64())
    }
}

fn device_buffer(r: &Renderer, bytes: u64, name: &str) -> Result<Buffer, RenderError> {
    Ok(Buffer::new(
        &r.device,
        bytes,
        BufferUsage::STORAGE_BUFFER | BufferUsage::TRANSFER_DST | BufferUsage::TRANSFER_SRC,
        MemoryLocation::GpuOnly,
        name,
    )?)
}

impl Renderer {
    /// Measures one wave of `samples` bounce rays per pixel of the current image, sorted by
    /// the top `key_bits` bits of `key` (origins quantised in `bounds`, the scene's), each
    /// phase timed `repeats` times interleaved and the fastest kept. Checks that the sorted
    /// wave traced the same rays to the same hits. Needs ray queries.
    pub fn reorder_benchmark(
        &mut self,
        key: CoherenceKey,
        key_bits: u32,
        samples: u32,
        bounds: (Vec3, Vec3),
        repeats: u32,
    ) -> Result<ReorderMeasurement, RenderError> {
        if !(MIN_KEY_BITS..=REORDER_KEY_BITS).contains(&key_bits) {
            return Err(RenderError::Settings(format!(
                "a reordering key has {MIN_KEY_BITS}..={REORDER_KEY_BITS} bits, not {key_bits}"
            )));
        }
        if !self.device.info.ray_query {
            return Err(RenderError::Settings("the reordering measurement needs VK_KHR_ray_query".into()));
        }
        let samples = samples.max(1);
        let (w, h) = (self.settings.width, self.settings.height);
        let wave = w as u64 * h as u64 * samples as u64;
        if wave > u32::MAX as u64 / 2 {
            return Err(RenderError::Settings(format!("a wave of {wave} rays is too many to index")));
        }
        let mut features = self.variant_key(&RenderSettings { aovs: Vec::new(), ..self.settings.clone() }).defines;
        features.retain(|(k, _)| k.starts_with("FEATURE_"));
        let kernel = |define: &str| {
            let mut defines = features.clone();
            defines.push((define.to_string(), "1".to_string()));
            VariantKey { entry: ENTRY, backend: TraceBackend::Query, defines }
        };
        let [generate, histogram, scan, scatter, trace_ordered, trace_sorted] = [
            "REORDER_GENERATE",
            "REORDER_HISTOGRAM",
            "REORDER_SCAN",
            "REORDER_SCATTER",
            "REORDER_TRACE_ORDERED",
            "REORDER_TRACE_SORTED",
        ]
        .map(kernel);
        for k in [&generate, &histogram, &scan, &scatter, &trace_ordered, &trace_sorted] {
            self.ensure_pipeline(k)?;
        }

        let ray_bytes = wave * std::mem::size_of::<GpuQueuedRay>() as u64;
        let rays = device_buffer(self, ray_bytes, "reorder rays")?;
        let sorted = device_buffer(self, ray_bytes, "reorder sorted rays")?;
        let keys = device_buffer(self, wave * 4, "reorder keys")?;
        let bins = device_buffer(self, (1u64 << key_bits) * 4, "reorder bins")?;
        let results = device_buffer(self, wave * 4, "reorder results")?;
        let (low, high) = bounds;
        let mut args = Buffer::new(
            &self.device,
            std::mem::size_of::<GpuReorderArgs>() as u64,
            BufferUsage::STORAGE_BUFFER,
            MemoryLocation::CpuToGpu,
            "reorder arguments",
        )?;
        args.write(&[GpuReorderArgs {
            rays: rays.address(),
            keys: keys.address(),
            bins: bins.address(),
            sorted: sorted.address(),
            results: results.address(),
            ray_count: wave as u32,
            key_kind: key.gpu_value(),
            bounds_min: low.to_array(),
            samples,
            bounds_extent: (high - low).max(Vec3::splat(1e-30)).to_array(),
            key_bits,
        }])?;
        let push = GpuPassConstants { sample_count: samples, kernel_args: args.address(), ..Default::default() };
        let linear_rows = (wave as u32).div_ceil(LINEAR_WIDTH);

        let descriptors = &self.descriptors;
        let pipeline = |k: &VariantKey| self.pipelines[k].clone();
        let (generate, histogram, scan, scatter) =
            (pipeline(&generate), pipeline(&histogram), pipeline(&scan), pipeline(&scatter));
        let (trace_ordered, trace_sorted) = (pipeline(&trace_ordered), pipeline(&trace_sorted));
        self.device.submit_and_wait(|rec| generate.record_launch(rec, descriptors, &push, w, h))?;

        let mut best =
            ReorderMeasurement { wave, rays: 0, ordered: Duration::MAX, sorted: Duration::MAX, sort: Duration::MAX };
        let mut hit_sums = (0u64, 0u64);
        let timed = |record: &dyn Fn(&mut crate::vk::Recorder)| -> Result<Duration, RenderError> {
            let (wall, gpu) = Self::timed(&self.device, self.timestamps.as_ref(), |rec| record(rec))?;
            Ok(gpu.unwrap_or(wall))
        };
        let hit_sum = |results: &Buffer| -> Result<u64, RenderError> {
            Ok(results.read::<u32>()?.iter().map(|&v| v as u64).sum())
        };
        for _ in 0..repeats.max(1) {
            self.counters.write(&[GpuCounters::default()])?;
            let t = timed(&|rec| trace_ordered.record_launch(rec, descriptors, &push, w, h))?;
            best.ordered = best.ordered.min(t);
            best.rays = self.counters.read::<GpuCounters>()?[0].rays_traced_low as u64;
            hit_sums.0 = hit_sum(&results)?;
            let t = timed(&|rec| {
                rec.fill_buffer(&bins, 0);
                rec.barrier_all();
                histogram.record_launch(rec, descriptors, &push, LINEAR_WIDTH, linear_rows);
                rec.barrier_all();
                scan.record_launch(rec, descriptors, &push, 8, 8);
                rec.barrier_all();
                scatter.record_launch(rec, descriptors, &push, LINEAR_WIDTH, linear_rows);
            })?;
            best.sort = best.sort.min(t);
            let t = timed(&|rec| trace_sorted.record_launch(rec, descriptors, &push, w, h))?;
            best.sorted = best.sorted.min(t);
            hit_sums.1 = hit_sum(&results)?;
        }
        if hit_sums.0 != hit_sums.1 {
            return Err(RenderError::Settings(format!(
                "the sorted wave found other hits than the ordered one (Σ {} against {}): the sort lost or repeated rays",
                hit_sums.1, hit_sums.0
            )));
        }
        Ok(best)
    }
}
