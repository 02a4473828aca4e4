//! `cargo xtask cost`: what a path costs in CPU instructions on lavapipe, counted by valgrind,
//! so that two builds or two settings can be compared without a clock.
//!
//! This machine's timings drift by up to ±30 % between runs of the same command, so a 5 %
//! change needs dozens of interleaved pairs to show. On llvmpipe the shaders are CPU code, and
//! the instructions they execute are a deterministic function of the scene, the settings and
//! the seed: `valgrind --tool=cachegrind --cache-sim=no` counts them (its "I refs") to within
//! about 1e-4 between repeats. With `--branch-sim=yes` it also counts the branches its
//! simulated predictor misses: each costs a CPU a pipeline flush (15–20 cycles), which an
//! instruction count does not show, and which accounts for part of the difference between a
//! count and a timing (docs/benchmarks.md, "Counting instructions: cargo xtask cost").
//!
//! Each cell renders the scene under valgrind at the same seed four times: at 1 spp (which
//! compiles the shader variant into Mesa's cache under valgrind's CPU identity; not counted),
//! at `lo` and at `hi` spp, whose difference is the cost of `(hi − lo) × pixels` paths (setup,
//! BVH builds, kernel compilation and readback cancel), and at `lo` again: the spread of that
//! repeat, carried through the difference, is the per-path figures' stated uncertainty. Rays
//! come from the runs' `--stats-json`.
//!
//! What the count does not see: cache misses and memory stalls (small for the suite's scenes,
//! whose BVHs fit in L2), what an instruction costs (a gather of eight lanes is one, and moving
//! the scene's tables from descriptors to addresses counted 0.964× the instructions on cornell
//! where the clock said 1.30×), the second core (valgrind runs the driver's threads one at a time,
//! so the idle tail at the end of a launch is not counted), and anything a real GPU does. It
//! is a cost model for lavapipe's JIT code, a check on a timing, not a replacement for one: a
//! change that should land on speed is still timed (interleaved pairs) before it does.
//!
//! Usage: `cargo xtask cost [--neelab BIN] [--size N] [--spp LO,HI] [--out FILE]
//! --config 'LABEL=FLAGS' [--config 'LABEL@BIN=FLAGS' …] SCENE…` — FLAGS are `neelab
//! render` flags split at white space (`--rr-start 5`); `@BIN` runs another build (an
//! experiment kept outside the tree). Ratios are against the first configuration.
use anyhow::{bail, Context, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

/// One column of the comparison: a label, the binary and the extra render flags.
#[derive(Debug, Clone, PartialEq)]
pub struct CostConfig {
    pub label: String,
    /// None: the run's `--neelab` binary.
    pub binary: Option<PathBuf>,
    pub flags: Vec<String>,
}

impl CostConfig {
    /// `LABEL=FLAGS` or `LABEL@BIN=FLAGS` (FLAGS may be empty).
    pub fn parse(text: &str) -> Result<CostConfig> {
        let (head, flags) = text.split_once('=').with_context(|| format!("--config {text:?}: expected LABEL=FLAGS"))?;
        let (label, binary) = match head.split_once('@') {
            Some((label, bin)) if !bin.is_empty() => (label, Some(PathBuf::from(bin))),
            Some(_) => bail!("--config {text:?}: `@` needs a binary's path"),
            None => (head, None),
        };
        if label.trim().is_empty() {
            bail!("--config {text:?}: the label is empty");
        }
        Ok(CostConfig {
            label: label.trim().to_string(),
            binary,
            flags: flags.split_whitespace().map(str::to_string).collect(),
        })
    }
}

#[derive(Debug)]
pub struct CostOptions {
    pub neelab: PathBuf,
    pub size: u32,
    pub spp_lo: u32,
    pub spp_hi: u32,
    pub configs: Vec<CostConfig>,
    pub scenes: Vec<PathBuf>,
    pub out: Option<PathBuf>,
}

const USAGE: &str = "usage: cargo xtask cost [--neelab BIN] [--size N] [--spp LO,HI] [--out FILE] --config 'LABEL=FLAGS' [--config 'LABEL@BIN=FLAGS' …] SCENE…";

impl CostOptions {
    pub fn parse(args: &[String], root: &Path) -> Result<CostOptions> {
        let target = std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| root.join("target"), PathBuf::from);
        let mut o = CostOptions {
            neelab: target.join("release/neelab"),
            size: 32,
            spp_lo: 16,
            spp_hi: 48,
            configs: Vec::new(),
            scenes: Vec::new(),
            out: None,
        };
        let mut it = args.iter();
        while let Some(a) = it.next() {
            let mut value = || it.next().with_context(|| format!("{a} needs a value"));
            match a.as_str() {
                "--neelab" => o.neelab = PathBuf::from(value()?),
                "--size" => o.size = value()?.parse().context("--size")?,
                "--spp" => {
                    let v = value()?;
                    let (lo, hi) = v.split_once(',').with_context(|| format!("--spp {v}: expected LO,HI"))?;
                    o.spp_lo = lo.trim().parse().context("--spp LO")?;
                    o.spp_hi = hi.trim().parse().context("--spp HI")?;
                }
                "--config" => o.configs.push(CostConfig::parse(value()?)?),
                "--out" => o.out = Some(PathBuf::from(value()?)),
                s if !s.starts_with("--") => o.scenes.push(PathBuf::from(s)),
                other => bail!("unknown cost option {other}\n{USAGE}"),
            }
        }
        if o.scenes.is_empty() {
            bail!("no scene given\n{USAGE}");
        }
        if o.configs.is_empty() {
            o.configs.push(CostConfig { label: "default".into(), binary: None, flags: Vec::new() });
        }
        if o.size == 0 || o.spp_lo == 0 || o.spp_hi <= o.spp_lo {
            bail!("need --size > 0 and 0 < LO < HI in --spp LO,HI");
        }
        Ok(o)
    }
}

