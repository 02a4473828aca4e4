//! Textures as the scene holds them: decoded 8-bit RGBA images with their whole mip chain,
//! the colour encoding their role asks for, and how they are sampled. Vulkan never appears
//! here (`render::gpu_scene` uploads them); the CPU evaluation (`Texture::eval_level0`) is the
//! twin of the device's `textureLod(…, 0)` that light power is integrated with.
//!
//! Decisions (README, "Textures"):
//! - PNG and JPEG, decoded by the `image` crate under limits (`MAX_TEXTURE_DIMENSION`,
//!   `MAX_TEXTURE_PIXELS`) checked from the header before any pixel is decoded.
//! - sRGB or linear per the role (glTF: base colour and emissive sRGB, metallic-roughness and
//!   normal linear; OBJ: `map_Kd`, `map_Ke` sRGB, `norm`/`map_bump` linear). The device filters
//!   sRGB textures after decoding (R8G8B8A8_SRGB), so mips are made in linear light too.
//! - Mipmaps by a 2×2 box filter in linear light, down to 1×1 (odd sizes: the last row or
//!   column is repeated).
//! - A texture that is missing or cannot be decoded is an error naming the file (and the
//!   material that uses it): a reference renderer must not silently render something else.
use glam::{Vec2, Vec4};

/// The largest width or height of a texture (Vulkan guarantees 4096; every desktop GPU and
/// lavapipe 16384).
pub const MAX_TEXTURE_DIMENSION: u32 = 16384;
/// The most texels one texture may have: 64 Mi, 256 MiB of RGBA8 (+ a third for its mips).
pub const MAX_TEXTURE_PIXELS: u64 = 1 << 26;
/// The largest texture file.
pub const MAX_TEXTURE_FILE_BYTES: u64 = 512 << 20;

/// How the 8-bit values encode colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Encoding {
    /// sRGB transfer function (colour textures); decoded to linear before filtering.
    Srgb,
    /// Linear values (data textures: metallic-roughness, normals).
    Linear,
}

/// Texture-coordinate wrapping (glTF sampler `wrapS`/`wrapT`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Wrap {
    Repeat,
    ClampToEdge,
    MirroredRepeat,
}

/// How a texture is filtered and wrapped (glTF sampler; OBJ textures use the default).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SamplerDesc {
    /// Magnification (and, at LOD 0, all) filtering: nearest texel instead of bilinear.
    pub nearest: bool,
    /// Mip levels are not blended (glTF `*_MIPMAP_NEAREST`).
    pub mip_nearest: bool,
    /// Mipmaps are made and used (false: glTF minFilter NEAREST or LINEAR, level 0 only).
    pub mipmapped: bool,
    pub wrap_u: Wrap,
    pub wrap_v: Wrap,
}

impl Default for SamplerDesc {
    /// Trilinear with repeat: glTF's default where a sampler says nothing.
    fn default() -> Self {
        SamplerDesc { nearest: false, mip_nearest: false, mipmapped: true, wrap_u: Wrap::Repeat, wrap_v: Wrap::Repeat }
    }
}

/// One level of a mip chain, rows top to bottom (glTF's uv (0, 0) is the top-left corner).
#[derive(Debug, Clone, PartialEq)]
pub struct MipLevel {
    pub width: u32,
    pub height: u32,
    pub texels: Vec<[u8; 4]>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    /// Where it came from (a file path, or "glTF image 3 of scene.gltf"), for messages.
    pub name: String,
    pub encoding: Encoding,
    pub sampler: SamplerDesc,
    /// Level 0 first, down to 1×1.
    pub levels: Vec<MipLevel>,
}

