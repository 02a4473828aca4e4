//! `cargo xtask golden [--bless] [--quick] [--case NAME]`: the golden-image and statistical
//! suite on the current device.
//!
//! Each case renders a scene of `assets/scenes/` at 32×32 and is checked two ways against
//! `tests/golden/<case>.exr` (which holds the blessed candidate as R, G, B, and a high-spp
//! reference as `reference.*` with its per-pixel sample variance as `reference_variance.*`):
//! 1. Regression: on the device that blessed it (`tests/golden/manifest.json`; for lavapipe
//!    that includes the host CPU, see `device_identity`), the same seed
//!    must reproduce the golden bit for bit (≤ 1e-6 relative, to allow for driver-side
//!    reassociation). On any other device this check is skipped: only the noise-aware check
//!    applies.
//! 2. Statistics (Mitsuba-style): per 8×8 block and channel, and over the whole image per
//!    channel, z = (candidate − reference) / sqrt(var_c/spp_c + var_r/spp_r) (var_c: see
//!    `statistical_check`); the case fails if
//!    any |z| exceeds the Šidák threshold for all its tests at a family-wise level of 1 % over
//!    the whole suite. An unbiased change passes, a biased one fails (tests below plant both).
//!
//! The report (`target/golden/report.md`) also gives relMSE and NVIDIA FLIP (LDR, sRGB of the
//! clamped values) against the reference. A failing case also writes its candidate, the
//! reference, a difference image and a −log10(p) image of the blocks to `target/golden/<case>/`.
//! 3. The other sampler (`--sampler`: Sobol when the default is independent and vice versa):
//!    the same case rendered with it must pass the same statistical test against the same
//!    reference (both samplers are unbiased; the Šidák family counts both checks of every
//!    case). Its pixels are independent across the image, and the per-pixel sample variance
//!    of QMC samples is the spread of the samples, not the (smaller) variance of their mean,
//!    so the test is conservative for it.
//! Exit code 1 when any case fails. `--bless` renders new goldens and says what changed.
use anyhow::{bail, Context, Result};
use neelab::lights::LightSamplerKind;
use neelab::output::{read_exr_channels, write_exr, write_exr_layers, write_false_colour_png, Image};
use neelab::render::{Aov, AovLayer, Integrator, RenderSettings, Renderer, TriangleSampling};
use neelab::sampling::mis::MisHeuristic;
use neelab::sampling::sobol::SamplerKind;
use neelab::scene::Scene;
use neelab::shaders::ShaderSources;
use neelab::stats::{block_z_test, sidak_z_threshold, two_sided_p, Estimate};
use neelab::vk::{Device, DeviceOptions};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub const SIZE: u32 = 32;
pub const CANDIDATE_SPP: u32 = 64;
pub const REFERENCE_SPP: u32 = 1024;
const CANDIDATE_SEED: u32 = 1;
const REFERENCE_SEED: u32 = 7777;
const BLOCK: u32 = 8;
/// Family-wise false-failure level of the whole suite.
const SUITE_ALPHA: f64 = 0.01;

pub struct Case {
    pub name: &'static str,
    pub scene: &'static str,
    pub integrator: Integrator,
    pub light_sampler: LightSamplerKind,
    pub triangle_sampling: TriangleSampling,
    pub mis_heuristic: MisHeuristic,
    /// In the `--quick` subset.
    pub quick: bool,
}

const fn case(name: &'static str, scene: &'static str, integrator: Integrator, quick: bool) -> Case {
    Case {
        name,
        scene,
        integrator,
        light_sampler: LightSamplerKind::Power,
        triangle_sampling: TriangleSampling::Area,
        mis_heuristic: MisHeuristic::Power,
        quick,
    }
}