/// The first number after `key` in a cachegrind summary (`==PID== I   refs:      1,844,620,778`,
/// `==PID== Mispredicts:      14,931,394  ( 12,732,111 cond + …)`).
pub fn parse_summary_count(valgrind_stderr: &str, key: &str) -> Option<u64> {
    valgrind_stderr.lines().find_map(|line| {
        let rest = line.split_once(key)?.1;
        rest.split_whitespace().next()?.replace(',', "").parse().ok()
    })
}

const INSTRUCTIONS_KEY: &str = "I   refs:";
const MISPREDICTS_KEY: &str = "Mispredicts:";

/// One render under valgrind: its instructions, its mispredicted branches (cachegrind's
/// simulated predictor) and the rays it traced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Counted {
    pub instructions: u64,
    pub mispredicts: u64,
    pub rays: u64,
}

fn render_counted(
    binary: &Path,
    scene: &Path,
    size: u32,
    spp: u32,
    flags: &[String],
    scratch: &Path,
) -> Result<Counted> {
    let stats = scratch.join("stats.json");
    let _ = std::fs::remove_file(&stats);
    let mut cmd = Command::new("valgrind");
    cmd.args(["--tool=cachegrind", "--cache-sim=no", "--branch-sim=yes", "--cachegrind-out-file=/dev/null"])
        .arg(binary)
        .arg("render")
        .arg(scene)
        .args(["--width", &size.to_string(), "--height", &size.to_string(), "--spp", &spp.to_string(), "--seed", "1"])
        .arg("-o")
        .arg(scratch.join("image.exr"))
        .arg("--stats-json")
        .arg(&stats)
        .args(flags);
    let out = cmd.output().with_context(|| {
        "cannot run valgrind (install it: apt-get install valgrind); cost counts instructions with it".to_string()
    })?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        let tail: Vec<&str> = stderr.lines().rev().take(12).collect();
        bail!(
            "{} render {} failed under valgrind ({}):\n{}",
            binary.display(),
            scene.display(),
            out.status,
            tail.into_iter().rev().collect::<Vec<_>>().join("\n")
        );
    }
    let instructions = parse_summary_count(&stderr, INSTRUCTIONS_KEY)
        .context("valgrind printed no \"I refs\" line (is it cachegrind?)")?;
    let mispredicts = parse_summary_count(&stderr, MISPREDICTS_KEY)
        .context("valgrind printed no \"Mispredicts\" line (cachegrind without --branch-sim?)")?;
    let text = std::fs::read_to_string(&stats).with_context(|| format!("cannot read {}", stats.display()))?;
    let json: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("{}", stats.display()))?;
    let rays = json["rays_traced"].as_u64().context("the stats JSON has no rays_traced")?;
    Ok(Counted { instructions, mispredicts, rays })
}

/// The cost of one (scene, configuration) cell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    pub instructions_per_path: f64,
    /// Branches the simulated predictor missed, per path: each costs a pipeline flush
    /// (15–20 cycles on a current x86 core), which instructions alone do not show.
    pub mispredicts_per_path: f64,
    pub rays_per_path: f64,
    /// How far the per-path figure can be off, relative: the `lo` count's repeat spread
    /// (|repeat − first| / first) taken as each count's error, through the difference.
    pub relative_uncertainty: f64,
}

