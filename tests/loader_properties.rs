//! Property test of every loader (issue 13): random bytes, and structured mutations of the
//! built-in scenes (numbers replaced by extreme values, lines deleted or repeated, bytes
//! flipped, files cut short), fed to `Scene::load` for a bounded number of cases with fixed
//! seeds. Each case must end in an error or a scene — no panic (proptest fails the case on
//! one, and an error may not be a caught dependency panic either) — within a time bound,
//! and the whole binary runs under an address-space limit, so an unbounded allocation
//! aborts the test instead of passing.
mod common;

use neelab::scene::Scene;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const ASSETS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/scenes");
/// Per load, in a debug build on a slow CPU: the largest base input loads in milliseconds.
const TIME_LIMIT: Duration = Duration::from_secs(5);
/// Address space for this test binary: the test harness and the base scenes need a few
/// hundred MB; the hostile claims of issue 13 asked for 4 to 51 GB.
const MEMORY_LIMIT_BYTES: u64 = 3 << 30;
const CASES: u32 = 600;

fn limit_memory() {
    rlimit::setrlimit(rlimit::Resource::AS, MEMORY_LIMIT_BYTES, MEMORY_LIMIT_BYTES).expect("setrlimit");
}

/// Loads `entry` (in `dir`) and checks the outcome.
fn load_checked(entry: &Path) -> Result<(), TestCaseError> {
    let start = Instant::now();
    let result = Scene::load(entry);
    let elapsed = start.elapsed();
    prop_assert!(elapsed < TIME_LIMIT, "{} took {elapsed:?}", entry.display());
    if let Err(e) = &result {
        let text = e.to_string();
        prop_assert!(!text.contains("neelab bug"), "a dependency panicked: {text}");
        prop_assert!(!text.is_empty());
    }
    Ok(())
}

/// A base scene: its files (name, bytes) and the file to load.
#[derive(Clone, Debug)]
struct Base {
    files: Vec<(String, Vec<u8>)>,
    entry: &'static str,
}

fn read(path: &str) -> Vec<u8> {
    std::fs::read(Path::new(ASSETS).join(path)).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn bases() -> Vec<Base> {
    let cornell = |entry| Base {
        files: vec![
            ("cornell.toml".into(), read("cornell/cornell.toml")),
            ("cornell.obj".into(), read("cornell/cornell.obj")),
            ("cornell.mtl".into(), read("cornell/cornell.mtl")),
        ],
        entry,
    };
    let gltf = read("glossy/spheres.gltf");
    let bin = read("glossy/spheres.bin");
    let exr = {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("e.exr");
        let pixels = (0..32).map(|i| [i as f32 * 0.1, 1.0, 0.5]).collect();
        neelab::output::write_exr(&p, &neelab::output::Image { width: 8, height: 4, pixels }).unwrap();
        std::fs::read(&p).unwrap()
    };
    vec![
        cornell("cornell.toml"),
        cornell("cornell.obj"),
        Base {
            files: vec![("spheres.gltf".into(), gltf.clone()), ("spheres.bin".into(), bin.clone())],
            entry: "spheres.gltf",
        },
        Base { files: vec![("spheres.glb".into(), glb_of(&gltf, &bin))], entry: "spheres.glb" },
        Base {
            files: vec![
                ("env.toml".into(), b"[environment]\npath = \"e.exr\"\nscale = 2\n".to_vec()),
                ("e.exr".into(), exr),
            ],
            entry: "env.toml",
        },
    ]
}

/// The glTF JSON with its buffer as the GLB BIN chunk.
fn glb_of(gltf: &[u8], bin: &[u8]) -> Vec<u8> {
    let mut json: serde_json::Value = serde_json::from_slice(gltf).unwrap();
    json["buffers"][0].as_object_mut().unwrap().remove("uri");
    common::glb(&json, bin)
}

/// Values a hostile file puts where a number belongs.
const EXTREMES: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e39",
    "-1e39",
    "4294967296",
    "-9223372036854775808",
    "1e-45",
    "99999999",
    "3",
    "-0",
    "65535",
    "2147483647",
];

#[derive(Clone, Debug)]
enum Mutation {
    /// Replace the k-th (mod count) number token by an extreme value.
    Number(usize, usize),
    DeleteLine(usize),
    RepeatLine(usize),
    Truncate(usize),
    FlipByte(usize, u8),
    /// Overwrite 4 bytes with a little-endian u32 (binary headers: lengths, counts).
    Word(usize, u32),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), 0..EXTREMES.len()).prop_map(|(k, v)| Mutation::Number(k, v)),
        any::<usize>().prop_map(Mutation::DeleteLine),
        any::<usize>().prop_map(Mutation::RepeatLine),
        any::<usize>().prop_map(Mutation::Truncate),
        (any::<usize>(), any::<u8>()).prop_map(|(k, b)| Mutation::FlipByte(k, b)),
        (any::<usize>(), prop_oneof![Just(0u32), Just(u32::MAX), Just(0x7fff_ffff), any::<u32>()])
            .prop_map(|(k, w)| Mutation::Word(k, w)),
    ]
}

