//! What `neelab render` writes: linear EXR, tonemapped PNG, stats JSON. Every file
//! is written to a temporary file beside the target and renamed, so a failure never leaves a
//! half-written output behind.
#![forbid(unsafe_code)]

mod false_colour;
pub mod merge;
pub mod ranges;
pub use false_colour::{false_colour_png_writer, false_colour_range, is_colour_layer, viridis, write_false_colour_png};

use std::path::{Path, PathBuf};

pub use crate::image::{linear_to_srgb, Image};

#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct OutputError {
    pub path: PathBuf,
    pub message: String,
}

/// Writes one output file to a temporary path (the closure's argument).
pub type Writer<'a> = Box<dyn FnOnce(&Path) -> Result<(), String> + 'a>;

/// Output files written together: each is written to a temporary file beside its target,
/// and the temporaries are renamed onto the targets only once every one of them was written,
/// so a run that fails (a bad path for the third output, a full disk) leaves no output of
/// it behind. Dropped without `commit`, it removes its temporaries (and the folders it made).
#[derive(Default)]
pub struct OutputBatch {
    /// (temporary, target) pairs.
    staged: Vec<(PathBuf, PathBuf)>,
    created_dirs: Vec<PathBuf>,
}

/// Whether `path` can be an output: its folder exists and it is not itself a folder.
pub fn check_output_path(path: &Path) -> Result<(), OutputError> {
    let err = |message: String| OutputError { path: path.to_path_buf(), message };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            return Err(err(format!("folder {} does not exist", dir.display())));
        }
    }
    if path.is_dir() {
        return Err(err("is a folder, not a file".into()));
    }
    Ok(())
}

impl OutputBatch {
    /// Writes `path`'s content to its temporary file now; it reaches `path` at `commit`.
    pub fn stage(&mut self, path: &Path, write: Writer) -> Result<(), OutputError> {
        let err = |message: String| OutputError { path: path.to_path_buf(), message };
        check_output_path(path)?;
        if self.staged.iter().any(|(_, target)| target == path) {
            return Err(err("named for two outputs of the same run".into()));
        }
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "output".into());
        let tmp = path.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
        if let Err(e) = write(&tmp) {
            let _ = std::fs::remove_file(&tmp);
            return Err(err(e));
        }
        self.staged.push((tmp, path.to_path_buf()));
        Ok(())
    }

    /// Creates `dir` (and its parents) for outputs staged into it; removed again, if still
    /// empty, when the batch is dropped uncommitted.
    pub fn create_dir(&mut self, dir: &Path) -> Result<(), OutputError> {
        let mut missing = Vec::new();
        let mut at = Some(dir);
        while let Some(d) = at.filter(|d| !d.as_os_str().is_empty() && !d.exists()) {
            missing.push(d.to_path_buf());
            at = d.parent();
        }
        std::fs::create_dir_all(dir)
            .map_err(|e| OutputError { path: dir.to_path_buf(), message: format!("cannot create folder: {e}") })?;
        self.created_dirs.extend(missing);
        Ok(())
    }

    /// Renames every temporary onto its target. A rename can only fail here if a target
    /// changed since it was checked (it became a folder); the outputs not yet renamed are
    /// then removed with their temporaries.
    pub fn commit(mut self) -> Result<(), OutputError> {
        for (tmp, target) in std::mem::take(&mut self.staged) {
            if let Err(e) = std::fs::rename(&tmp, &target) {
                let _ = std::fs::remove_file(&tmp);
                return Err(OutputError { path: target, message: format!("cannot rename temporary file: {e}") });
            }
        }
        self.created_dirs.clear();
        Ok(())
    }
}

impl Drop for OutputBatch {
    fn drop(&mut self) {
        for (tmp, _) in &self.staged {
            let _ = std::fs::remove_file(tmp);
        }
        // Innermost first; `remove_dir` leaves a folder that is not empty.
        for dir in &self.created_dirs {
            let _ = std::fs::remove_dir(dir);
        }
    }
}

