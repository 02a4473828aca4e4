//! The layers of `src/` (docs/architecture.md, "Layers"): a module may use its own layer and
//! those below it, never one above. Checked on the source text: every `crate::module` path
//! (and every module named in a `use crate::{…}` group) in each module's files. And the
//! folders of `src/` are the layers, so `ls src` shows the architecture.
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Lowest first: the layer, the folder of src/ it lives in (`src/<folder>/<module>`; a layer
/// of one module is that module's folder), its modules. Within a layer modules may use each
/// other.
const LAYERS: &[(&str, &str, &[&str])] = &[
    ("core", "base", &["hash", "setting", "image"]),
    ("shared with the shaders, sampling, statistics", "base", &["gpu_types", "sampling", "stats"]),
    ("scene", "world", &["scene", "materials", "lights"]),
    ("device", "device", &["vk", "shaders"]),
    ("render", "render", &["render"]),
    ("output", "output", &["output"]),
    ("frontends", "frontends", &["cli", "bench", "view"]),
];

/// Where `module` lives: `src/<folder>/<module>.rs` or `src/<folder>/<module>/`, or the
/// folder itself for a layer of one module.
fn module_path(folder: &str, module: &str) -> PathBuf {
    if folder == module {
        return src().join(folder);
    }
    let file = src().join(folder).join(format!("{module}.rs"));
    if file.is_file() {
        file
    } else {
        src().join(folder).join(module)
    }
}

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|(_, _, modules)| modules.contains(&module))
}

fn is_layer_folder(name: &str) -> bool {
    LAYERS.iter().any(|(_, folder, modules)| *folder == name && !modules.contains(&name))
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
            let first = ident(rest);
            // `crate::world::scene` names the module `scene` (the folders re-export theirs).
            match rest[first.len()..].strip_prefix("::") {
                Some(next) if is_layer_folder(&first) => out.insert(ident(next)),
                _ => out.insert(first),
            };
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
    for (level, (_, folder, modules)) in LAYERS.iter().enumerate() {
        for module in *modules {
            let path = module_path(folder, module);
            assert!(path.exists(), "{module}: no {}", path.display());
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

/// Every module the layer folders declare has a layer there (a new module is placed, not
/// forgotten), and src/ holds nothing but the layers' folders, lib.rs and main.rs.
#[test]
fn every_module_has_a_layer_and_src_is_the_layers() {
    let mut declared = Vec::new();
    for (_, folder, modules) in LAYERS {
        if modules.contains(folder) {
            continue;
        }
        let text = std::fs::read_to_string(src().join(folder).join("mod.rs")).unwrap();
        for module in text.lines().filter_map(|l| l.trim().strip_prefix("pub mod ")).map(|l| l.trim_end_matches(';')) {
            declared.push(module.to_string());
            assert!(
                LAYERS.iter().any(|(_, f, m)| f == folder && m.contains(&module)),
                "src/{folder}/mod.rs declares `{module}`, which tests/architecture.rs puts in no layer of that folder"
            );
        }
    }
    assert!(declared.len() >= 13, "{declared:?}");
    let lib = std::fs::read_to_string(src().join("lib.rs")).unwrap();
    for line in lib.lines().filter_map(|l| l.trim().strip_prefix("pub mod ")) {
        let name = line.trim_end_matches(';');
        assert!(LAYERS.iter().any(|(_, f, _)| *f == name), "src/lib.rs declares `{name}`, not a layer's folder");
    }
    let mut entries: Vec<String> =
        std::fs::read_dir(src()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    entries.sort();
    let mut expected: Vec<String> = LAYERS.iter().map(|(_, f, _)| f.to_string()).collect();
    expected.extend(["lib.rs".to_string(), "main.rs".to_string()]);
    expected.sort();
    expected.dedup();
    assert_eq!(entries, expected, "src/ should hold only the layers' folders, lib.rs and main.rs");
}

/// The scan itself: an upward path in any of its spellings is seen.
#[test]
fn the_scan_sees_every_spelling_of_a_path() {
    let seen =
        referenced_modules("use crate::render::Renderer;\nlet x = crate::view::f();\nuse crate::{cli::keys, bench};\nuse crate::frontends::bench::x;\n");
    assert!(seen.contains("render") && seen.contains("view") && seen.contains("cli"), "{seen:?}");
    assert!(
        seen.contains("bench") && !seen.contains("frontends"),
        "a path through a layer's folder names its module: {seen:?}"
    );
}
