//! Textures as the scene holds them: decoded 8-bit RGBA images with their whole mip chain,
//! the colour encoding their role asks for, and how they are sampled. Vulkan never appears
//! here (`render::gpu_scene` uploads them); the CPU evaluation (`Texture::eval_level0`) is the
//! twin of the device's `textureLod(…, 0)` that light power is integrated with.
//!
//! Decisions (docs/scenes.md, "Textures"):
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
use std::collections::HashMap;
use std::sync::Arc;

/// The largest width or height of a texture (Vulkan guarantees 4096; every desktop GPU and
/// lavapipe 16384).
pub const MAX_TEXTURE_DIMENSION: u32 = 16384;
/// The most texels one texture may have: 64 Mi, 256 MiB of RGBA8 (+ a third for its mips).
pub const MAX_TEXTURE_PIXELS: u64 = 1 << 26;
/// The largest texture file.
pub const MAX_TEXTURE_FILE_BYTES: u64 = 512 << 20;
/// The most memory a scene's decoded textures may take (RGBA8 with their mips: 4/3 × 4 bytes a
/// texel), summed from each image's header before it is decoded: 2 GiB, eight of the largest
/// textures. An image is decoded once however many samplers, materials and spellings of its
/// path use it (`TextureCache`).
pub const MAX_SCENE_TEXTURE_BYTES: u64 = 2 << 30;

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

/// A texture slot: an image's mip chain (shared by every slot that uses the same image in
/// the same encoding: one decode, one upload) and the sampler this slot reads it with.
#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    /// Where it came from (a file path, or "glTF image 3 of scene.gltf"), for messages.
    pub name: String,
    pub encoding: Encoding,
    pub sampler: SamplerDesc,
    /// Level 0 first, down to 1×1 (always the whole chain: a sampler that is not mipmapped
    /// reads level 0 only).
    pub levels: Arc<[MipLevel]>,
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
        let levels = decode_levels(bytes, encoding, MAX_SCENE_TEXTURE_BYTES, MAX_SCENE_TEXTURE_BYTES)?;
        Ok(Texture { name: name.to_string(), encoding, sampler, levels })
    }

    /// A texture from level-0 texels (rows top to bottom), with its mip chain built.
    pub fn from_rgba8(
        name: &str,
        width: u32,
        height: u32,
        texels: Vec<[u8; 4]>,
        encoding: Encoding,
        sampler: SamplerDesc,
    ) -> Texture {
        Texture { name: name.to_string(), encoding, sampler, levels: mip_chain(width, height, texels, encoding) }
    }

    pub fn width(&self) -> u32 {
        self.levels[0].width
    }

    pub fn height(&self) -> u32 {
        self.levels[0].height
    }

    /// Texel (x, y) of level 0 in linear values (sRGB decoded; alpha is always linear).
    pub fn texel_linear(&self, x: u32, y: u32) -> Vec4 {
        self.texel_linear_at(0, x, y)
    }

    /// Texel (x, y) of mip level `level` in linear values.
    fn texel_linear_at(&self, level: usize, x: u32, y: u32) -> Vec4 {
        let l = &self.levels[level];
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
        self.eval_level(0, uv)
    }

    /// `eval_level0` on mip level `level` (light power integration reads coarse levels).
    pub fn eval_level(&self, level: usize, uv: Vec2) -> Vec4 {
        let l = &self.levels[level];
        let (w, h) = (l.width as i64, l.height as i64);
        let x = uv.x as f64 * w as f64;
        let y = uv.y as f64 * h as f64;
        if self.sampler.nearest {
            let i = wrap(x.floor() as i64, w, self.sampler.wrap_u);
            let j = wrap(y.floor() as i64, h, self.sampler.wrap_v);
            return self.texel_linear_at(level, i as u32, j as u32);
        }
        let (fx, fy) = (x - 0.5, y - 0.5);
        let (x0, y0) = (fx.floor(), fy.floor());
        let (tx, ty) = ((fx - x0) as f32, (fy - y0) as f32);
        let at = |i: i64, j: i64| {
            let i = wrap(i, w, self.sampler.wrap_u);
            let j = wrap(j, h, self.sampler.wrap_v);
            self.texel_linear_at(level, i as u32, j as u32)
        };
        let (x0, y0) = (x0 as i64, y0 as i64);
        let top = at(x0, y0) * (1.0 - tx) + at(x0 + 1, y0) * tx;
        let bottom = at(x0, y0 + 1) * (1.0 - tx) + at(x0 + 1, y0 + 1) * tx;
        top * (1.0 - ty) + bottom * ty
    }
}