/// sRGB transfer function, decoding (IEC 61966-2-1).
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// sRGB transfer function, encoding.
pub fn linear_to_srgb(c: f32) -> f32 {
    if c <= 0.0031308 {
        c * 12.92
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

impl Texture {
    /// Decodes a PNG or JPEG file's bytes (`name` for messages). Errors say what is wrong.
    pub fn decode(bytes: &[u8], name: &str, encoding: Encoding, sampler: SamplerDesc) -> Result<Texture, String> {
        use image::ImageDecoder as _;
        let format = image::guess_format(bytes).map_err(|_| "not a PNG or JPEG image".to_string())?;
        if !matches!(format, image::ImageFormat::Png | image::ImageFormat::Jpeg) {
            return Err(format!("{format:?} images are not supported (PNG and JPEG are)"));
        }
        let cursor = std::io::Cursor::new(bytes);
        let reader = image::ImageReader::with_format(cursor, format);
        // The header first: a 65536² claim is refused before anything is allocated.
        let mut decoder = reader.into_decoder().map_err(|e| format!("cannot decode: {e}"))?;
        let (w, h) = decoder.dimensions();
        check_dimensions(w, h)?;
        let mut limits = image::Limits::default();
        limits.max_image_width = Some(MAX_TEXTURE_DIMENSION);
        limits.max_image_height = Some(MAX_TEXTURE_DIMENSION);
        limits.max_alloc = Some(MAX_TEXTURE_PIXELS * 16);
        decoder.set_limits(limits).map_err(|e| format!("cannot decode: {e}"))?;
        let image = image::DynamicImage::from_decoder(decoder).map_err(|e| format!("cannot decode: {e}"))?;
        let rgba = image.to_rgba8();
        let texels: Vec<[u8; 4]> = rgba.pixels().map(|p| p.0).collect();
        Ok(Texture::from_rgba8(name, w, h, texels, encoding, sampler))
    }

    /// A texture from level-0 texels (rows top to bottom), with its mip chain built (unless
    /// the sampler is not mipmapped).
    pub fn from_rgba8(
        name: &str,
        width: u32,
        height: u32,
        texels: Vec<[u8; 4]>,
        encoding: Encoding,
        sampler: SamplerDesc,
    ) -> Texture {
        assert_eq!(texels.len(), width as usize * height as usize, "texel count");
        let mut levels = vec![MipLevel { width, height, texels }];
        while let Some(last) = levels.last().filter(|l| sampler.mipmapped && (l.width > 1 || l.height > 1)) {
            levels.push(downsample(last, encoding));
        }
        Texture { name: name.to_string(), encoding, sampler, levels }
    }

    pub fn width(&self) -> u32 {
        self.levels[0].width
    }

    pub fn height(&self) -> u32 {
        self.levels[0].height
    }

    /// Texel (x, y) of level 0 in linear values (sRGB decoded; alpha is always linear).
    pub fn texel_linear(&self, x: u32, y: u32) -> Vec4 {
        let l = &self.levels[0];
        let t = l.texels[(y * l.width + x) as usize];
        let c = |v: u8| v as f32 / 255.0;
        match self.encoding {
            Encoding::Srgb => {
                Vec4::new(srgb_to_linear(c(t[0])), srgb_to_linear(c(t[1])), srgb_to_linear(c(t[2])), c(t[3]))
            }
            Encoding::Linear => Vec4::new(c(t[0]), c(t[1]), c(t[2]), c(t[3])),
        }
    }

    /// The texture at `uv` on level 0 with this texture's filter and wrap: the CPU twin of
    /// the shaders' `textureLod(texture, uv, 0.0)` (bilinear weights in f32, where the device
    /// uses its own sub-texel precision: 8 bits on most hardware).
    pub fn eval_level0(&self, uv: Vec2) -> Vec4 {
        let (w, h) = (self.width() as i64, self.height() as i64);
        let x = uv.x as f64 * w as f64;
        let y = uv.y as f64 * h as f64;
        if self.sampler.nearest {
            let i = wrap(x.floor() as i64, w, self.sampler.wrap_u);
            let j = wrap(y.floor() as i64, h, self.sampler.wrap_v);
            return self.texel_linear(i as u32, j as u32);
        }
        let (fx, fy) = (x - 0.5, y - 0.5);
        let (x0, y0) = (fx.floor(), fy.floor());
        let (tx, ty) = ((fx - x0) as f32, (fy - y0) as f32);
        let at = |i: i64, j: i64| {
            let i = wrap(i, w, self.sampler.wrap_u);
            let j = wrap(j, h, self.sampler.wrap_v);
            self.texel_linear(i as u32, j as u32)
        };
        let (x0, y0) = (x0 as i64, y0 as i64);
        let top = at(x0, y0) * (1.0 - tx) + at(x0 + 1, y0) * tx;
        let bottom = at(x0, y0 + 1) * (1.0 - tx) + at(x0 + 1, y0 + 1) * tx;
        top * (1.0 - ty) + bottom * ty
    }
}

/// A texel index under a wrap mode (Vulkan's rules for REPEAT, CLAMP_TO_EDGE,
/// MIRRORED_REPEAT).
fn wrap(i: i64, n: i64, mode: Wrap) -> i64 {
    match mode {
        Wrap::Repeat => i.rem_euclid(n),
        Wrap::ClampToEdge => i.clamp(0, n - 1),
        Wrap::MirroredRepeat => {
            let m = i.rem_euclid(2 * n);
            if m < n {
                m
            } else {
                2 * n - 1 - m
            }
        }
    }
}

fn check_dimensions(w: u32, h: u32) -> Result<(), String> {
    if w == 0 || h == 0 {
        return Err(format!("an image of {w}×{h} texels"));
    }
    if w > MAX_TEXTURE_DIMENSION || h > MAX_TEXTURE_DIMENSION || w as u64 * h as u64 > MAX_TEXTURE_PIXELS {
        return Err(format!(
            "{w}×{h} texels exceed the limit ({MAX_TEXTURE_DIMENSION} per side, {MAX_TEXTURE_PIXELS} in all)"
        ));
    }
    Ok(())
}

/// The next mip level: each texel the mean of (up to) 2×2 texels of `l` in linear light.
fn downsample(l: &MipLevel, encoding: Encoding) -> MipLevel {
    let (w, h) = ((l.width / 2).max(1), (l.height / 2).max(1));
    let decode = |v: u8| match encoding {
        Encoding::Srgb => srgb_to_linear(v as f32 / 255.0),
        Encoding::Linear => v as f32 / 255.0,
    };
    let encode = |v: f32| {
        let v = match encoding {
            Encoding::Srgb => linear_to_srgb(v),
            Encoding::Linear => v,
        };
        (v.clamp(0.0, 1.0) * 255.0).round() as u8
    };
    let mut texels = Vec::with_capacity((w * h) as usize);
    for y in 0..h {
        for x in 0..w {
            let mut sum = [0.0f32; 4];
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let sx = (2 * x + dx).min(l.width - 1);
                let sy = (2 * y + dy).min(l.height - 1);
                let t = l.texels[(sy * l.width + sx) as usize];
                for c in 0..3 {
                    sum[c] += decode(t[c]);
                }
                sum[3] += t[3] as f32 / 255.0;
            }
            texels.push([
                encode(sum[0] / 4.0),
                encode(sum[1] / 4.0),
                encode(sum[2] / 4.0),
                (sum[3] / 4.0 * 255.0).round() as u8,
            ]);
        }
    }
    MipLevel { width: w, height: h, texels }
}

/// KHR_texture_transform: uv' = offset + R(rotation) · (scale ⊙ uv), the rotation turning
/// the UVs counter-clockwise as the extension's example reads them (`offset [0, 1]`, rotation
/// π/2, scale ½ selects the lower-left quadrant): u' = cos·u + sin·v, v' = −sin·u + cos·v.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UvTransform {
    pub offset: Vec2,
    pub rotation: f32,
    pub scale: Vec2,
}

