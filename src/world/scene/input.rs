//! Reading input files without trusting them: only regular files (a device such as
//! `/dev/zero` or a FIFO is refused before it is opened, so nothing blocks or reads forever),
//! each read bounded by a documented cap checked against the file's own length first, and
//! the limits that every loader checks a file's claims against before it allocates
//! (docs/scenes.md, "Input limits").
use super::SceneError;
use std::io::Read;
use std::path::Path;

const MIB: u64 = 1 << 20;

/// The largest TOML scene file or settings file.
pub const MAX_SCENE_FILE_BYTES: u64 = 16 * MIB;
/// The largest MTL material library.
pub const MAX_MTL_BYTES: u64 = 64 * MIB;
/// The largest OBJ, glTF JSON, GLB or external glTF buffer file.
pub const MAX_MODEL_BYTES: u64 = 2048 * MIB;
/// The largest EXR file (environment maps, reference images).
pub const MAX_EXR_BYTES: u64 = 2048 * MIB;
/// The most pixels an EXR may claim (16384 × 8192): 1.6 GB of f32 RGB once decoded.
pub const MAX_EXR_PIXELS: u64 = 1 << 27;
/// The most mesh instances a scene may have once its glTF node graph is flattened (TLAS
/// instances cost 64 bytes each; Vulkan's custom index has 24 bits, this is 2^20).
pub const MAX_INSTANCES: usize = 1 << 20;
/// The most vertices or triangles one mesh may have: indices are 32-bit on the device.
pub const MAX_MESH_ELEMENTS: u64 = 1 << 31;

/// Reads a whole input file: `role` says what it is in messages ("OBJ mesh", "glTF
/// buffer 0"), `cap` is the most bytes accepted.
pub fn read_bounded(path: &Path, role: &str, cap: u64) -> Result<Vec<u8>, SceneError> {
    let err = |m: String| SceneError::new(path, format!("{role}: {m}"));
    // `metadata` follows symlinks, so a link to /dev/zero is seen as the device it is, and a
    // FIFO is refused here without being opened (opening one blocks until a writer comes).
    let meta = std::fs::metadata(path).map_err(|e| err(format!("cannot read: {}", io_reason(&e))))?;
    if !meta.is_file() {
        let kind = if meta.is_dir() { "a folder" } else { "not a regular file (a device, FIFO or socket)" };
        return Err(err(format!("is {kind}: refused")));
    }
    check_size(meta.len(), cap).map_err(err)?;
    let file = std::fs::File::open(path).map_err(|e| err(format!("cannot open: {}", io_reason(&e))))?;
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // The file may have grown since `metadata`: read at most one byte past the cap.
    file.take(cap + 1).read_to_end(&mut bytes).map_err(|e| err(format!("cannot read: {}", io_reason(&e))))?;
    check_size(bytes.len() as u64, cap).map_err(err)?;
    Ok(bytes)
}

/// `read_bounded` for UTF-8 text.
pub fn read_text_bounded(path: &Path, role: &str, cap: u64) -> Result<String, SceneError> {
    let bytes = read_bounded(path, role, cap)?;
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() + 1;
        SceneError::new(path, format!("{role}: line {line}: not valid UTF-8 text (byte {at})"))
    })
}

fn check_size(len: u64, cap: u64) -> Result<(), String> {
    if len > cap {
        Err(format!(
            "{len} bytes is more than the {} MiB this kind of file may have (docs/scenes.md, \"Input limits\")",
            cap / MIB
        ))
    } else {
        Ok(())
    }
}

/// An I/O error in words, without Rust's "(os error N)" suffix.
pub fn io_reason(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "file not found".into(),
        std::io::ErrorKind::PermissionDenied => "permission denied".into(),
        _ => {
            let s = e.to_string();
            s.split(" (os error").next().unwrap_or(&s).to_string()
        }
    }
}

/// An EXR's first RGB(A) layer, read bounded: the headers are read first and their claims
/// (pixel count, and for uncompressed files the bytes those pixels need) checked against
/// [`MAX_EXR_PIXELS`] and the file's length before any pixel buffer is allocated. Returns
/// (width, height, row-major RGB, row 0 at the top).
pub fn read_rgb_exr(path: &Path, role: &str) -> Result<(usize, usize, Vec<[f32; 3]>), SceneError> {
    use exr::prelude::*;
    let err = |m: String| SceneError::new(path, format!("{role}: {m}"));
    let bytes = read_bounded(path, role, MAX_EXR_BYTES)?;
    let meta = exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(&bytes[..]), false)
        .map_err(|e| err(format!("not a readable EXR header: {e}")))?;
    for header in meta.headers.iter() {
        let (w, h) = (header.layer_size.width() as u64, header.layer_size.height() as u64);
        if w * h > MAX_EXR_PIXELS {
            return Err(err(format!("claims {w}×{h} pixels, more than the {MAX_EXR_PIXELS} allowed")));
        }
        let raw = w * h * header.channels.bytes_per_pixel as u64;
        if header.compression == Compression::Uncompressed && raw > bytes.len() as u64 {
            return Err(err(format!(
                "claims {w}×{h} uncompressed pixels ({raw} bytes) but the file has {} bytes",
                bytes.len()
            )));
        }
    }
    // The decoder is a dependency: should it panic on bytes the checks above let through,
    // the file is named instead of the process dying (and nothing is printed).
    let decoded = guarded("the EXR decoder", || {
        read()
            .no_deep_data()
            .largest_resolution_level()
            .rgba_channels(
                |res, _| (res.width(), vec![[0.0f32; 3]; res.width() * res.height()]),
                |(w, px): &mut (usize, Vec<[f32; 3]>), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                    px[pos.y() * *w + pos.x()] = [r, g, b]
                },
            )
            .first_valid_layer()
            .all_attributes()
            .from_buffered(std::io::Cursor::new(&bytes[..]))
    })
    .map_err(err)?
    .map_err(|e| err(format!("cannot read EXR: {e}")))?;
    let size = decoded.layer_data.size;
    Ok((size.width(), size.height(), decoded.layer_data.channel_data.pixels.1))
}

