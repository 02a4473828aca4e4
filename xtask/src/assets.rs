//! Generators of the scenes in `assets/` (all made by this project).
use anyhow::{Context, Result};
use std::fmt::Write as _;
use std::path::Path;

type V3 = [f64; 3];

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// An OBJ being written: quads whose front side (CCW) is checked against the intended normal.
#[derive(Default)]
pub struct ObjWriter {
    text: String,
    vertex_count: usize,
}

impl ObjWriter {
    pub fn object(&mut self, name: &str, material: &str) {
        let _ = writeln!(self.text, "\no {name}\nusemtl {material}");
    }

    /// A planar quad p0 p1 p2 p3 (in order around it), wound so it faces `normal`.
    pub fn quad(&mut self, mut p: [V3; 4], normal: V3) {
        if dot(cross(sub(p[1], p[0]), sub(p[2], p[0])), normal) < 0.0 {
            p.reverse();
        }
        for v in p {
            let _ = writeln!(self.text, "v {} {} {}", fmt(v[0]), fmt(v[1]), fmt(v[2]));
        }
        let n = self.vertex_count;
        let _ = writeln!(self.text, "f {} {} {} {}", n + 1, n + 2, n + 3, n + 4);
        self.vertex_count += 4;
    }

    /// An axis-aligned box of `size` rotated by `angle_deg` about +Y, standing on y = 0 at
    /// (cx, cz): its four sides and top, facing out.
    pub fn rotated_box(&mut self, cx: f64, cz: f64, size: V3, angle_deg: f64) {
        let (s, c) = angle_deg.to_radians().sin_cos();
        let at = |x: f64, y: f64, z: f64| -> V3 { [cx + c * x + s * z, y, cz - s * x + c * z] };
        let rot = |n: V3| -> V3 { [c * n[0] + s * n[2], n[1], -s * n[0] + c * n[2]] };
        let (hx, h, hz) = (size[0] / 2.0, size[1], size[2] / 2.0);
        self.quad(
            [
                at(-hx, h, -hz),
                at(hx, h, -hz),
                at(hx, h, hz),
                at(-hx, h, hz),
            ],
            [0.0, 1.0, 0.0],
        );
        self.quad(
            [
                at(-hx, 0.0, hz),
                at(hx, 0.0, hz),
                at(hx, h, hz),
                at(-hx, h, hz),
            ],
            rot([0.0, 0.0, 1.0]),
        );
        self.quad(
            [
                at(-hx, 0.0, -hz),
                at(hx, 0.0, -hz),
                at(hx, h, -hz),
                at(-hx, h, -hz),
            ],
            rot([0.0, 0.0, -1.0]),
        );
        self.quad(
            [
                at(hx, 0.0, -hz),
                at(hx, 0.0, hz),
                at(hx, h, hz),
                at(hx, h, -hz),
            ],
            rot([1.0, 0.0, 0.0]),
        );
        self.quad(
            [
                at(-hx, 0.0, -hz),
                at(-hx, 0.0, hz),
                at(-hx, h, hz),
                at(-hx, h, -hz),
            ],
            rot([-1.0, 0.0, 0.0]),
        );
    }

    pub fn finish(self, header: &str, mtllib: &str) -> String {
        format!("{header}mtllib {mtllib}\n{}", self.text)
    }
}

