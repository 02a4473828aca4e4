//! Helpers shared by the integration tests: scene files in temp folders, a device with
//! validation, renders that assert no validation message and no non-finite sample.
#![allow(dead_code)]

use neelab::output::Image;
use neelab::render::{RenderSettings, RenderTotals, Renderer};
use neelab::scene::{ObjWriter, Scene};
use neelab::shaders::ShaderSources;
use neelab::vk::{Device, DeviceOptions};
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// A device with validation on (tests always validate).
pub fn device() -> Arc<Device> {
    let mut options = DeviceOptions::from_env(None);
    options.validation = true;
    Device::new(&options).expect("a ray-tracing device (lavapipe) is needed for this test")
}

/// Renders to completion; fails on any validation message or non-finite sample.
pub fn render(scene: &Scene, settings: RenderSettings) -> (Image, RenderTotals) {
    let device = device();
    let mut renderer = Renderer::new(&device, scene, settings, ShaderSources::default()).unwrap();
    while !renderer.is_complete() {
        renderer.render_pass().unwrap();
    }
    let image = renderer.image().unwrap();
    let totals = renderer.totals();
    assert_eq!(device.validation_error_count(), 0, "validation: {:?}", device.validation().map(|v| v.messages()));
    assert_eq!(totals.nonfinite_samples, 0, "non-finite samples");
    (image, totals)
}

/// A closed cube [−1, 1]³ facing inwards, every face Lambert `albedo` emitting `emission`,
/// viewed from its centre. Returns the TOML path.
pub fn closed_box_scene(dir: &Path, albedo: f32, emission: f32) -> PathBuf {
    let mut obj = ObjWriter::default();
    obj.object("box", "wall");
    obj.cube(1.0, true);
    write(dir, "box.obj", &obj.finish("", "box.mtl"));
    write(
        dir,
        "box.mtl",
        &format!("newmtl wall\nKd {albedo} {albedo} {albedo}\nKe {emission} {emission} {emission}\n"),
    );
    write(
        dir,
        "box.toml",
        "[camera]\nfrom = [0.1, 0.2, 0.3]\nto = [0.1, 0.2, -1.0]\nvfov = 90\n\n[[mesh]]\npath = \"box.obj\"\n",
    )
}

/// Mean and standard error of the mean of one channel over all pixels (pixels are i.i.d.
/// when every pixel has the same expectation).
pub fn mean_and_standard_error(image: &Image, channel: usize) -> (f64, f64) {
    let n = image.pixels.len() as f64;
    let mean = image.pixels.iter().map(|p| p[channel] as f64).sum::<f64>() / n;
    let var = image.pixels.iter().map(|p| (p[channel] as f64 - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}