impl Default for UvTransform {
    fn default() -> Self {
        UvTransform { offset: Vec2::ZERO, rotation: 0.0, scale: Vec2::ONE }
    }
}

impl UvTransform {
    /// The affine map as two rows [a, b, c]: u' = a·u + b·v + c (the shaders' layout).
    pub fn rows(&self) -> [[f32; 3]; 2] {
        let (s, c) = self.rotation.sin_cos();
        [[c * self.scale.x, s * self.scale.y, self.offset.x], [-s * self.scale.x, c * self.scale.y, self.offset.y]]
    }

    pub fn apply(&self, uv: Vec2) -> Vec2 {
        let r = self.rows();
        Vec2::new(r[0][0] * uv.x + r[0][1] * uv.y + r[0][2], r[1][0] * uv.x + r[1][1] * uv.y + r[1][2])
    }
}

/// A material's use of a texture: which one, and the UV transform in front of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TextureRef {
    /// Index into `Scene::textures`.
    pub texture: u32,
    pub transform: UvTransform,
}

impl TextureRef {
    pub fn new(texture: u32) -> TextureRef {
        TextureRef { texture, transform: UvTransform::default() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_round_trips_and_mips_average_in_linear_light() {
        for v in 0..=255u8 {
            let back = (linear_to_srgb(srgb_to_linear(v as f32 / 255.0)) * 255.0).round() as u8;
            assert_eq!(back, v);
        }
        // Black and white texels average to linear 0.5 = sRGB 188, not 128.
        let t = Texture::from_rgba8(
            "t",
            2,
            2,
            vec![[0, 0, 0, 0], [255, 255, 255, 255], [255, 255, 255, 255], [0, 0, 0, 0]],
            Encoding::Srgb,
            SamplerDesc::default(),
        );
        assert_eq!(t.levels.len(), 2);
        assert_eq!(t.levels[1].texels, vec![[188, 188, 188, 128]]);
        let lin = Texture { encoding: Encoding::Linear, ..t.clone() };
        assert_eq!(downsample(&lin.levels[0], Encoding::Linear).texels, vec![[128, 128, 128, 128]]);
        // A 5×3 chain: 2×1, then 1×1.
        let t = Texture::from_rgba8("t", 5, 3, vec![[9; 4]; 15], Encoding::Linear, SamplerDesc::default());
        let sizes: Vec<(u32, u32)> = t.levels.iter().map(|l| (l.width, l.height)).collect();
        assert_eq!(sizes, vec![(5, 3), (2, 1), (1, 1)]);
    }

    #[test]
    fn level0_evaluation_filters_and_wraps_like_vulkan() {
        let texels = vec![[0, 0, 0, 255], [255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 255, 255]];
        let mut s = SamplerDesc { nearest: true, ..SamplerDesc::default() };
        let t = Texture::from_rgba8("t", 2, 2, texels.clone(), Encoding::Linear, s);
        assert_eq!(t.eval_level0(Vec2::new(0.75, 0.25)), Vec4::new(1.0, 0.0, 0.0, 1.0));
        assert_eq!(t.eval_level0(Vec2::new(1.25, -0.75)), Vec4::new(0.0, 0.0, 0.0, 1.0), "repeat");
        s.wrap_u = Wrap::ClampToEdge;
        let t = Texture { sampler: s, ..t };
        assert_eq!(t.eval_level0(Vec2::new(1.25, 0.25)), Vec4::new(1.0, 0.0, 0.0, 1.0), "clamp");
        s.wrap_u = Wrap::MirroredRepeat;
        let t = Texture { sampler: s, ..t };
        assert_eq!(t.eval_level0(Vec2::new(1.25, 0.25)), Vec4::new(1.0, 0.0, 0.0, 1.0), "mirror");
        assert_eq!(t.eval_level0(Vec2::new(1.75, 0.25)), Vec4::new(0.0, 0.0, 0.0, 1.0), "mirror");
        // Bilinear: the centre of the four texels is their mean.
        let t = Texture { sampler: SamplerDesc::default(), ..t };
        let c = t.eval_level0(Vec2::new(0.5, 0.5));
        assert!((c - Vec4::new(0.25, 0.25, 0.25, 1.0)).abs().max_element() < 1e-6, "{c}");
    }

    #[test]
    fn texture_transform_matches_the_extension_example() {
        // offset [0, 1], rotation π/2, scale ½: the lower-left quadrant (v grows downwards).
        let t =
            UvTransform { offset: Vec2::new(0.0, 1.0), rotation: std::f32::consts::FRAC_PI_2, scale: Vec2::splat(0.5) };
        for (uv, expected) in [
            (Vec2::new(0.0, 0.0), Vec2::new(0.0, 1.0)),
            (Vec2::new(1.0, 0.0), Vec2::new(0.0, 0.5)),
            (Vec2::new(0.0, 1.0), Vec2::new(0.5, 1.0)),
            (Vec2::new(1.0, 1.0), Vec2::new(0.5, 0.5)),
        ] {
            assert!((t.apply(uv) - expected).length() < 1e-6, "{uv} → {} (expected {expected})", t.apply(uv));
        }
    }

    #[test]
    fn decoding_refuses_bad_images_before_allocating() {
        let s = SamplerDesc::default();
        assert!(Texture::decode(b"not an image", "x", Encoding::Srgb, s).unwrap_err().contains("not a PNG or JPEG"));
        // A PNG header claiming 100000 × 100000 pixels.
        let mut bytes = Vec::new();
        {
            use image::ImageEncoder as _;
            image::codecs::png::PngEncoder::new(&mut bytes)
                .write_image(&[1, 2, 3, 4], 1, 1, image::ExtendedColorType::Rgba8)
                .unwrap();
        }
        let decoded = Texture::decode(&bytes, "x", Encoding::Srgb, s).unwrap();
        assert_eq!(decoded.levels[0].texels, vec![[1, 2, 3, 4]]);
        // IHDR starts at byte 16: width, height (big-endian), then its CRC — patch both.
        let mut huge = bytes.clone();
        huge[16..20].copy_from_slice(&100_000u32.to_be_bytes());
        huge[20..24].copy_from_slice(&100_000u32.to_be_bytes());
        let crc = crc32(&huge[12..29]);
        huge[29..33].copy_from_slice(&crc.to_be_bytes());
        let e = Texture::decode(&huge, "x", Encoding::Srgb, s).unwrap_err();
        assert!(e.contains("exceed the limit") || e.contains("limit"), "{e}");
    }

    fn crc32(data: &[u8]) -> u32 {
        let mut crc = 0xffff_ffffu32;
        for &b in data {
            crc ^= b as u32;
            for _ in 0..8 {
                crc = if crc & 1 != 0 { (crc >> 1) ^ 0xedb8_8320 } else { crc >> 1 };
            }
        }
        !crc
    }
}