/// Writes one file through `write(temp_path)`, then renames it onto `path`.
pub fn write_atomically(path: &Path, write: impl FnOnce(&Path) -> Result<(), String>) -> Result<(), OutputError> {
    let mut batch = OutputBatch::default();
    batch.stage(path, Box::new(write))?;
    batch.commit()
}

/// Linear float32 EXR with channels R, G, B.
pub fn write_exr(path: &Path, image: &Image) -> Result<(), OutputError> {
    write_atomically(path, exr_writer(image))
}

/// [`write_exr`]'s content, for an [`OutputBatch`].
pub fn exr_writer(image: &Image) -> Writer<'_> {
    Box::new(move |tmp| {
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
    write_atomically(path, exr_with_aovs_writer(beauty, aovs))
}

/// [`write_exr_with_aovs`]'s content, for an [`OutputBatch`].
pub fn exr_with_aovs_writer<'a>(beauty: &'a Image, aovs: &[crate::render::AovLayer]) -> Writer<'a> {
    let groups: Vec<(String, usize, Vec<[f32; 4]>)> = aovs
        .iter()
        .filter(|l| l.aov != crate::render::Aov::Beauty)
        .map(|l| (l.aov.name().to_string(), l.aov.channels(), l.pixels.clone()))
        .collect();
    exr_layers_writer(beauty, groups)
}

/// Beauty as R, G, B plus channel groups (name, channel count 3 or 4, pixels) named
/// `<name>.R/G/B(/A)`, in one EXR part.
pub fn write_exr_layers(
    path: &Path,
    beauty: &Image,
    groups: &[(String, usize, Vec<[f32; 4]>)],
) -> Result<(), OutputError> {
    write_atomically(path, exr_layers_writer(beauty, groups.to_vec()))
}

/// [`write_exr_layers`]'s content, for an [`OutputBatch`].
pub fn exr_layers_writer(beauty: &Image, groups: Vec<(String, usize, Vec<[f32; 4]>)>) -> Writer<'_> {
    use exr::prelude::*;
    let (w, h) = (beauty.width as usize, beauty.height as usize);
    let mut channels: exr::prelude::SmallVec<[AnyChannel<FlatSamples>; 4]> = exr::prelude::SmallVec::new();
    for (c, name) in ["R", "G", "B"].iter().enumerate() {
        channels.push(AnyChannel::new(*name, FlatSamples::F32(beauty.pixels.iter().map(|p| p[c]).collect())));
    }
    for (group, count, pixels) in &groups {
        for (c, suffix) in ["R", "G", "B", "A"].iter().enumerate().take(*count) {
            let name = format!("{group}.{suffix}");
            channels.push(AnyChannel::new(name.as_str(), FlatSamples::F32(pixels.iter().map(|p| p[c]).collect())));
        }
    }
    let layer = Layer::new((w, h), LayerAttributes::default(), Encoding::FAST_LOSSLESS, AnyChannels::sort(channels));
    Box::new(move |tmp| Image::from_layer(layer).write().to_file(tmp).map_err(|e| format!("cannot write EXR: {e}")))
}

/// An EXR of named f32 channels (`R`, `G`, `B` first, as every viewer reads them, then
/// `layer.R/G/B(/A)` and counts like `light_pmf.N`), with `header` as string attributes of the
/// layer (`neelab_samples = 0..64`, …: readable by OpenEXR's own tools and bindings).
pub fn exr_channels_writer(
    width: u32,
    height: u32,
    channels: Vec<(String, Vec<f32>)>,
    header: Vec<(String, String)>,
) -> Writer<'static> {
    use exr::prelude::*;
    let mut list: exr::prelude::SmallVec<[AnyChannel<FlatSamples>; 4]> = exr::prelude::SmallVec::new();
    for (name, values) in channels {
        list.push(AnyChannel::new(name.as_str(), FlatSamples::F32(values)));
    }
    let mut attributes = LayerAttributes::default();
    for (key, value) in header {
        attributes.other.insert(Text::from(key.as_str()), AttributeValue::Text(Text::from(value.as_str())));
    }
    let layer =
        Layer::new((width as usize, height as usize), attributes, Encoding::FAST_LOSSLESS, AnyChannels::sort(list));
    Box::new(move |tmp| Image::from_layer(layer).write().to_file(tmp).map_err(|e| format!("cannot write EXR: {e}")))
}

