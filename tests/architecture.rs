//! The layers of `src/` (docs/architecture.md, "Layers"): a module may use its own layer and
//! those below it, never one above. Checked on the source text: every `crate::module` path
//! (and every module named in a `use crate::{…}` group) in each module's files.
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Lowest first. Within a layer modules may use each other.
const LAYERS: &[(&str, &[&str])] = &[
    ("core", &["hash", "setting", "image"]),
    ("shared with the shaders, sampling, statistics", &["gpu_types", "sampling", "stats"]),
    ("scene", &["scene", "materials", "lights"]),
    ("device", &["vk", "shaders"]),
    ("render", &["render"]),
    ("output", &["output"]),
    ("frontends", &["cli", "bench", "view"]),
];

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|(_, modules)| modules.contains(&module))
}

fn rust_files(path: &Path) -> Vec<PathBuf> {
    if path.is_file() {
        return vec![path.to_path_buf()];
    }
    let mut out = Vec::new();
    for entry in std::fs::read_dir(path).unwrap() {
        out.extend(rust_files(&entry.unwrap().path()));
    }
    out.retain(|p| p.extension().is_some_and(|e| e == "rs"));
    out
}

/// The modules `text` names as `crate::module`, or inside `use crate::{…}`.
fn referenced_modules(text: &str) -> BTreeSet<String> {
    let ident = |s: &str| {
        s.chars().take_while(|c| c.is_ascii_lowercase() || *c == '_' || c.is_ascii_digit()).collect::<String>()
    };
    let mut out = BTreeSet::new();
    for (i, _) in text.match_indices("crate::") {
        let rest = &text[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let group = &group[..group.find(';').unwrap_or(group.len())];
            for part in group.split([',', '{', '\n', ' ']) {
                let name = ident(part.trim());
                if part.trim().starts_with(&format!("{name}::")) && !name.is_empty() {
                    out.insert(name);
                }
            }
        } else {
            out.insert(ident(rest));
        }
    }
    out
}

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

#[test]
fn no_module_uses_a_layer_above_its_own() {
    let mut upward = Vec::new();
    let mut checked = 0;
    for (level, (_, modules)) in LAYERS.iter().enumerate() {
        for module in *modules {
            let path = if src().join(format!("{module}.rs")).is_file() {
                src().join(format!("{module}.rs"))
            } else {
                src().join(module)
            };
            assert!(path.exists(), "{module}: no src/{module}.rs or src/{module}/");
            for file in rust_files(&path) {
                checked += 1;
                let text = std::fs::read_to_string(&file).unwrap();
                for used in referenced_modules(&text) {
                    if let Some(used_level) = layer_of(&used).filter(|&l| l > level) {
                        upward.push(format!(
                            "{} ({}) uses crate::{used} ({})",
                            file.strip_prefix(src()).unwrap().display(),
                            LAYERS[level].0,
                            LAYERS[used_level].0
                        ));
                    }
                }
            }
        }
    }
    assert!(checked > 50, "only {checked} files checked: the scan is broken");
    assert!(upward.is_empty(), "imports that point up the layers:\n  {}", upward.join("\n  "));
}

/// Every module lib.rs declares has a layer (a new module is placed, not forgotten).
#[test]
fn every_module_has_a_layer() {
    let lib = std::fs::read_to_string(src().join("lib.rs")).unwrap();
    let declared: Vec<&str> =
        lib.lines().filter_map(|l| l.trim().strip_prefix("pub mod ")).map(|l| l.trim_end_matches(';')).collect();
    assert!(declared.len() >= 15, "{declared:?}");
    for module in &declared {
        assert!(
            layer_of(module).is_some(),
            "src/lib.rs declares `{module}`, which tests/architecture.rs puts in no layer"
        );
    }
}

/// The scan itself: an upward path in any of its spellings is seen.
#[test]
fn the_scan_sees_every_spelling_of_a_path() {
    let seen =
        referenced_modules("use crate::render::Renderer;\nlet x = crate::view::f();\nuse crate::{cli::keys, bench};\n");
    assert!(seen.contains("render") && seen.contains("view") && seen.contains("cli"), "{seen:?}");
}
