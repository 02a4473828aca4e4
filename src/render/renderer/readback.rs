//! Reading a render back: the accumulation decoded into images (mean, variance, standard
//! error, the error estimate's half), the AOV layers, one pixel's AOVs, what a merge needs,
//! ReSTIR's reservoirs.
use super::*;

impl Renderer {
    /// Device addresses of the accumulation and AOV buffers and the AOV slots, for drawing
    /// them on the device (the inspector displays them without copying them to the host).
    /// The addresses change when the resolution or the AOV set does.
    pub fn accumulation_addresses(&self) -> (u64, u64, Vec<(crate::render::aov::Aov, u32)>) {
        (self.accumulation.address(), self.aov_accumulation.address(), crate::render::aov::slots(&self.settings.aovs))
    }

    /// A `position` AOV value back in world coordinates (render coordinates + the origin);
    /// pixels the camera ray missed (written as 0) stay 0.
    pub(super) fn world_position(&self, v: [f32; 4]) -> [f32; 4] {
        if self.shared.origin == glam::DVec3::ZERO || v[..3] == [0.0; 3] {
            return v;
        }
        let w = glam::DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64) + self.shared.origin;
        [w.x as f32, w.y as f32, w.z as f32, v[3]]
    }

    /// Every AOV of the settings at one pixel, normalised as in [`Renderer::aov_layers`].
    pub fn pixel_aovs(&self, x: u32, y: u32) -> Result<Vec<(crate::render::aov::Aov, [f32; 4])>, RenderError> {
        use crate::render::aov::{normalize, slots, Aov};
        let (w, h) = (self.settings.width, self.settings.height);
        if x >= w || y >= h {
            return Ok(Vec::new());
        }
        let pixel = (y * w + x) as usize;
        let main: Vec<[f32; 4]> = self.accumulation.read_range(2 * pixel, 2)?;
        let n = main[0][3];
        let slot_list = slots(&self.settings.aovs);
        let count = slot_list.len();
        let per_slot: Vec<[f32; 4]> =
            if count == 0 { Vec::new() } else { self.aov_accumulation.read_range(pixel * count, count)? };
        let mut aovs = self.settings.aovs.clone();
        aovs.sort();
        aovs.dedup();
        Ok(aovs
            .into_iter()
            .map(|aov| {
                let value = match aov {
                    Aov::Beauty => [main[0][0], main[0][1], main[0][2], 0.0],
                    Aov::Variance if n > 1.0 => {
                        [main[1][0] / (n - 1.0), main[1][1] / (n - 1.0), main[1][2] / (n - 1.0), 0.0]
                    }
                    Aov::Variance => [0.0; 4],
                    Aov::Spp => [n, n, n, 0.0],
                    Aov::NanInf => [main[1][3]; 4],
                    _ => {
                        let slot = slot_list.iter().find(|(a, _)| *a == aov).expect("every shader AOV has a slot").1;
                        let v = normalize(aov, &[per_slot[slot as usize]], &[n])[0];
                        if aov == Aov::Position {
                            self.world_position(v)
                        } else {
                            v
                        }
                    }
                };
                (aov, value)
            })
            .collect())
    }

    /// ReSTIR's reservoirs after the last sample (three planes of width × height: initial
    /// and temporal, spatial — the one shaded —, history); empty unless ReSTIR runs.
    pub fn reservoirs(&self) -> Result<Vec<crate::gpu_types::GpuReservoir>, RenderError> {
        if !self.settings.uses_restir() {
            return Ok(Vec::new());
        }
        Ok(self.reservoirs.read()?)
    }

    /// The current estimate: the mean of the finite samples of each pixel.
    pub fn image(&self) -> Result<Image, RenderError> {
        Ok(self.image_with_variance()?.0)
    }

    /// The mean image and the per-pixel sample variance of the radiance (unbiased, n − 1;
    /// 0 where fewer than 2 samples). The variance of a pixel's mean is variance / spp.
    pub fn image_with_variance(&self) -> Result<(Image, Image), RenderError> {
        let main: Vec<[f32; 4]> = self.accumulation.read()?;
        let (mut mean, mut var) = (Vec::with_capacity(main.len() / 2), Vec::with_capacity(main.len() / 2));
        for px in main.chunks_exact(2) {
            let (m, m2) = (px[0], px[1]);
            let n = m[3];
            mean.push([m[0], m[1], m[2]]);
            var.push(if n > 1.0 { [m2[0] / (n - 1.0), m2[1] / (n - 1.0), m2[2] / (n - 1.0)] } else { [0.0; 3] });
        }
        let (w, h) = (self.settings.width, self.settings.height);
        Ok((Image { width: w, height: h, pixels: mean }, Image { width: w, height: h, pixels: var }))
    }

    /// The mean image and each pixel's variance of that mean (sample variance / its own
    /// sample count, which differs by one between pixels during a band sweep).
    pub fn mean_and_error(&self) -> Result<(Image, Image), RenderError> {
        let main: Vec<[f32; 4]> = self.accumulation.read()?;
        let (mut mean, mut err) = (Vec::with_capacity(main.len() / 2), Vec::with_capacity(main.len() / 2));
        for px in main.chunks_exact(2) {
            let n = px[0][3];
            mean.push([px[0][0], px[0][1], px[0][2]]);
            err.push(if n > 1.0 { [0, 1, 2].map(|c| px[1][c] / (n - 1.0) / n) } else { [0.0; 3] });
        }
        let (w, h) = (self.settings.width, self.settings.height);
        Ok((Image { width: w, height: h, pixels: mean }, Image { width: w, height: h, pixels: err }))
    }

    /// The render's own estimate of its relMSE (the bench's measure: mean over pixels and
    /// channels of (x − ref)² / (ref² + 0.01)), without a reference: from the two independent
    /// halves of `error_estimate`, whose means m0, m1 (n0, n1 samples) differ by what the
    /// noise of each makes them differ; Var(mean) ≈ (m0 − m1)² n0 n1 / n², divided by the
    /// mean's square + 0.01. Holds for Sobol and ReSTIR (their halves are independent as whole
    /// sequences and chains, though their samples are not), and assumes no bias. `None` without
    /// `error_estimate`, or while no pixel has samples in both halves (pixels without are
    /// left out).
    pub fn error_estimate(&self) -> Result<Option<crate::render::stop::ErrorEstimate>, RenderError> {
        if !self.settings.error_estimate {
            return Ok(None);
        }
        let main: Vec<[f32; 4]> = self.accumulation.read()?;
        let half: Vec<[f32; 4]> = self.half_accumulation.read()?;
        Ok(crate::render::stop::ErrorEstimate::from_halves(main.chunks_exact(2).map(|p| p[0]).zip(half)))
    }

    /// What a merge of sample ranges needs beside the AOV layers (docs/cluster.md): per AOV
    /// that is a mean over its own events (`PerEvent`) or a fraction of its own total
    /// (`ClassFractions`), that count per pixel; and with `error_estimate`, half 0's mean
    /// and count per pixel.
    pub fn merge_data(&self) -> Result<MergeData, RenderError> {
        use crate::render::aov::{slots, Normalization};
        let slot_list = slots(&self.settings.aovs);
        let per_slot: Vec<[f32; 4]> = if slot_list.is_empty() { Vec::new() } else { self.aov_accumulation.read()? };
        let pixels = (self.settings.width * self.settings.height) as usize;
        let count = slot_list.len();
        let mut counts = Vec::new();
        for &(aov, slot) in &slot_list {
            let of = |p: usize| per_slot[p * count + slot as usize];
            let n: Vec<f32> = match aov.normalization() {
                Normalization::PerEvent => (0..pixels).map(|p| of(p)[3]).collect(),
                Normalization::ClassFractions => (0..pixels).map(|p| of(p).iter().sum()).collect(),
                _ => continue,
            };
            counts.push((aov, n));
        }
        let half = if self.settings.error_estimate { Some(self.half_accumulation.read()?) } else { None };
        Ok(MergeData { counts, half })
    }

    /// Every AOV of the settings, normalised (see `aov::Normalization`), in `Aov` order.
    pub fn aov_layers(&self) -> Result<Vec<AovLayer>, RenderError> {
        use crate::render::aov::{normalize, slots, Aov};
        let (w, h) = (self.settings.width, self.settings.height);
        let main: Vec<[f32; 4]> = self.accumulation.read()?;
        let n: Vec<f32> = main.chunks_exact(2).map(|p| p[0][3]).collect();
        let (mean, variance) = self.image_with_variance()?;
        let slot_list = slots(&self.settings.aovs);
        let per_slot: Vec<[f32; 4]> = if slot_list.is_empty() { Vec::new() } else { self.aov_accumulation.read()? };
        let count = slot_list.len();
        let mut layers = Vec::new();
        let mut aovs = self.settings.aovs.clone();
        aovs.sort();
        aovs.dedup();
        for aov in aovs {
            let rgb = |img: &Image| img.pixels.iter().map(|p| [p[0], p[1], p[2], 0.0]).collect::<Vec<_>>();
            let pixels = match aov {
                Aov::Beauty => rgb(&mean),
                Aov::Variance => rgb(&variance),
                Aov::Spp => n.iter().map(|&c| [c, c, c, 0.0]).collect(),
                Aov::NanInf => main.chunks_exact(2).map(|p| [p[1][3], p[1][3], p[1][3], 0.0]).collect(),
                _ => {
                    let slot =
                        slot_list.iter().find(|(a, _)| *a == aov).expect("every shader AOV has a slot").1 as usize;
                    let sums: Vec<[f32; 4]> = (0..(w * h) as usize).map(|p| per_slot[p * count + slot]).collect();
                    let mut values = normalize(aov, &sums, &n);
                    if aov == Aov::Position {
                        values.iter_mut().for_each(|v| *v = self.world_position(*v));
                    }
                    values
                }
            };
            layers.push(AovLayer { aov, width: w, height: h, pixels });
        }
        Ok(layers)
    }
}