impl Cell {
    pub fn instructions_per_ray(&self) -> f64 {
        self.instructions_per_path / self.rays_per_path
    }
}

/// Per-path figures from the two counted runs (`paths` = (hi − lo) × pixels) and the
/// instruction count of the repeated `lo` run.
pub fn cell_from_counts(lo: Counted, hi: Counted, lo_repeat: u64, paths: u64) -> Result<Cell> {
    if hi.instructions <= lo.instructions || hi.rays <= lo.rays || hi.mispredicts < lo.mispredicts {
        bail!(
            "the render at more spp counted no more instructions or rays than the smaller one \
             (instructions {} then {}, rays {} then {}): a shader compiled inside the smaller run, or the render did not run",
            lo.instructions,
            hi.instructions,
            lo.rays,
            hi.rays
        );
    }
    let spread = (lo_repeat as f64 - lo.instructions as f64).abs() / lo.instructions as f64;
    let per_path = |a: u64, b: u64| (b - a) as f64 / paths as f64;
    Ok(Cell {
        instructions_per_path: per_path(lo.instructions, hi.instructions),
        mispredicts_per_path: per_path(lo.mispredicts, hi.mispredicts),
        rays_per_path: per_path(lo.rays, hi.rays),
        relative_uncertainty: spread * (lo.instructions + hi.instructions) as f64
            / (hi.instructions - lo.instructions) as f64,
    })
}

fn measure(o: &CostOptions, config: &CostConfig, scene: &Path, scratch: &Path) -> Result<Cell> {
    let binary = config.binary.as_deref().unwrap_or(&o.neelab);
    if !binary.is_file() {
        bail!("{}: no neelab binary there (cargo build --release, or --neelab BIN)", binary.display());
    }
    // The first run compiles the variant into Mesa's cache under valgrind's CPU identity.
    render_counted(binary, scene, o.size, 1, &config.flags, scratch)?;
    let lo = render_counted(binary, scene, o.size, o.spp_lo, &config.flags, scratch)?;
    let hi = render_counted(binary, scene, o.size, o.spp_hi, &config.flags, scratch)?;
    let repeat = render_counted(binary, scene, o.size, o.spp_lo, &config.flags, scratch)?;
    let paths = (o.spp_hi - o.spp_lo) as u64 * o.size as u64 * o.size as u64;
    cell_from_counts(lo, hi, repeat.instructions, paths)
}

/// The Markdown table: one row per scene and configuration, ratios against the first.
pub fn table(o: &CostOptions, cells: &[(PathBuf, Vec<Cell>)]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Instructions per path on lavapipe (valgrind cachegrind), {0}×{0}, the difference between {1} and {2} spp at seed 1; \
         ratios against `{3}` (< 1: cheaper).\n",
        o.size, o.spp_lo, o.spp_hi, o.configs[0].label
    );
    let _ = writeln!(
        s,
        "| scene | configuration | instructions/path | rays/path | instructions/ray | mispredicts/path | cost ratio | per-ray ratio | mispredicts ratio |"
    );
    let _ = writeln!(s, "|---|---|---:|---:|---:|---:|---:|---:|---:|");
    let mut uncertainty: f64 = 0.0;
    for (scene, row) in cells {
        let name = scene.file_stem().map_or_else(|| scene.display().to_string(), |n| n.to_string_lossy().into_owned());
        let base = row[0];
        for (config, cell) in o.configs.iter().zip(row) {
            uncertainty = uncertainty.max(cell.relative_uncertainty);
            let _ = writeln!(
                s,
                "| {name} | {} | {:.0} | {:.3} | {:.0} | {:.1} | {:.3} | {:.3} | {:.3} |",
                config.label,
                cell.instructions_per_path,
                cell.rays_per_path,
                cell.instructions_per_ray(),
                cell.mispredicts_per_path,
                cell.instructions_per_path / base.instructions_per_path,
                cell.instructions_per_ray() / base.instructions_per_ray(),
                cell.mispredicts_per_path / base.mispredicts_per_path
            );
        }
    }
    let _ = writeln!(
        s,
        "\nRepeatability: from the spread between two counts of the same render, each per-path figure is good to \
         ±{uncertainty:.1e} (relative)."
    );
    for c in &o.configs {
        let bin = c.binary.as_deref().unwrap_or(&o.neelab);
        let _ = writeln!(s, "- `{}`: `{}` {}", c.label, bin.display(), c.flags.join(" "));
    }
    s
}