/// Every channel of an EXR's first layer by name and its string attributes.
pub fn read_exr_with_header(path: &Path) -> Result<(ExrChannels, Vec<(String, String)>), OutputError> {
    use exr::prelude::*;
    let err = |e: exr::error::Error| OutputError { path: path.to_path_buf(), message: format!("cannot read EXR: {e}") };
    let bytes = crate::scene::input::read_bounded(path, "EXR image", crate::scene::input::MAX_EXR_BYTES)
        .map_err(|e| OutputError { path: path.to_path_buf(), message: e.message })?;
    let image = crate::scene::input::guarded("the EXR decoder", || {
        read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .from_buffered(std::io::Cursor::new(&bytes[..]))
    })
    .map_err(|m| OutputError { path: path.to_path_buf(), message: m })?
    .map_err(err)?;
    let size = image.layer_data.size;
    let header = image
        .layer_data
        .attributes
        .other
        .iter()
        .filter_map(|(k, v)| match v {
            AttributeValue::Text(t) => Some((k.to_string(), t.to_string())),
            _ => None,
        })
        .collect();
    let channels = image
        .layer_data
        .channel_data
        .list
        .iter()
        .map(|c| (c.name.to_string(), c.sample_data.values_as_f32().collect()))
        .collect();
    Ok(((size.width() as u32, size.height() as u32, channels), header))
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

/// Reads the R, G, B channels of an EXR's first layer (references, tests, comparisons),
/// bounded as every input is (`scene::input::read_rgb_exr`).
pub fn read_exr(path: &Path) -> Result<Image, OutputError> {
    let (width, height, pixels) = crate::scene::input::read_rgb_exr(path, "EXR image")
        .map_err(|e| OutputError { path: path.to_path_buf(), message: e.message })?;
    Ok(Image { width: width as u32, height: height as u32, pixels })
}

/// 8-bit sRGB PNG: linear values clamped to [0, 1] (no exposure, no tone curve), so the PNG
/// shows exactly what the EXR holds where it is in range. NaN shows as black.
pub fn write_png(path: &Path, image: &Image) -> Result<(), OutputError> {
    write_atomically(path, png_writer(image))
}

/// [`write_png`]'s content, for an [`OutputBatch`].
pub fn png_writer(image: &Image) -> Writer<'_> {
    let bytes: Vec<u8> = image
        .pixels
        .iter()
        .flat_map(|p| p.map(|c| (linear_to_srgb(if c.is_nan() { 0.0 } else { c.clamp(0.0, 1.0) }) * 255.0 + 0.5) as u8))
        .collect();
    Box::new(move |tmp| {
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
    /// `--error-estimate`: the render's own estimate of its relMSE (no reference).
    pub estimated_rel_mse: Option<f64>,
    /// What ended the render: `sample-count`, `target-error` or `time-limit`.
    pub stopped_by: String,
}

impl RenderStats {
    pub fn summary_line(&self) -> String {
        let estimate = self.estimated_rel_mse.map_or(String::new(), |e| format!(" | estimated relMSE {e:.3e}"));
        let stopped = if self.stopped_by == "sample-count" {
            String::new()
        } else {
            format!(" (stopped by {})", self.stopped_by)
        };
        format!(
            "{} | {}×{} × {} spp{stopped} | {} ({}) | setup {:.2} s, render {:.2} s | {:.3} M samples/s, {:.3} M rays/s | non-finite samples: {}{estimate}",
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
        write_atomically(path, self.json_writer())
    }

    /// [`RenderStats::write_json`]'s content, for an [`OutputBatch`].
    pub fn json_writer(&self) -> Writer<'static> {
        let text = serde_json::to_string_pretty(self).expect("plain data serialises");
        Box::new(move |tmp| std::fs::write(tmp, text + "\n").map_err(|e| e.to_string()))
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