fn fmt(x: f64) -> String {
    let r = (x * 1e6).round() / 1e6;
    let s = format!("{r}");
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

/// The default scene: a Cornell-style box (x ∈ [−1, 1], y ∈ [0, 2], z ∈ [−1, 1], open at +z)
/// with a 0.5 × 0.5 area light under the ceiling and two boxes.
pub fn cornell() -> Vec<(&'static str, String)> {
    let mut obj = ObjWriter::default();
    obj.object("floor", "white");
    obj.quad(
        [
            [-1.0, 0.0, -1.0],
            [1.0, 0.0, -1.0],
            [1.0, 0.0, 1.0],
            [-1.0, 0.0, 1.0],
        ],
        [0.0, 1.0, 0.0],
    );
    obj.object("ceiling", "white");
    obj.quad(
        [
            [-1.0, 2.0, -1.0],
            [1.0, 2.0, -1.0],
            [1.0, 2.0, 1.0],
            [-1.0, 2.0, 1.0],
        ],
        [0.0, -1.0, 0.0],
    );
    obj.object("back_wall", "white");
    obj.quad(
        [
            [-1.0, 0.0, -1.0],
            [1.0, 0.0, -1.0],
            [1.0, 2.0, -1.0],
            [-1.0, 2.0, -1.0],
        ],
        [0.0, 0.0, 1.0],
    );
    obj.object("left_wall", "red");
    obj.quad(
        [
            [-1.0, 0.0, -1.0],
            [-1.0, 0.0, 1.0],
            [-1.0, 2.0, 1.0],
            [-1.0, 2.0, -1.0],
        ],
        [1.0, 0.0, 0.0],
    );
    obj.object("right_wall", "green");
    obj.quad(
        [
            [1.0, 0.0, -1.0],
            [1.0, 0.0, 1.0],
            [1.0, 2.0, 1.0],
            [1.0, 2.0, -1.0],
        ],
        [-1.0, 0.0, 0.0],
    );
    obj.object("light", "light");
    obj.quad(
        [
            [-0.25, 1.98, -0.25],
            [0.25, 1.98, -0.25],
            [0.25, 1.98, 0.25],
            [-0.25, 1.98, 0.25],
        ],
        [0.0, -1.0, 0.0],
    );
    obj.object("short_box", "white");
    obj.rotated_box(0.35, 0.35, [0.6, 0.6, 0.6], -18.0);
    obj.object("tall_box", "white");
    obj.rotated_box(-0.35, -0.3, [0.6, 1.2, 0.6], 20.0);
    let header = "# neelab default scene: a Cornell-style box with one area light.\n# Generated by `cargo xtask gen-assets` (xtask/src/assets.rs); do not edit by hand.\n";
    let mtl = "# Generated by `cargo xtask gen-assets`.\n\
newmtl white\nKd 0.73 0.73 0.73\nKs 0 0 0\nKe 0 0 0\nillum 1\n\n\
newmtl red\nKd 0.63 0.065 0.05\nKs 0 0 0\nKe 0 0 0\nillum 1\n\n\
newmtl green\nKd 0.14 0.45 0.091\nKs 0 0 0\nKe 0 0 0\nillum 1\n\n\
newmtl light\nKd 0.78 0.78 0.78\nKs 0 0 0\nKe 15 11 6\nillum 1\n";
    let toml = "# neelab default scene: a Cornell-style box with one area light.\n\
# Generated by `cargo xtask gen-assets` (xtask/src/assets.rs).\n\n\
[camera]\nfrom = [0.0, 1.0, 3.9]\nto = [0.0, 1.0, 0.0]\nup = [0.0, 1.0, 0.0]\nvfov = 38.0\n\n\
[render]\nwidth = 256\nheight = 256\nspp = 64\nmax_bounces = 8\nseed = 1\n\n\
[[mesh]]\npath = \"cornell.obj\"\n";
    vec![
        (
            "scenes/cornell/cornell.obj",
            obj.finish(header, "cornell.mtl"),
        ),
        ("scenes/cornell/cornell.mtl", mtl.to_string()),
        ("scenes/cornell/cornell.toml", toml.to_string()),
    ]
}

/// Writes (or with `check`, compares) every generated asset; returns the paths that differ.
pub fn write_all(assets: &Path, check: bool) -> Result<Vec<String>> {
    let mut differing = Vec::new();
    for (rel, text) in cornell() {
        let path = assets.join(rel);
        let current = std::fs::read_to_string(&path).ok();
        if current.as_deref() != Some(text.as_str()) {
            differing.push(rel.to_string());
            if !check {
                std::fs::create_dir_all(path.parent().expect("asset paths have a folder"))?;
                std::fs::write(&path, &text)
                    .with_context(|| format!("writing {}", path.display()))?;
                println!("wrote {}", path.display());
            }
        }
    }
    Ok(differing)
}

#[cfg(test)]
mod tests {
    #[test]
    fn committed_assets_match_their_generators() {
        let assets = super::super::workspace_root().join("assets");
        let differing = super::write_all(&assets, true).unwrap();
        assert!(
            differing.is_empty(),
            "run `cargo xtask gen-assets`: {differing:?}"
        );
    }
}