/// Decodes a PNG or JPEG file's bytes into a mip chain, refusing one whose decoded size (from
/// its header, before any pixel is decoded) exceeds `budget` bytes (what is left of `cap`). The png and jpeg crates
/// panic on some malformed files (a PLTE chunk whose length is not a multiple of 3): behind
/// `input::guarded` that is an error like any other.
pub fn decode_levels(bytes: &[u8], encoding: Encoding, budget: u64, cap: u64) -> Result<Arc<[MipLevel]>, String> {
    super::input::guarded("the PNG/JPEG decoder", || decode_levels_unguarded(bytes, encoding, budget, cap))?
}

fn decode_levels_unguarded(bytes: &[u8], encoding: Encoding, budget: u64, cap: u64) -> Result<Arc<[MipLevel]>, String> {
    use image::ImageDecoder as _;
    let format = image::guess_format(bytes).map_err(|_| "not a PNG or JPEG image".to_string())?;
    if !matches!(format, image::ImageFormat::Png | image::ImageFormat::Jpeg) {
        return Err(format!("{format:?} images are not supported (PNG and JPEG are)"));
    }
    if format == image::ImageFormat::Png {
        check_png_chunks(bytes).map_err(|m| format!("cannot decode: {m}"))?;
    }
    let cursor = std::io::Cursor::new(bytes);
    let reader = image::ImageReader::with_format(cursor, format);
    // The header first: a 65536² claim is refused before anything is allocated.
    let mut decoder = reader.into_decoder().map_err(|e| format!("cannot decode: {e}"))?;
    let (w, h) = decoder.dimensions();
    check_dimensions(w, h)?;
    let needed = decoded_bytes(w, h);
    if needed > budget {
        return Err(format!(
            "{w}×{h} texels would take {:.1} MiB decoded with mips; the scene's textures may take {:.1} MiB in \
             all ({:.1} MiB are left)",
            needed as f64 / (1 << 20) as f64,
            cap as f64 / (1 << 20) as f64,
            budget as f64 / (1 << 20) as f64
        ));
    }
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_TEXTURE_DIMENSION);
    limits.max_image_height = Some(MAX_TEXTURE_DIMENSION);
    limits.max_alloc = Some(MAX_TEXTURE_PIXELS * 16);
    decoder.set_limits(limits).map_err(|e| format!("cannot decode: {e}"))?;
    let image = image::DynamicImage::from_decoder(decoder).map_err(|e| format!("cannot decode: {e}"))?;
    let rgba = image.to_rgba8();
    let texels: Vec<[u8; 4]> = rgba.pixels().map(|p| p.0).collect();
    Ok(mip_chain(w, h, texels, encoding))
}

/// The PNG chunk rules the png crate assumes and does not check (it panicked on a PLTE chunk
/// whose length is not a multiple of 3, also with tRNS or at 4-bit depth): chunks lie within
/// the file, IHDR comes first and is 13 bytes, a palette has whole RGB entries — at most 256,
/// and at most 2^depth for an indexed image — and a tRNS chunk fits its colour type (no more
/// alphas than palette entries; 2 bytes for grey, 6 for RGB; none for images with alpha).
pub fn check_png_chunks(bytes: &[u8]) -> Result<(), String> {
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    let mut at = 8usize;
    let (mut depth, mut colour, mut palette) = (None::<u8>, None::<u8>, None::<usize>);
    while at + 8 <= bytes.len() {
        let len = be(&bytes[at..at + 4]) as usize;
        let kind = &bytes[at + 4..at + 8];
        let data =
            at.checked_add(8 + len).filter(|&end| end <= bytes.len()).map(|end| &bytes[at + 8..end]).ok_or_else(
                || format!("PNG: chunk {} at byte {at} claims {len} bytes past the end", String::from_utf8_lossy(kind)),
            )?;
        match kind {
            b"IHDR" => {
                if len != 13 {
                    return Err(format!("PNG: IHDR of {len} bytes (it is 13)"));
                }
                depth = Some(data[8]);
                colour = Some(data[9]);
            }
            _ if depth.is_none() => return Err("PNG: the first chunk is not IHDR".into()),
            b"PLTE" => {
                let entries = len / 3;
                if !len.is_multiple_of(3) || entries == 0 || entries > 256 {
                    return Err(format!(
                        "PNG: a PLTE chunk of {len} bytes (a palette is 1 to 256 RGB entries of 3 bytes)"
                    ));
                }
                if colour == Some(3) && depth.is_some_and(|d| d < 8 && entries > 1 << d) {
                    return Err(format!(
                        "PNG: {entries} palette entries for a {}-bit indexed image",
                        depth.unwrap_or(0)
                    ));
                }
                palette = Some(entries);
            }
            b"tRNS" => {
                let fits = match colour {
                    Some(0) => len == 2,
                    Some(2) => len == 6,
                    Some(3) => palette.is_some_and(|p| len <= p),
                    _ => false,
                };
                if !fits {
                    return Err(format!(
                        "PNG: a tRNS chunk of {len} bytes does not fit colour type {:?}",
                        colour.unwrap_or(0)
                    ));
                }
            }
            b"IEND" => break,
            _ => {}
        }
        at += 12 + len;
    }
    Ok(())
}

