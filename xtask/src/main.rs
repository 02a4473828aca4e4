//! Project tasks: `cargo xtask <task>`.
//!
//! - `test [ARGS…]`: the whole test suite with Vulkan validation on and required
//!   (`NEELAB_VALIDATION=1 NEELAB_REQUIRE_VALIDATION=1 cargo test --workspace ARGS…`), then,
//!   without ARGS, the full golden suite.
//! - `bench [--quick] [--out DIR] …`: what accuracy costs in time (see `bench/mod.rs`); report
//!   in `target/bench/`. Runs itself as a release build (scene loading, BVH input and the
//!   analysis are host code), validation off unless `NEELAB_VALIDATION=1`.
//! - `aov SCENE [--integrators …] [--light-samplers …] [--size N] [--spp N] [--out DIR]`:
//!   AOV EXRs of every combination and a Markdown + PNG report (see `aov_report.rs`).
//! - `cost [--config 'LABEL=FLAGS' …] SCENE…`: instructions per path on lavapipe, counted by
//!   valgrind (deterministic, unlike this machine's timings; see `cost.rs`).
//! - `golden [--bless] [--quick] [--case NAME]`: the golden-image and statistical suite
//!   (see `golden.rs`); report in `target/golden/report.md`.
//! - `gen-assets [--check]`: writes the scenes under `assets/` from the generators in
//!   `xtask/src/assets.rs` (`--check`: fails if the committed files differ).
//! - `settings-doc [--check]`: writes the keys' table of docs/settings.md from the settings'
//!   declarations (`--check`: fails if the page's table differs; tests/docs.rs checks it too).
mod aov_report;
mod assets;
mod bench;
mod cost;
mod golden;
mod scenes;

use anyhow::{bail, Context, Result};
use std::path::PathBuf;
use std::process::Command;

/// The workspace this xtask was run from. `cargo run` sets CARGO_MANIFEST_DIR for the process
/// too: read it at run time first, since a shared CARGO_TARGET_DIR can hand a checkout an xtask
/// binary compiled in another one (whose compile-time path may no longer exist).
fn workspace_root() -> PathBuf {
    let manifest_dir =
        std::env::var_os("CARGO_MANIFEST_DIR").map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")), PathBuf::from);
    manifest_dir.parent().expect("xtask lives in the workspace").to_path_buf()
}

fn cargo() -> Command {
    Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
}

fn run(mut cmd: Command) -> Result<()> {
    let status = cmd.status().with_context(|| format!("cannot run {cmd:?}"))?;
    if !status.success() {
        bail!("{cmd:?} failed with {status}");
    }
    Ok(())
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let root = workspace_root();
    match args.first().map(String::as_str) {
        Some("test") => {
            let mut cmd = cargo();
            cmd.current_dir(&root).args(["test", "--workspace"]).args(&args[1..]);
            cmd.env("NEELAB_VALIDATION", "1").env("NEELAB_REQUIRE_VALIDATION", "1");
            run(cmd)?;
            // Then the whole golden suite (about a minute on lavapipe), unless cargo test was
            // asked for something narrower.
            if args.len() == 1 {
                std::env::set_var("NEELAB_VALIDATION", "1");
                std::env::set_var("NEELAB_REQUIRE_VALIDATION", "1");
                if !golden::golden(&root, &golden::GoldenOptions { bless: false, quick: false, case: None })? {
                    bail!("golden suite failed: see target/golden/report.md");
                }
                println!("golden: {} passed, 0 failed", golden::cases().len());
            }
            Ok(())
        }
        Some("aov") => {
            let report = aov_report::report(&root, &aov_report::AovOptions::parse(&args[1..])?)?;
            println!("wrote {}", report.display());
            Ok(())
        }
        Some("golden") => {
            if golden::golden(&root, &golden::GoldenOptions::parse(&args[1..])?)? {
                Ok(())
            } else {
                bail!("golden suite failed: see target/golden/report.md")
            }
        }
        Some("bench") => {
            let options = bench::BenchOptions::parse(&args[1..])?;
            if cfg!(debug_assertions) {
                // Timings of a debug build would measure the debug build: run the release one.
                let mut cmd = cargo();
                cmd.current_dir(&root).args(["run", "--release", "--quiet", "-p", "xtask", "--"]).args(&args);
                return run(cmd);
            }
            bench::bench(&root, &options)
        }
        Some("cost") => {
            let report = cost::cost(&cost::CostOptions::parse(&args[1..], &root)?)?;
            print!("{report}");
            Ok(())
        }
        Some("gen-assets") => {
            let check = args.iter().any(|a| a == "--check");
            let differing = assets::write_all(&root.join("assets"), check)?;
            if check && !differing.is_empty() {
                bail!("assets differ from their generators: {differing:?} (run `cargo xtask gen-assets`)");
            }
            Ok(())
        }
        Some("settings-doc") => {
            let path = root.join("docs/settings.md");
            let page = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
            let updated = neelab::cli::keys::with_settings_table(&page).map_err(anyhow::Error::msg)?;
            if args.iter().any(|a| a == "--check") {
                if updated != page {
                    bail!(
                        "{}: the keys' table differs from the declarations (run `cargo xtask settings-doc`)",
                        path.display()
                    );
                }
            } else if updated != page {
                std::fs::write(&path, updated).with_context(|| format!("cannot write {}", path.display()))?;
                println!("wrote {}", path.display());
            }
            Ok(())
        }
        _ => {
            eprintln!("usage: cargo xtask <test [cargo test args…] | golden [--bless] [--quick] [--case NAME] | aov SCENE [options] | bench [options] | cost [options] SCENE… | gen-assets [--check] | settings-doc [--check]>");
            std::process::exit(2);
        }
    }
}