/// Runs a dependency's decoder (`what` names it: "the PNG/JPEG decoder") on untrusted bytes:
/// should it panic on bytes the checks before it let through, the panic becomes an error
/// (its message kept, the caller names the file) and nothing is printed — the default panic
/// hook's "thread … panicked at …" text is for neelab's own bugs, not for a malformed file.
/// The one guard every decoder runs behind (png and jpeg through `image`, the gltf crate,
/// exr, tobj). Guards nest; a panic outside one still reaches the default hook.
pub fn guarded<T>(what: &str, decode: impl FnOnce() -> T) -> Result<T, String> {
    use std::cell::{Cell, RefCell};
    thread_local! {
        static DEPTH: Cell<u32> = const { Cell::new(0) };
        static MESSAGE: RefCell<Option<String>> = const { RefCell::new(None) };
    }
    static QUIET_HOOK: std::sync::Once = std::sync::Once::new();
    QUIET_HOOK.call_once(|| {
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if DEPTH.with(Cell::get) > 0 {
                let payload = info.payload();
                let text = payload
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| payload.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "no message".into());
                MESSAGE.with(|m| *m.borrow_mut() = Some(text));
            } else {
                default(info)
            }
        }));
    });
    DEPTH.with(|d| d.set(d.get() + 1));
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(decode));
    DEPTH.with(|d| d.set(d.get() - 1));
    result.map_err(|_| {
        let message = MESSAGE.with(|m| m.borrow_mut().take()).unwrap_or_else(|| "no message".into());
        format!(
            "{what} failed on this file ({message}): it is malformed in a way neelab does not check yet (a neelab \
             bug: please report it)"
        )
    })
}

/// A finite number, or an error naming `what`.
pub fn finite_f32(what: &str, v: f32) -> Result<f32, String> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("{what} is not finite: {v}"))
    }
}

/// A finite number in [lo, hi], or an error naming `what`.
pub fn in_range_f32(what: &str, v: f32, lo: f32, hi: f32) -> Result<f32, String> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{what} must be in [{lo}, {hi}], got {v}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_guarded_panic_is_an_error_with_its_message() {
        let e = guarded("the test decoder", || -> u32 { panic!("index out of range") }).unwrap_err();
        assert!(e.starts_with("the test decoder failed on this file (index out of range)"), "{e}");
        assert_eq!(guarded("x", || 7), Ok(7));
        // Nested: the inner guard's panic stays inside it.
        let outer = guarded("outer", || guarded("inner", || -> u8 { panic!("{}", 42) }));
        assert!(outer.unwrap().unwrap_err().contains("inner failed on this file (42)"));
    }

    #[test]
    fn devices_folders_and_oversized_files_are_refused() {
        let e = read_bounded(Path::new("/dev/zero"), "OBJ mesh", MAX_MODEL_BYTES).unwrap_err();
        assert!(e.to_string().contains("/dev/zero: OBJ mesh: is not a regular file"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let e = read_bounded(dir.path(), "scene", 10).unwrap_err();
        assert!(e.to_string().contains("is a folder"), "{e}");
        let f = dir.path().join("big.toml");
        std::fs::write(&f, vec![b'#'; 11]).unwrap();
        let e = read_bounded(&f, "scene", 10).unwrap_err();
        assert!(e.to_string().contains("11 bytes is more than"), "{e}");
        assert_eq!(read_bounded(&f, "scene", 11).unwrap().len(), 11);
        let e = read_bounded(&dir.path().join("missing"), "scene", 10).unwrap_err();
        assert!(e.to_string().ends_with("scene: cannot read: file not found"), "{e}");
        std::fs::write(&f, b"ok\n\xff").unwrap();
        let e = read_text_bounded(&f, "scene", 10).unwrap_err();
        assert!(e.to_string().contains("line 2: not valid UTF-8"), "{e}");
    }
}
