//! Images and what `neelab render` writes: linear EXR, tonemapped PNG, stats JSON. Every file
//! is written to a temporary file beside the target and renamed, so a failure never leaves a
//! half-written output behind.
#![forbid(unsafe_code)]

mod false_colour;
pub use false_colour::{false_colour_range, is_colour_layer, viridis, write_false_colour_png};

use std::path::{Path, PathBuf};

/// A linear Rec.709 RGB float image; row 0 is the top.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<[f32; 3]>,
}

impl Image {
    pub fn pixel(&self, x: u32, y: u32) -> [f32; 3] {
        self.pixels[(y * self.width + x) as usize]
    }

    /// Mean of each channel.
    pub fn mean(&self) -> [f64; 3] {
        let mut m = [0.0f64; 3];
        for p in &self.pixels {
            for c in 0..3 {
                m[c] += p[c] as f64;
            }
        }
        m.map(|v| v / self.pixels.len().max(1) as f64)
    }
}

#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct OutputError {
    pub path: PathBuf,
    pub message: String,
}

fn temp_path_for(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "output".into());
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Writes through `write(temp_path)`, then renames onto `path`; removes the temp on failure.
pub fn write_atomically(path: &Path, write: impl FnOnce(&Path) -> Result<(), String>) -> Result<(), OutputError> {
    let err = |message: String| OutputError { path: path.to_path_buf(), message };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            return Err(err(format!("folder {} does not exist", dir.display())));
        }
    }
    let tmp = temp_path_for(path);
    if let Err(e) = write(&tmp) {
        let _ = std::fs::remove_file(&tmp);
        return Err(err(e));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        err(format!("cannot rename temporary file: {e}"))
    })
}

/// Linear float32 EXR with channels R, G, B.
pub fn write_exr(path: &Path, image: &Image) -> Result<(), OutputError> {
    write_atomically(path, |tmp| {
        exr::prelude::write_rgb_file(tmp, image.width as usize, image.height as usize, |x, y| {
            let p = image.pixels[y * image.width as usize + x];
            (p[0], p[1], p[2])
        })
        .map_err(|e| format!("cannot write EXR: {e}"))
    })
}

/// A multi-layer EXR: beauty as the default channels R, G, B (so the file stays what the
/// scene-file contract says an output is), every other AOV as the channel group
/// `<name>.R`, `<name>.G`, `<name>.B` (and `.A` for four-channel AOVs) — OpenEXR's layer naming.
pub fn write_exr_with_aovs(path: &Path, beauty: &Image, aovs: &[crate::render::AovLayer]) -> Result<(), OutputError> {
    let groups: Vec<(String, usize, Vec<[f32; 4]>)> = aovs
        .iter()
        .filter(|l| l.aov != crate::render::Aov::Beauty)
        .map(|l| (l.aov.name().to_string(), l.aov.channels(), l.pixels.clone()))
        .collect();
    write_exr_layers(path, beauty, &groups)
}

/// Beauty as R, G, B plus channel groups (name, channel count 3 or 4, pixels) named
/// `<name>.R/G/B(/A)`, in one EXR part.
pub fn write_exr_layers(
    path: &Path,
    beauty: &Image,
    groups: &[(String, usize, Vec<[f32; 4]>)],
) -> Result<(), OutputError> {
    use exr::prelude::*;
    let (w, h) = (beauty.width as usize, beauty.height as usize);
    let mut channels: exr::prelude::SmallVec<[AnyChannel<FlatSamples>; 4]> = exr::prelude::SmallVec::new();
    for (c, name) in ["R", "G", "B"].iter().enumerate() {
        channels.push(AnyChannel::new(*name, FlatSamples::F32(beauty.pixels.iter().map(|p| p[c]).collect())));
    }
    for (group, count, pixels) in groups {
        for (c, suffix) in ["R", "G", "B", "A"].iter().enumerate().take(*count) {
            let name = format!("{group}.{suffix}");
            channels.push(AnyChannel::new(name.as_str(), FlatSamples::F32(pixels.iter().map(|p| p[c]).collect())));
        }
    }
    let layer = Layer::new((w, h), LayerAttributes::default(), Encoding::FAST_LOSSLESS, AnyChannels::sort(channels));
    write_atomically(path, |tmp| {
        Image::from_layer(layer).write().to_file(tmp).map_err(|e| format!("cannot write EXR: {e}"))
    })
}

/// An EXR's first layer: width, height and every channel's samples by name.
pub type ExrChannels = (u32, u32, Vec<(String, Vec<f32>)>);