pub fn cases() -> Vec<Case> {
    vec![
        case("cornell-mis", "cornell/cornell.toml", Integrator::Mis, true),
        case("cornell-bsdf", "cornell/cornell.toml", Integrator::Bsdf, false),
        Case {
            triangle_sampling: TriangleSampling::SolidAngle,
            ..case("cornell-nee-solid-angle", "cornell/cornell.toml", Integrator::Nee, false)
        },
        case("punctual-mis", "punctual/punctual.toml", Integrator::Mis, true),
        case("sun-mis", "sun/sun.toml", Integrator::Mis, true),
        case("sun-bsdf", "sun/sun.toml", Integrator::Bsdf, false),
        case("mirror-mis", "mirror/mirror.toml", Integrator::Mis, true),
        case("glass-mis", "glass/glass.toml", Integrator::Mis, false),
        case("textured-mis", "textured/textured.toml", Integrator::Mis, false),
        case("glossy-mis", "glossy/glossy.toml", Integrator::Mis, false),
        Case {
            mis_heuristic: MisHeuristic::Balance,
            ..case("glossy-mis-balance", "glossy/glossy.toml", Integrator::Mis, false)
        },
        case("many-lights-power", "many_lights/many_lights.toml", Integrator::Mis, true),
        Case {
            light_sampler: LightSamplerKind::Uniform,
            ..case("many-lights-uniform", "many_lights/many_lights.toml", Integrator::Mis, false)
        },
        case("grazing-mis", "grazing/grazing.toml", Integrator::Mis, false),
        Case {
            triangle_sampling: TriangleSampling::SolidAngle,
            ..case("grazing-mis-solid-angle", "grazing/grazing.toml", Integrator::Mis, false)
        },
    ]
}

/// A render with per-pixel variances.
pub struct Estimated {
    pub mean: Image,
    pub variance: Image,
    pub spp: u32,
}

impl Estimated {
    fn estimate(&self) -> Estimate<'_> {
        Estimate { mean: &self.mean, variance: &self.variance, spp: self.spp }
    }
}

pub fn settings(case: &Case, scene: &Scene, spp: u32, seed: u32) -> RenderSettings {
    RenderSettings {
        width: SIZE,
        height: SIZE,
        spp,
        seed,
        integrator: case.integrator,
        light_sampler: case.light_sampler,
        triangle_sampling: case.triangle_sampling,
        mis_heuristic: case.mis_heuristic,
        ..RenderSettings::from_scene_file(&scene.render)
    }
}

pub fn render(device: &Arc<Device>, scene: &Scene, s: RenderSettings) -> Result<Estimated> {
    let spp = s.spp;
    let mut r = Renderer::new(device, scene, s, ShaderSources::default())?;
    while !r.is_complete() {
        r.render_pass()?;
    }
    if r.totals().nonfinite_samples > 0 {
        bail!("{} non-finite samples", r.totals().nonfinite_samples);
    }
    let (mean, variance) = r.image_with_variance()?;
    Ok(Estimated { mean, variance, spp })
}

/// A golden file: the blessed candidate and the reference with its variance.
pub struct Golden {
    pub candidate: Image,
    pub reference: Estimated,
}

fn golden_path(root: &Path, case: &str) -> PathBuf {
    root.join("tests/golden").join(format!("{case}.exr"))
}

fn manifest_path(root: &Path) -> PathBuf {
    root.join("tests/golden/manifest.json")
}

fn read_manifest(root: &Path) -> BTreeMap<String, serde_json::Value> {
    std::fs::read_to_string(manifest_path(root)).ok().and_then(|t| serde_json::from_str(&t).ok()).unwrap_or_default()
}

pub fn read_golden(root: &Path, case: &str) -> Result<Golden> {
    let path = golden_path(root, case);
    let (w, h, channels) =
        read_exr_channels(&path).with_context(|| format!("no golden for {case}: run `cargo xtask golden --bless`"))?;
    let get = |prefix: &str| -> Result<Image> {
        let ch = |c: &str| {
            let name = if prefix.is_empty() { c.to_string() } else { format!("{prefix}.{c}") };
            channels
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, v)| v.clone())
                .with_context(|| format!("{}: no channel {name}", path.display()))
        };
        let (r, g, b) = (ch("R")?, ch("G")?, ch("B")?);
        Ok(Image { width: w, height: h, pixels: (0..r.len()).map(|i| [r[i], g[i], b[i]]).collect() })
    };
    Ok(Golden {
        candidate: get("")?,
        reference: Estimated { mean: get("reference")?, variance: get("reference_variance")?, spp: REFERENCE_SPP },
    })
}

