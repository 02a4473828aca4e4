//! False-colour PNGs of AOVs with a scale bar (`--aov-png DIR`).
//!
//! Scalar layers (radiance as luminance, pdfs, weights, depth, ids, counts) are mapped through
//! viridis from 0 (or the minimum, if negative) to the 99.5th percentile, with a scale bar and
//! its two end values drawn under the image in a built-in 3×5 pixel font. Colour layers —
//! `albedo`, `light_id`, `shadow_class` (R own triangle, G light's triangle, B near the light;
//! black where only real occluders or nothing) and `normal` (mapped to (n + 1)/2) — are written
//! as they are.
use super::{linear_to_srgb, write_atomically, OutputError};
use crate::render::{Aov, AovLayer};
use std::path::Path;

/// Viridis, as a degree-6 polynomial fit (max error ≈ 1/255).
pub fn viridis(t: f32) -> [f32; 3] {
    const C: [[f32; 3]; 7] = [
        [0.277_727_33, 0.005_407_344_5, 0.334_099_8],
        [0.105_093_04, 1.404_613_5, 1.384_590_2],
        [-0.330_861_83, 0.214_847_56, 0.095_095_16],
        [-4.634_230_5, -5.799_101, -19.332_441],
        [6.228_27, 14.179_933, 56.690_55],
        [4.776_385, -13.745_145, -65.353_03],
        [-5.435_456, 4.645_852_6, 26.312_435],
    ];
    let t = t.clamp(0.0, 1.0);
    let mut out = [0.0f32; 3];
    for (c, o) in out.iter_mut().enumerate() {
        let mut v = C[6][c];
        for k in (0..6).rev() {
            v = C[k][c] + t * v;
        }
        *o = v.clamp(0.0, 1.0);
    }
    out
}

/// 3×5 glyphs for the scale-bar labels, rows top to bottom, 3 bits each (MSB = left).
fn glyph(c: char) -> [u8; 5] {
    match c {
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 7, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 1, 1, 1],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        '.' => [0, 0, 0, 0, 2],
        '-' => [0, 0, 7, 0, 0],
        '+' => [0, 2, 7, 2, 0],
        'e' => [0, 7, 7, 4, 7],
        _ => [0; 5],
    }
}

/// A value in at most 7 glyphs: plain in [0.01, 1000), scientific otherwise.
fn short_number(v: f32) -> String {
    if v == 0.0 {
        "0".into()
    } else if (0.01..1000.0).contains(&v.abs()) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.1e}")
    }
}

/// Layers shown as colour rather than false colour: albedo, light_id, shadow_class, normal.
pub fn is_colour_layer(aov: Aov) -> bool {
    matches!(aov, Aov::Albedo | Aov::LightId | Aov::ShadowClass | Aov::Normal)
}

fn scalar(aov: Aov, p: &[f32; 4]) -> f32 {
    match aov.normalization() {
        crate::render::aov::Normalization::PerSample => 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2],
        _ => p[0],
    }
}

/// The range a false colour spans: from 0 (or the minimum, if negative) to the 99.5th
/// percentile of the finite values ((0, 1) when there are none; never empty).
pub fn false_colour_range(values: impl Iterator<Item = f32>) -> (f32, f32) {
    let mut v: Vec<f32> = values.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return (0.0, 1.0);
    }
    let lo = v.iter().copied().fold(0.0f32, f32::min);
    let k = ((v.len() as f32 * 0.995) as usize).min(v.len() - 1);
    let hi = *v.select_nth_unstable_by(k, f32::total_cmp).1;
    (lo, if hi > lo { hi } else { lo + 1.0 })
}

/// Writes one AOV as a false-colour PNG (see the module docs).
pub fn write_false_colour_png(path: &Path, layer: &AovLayer) -> Result<(), OutputError> {
    write_atomically(path, false_colour_png_writer(layer))
}

/// [`write_false_colour_png`]'s content, for an [`super::OutputBatch`].
pub fn false_colour_png_writer(layer: &AovLayer) -> super::Writer<'static> {
    let (w, h) = (layer.width as usize, layer.height as usize);
    let colour = is_colour_layer(layer.aov);
    let bar = if colour { 0 } else { 14 };
    let (out_w, out_h) = (w.max(40), h + bar);
    let mut rgb = vec![0u8; out_w * out_h * 3];
    let put = |x: usize, y: usize, c: [f32; 3], rgb: &mut Vec<u8>| {
        for k in 0..3 {
            rgb[(y * out_w + x) * 3 + k] = (linear_to_srgb(c[k].clamp(0.0, 1.0)) * 255.0 + 0.5) as u8;
        }
    };
    let (lo, hi) =
        if colour { (0.0, 1.0) } else { false_colour_range(layer.pixels.iter().map(|p| scalar(layer.aov, p))) };
    for y in 0..h {
        for x in 0..w {
            let p = &layer.pixels[y * w + x];
            let c = if colour {
                if layer.aov == Aov::Normal {
                    [(p[0] + 1.0) * 0.5, (p[1] + 1.0) * 0.5, (p[2] + 1.0) * 0.5]
                } else {
                    [p[0], p[1], p[2]]
                }
            } else {
                let s = scalar(layer.aov, p);
                // viridis is defined in display space: undo the sRGB encoding `put` applies.
                viridis((s - lo) / (hi - lo)).map(|c| c.powf(2.2))
            };
            put(x, y, c, &mut rgb);
        }
    }
    if !colour {
        // The bar: rows h+1 ..= h+4, then the end values under its ends.
        for y in h + 1..h + 5 {
            for x in 0..out_w {
                put(x, y, viridis(x as f32 / (out_w - 1) as f32).map(|c| c.powf(2.2)), &mut rgb);
            }
        }
        let label = |text: &str, x0: usize, rgb: &mut Vec<u8>| {
            for (i, ch) in text.chars().enumerate() {
                for (row, bits) in glyph(ch).iter().enumerate() {
                    for col in 0..3 {
                        let (x, y) = (x0 + i * 4 + col, h + 7 + row);
                        if bits & (4 >> col) != 0 && x < out_w && y < out_h {
                            put(x, y, [1.0; 3], rgb);
                        }
                    }
                }
            }
        };
        let lo_text = short_number(lo);
        let hi_text = short_number(hi);
        label(&lo_text, 0, &mut rgb);
        label(&hi_text, out_w.saturating_sub(hi_text.len() * 4), &mut rgb);
    }
    Box::new(move |tmp| {
        image::save_buffer_with_format(
            tmp,
            &rgb,
            out_w as u32,
            out_h as u32,
            image::ColorType::Rgb8,
            image::ImageFormat::Png,
        )
        .map_err(|e| format!("cannot write PNG: {e}"))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_are_short_and_drawable() {
        for (v, s) in [(0.0, "0"), (1.0, "1"), (11.6, "11.6"), (0.125, "0.125"), (3.2e-5, "3.2e-5"), (12345.0, "1.2e4")]
        {
            assert_eq!(short_number(v), s);
            assert!(s.chars().all(|c| glyph(c) != [0; 5] || c == ' '), "{s} has a glyph missing");
        }
    }

    #[test]
    fn viridis_endpoints() {
        let a = viridis(0.0);
        let b = viridis(1.0);
        assert!((a[0] - 0.267).abs() < 0.02 && (a[2] - 0.329).abs() < 0.02, "{a:?}");
        assert!((b[0] - 0.993).abs() < 0.02 && (b[1] - 0.906).abs() < 0.02, "{b:?}");
    }
}