/// What a w × h image takes decoded: RGBA8 with its mip chain (at most 4/3 of level 0).
pub fn decoded_bytes(w: u32, h: u32) -> u64 {
    (w as u64 * h as u64 * 4).div_ceil(3) * 4
}

/// Level 0 and every level below it down to 1×1.
fn mip_chain(width: u32, height: u32, texels: Vec<[u8; 4]>, encoding: Encoding) -> Arc<[MipLevel]> {
    assert_eq!(texels.len(), width as usize * height as usize, "texel count");
    let mut levels = vec![MipLevel { width, height, texels }];
    while let Some(last) = levels.last().filter(|l| l.width > 1 || l.height > 1) {
        levels.push(downsample(last, encoding));
    }
    levels.into()
}

/// Where an image's bytes came from, for `TextureCache`: a file by its canonical path (every
/// spelling of it — `sub/../t.png`, a symlink — is one file), or an image embedded in a glTF
/// file (a buffer view or data URI) by that file's canonical path and the image's index.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum ImageSource {
    File(std::path::PathBuf),
    Embedded(std::path::PathBuf, usize),
}

impl ImageSource {
    /// The source of a file, canonicalised where it exists.
    pub fn file(path: &std::path::Path) -> ImageSource {
        ImageSource::File(std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf()))
    }

    pub fn embedded(gltf: &std::path::Path, image: usize) -> ImageSource {
        ImageSource::Embedded(std::fs::canonicalize(gltf).unwrap_or_else(|_| gltf.to_path_buf()), image)
    }
}

/// The images a scene has decoded, by source and encoding, and the memory they take: each is
/// decoded once (a 16384 × 4096 PNG used by 18 samplers took 4.2 GiB before), and the scene's
/// total is held to `MAX_SCENE_TEXTURE_BYTES` from each header before decoding.
#[derive(Debug, Clone)]
pub struct TextureCache {
    decoded: HashMap<(ImageSource, Encoding), Arc<[MipLevel]>>,
    bytes: u64,
    cap: u64,
}

impl Default for TextureCache {
    fn default() -> Self {
        TextureCache::with_cap(MAX_SCENE_TEXTURE_BYTES)
    }
}

impl TextureCache {
    /// A cache that holds the decoded textures to `cap` bytes (`MAX_SCENE_TEXTURE_BYTES` for
    /// a scene; tests use less).
    pub fn with_cap(cap: u64) -> TextureCache {
        TextureCache { decoded: HashMap::new(), bytes: 0, cap }
    }

    /// The mip chain of `source` in `encoding`, decoded from `read()`'s bytes on first use.
    /// The same image in both encodings (colour and data) is decoded twice: its texels differ.
    pub fn get_or_decode<E>(
        &mut self,
        source: ImageSource,
        encoding: Encoding,
        read: impl FnOnce() -> Result<Vec<u8>, E>,
        decode_error: impl FnOnce(String) -> E,
    ) -> Result<Arc<[MipLevel]>, E> {
        if let Some(levels) = self.decoded.get(&(source.clone(), encoding)) {
            return Ok(levels.clone());
        }
        let bytes = read()?;
        let levels =
            decode_levels(&bytes, encoding, self.cap.saturating_sub(self.bytes), self.cap).map_err(decode_error)?;
        self.bytes += decoded_bytes(levels[0].width, levels[0].height);
        self.decoded.insert((source, encoding), levels.clone());
        Ok(levels)
    }