fn write_golden(root: &Path, case: &str, candidate: &Image, reference: &Estimated) -> Result<()> {
    let group = |name: &str, img: &Image| {
        (name.to_string(), 3, img.pixels.iter().map(|p| [p[0], p[1], p[2], 0.0]).collect::<Vec<_>>())
    };
    let groups = vec![group("reference", &reference.mean), group("reference_variance", &reference.variance)];
    std::fs::create_dir_all(root.join("tests/golden"))?;
    write_exr_layers(&golden_path(root, case), candidate, &groups)?;
    Ok(())
}

pub fn rel_mse(a: &Image, reference: &Image) -> f64 {
    neelab::stats::rel_mse(a, reference)
}

pub use neelab::stats::flip;

/// The statistical check of one case.
pub struct StatCheck {
    pub block_z: Vec<f64>,
    pub image_z: Vec<f64>,
    pub threshold: f64,
}

impl StatCheck {
    pub fn passed(&self) -> bool {
        self.block_z.iter().chain(&self.image_z).all(|z| z.abs() < self.threshold)
    }

    pub fn max_abs_z(&self) -> f64 {
        self.block_z.iter().chain(&self.image_z).fold(0.0f64, |m, z| m.max(z.abs()))
    }
}

/// Blocks and whole image against the reference at the case's share of the suite's level.
///
/// The candidate's variance per pixel is the larger of its own and the reference's sample
/// variance: at 64 spp a heavy-tailed estimator (BSDF sampling of a small sun) has usually
/// not drawn its rare large samples, so its own sample variance underestimates the truth,
/// while the 1024-spp reference has; taking the maximum keeps an unbiased but noisier change
/// from failing too.
pub fn statistical_check(candidate: &Estimated, reference: &Estimated, cases_in_suite: usize) -> StatCheck {
    let variance = Image {
        pixels: candidate
            .variance
            .pixels
            .iter()
            .zip(&reference.variance.pixels)
            .map(|(c, r)| [c[0].max(r[0]), c[1].max(r[1]), c[2].max(r[2])])
            .collect(),
        ..candidate.variance.clone()
    };
    let robust = Estimated { mean: candidate.mean.clone(), variance, spp: candidate.spp };
    let candidate = &robust;
    let blocks = block_z_test(&candidate.estimate(), &reference.estimate(), BLOCK, 0.5);
    let whole = block_z_test(
        &candidate.estimate(),
        &reference.estimate(),
        candidate.mean.width.max(candidate.mean.height),
        0.5,
    );
    let tests = (blocks.z.len() + whole.z.len()) * cases_in_suite;
    StatCheck { block_z: blocks.z, image_z: whole.z, threshold: sidak_z_threshold(SUITE_ALPHA, tests) }
}

fn layer_of(img: &Image, aov: Aov) -> AovLayer {
    AovLayer {
        aov,
        width: img.width,
        height: img.height,
        pixels: img.pixels.iter().map(|p| [p[0], p[1], p[2], 0.0]).collect(),
    }
}