fn apply(bytes: &[u8], m: &Mutation) -> Vec<u8> {
    let lines = |b: &[u8]| -> Vec<Vec<u8>> { b.split(|&c| c == b'\n').map(<[u8]>::to_vec).collect() };
    match *m {
        Mutation::Number(k, v) => {
            // Number tokens: maximal runs of [0-9.eE+-] starting with a digit or sign.
            let mut spans = Vec::new();
            let mut i = 0;
            while i < bytes.len() {
                let starts =
                    bytes[i].is_ascii_digit() || (bytes[i] == b'-' && bytes.get(i + 1).is_some_and(u8::is_ascii_digit));
                if starts && (i == 0 || !bytes[i - 1].is_ascii_alphanumeric()) {
                    let s = i;
                    while i < bytes.len() && (bytes[i].is_ascii_digit() || b".eE+-".contains(&bytes[i])) {
                        i += 1;
                    }
                    spans.push((s, i));
                } else {
                    i += 1;
                }
            }
            if spans.is_empty() {
                return bytes.to_vec();
            }
            let (s, e) = spans[k % spans.len()];
            [&bytes[..s], EXTREMES[v].as_bytes(), &bytes[e..]].concat()
        }
        Mutation::DeleteLine(k) => {
            let mut l = lines(bytes);
            l.remove(k % l.len());
            l.join(&b'\n')
        }
        Mutation::RepeatLine(k) => {
            let mut l = lines(bytes);
            let i = k % l.len();
            let line = l[i].clone();
            l.insert(i, line);
            l.join(&b'\n')
        }
        Mutation::Truncate(k) => bytes[..k % (bytes.len() + 1)].to_vec(),
        Mutation::FlipByte(k, b) => {
            let mut out = bytes.to_vec();
            if !out.is_empty() {
                let i = k % out.len();
                out[i] ^= b.max(1);
            }
            out
        }
        Mutation::Word(k, w) => {
            let mut out = bytes.to_vec();
            if out.len() >= 4 {
                // Binary headers sit at the start: favour the first 64 bytes.
                let i = if k % 2 == 0 { k / 2 % out.len().min(64) } else { k / 2 % out.len() }.min(out.len() - 4);
                out[i..i + 4].copy_from_slice(&w.to_le_bytes());
            }
            out
        }
    }
}

fn runner(seed: u8) -> TestRunner {
    let config = Config { cases: CASES, failure_persistence: None, ..Config::default() };
    TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &[seed; 32]))
}

fn write_files(dir: &Path, files: &[(String, Vec<u8>)]) -> PathBuf {
    for (name, bytes) in files {
        std::fs::write(dir.join(name), bytes).unwrap();
    }
    dir.to_path_buf()
}

#[test]
fn loaders_survive_random_and_mutated_input() {
    limit_memory();
    let bases = bases();

    // Structured mutations: one to three of them, on one file of a base scene.
    let strategy = (0..bases.len(), any::<usize>(), proptest::collection::vec(mutation(), 1..4));
    runner(1)
        .run(&strategy, |(b, file, mutations)| {
            let base = &bases[b];
            let dir = tempfile::tempdir().unwrap();
            let mut files = base.files.clone();
            let k = file % files.len();
            for m in &mutations {
                files[k].1 = apply(&files[k].1, m);
            }
            write_files(dir.path(), &files);
            load_checked(&dir.path().join(base.entry))
        })
        .unwrap();

    // Random bytes as each kind of file, after the magic its loader looks for.
    let kinds: &[(&str, &[u8])] = &[
        ("r.obj", b""),
        ("r.toml", b""),
        ("r.gltf", b"{"),
        ("r.glb", b"glTF\x02\0\0\0"),
        ("m.mtl", b"newmtl a\n"),
        ("r.exr", b"\x76\x2f\x31\x01\x02\0\0\0"),
    ];
    // Half of them printable text (lines, spaces, ASCII), which gets past the UTF-8 check.
    let text = proptest::collection::vec(prop_oneof![Just(b'\n'), Just(b' '), 0x21u8..0x7f], 0..2048);
    let bytes = prop_oneof![proptest::collection::vec(any::<u8>(), 0..2048), text];
    let strategy = (0..kinds.len(), bytes);
    runner(2)
        .run(&strategy, |(k, bytes)| {
            let (name, magic) = kinds[k];
            let dir = tempfile::tempdir().unwrap();
            std::fs::write(dir.path().join(name), [magic, &bytes[..]].concat()).unwrap();
            let entry = match name {
                "m.mtl" => {
                    std::fs::write(
                        dir.path().join("t.obj"),
                        "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n",
                    )
                    .unwrap();
                    dir.path().join("t.obj")
                }
                "r.exr" => {
                    std::fs::write(dir.path().join("s.toml"), "[environment]\npath = \"r.exr\"\n").unwrap();
                    dir.path().join("s.toml")
                }
                _ => dir.path().join(name),
            };
            load_checked(&entry)
        })
        .unwrap();
}
