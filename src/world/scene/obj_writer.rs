//! Writing OBJ geometry: used by the asset generators (`cargo xtask gen-assets`) and tests.
//! Quads are wound so their front (counter-clockwise) side faces the normal the caller means.
use std::fmt::Write as _;

pub type P3 = [f64; 3];

fn sub(a: P3, b: P3) -> P3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn cross(a: P3, b: P3) -> P3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
fn dot(a: P3, b: P3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Formats a coordinate with at most 6 decimals and no "-0".
fn fmt(x: f64) -> String {
    let r = (x * 1e6).round() / 1e6;
    let s = format!("{r}");
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

#[derive(Default)]
pub struct ObjWriter {
    text: String,
    vertex_count: usize,
    /// Write coordinates exactly (shortest round-trip form) instead of to 6 decimals.
    precise: bool,
}

impl ObjWriter {
    /// A writer that keeps every coordinate exactly (for geometry at tiny or huge scales; the
    /// default 6 decimals keep the generated assets readable).
    pub fn precise() -> ObjWriter {
        ObjWriter { precise: true, ..Default::default() }
    }

    /// Starts an object (`o`) using material `material` (`usemtl`).
    pub fn object(&mut self, name: &str, material: &str) {
        let _ = writeln!(self.text, "\no {name}\nusemtl {material}");
    }

    /// Switches the material of the faces that follow (`usemtl`) within the current object.
    pub fn use_material(&mut self, material: &str) {
        let _ = writeln!(self.text, "usemtl {material}");
    }

    /// A planar quad p0 p1 p2 p3 (in order around it), wound so it faces `normal`.
    pub fn quad(&mut self, mut p: [P3; 4], normal: P3) {
        if dot(cross(sub(p[1], p[0]), sub(p[2], p[0])), normal) < 0.0 {
            p.reverse();
        }
        self.polygon(&p);
    }

    /// A triangle exactly as given (no winding change).
    pub fn triangle(&mut self, p: [P3; 3]) {
        self.polygon(&p);
    }

    fn polygon(&mut self, p: &[P3]) {
        let f = |x: f64| if self.precise { format!("{x:?}") } else { fmt(x) };
        for v in p {
            let _ = writeln!(self.text, "v {} {} {}", f(v[0]), f(v[1]), f(v[2]));
        }
        let n = self.vertex_count;
        let face: Vec<String> = (1..=p.len()).map(|i| (n + i).to_string()).collect();
        let _ = writeln!(self.text, "f {}", face.join(" "));
        self.vertex_count += p.len();
    }

    /// An axis-aligned box of `size` rotated by `angle_deg` about +Y, standing on y = 0 at
    /// (cx, cz): its four sides and top, facing out.
    pub fn rotated_box(&mut self, cx: f64, cz: f64, size: P3, angle_deg: f64) {
        let (s, c) = angle_deg.to_radians().sin_cos();
        let at = |x: f64, y: f64, z: f64| -> P3 { [cx + c * x + s * z, y, cz - s * x + c * z] };
        let rot = |n: P3| -> P3 { [c * n[0] + s * n[2], n[1], -s * n[0] + c * n[2]] };
        let (hx, h, hz) = (size[0] / 2.0, size[1], size[2] / 2.0);
        self.quad([at(-hx, h, -hz), at(hx, h, -hz), at(hx, h, hz), at(-hx, h, hz)], [0.0, 1.0, 0.0]);
        self.quad([at(-hx, 0.0, hz), at(hx, 0.0, hz), at(hx, h, hz), at(-hx, h, hz)], rot([0.0, 0.0, 1.0]));
        self.quad([at(-hx, 0.0, -hz), at(hx, 0.0, -hz), at(hx, h, -hz), at(-hx, h, -hz)], rot([0.0, 0.0, -1.0]));
        self.quad([at(hx, 0.0, -hz), at(hx, 0.0, hz), at(hx, h, hz), at(hx, h, -hz)], rot([1.0, 0.0, 0.0]));
        self.quad([at(-hx, 0.0, -hz), at(-hx, 0.0, hz), at(-hx, h, hz), at(-hx, h, -hz)], rot([-1.0, 0.0, 0.0]));
    }

    /// The six faces of the cube [−h, h]³, facing inwards (`inward`) or outwards.
    pub fn cube(&mut self, h: f64, inward: bool) {
        let s = if inward { -1.0 } else { 1.0 };
        for axis in 0..3 {
            for side in [-1.0, 1.0] {
                let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                let corner = |a: f64, b: f64| {
                    let mut p = [0.0; 3];
                    p[axis] = side * h;
                    p[u] = a * h;
                    p[v] = b * h;
                    p
                };
                let mut n = [0.0; 3];
                n[axis] = side * s;
                self.quad([corner(-1.0, -1.0), corner(1.0, -1.0), corner(1.0, 1.0), corner(-1.0, 1.0)], n);
            }
        }
    }

    /// A flat-shaded icosphere (a convex polyhedron) facing outwards (see [`icosphere`]).
    pub fn icosphere(&mut self, center: P3, radius: f64, subdivisions: u32) {
        for tri in icosphere(center, radius, subdivisions) {
            self.polygon(&tri);
        }
    }

    /// An icosphere with vertex normals (the sphere's own, `vn` per vertex): smooth shading.
    pub fn smooth_icosphere(&mut self, center: P3, radius: f64, subdivisions: u32) {
        let f = |x: f64| if self.precise { format!("{x:?}") } else { fmt(x) };
        for tri in icosphere(center, radius, subdivisions) {
            for v in &tri {
                let n = [(v[0] - center[0]) / radius, (v[1] - center[1]) / radius, (v[2] - center[2]) / radius];
                let _ = writeln!(
                    self.text,
                    "v {} {} {}\nvn {} {} {}",
                    f(v[0]),
                    f(v[1]),
                    f(v[2]),
                    f(n[0]),
                    f(n[1]),
                    f(n[2])
                );
            }
            // Vertex k has normal k: one `vn` was written per `v`.
            let n = self.vertex_count;
            let _ = writeln!(self.text, "f {a}//{a} {b}//{b} {c}//{c}", a = n + 1, b = n + 2, c = n + 3);
            self.vertex_count += 3;
        }
    }

    /// The OBJ text, with a header comment and `mtllib` line.
    pub fn finish(self, header: &str, mtllib: &str) -> String {
        format!("{header}mtllib {mtllib}\n{}", self.text)
    }
}

/// The triangles of an icosphere: the icosahedron with each face split `subdivisions` times
/// into four, vertices pushed onto the sphere, every triangle wound to face outwards.
pub fn icosphere(center: P3, radius: f64, subdivisions: u32) -> Vec<[P3; 3]> {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let norm = |v: P3| {
        let l = dot(v, v).sqrt();
        [v[0] / l, v[1] / l, v[2] / l]
    };
    let verts: Vec<P3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .into_iter()
    .map(norm)
    .collect();
    let faces: [[usize; 3]; 20] = [
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let mut tris: Vec<[P3; 3]> = faces.iter().map(|f| [verts[f[0]], verts[f[1]], verts[f[2]]]).collect();
    for _ in 0..subdivisions {
        let mid = |a: P3, b: P3| norm([(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0, (a[2] + b[2]) / 2.0]);
        tris = tris
            .iter()
            .flat_map(|&[a, b, c]| {
                let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
                [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
            })
            .collect();
    }
    tris.into_iter()
        .map(|[a, b, c]| {
            let place = |v: P3| [center[0] + radius * v[0], center[1] + radius * v[1], center[2] + radius * v[2]];
            let (a, mut b, mut c) = (place(a), place(b), place(c));
            let centroid = [
                (a[0] + b[0] + c[0]) / 3.0 - center[0],
                (a[1] + b[1] + c[1]) / 3.0 - center[1],
                (a[2] + b[2] + c[2]) / 3.0 - center[2],
            ];
            if dot(cross(sub(b, a), sub(c, a)), centroid) < 0.0 {
                std::mem::swap(&mut b, &mut c);
            }
            [a, b, c]
        })
        .collect()
}