/// Writes what a person needs to look at a failure.
fn write_failure(out: &Path, candidate: &Estimated, reference: &Estimated, check: &StatCheck) -> Result<()> {
    std::fs::create_dir_all(out)?;
    write_exr(&out.join("candidate.exr"), &candidate.mean)?;
    write_exr(&out.join("reference.exr"), &reference.mean)?;
    let diff = Image {
        width: candidate.mean.width,
        height: candidate.mean.height,
        pixels: candidate
            .mean
            .pixels
            .iter()
            .zip(&reference.mean.pixels)
            .map(|(c, r)| [(c[0] - r[0]).abs(), (c[1] - r[1]).abs(), (c[2] - r[2]).abs()])
            .collect(),
    };
    write_false_colour_png(&out.join("difference.png"), &layer_of(&diff, Aov::Emission))?;
    // −log10 p of each block (worst channel), drawn at block resolution.
    let (bw, bh) = (candidate.mean.width.div_ceil(BLOCK), candidate.mean.height.div_ceil(BLOCK));
    let mut pix = Vec::new();
    for b in 0..(bw * bh) as usize {
        let z = (0..3).map(|c| check.block_z[b * 3 + c].abs()).fold(0.0f64, f64::max);
        let v = -(two_sided_p(z).max(1e-300)).log10() as f32;
        pix.push([v, v, v, 0.0]);
    }
    write_false_colour_png(
        &out.join("p_values.png"),
        &AovLayer { aov: Aov::MisAudit, width: bw, height: bh, pixels: pix },
    )?;
    Ok(())
}

/// What must match for the bit-for-bit regression check: the device name and driver, and for a
/// CPU device (lavapipe) the host CPU too — llvmpipe's code, and so its rounding, depends on
/// the CPU's features, which its name ("256 bits") only partly says.
pub fn device_identity(info: &neelab::vk::DeviceInfo) -> String {
    let mut id = format!("{} | {}", info.name, info.driver);
    if info.kind == "CPU" {
        let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        let field = |key: &str| {
            cpuinfo
                .lines()
                .find(|l| l.starts_with(key))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
                .unwrap_or_default()
        };
        // The model, and a hash of the feature flags (they decide LLVM's instruction choice).
        let flags = field("flags");
        let hash = flags.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3));
        id.push_str(&format!(" | {} | flags {hash:016x}", field("model name")));
    }
    id
}

pub struct GoldenOptions {
    pub bless: bool,
    pub quick: bool,
    pub case: Option<String>,
}

impl GoldenOptions {
    pub fn parse(args: &[String]) -> Result<GoldenOptions> {
        let mut o = GoldenOptions { bless: false, quick: false, case: None };
        let mut it = args.iter();
        while let Some(a) = it.next() {
            match a.as_str() {
                "--bless" => o.bless = true,
                "--quick" => o.quick = true,
                "--case" => o.case = Some(it.next().context("--case needs a name")?.clone()),
                other => bail!("unknown golden option {other} (--bless, --quick, --case NAME)"),
            }
        }
        Ok(o)
    }
}