    /// The decoded memory of the scene's textures so far (bytes, by the headers' sizes).
    pub fn bytes(&self) -> u64 {
        self.bytes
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

/// The largest |offset|, |scale| and |rotation| (radians) of a texture transform: 2²⁰. With
/// texture coordinates up to `MAX_UV_COORDINATE`, every transformed coordinate and the uv
/// areas the ray cones use stay far inside f32 (a scale of 1e39 made a third of the samples
/// non-finite); a rotation past 2²⁰ radians has lost its fraction of a turn in f32.
pub const MAX_UV_TRANSFORM: f32 = 1_048_576.0;
/// The largest |u| or |v| of a vertex's texture coordinates: 2³² (uv areas, products of two
/// uv differences, stay below 1e20).
pub const MAX_UV_COORDINATE: f32 = 4_294_967_296.0;
/// The largest |normal scale| (glTF `normalTexture.scale`, MTL `-bm`): 10⁶ (a map is a step
/// function at every texel long before; past ~1e19 the perturbed normal's length overflows).
pub const MAX_NORMAL_SCALE: f32 = 1e6;

/// A finite number within ±`limit`, or what is wrong with it (`what` names the field).
pub fn check_magnitude(what: &str, v: f32, limit: f32) -> Result<f32, String> {
    if !v.is_finite() {
        Err(format!("{what} is not finite ({v})"))
    } else if v.abs() > limit {
        Err(format!("{what} is {v:e}, beyond ±{limit:e}"))
    } else {
        Ok(v)
    }
}

impl UvTransform {
    /// Whether every component is finite and within ±`MAX_UV_TRANSFORM` (the error names it).
    pub fn check(&self) -> Result<(), String> {
        for (what, v) in [
            ("offset u", self.offset.x),
            ("offset v", self.offset.y),
            ("scale u", self.scale.x),
            ("scale v", self.scale.y),
            ("rotation", self.rotation),
        ] {
            check_magnitude(what, v, MAX_UV_TRANSFORM)?;
        }
        Ok(())
    }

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
    fn an_image_is_decoded_once_and_the_total_is_capped_before_decoding() {
        use image::ImageEncoder as _;
        let mut png = Vec::new();
        image::codecs::png::PngEncoder::new(&mut png)
            .write_image(&[7u8; 64 * 64 * 4], 64, 64, image::ExtendedColorType::Rgba8)
            .unwrap();
        let mut cache = TextureCache::with_cap(2 * decoded_bytes(64, 64));
        let mut reads = 0;
        let get = |cache: &mut TextureCache, k: usize, reads: &mut i32| {
            cache.get_or_decode(
                ImageSource::Embedded("scene.gltf".into(), k),
                Encoding::Srgb,
                || -> Result<Vec<u8>, String> {
                    *reads += 1;
                    Ok(png.clone())
                },
                |m| m,
            )
        };
        let a = get(&mut cache, 0, &mut reads).unwrap();
        let again = get(&mut cache, 0, &mut reads).unwrap();
        assert!(Arc::ptr_eq(&a, &again) && reads == 1, "decoded once, read once");
        get(&mut cache, 1, &mut reads).unwrap();
        assert_eq!(cache.bytes(), 2 * decoded_bytes(64, 64));
        let e = get(&mut cache, 2, &mut reads).unwrap_err();
        assert!(e.contains("64×64 texels would take") && e.contains("(0.0 MiB are left)"), "{e}");
    }

    #[test]
    fn transforms_beyond_their_limits_are_named() {
        assert!(UvTransform::default().check().is_ok());
        let big = UvTransform { scale: Vec2::new(1.0, 3e6), ..Default::default() };
        assert_eq!(big.check().unwrap_err(), "scale v is 3e6, beyond ±1.048576e6");
        let inf = UvTransform { offset: Vec2::new(f32::INFINITY, 0.0), ..Default::default() };
        assert!(inf.check().unwrap_err().starts_with("offset u is not finite"));
        let spun = UvTransform { rotation: -2e6, ..Default::default() };
        assert!(spun.check().unwrap_err().starts_with("rotation is -2e6"));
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