pub fn cost(o: &CostOptions) -> Result<String> {
    let scratch = std::env::temp_dir().join(format!("neelab-cost-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).with_context(|| format!("cannot create {}", scratch.display()))?;
    let mut cells = Vec::new();
    for scene in &o.scenes {
        let mut row = Vec::new();
        for config in &o.configs {
            eprintln!("cost: {} · {}", scene.display(), config.label);
            row.push(measure(o, config, scene, &scratch)?);
        }
        cells.push((scene.clone(), row));
    }
    let _ = std::fs::remove_dir_all(&scratch);
    let report = table(o, &cells);
    if let Some(out) = &o.out {
        let text = report.clone();
        neelab::output::write_atomically(out, move |tmp| std::fs::write(tmp, text).map_err(|e| e.to_string()))
            .with_context(|| format!("cannot write {}", out.display()))?;
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_instruction_total_of_a_cachegrind_summary() {
        let stderr = "==12261== Cachegrind, a high-precision tracing profiler\n\
                      ==12261== \n\
                      ==12261== I   refs:      1,844,620,778\n";
        assert_eq!(parse_summary_count(stderr, INSTRUCTIONS_KEY), Some(1_844_620_778));
        assert_eq!(parse_summary_count("==1== I1  misses: 5\n", INSTRUCTIONS_KEY), None);
        // A PID's digits are not part of the count.
        assert_eq!(parse_summary_count("==99999== I   refs:      12\n", INSTRUCTIONS_KEY), Some(12));
        // The branch simulator's total, not its parts.
        let branches = "==12751== Branches:        346,932,493  (332,699,453 cond + 14,233,040 ind)\n\
                        ==12751== Mispredicts:      14,931,394  ( 12,732,111 cond +  2,199,283 ind)\n";
        assert_eq!(parse_summary_count(branches, MISPREDICTS_KEY), Some(14_931_394));
    }

    #[test]
    fn a_cell_is_the_difference_of_two_runs_per_path() {
        let counted = |instructions, mispredicts, rays| Counted { instructions, mispredicts, rays };
        let cell = cell_from_counts(counted(1_000, 30, 10), counted(41_000, 90, 110), 1_001, 20).unwrap();
        assert_eq!(cell.instructions_per_path, 2_000.0);
        assert_eq!(cell.mispredicts_per_path, 3.0);
        assert_eq!(cell.rays_per_path, 5.0);
        assert_eq!(cell.instructions_per_ray(), 400.0);
        // The 1e-3 spread of each count, through the difference: 1e-3 × 42 000 / 40 000.
        assert!((cell.relative_uncertainty - 1.05e-3).abs() < 1e-12);
        // A compile inside the smaller run shows up as a negative difference: refused.
        assert!(cell_from_counts(counted(50_000, 30, 10), counted(41_000, 90, 110), 50_000, 20).is_err());
    }

    #[test]
    fn configurations_name_a_binary_and_flags() {
        let c = CostConfig::parse("rr 5=--rr-start 5").unwrap();
        assert_eq!(
            (c.label.as_str(), c.binary.clone(), c.flags.clone()),
            ("rr 5", None, vec!["--rr-start".into(), "5".into()])
        );
        let c = CostConfig::parse("old@/tmp/neelab-old=").unwrap();
        assert_eq!(c.binary, Some(PathBuf::from("/tmp/neelab-old")));
        assert!(c.flags.is_empty());
        assert!(CostConfig::parse("no equals sign").is_err());
        assert!(CostConfig::parse("=--spp 4").is_err());
        assert!(CostConfig::parse("x@=--spp 4").is_err());
    }

    #[test]
    fn options_need_a_scene_and_an_increasing_spp_pair() {
        let root = Path::new("/nonexistent");
        let args = |s: &str| s.split_whitespace().map(str::to_string).collect::<Vec<_>>();
        let o = CostOptions::parse(&args("--spp 8,24 --size 16 a.toml b.toml"), root).unwrap();
        assert_eq!((o.spp_lo, o.spp_hi, o.size, o.scenes.len(), o.configs.len()), (8, 24, 16, 2, 1));
        assert!(CostOptions::parse(&args("--spp 8,24"), root).is_err());
        assert!(CostOptions::parse(&args("--spp 24,8 a.toml"), root).is_err());
        assert!(CostOptions::parse(&args("--bogus a.toml"), root).is_err());
    }
}