/// Runs (or blesses) the suite; returns whether every case passed.
pub fn golden(root: &Path, o: &GoldenOptions) -> Result<bool> {
    let all = cases();
    let selected: Vec<&Case> = all
        .iter()
        .filter(|c| o.case.as_deref().is_none_or(|n| n == c.name))
        .filter(|c| !o.quick || c.quick || o.case.is_some())
        .collect();
    if selected.is_empty() {
        bail!("no golden case matches");
    }
    let device = Device::new(&DeviceOptions::from_env(None))?;
    let mut manifest = read_manifest(root);
    let out_dir = root.join("target/golden");
    std::fs::create_dir_all(&out_dir)?;
    let mut md = String::new();
    let _ = writeln!(md, "# Golden suite on {}\n", device.info.name);
    let _ = writeln!(
        md,
        "{SIZE}×{SIZE} pixels; candidate {CANDIDATE_SPP} spp (seed {CANDIDATE_SEED}) against a {REFERENCE_SPP}-spp reference; Z-tests per {BLOCK}×{BLOCK} block and channel and per image, Šidák-corrected to {:.0} % over the whole suite.\n",
        SUITE_ALPHA * 100.0
    );
    let default_sampler = RenderSettings::default().sampler;
    let other_sampler =
        if default_sampler == SamplerKind::Sobol { SamplerKind::Independent } else { SamplerKind::Sobol };
    let _ = writeln!(
        md,
        "| case | regression | max \\|z\\| | threshold | relMSE | FLIP | max \\|z\\| with the {} sampler | result |",
        neelab::cli::keys::value_name(other_sampler)
    );
    let _ = writeln!(md, "|---|---|---:|---:|---:|---:|---:|---|");
    let mut all_passed = true;
    let start = std::time::Instant::now();
    for case in &selected {
        let scene = Scene::load(&root.join("assets/scenes").join(case.scene))?;
        let candidate = render(&device, &scene, settings(case, &scene, CANDIDATE_SPP, CANDIDATE_SEED))?;
        if o.bless {
            // Independent samples, so the reference's variance is its error (see check 3).
            let reference_settings = RenderSettings {
                sampler: SamplerKind::Independent,
                ..settings(case, &scene, REFERENCE_SPP, REFERENCE_SEED)
            };
            let reference = render(&device, &scene, reference_settings)?;
            let summary = match read_golden(root, case.name) {
                Ok(old) => {
                    let bits_changed = old.candidate.pixels != candidate.mean.pixels;
                    let t = statistical_check(&reference, &old.reference, all.len());
                    format!(
                        "regression image {}; new vs old reference: relMSE {:.2e}, max |z| {:.2} ({})",
                        if bits_changed { "changed" } else { "unchanged" },
                        rel_mse(&reference.mean, &old.reference.mean),
                        t.max_abs_z(),
                        if t.passed() { "statistically the same" } else { "STATISTICALLY DIFFERENT" }
                    )
                }
                Err(_) => "new".into(),
            };
            println!("blessed {}: {summary}", case.name);
            write_golden(root, case.name, &candidate.mean, &reference)?;
            manifest.insert(
                case.name.to_string(),
                serde_json::json!({
                    "device": device_identity(&device.info),
                    "scene": case.scene,
                    "integrator": case.integrator.name(),
                    "light_sampler": format!("{:?}", case.light_sampler).to_lowercase(),
                    "triangle_sampling": format!("{:?}", case.triangle_sampling).to_lowercase(),
                    "mis_heuristic": format!("{:?}", case.mis_heuristic).to_lowercase(),
                    "size": SIZE,
                    "candidate_spp": CANDIDATE_SPP,
                    "reference_spp": REFERENCE_SPP,
                }),
            );
            continue;
        }
        let golden = read_golden(root, case.name)?;
        let blessed_on = manifest.get(case.name).and_then(|m| m["device"].as_str()).unwrap_or("").to_string();
        let regression = if blessed_on == device_identity(&device.info) {
            let worst = candidate
                .mean
                .pixels
                .iter()
                .zip(&golden.candidate.pixels)
                .flat_map(|(a, b)| (0..3).map(move |c| (a[c] - b[c]).abs() / b[c].abs().max(1.0)))
                .fold(0.0f32, f32::max);
            if worst <= 1e-6 {
                Ok(if worst == 0.0 { "bit-identical".to_string() } else { format!("≤ {worst:.1e}") })
            } else {
                Err(format!("differs by {worst:.2e}"))
            }
        } else {
            Ok(format!("skipped (blessed on {blessed_on})"))
        };
        // Two statistical checks per case (both samplers) in the Šidák family.
        let tests_in_suite = 2 * all.len();
        let check = statistical_check(&candidate, &golden.reference, tests_in_suite);
        let other = render(
            &device,
            &scene,
            RenderSettings { sampler: other_sampler, ..settings(case, &scene, CANDIDATE_SPP, CANDIDATE_SEED) },
        )?;
        let other_check = statistical_check(&other, &golden.reference, tests_in_suite);
        let passed = regression.is_ok() && check.passed() && other_check.passed();
        all_passed &= passed;
        let (e, f) = (rel_mse(&candidate.mean, &golden.reference.mean), flip(&candidate.mean, &golden.reference.mean));
        let _ = writeln!(
            md,
            "| {} | {} | {:.2} | {:.2} | {e:.2e} | {f:.4} | {:.2} | {} |",
            case.name,
            regression.as_ref().unwrap_or_else(|e| e),
            check.max_abs_z(),
            check.threshold,
            other_check.max_abs_z(),
            if passed { "pass".to_string() } else { format!("**FAIL** ([files]({}/))", case.name) }
        );
        println!("{:<26} {}", case.name, if passed { "pass" } else { "FAIL" });
        if !passed {
            let (failed, failed_check) = if check.passed() { (&other, &other_check) } else { (&candidate, &check) };
            write_failure(&out_dir.join(case.name), failed, &golden.reference, failed_check)?;
        }
    }
    if o.bless {
        std::fs::write(manifest_path(root), serde_json::to_string_pretty(&manifest)? + "\n")?;
        println!("blessed {} cases in {:.1} s", selected.len(), start.elapsed().as_secs_f64());
        return Ok(true);
    }
    let _ = writeln!(md, "\n{} cases in {:.1} s.", selected.len(), start.elapsed().as_secs_f64());
    std::fs::write(out_dir.join("report.md"), &md)?;
    println!("{md}\n(report: {})", out_dir.join("report.md").display());
    Ok(all_passed)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixture(name: &str) -> (Arc<Device>, Scene, Case, Golden) {
        let root = crate::workspace_root();
        let case = cases().into_iter().find(|c| c.name == name).unwrap();
        let scene = Scene::load(&root.join("assets/scenes").join(case.scene)).unwrap();
        let golden = read_golden(&root, name).unwrap();
        (Device::new(&DeviceOptions::from_env(None)).unwrap(), scene, case, golden)
    }

    /// The statistical check has the power to see a 1 % bias: with a 1024-spp candidate the
    /// unbiased render passes and the same render × 1.01 fails.
    #[test]
    fn a_one_percent_bias_fails_the_statistical_check() {
        let (device, scene, case, golden) = fixture("sun-mis");
        let candidate = render(&device, &scene, settings(&case, &scene, 1024, 99)).unwrap();
        assert!(
            statistical_check(&candidate, &golden.reference, cases().len()).passed(),
            "an unbiased render must pass"
        );
        let biased = Estimated {
            mean: Image {
                pixels: candidate.mean.pixels.iter().map(|p| p.map(|c| c * 1.01)).collect(),
                ..candidate.mean.clone()
            },
            variance: candidate.variance.clone(),
            spp: candidate.spp,
        };
        let check = statistical_check(&biased, &golden.reference, cases().len());
        assert!(!check.passed(), "a 1 % bias must fail: max |z| {:.2} < {:.2}", check.max_abs_z(), check.threshold);
        // A failure leaves what a person needs to look at it.
        let dir = tempfile::tempdir().unwrap();
        write_failure(dir.path(), &biased, &golden.reference, &check).unwrap();
        for f in ["candidate.exr", "reference.exr", "difference.png", "p_values.png"] {
            assert!(dir.path().join(f).exists(), "{f}");
        }
    }

    /// Dropping the MIS weights (NEE + BSDF hits both at weight 1) fails at the suite's spp.
    #[test]
    fn dropping_the_mis_weight_fails_the_statistical_check() {
        let (device, scene, case, golden) = fixture("cornell-mis");
        let s = RenderSettings {
            integrator: Integrator::NeeBsdf,
            ..settings(&case, &scene, CANDIDATE_SPP, CANDIDATE_SEED)
        };
        let check = statistical_check(&render(&device, &scene, s).unwrap(), &golden.reference, cases().len());
        assert!(!check.passed(), "double counting must fail: max |z| {:.2}", check.max_abs_z());
    }

    #[test]
    fn flip_is_zero_for_identical_images_and_grows_with_error() {
        let img = Image { width: 16, height: 16, pixels: (0..256).map(|i| [i as f32 / 256.0, 0.5, 0.2]).collect() };
        assert_eq!(flip(&img, &img), 0.0);
        let darker = Image { pixels: img.pixels.iter().map(|p| p.map(|c| c * 0.5)).collect(), ..img.clone() };
        assert!(flip(&darker, &img) > 0.05);
    }
}