/// Every channel of an EXR's first layer by name (for tests and tools).
pub fn read_exr_channels(path: &Path) -> Result<ExrChannels, OutputError> {
    use exr::prelude::*;
    let err = |e: exr::error::Error| OutputError { path: path.to_path_buf(), message: format!("cannot read EXR: {e}") };
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .map_err(err)?;
    let size = image.layer_data.size;
    let channels = image
        .layer_data
        .channel_data
        .list
        .iter()
        .map(|c| (c.name.to_string(), c.sample_data.values_as_f32().collect()))
        .collect();
    Ok((size.width() as u32, size.height() as u32, channels))
}

/// Reads the R, G, B channels of an EXR's first layer (for tests and comparisons).
pub fn read_exr(path: &Path) -> Result<Image, OutputError> {
    use exr::prelude::read_first_rgba_layer_from_file;
    let image = read_first_rgba_layer_from_file(
        path,
        |res, _| (res.width(), vec![[0.0f32; 3]; res.width() * res.height()]),
        |(w, px): &mut (usize, Vec<[f32; 3]>), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
            px[pos.y() * *w + pos.x()] = [r, g, b]
        },
    )
    .map_err(|e| OutputError { path: path.to_path_buf(), message: format!("cannot read EXR: {e}") })?;
    let size = image.layer_data.size;
    Ok(Image {
        width: size.width() as u32,
        height: size.height() as u32,
        pixels: image.layer_data.channel_data.pixels.1,
    })
}

/// The sRGB transfer function of a linear value in [0, 1].
pub fn linear_to_srgb(x: f32) -> f32 {
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// 8-bit sRGB PNG: linear values clamped to [0, 1] (no exposure, no tone curve), so the PNG
/// shows exactly what the EXR holds where it is in range. NaN shows as black.
pub fn write_png(path: &Path, image: &Image) -> Result<(), OutputError> {
    let bytes: Vec<u8> = image
        .pixels
        .iter()
        .flat_map(|p| p.map(|c| (linear_to_srgb(if c.is_nan() { 0.0 } else { c.clamp(0.0, 1.0) }) * 255.0 + 0.5) as u8))
        .collect();
    write_atomically(path, |tmp| {
        image::save_buffer_with_format(
            tmp,
            &bytes,
            image.width,
            image.height,
            image::ColorType::Rgb8,
            image::ImageFormat::Png,
        )
        .map_err(|e| format!("cannot write PNG: {e}"))
    })
}

/// What `--stats-json` writes and the last line of every render prints.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct RenderStats {
    pub device: String,
    pub scene: String,
    pub integrator: String,
    /// The trace path the render took (`--backend`, resolved): pipeline | query.
    #[serde(default)]
    pub backend: String,
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    /// Device creation, scene load, upload + BVH builds, shader compilation and pipelines.
    pub setup_seconds: f64,
    /// The sample passes only.
    pub render_seconds: f64,
    /// Camera samples (paths) per second: width × height × spp / render_seconds.
    pub samples_per_second: f64,
    /// Rays of every kind traced per second (counted in the shader).
    pub rays_per_second: f64,
    pub rays_traced: u64,
    pub nonfinite_samples: u64,
    pub shader_features: Vec<String>,
}

impl RenderStats {
    pub fn summary_line(&self) -> String {
        format!(
            "{} | {}×{} × {} spp | {} ({}) | setup {:.2} s, render {:.2} s | {:.3} M samples/s, {:.3} M rays/s | non-finite samples: {}",
            self.device,
            self.width,
            self.height,
            self.spp,
            self.integrator,
            self.backend,
            self.setup_seconds,
            self.render_seconds,
            self.samples_per_second / 1e6,
            self.rays_per_second / 1e6,
            self.nonfinite_samples
        )
    }

    pub fn write_json(&self, path: &Path) -> Result<(), OutputError> {
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| OutputError { path: path.to_path_buf(), message: e.to_string() })?;
        write_atomically(path, |tmp| std::fs::write(tmp, text + "\n").map_err(|e| e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exr_round_trip_and_no_temp_left() {
        let dir = std::env::temp_dir().join(format!("neelab-out-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let img = Image { width: 3, height: 2, pixels: (0..6).map(|i| [i as f32, 0.5, -1.0]).collect() };
        let p = dir.join("a.exr");
        write_exr(&p, &img).unwrap();
        assert_eq!(read_exr(&p).unwrap(), img);
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "only the output, no temp file");
        assert!(write_exr(&dir.join("missing/x.exr"), &img).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn srgb_curve_endpoints() {
        assert_eq!(linear_to_srgb(0.0), 0.0);
        assert!((linear_to_srgb(1.0) - 1.0).abs() < 1e-6);
        assert!((linear_to_srgb(0.18) - 0.4613).abs() < 1e-3);
    }
}
