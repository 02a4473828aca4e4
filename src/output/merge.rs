//! `neelab merge`: renders of disjoint sample ranges of one render (`neelab render --samples
//! A..B`, `--shard K/N`) combined into the render of all of their samples (docs/cluster.md).
//!
//! A range's EXR carries what a merge needs: its header (`neelab_*` attributes: version,
//! scene content hash, settings text, sample range, seed, device, render seconds), the
//! per-pixel finite-sample count (`spp`), the sample variance (`variance`), and for every
//! layer that is a mean over something other than samples the count it is over (`<layer>.N`).
//! Combining is exact up to float rounding: means weighted by their counts, variances by the
//! parallel formula (Chan et al.: M2 = Σ M2_i + Σ n_i (m_i − m)²), counts summed, the MIS
//! audit's running maximum as the maximum; the first-hit layers (written by sample 0) come from
//! the range that holds sample 0, and must be the same bits wherever more than one input
//! has them.
use super::{Image, OutputError};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The header attributes of a render's EXR.
pub const VERSION: &str = "neelab_version";
pub const SCENE_HASH: &str = "neelab_scene_hash";
pub const SETTINGS: &str = "neelab_settings";
pub const SAMPLES: &str = "neelab_samples";
pub const SEED: &str = "neelab_seed";
pub const DEVICE: &str = "neelab_device";
pub const RENDER_SECONDS: &str = "neelab_render_seconds";
/// A merge's inputs, by file name (informational).
pub const MERGED_FROM: &str = "neelab_merged_from";

/// The merged render's estimate of its own relMSE, where its ranges were rendered with
/// `--error-estimate` (their `half0` layers merged): `render::ErrorEstimate` of the whole.
pub fn estimated_rel_mse(merged: &Merged) -> Option<f64> {
    let get = |n: &str| merged.channels.iter().find(|(c, _)| c == n).map(|(_, v)| v);
    let (r, g, b, n) = (get("R")?, get("G")?, get("B")?, get("spp.R")?);
    let (h0r, h0g, h0b, h0n) = (get("half0.R")?, get("half0.G")?, get("half0.B")?, get("half0.A")?);
    let pixels = (0..r.len()).map(|p| ([r[p], g[p], b[p], n[p]], [h0r[p], h0g[p], h0b[p], h0n[p]]));
    crate::render::ErrorEstimate::from_halves(pixels).map(|e| e.rel_mse)
}

/// Half-open sample ranges as written in `neelab_samples`: `A..B`, several joined by `,`.
pub fn parse_ranges(text: &str) -> Result<Vec<(u32, u32)>, String> {
    text.split(',')
        .map(|r| {
            let (a, b) = r.trim().split_once("..").ok_or_else(|| format!("'{r}' is not a range A..B"))?;
            let (a, b): (u32, u32) = (
                a.trim().parse().map_err(|_| format!("'{r}': bad start"))?,
                b.trim().parse().map_err(|_| format!("'{r}': bad end"))?,
            );
            if a >= b {
                return Err(format!("'{r}' is empty"));
            }
            Ok((a, b))
        })
        .collect()
}

pub fn format_ranges(ranges: &[(u32, u32)]) -> String {
    ranges.iter().map(|(a, b)| format!("{a}..{b}")).collect::<Vec<_>>().join(",")
}

/// Sorted ranges with adjacent ones joined.
fn coalesce(mut ranges: Vec<(u32, u32)>) -> Vec<(u32, u32)> {
    ranges.sort();
    let mut out: Vec<(u32, u32)> = Vec::new();
    for (a, b) in ranges {
        match out.last_mut() {
            Some(last) if last.1 == a => last.1 = b,
            _ => out.push((a, b)),
        }
    }
    out
}

/// What a layer's pixels are, for merging: by its name (the AOV names of `render::aov`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// A mean over samples (beauty and the decompositions): weighted by `spp`.
    PerSample,
    /// A mean over its own count (`<layer>.N`).
    Counted,
    /// A count: summed.
    Sum,
    /// Written by sample 0.
    FirstSample,
    /// The sample variance (Chan's formula).
    Variance,
    /// The finite-sample count itself.
    Spp,
    /// One half's mean (error estimate) with its count in A.
    Half,
}

fn kind(layer: &str) -> Kind {
    use crate::render::aov::{Aov, Normalization};
    match layer {
        "" => Kind::PerSample,
        "spp" => Kind::Spp,
        "variance" => Kind::Variance,
        "nan_inf" => Kind::Sum,
        "half0" => Kind::Half,
        _ => match Aov::parse(layer).map(Aov::normalization) {
            Some(Normalization::PerSample) => Kind::PerSample,
            Some(Normalization::FirstSample) => Kind::FirstSample,
            Some(Normalization::PerEvent | Normalization::ClassFractions) => Kind::Counted,
            None => Kind::PerSample,
        },
    }
}

/// One range's EXR, read.
struct Input {
    path: PathBuf,
    width: u32,
    height: u32,
    header: BTreeMap<String, String>,
    /// Channel name → samples.
    channels: BTreeMap<String, Vec<f32>>,
    ranges: Vec<(u32, u32)>,
}

impl Input {
    fn read(path: &Path) -> Result<Input, OutputError> {
        let err = |m: String| OutputError { path: path.to_path_buf(), message: m };
        let ((width, height, channels), header) = super::read_exr_with_header(path)?;
        let header: BTreeMap<String, String> = header.into_iter().collect();
        let Some(samples) = header.get(SAMPLES) else {
            return Err(err(format!(
                "not a range of a render: no {SAMPLES} in its header (render it with --samples A..B or --shard K/N)"
            )));
        };
        let ranges = parse_ranges(samples).map_err(|m| err(format!("{SAMPLES}: {m}")))?;
        let channels: BTreeMap<String, Vec<f32>> = channels.into_iter().collect();
        if !channels.contains_key("spp.R") || !channels.contains_key("variance.R") {
            return Err(err("lacks the spp and variance layers a merge needs".into()));
        }
        Ok(Input { path: path.to_path_buf(), width, height, header, channels, ranges })
    }

    fn channel(&self, name: &str) -> Option<&[f32]> {
        self.channels.get(name).map(Vec::as_slice)
    }
}

/// A merged render: beauty, every channel by name (`R`, `G`, `B`, `nee.R`, …, `spp.R`,
/// `light_pmf.N`), the header, the ranges held and those no input held between the lowest and
/// the highest sample.
pub struct Merged {
    pub beauty: Image,
    pub channels: Vec<(String, Vec<f32>)>,
    pub header: Vec<(String, String)>,
    pub missing: Vec<(u32, u32)>,
    pub ranges: Vec<(u32, u32)>,
    /// The devices the ranges were rendered on, each once. Ranges from other devices merge
    /// (each is an unbiased estimate of the same image) but are not the bits one device's
    /// render of all the samples would give (docs/cluster.md, "The exactness guarantee, and its limits").
    pub devices: Vec<String>,
}

/// The layer name and channel suffix of an EXR channel (`nee.R` → (`nee`, `R`); `R` → (``, `R`)).
fn split_channel(name: &str) -> (&str, &str) {
    name.rsplit_once('.').unwrap_or(("", name))
}

/// Merges the range EXRs at `paths` (see the module doc). Refuses, naming the file and the
/// field, inputs that do not belong to one render: another neelab version, scene, other settings or seed,
/// another size or set of layers, overlapping ranges.
pub fn merge(paths: &[PathBuf]) -> Result<Merged, OutputError> {
    if paths.is_empty() {
        return Err(OutputError { path: PathBuf::from("."), message: "nothing to merge".into() });
    }
    let inputs: Vec<Input> = paths.iter().map(|p| Input::read(p)).collect::<Result<_, _>>()?;
    let first = &inputs[0];
    for input in &inputs[1..] {
        let refuse = |field: &str, a: &str, b: &str| OutputError {
            path: input.path.clone(),
            message: format!(
                "{field} differs from {}'s ('{b}' here, '{a}' there): not a range of the same render",
                first.path.display()
            ),
        };
        // Another version may trace other paths (fixes, new defaults): refused like another scene.
        for field in [VERSION, SCENE_HASH, SETTINGS, SEED] {
            let (a, b) = (first.header.get(field).map_or("none", |s| s), input.header.get(field).map_or("none", |s| s));
            if a != b && field == SETTINGS {
                // The settings text is one key per line: name the keys that differ.
                let only = |x: &str, y: &str| -> String {
                    x.lines().filter(|l| !y.lines().any(|m| m == *l)).collect::<Vec<_>>().join("; ")
                };
                return Err(refuse(field, &only(a, b), &only(b, a)));
            }
            if a != b {
                return Err(refuse(field, a, b));
            }
        }
        if (input.width, input.height) != (first.width, first.height) {
            return Err(refuse(
                "size",
                &format!("{}x{}", first.width, first.height),
                &format!("{}x{}", input.width, input.height),
            ));
        }
        let layers = |i: &Input| -> Vec<String> {
            i.channels.keys().filter(|c| kind(split_channel(c).0) != Kind::FirstSample).cloned().collect()
        };
        if layers(input) != layers(first) {
            return Err(refuse("layers", &layers(first).join(" "), &layers(input).join(" ")));
        }
    }
    // Disjoint ranges.
    let mut all: Vec<((u32, u32), &Path)> =
        inputs.iter().flat_map(|i| i.ranges.iter().map(move |r| (*r, i.path.as_path()))).collect();
    all.sort_by_key(|(r, _)| *r);
    for w in all.windows(2) {
        let ((a, pa), (b, pb)) = (w[0], w[1]);
        if b.0 < a.1 {
            return Err(OutputError {
                path: pb.to_path_buf(),
                message: format!(
                    "samples {}..{} overlap {}..{} of {}: a sample may be counted once",
                    b.0,
                    b.1,
                    a.0,
                    a.1,
                    pa.display()
                ),
            });
        }
    }
    let ranges = coalesce(all.iter().map(|(r, _)| *r).collect());
    let missing: Vec<(u32, u32)> = ranges.windows(2).map(|w| (w[0].1, w[1].0)).collect();

    let pixels = (first.width * first.height) as usize;
    let mut out_channels: BTreeMap<String, Vec<f32>> = BTreeMap::new();
    // Counts first: spp per pixel, and each counted layer's N.
    let spp: Vec<Vec<f32>> = inputs.iter().map(|i| i.channel("spp.R").expect("checked").to_vec()).collect();
    let n_total: Vec<f64> = (0..pixels).map(|p| spp.iter().map(|s| s[p] as f64).sum()).collect();
    let names: Vec<String> = first.channels.keys().cloned().collect();
    let mut first_sample_layers: BTreeMap<String, Vec<f32>> = BTreeMap::new();
    for input in &inputs {
        for (name, values) in &input.channels {
            if kind(split_channel(name).0) == Kind::FirstSample {
                if let Some(previous) = first_sample_layers.get(name) {
                    if previous != values {
                        return Err(OutputError {
                            path: input.path.clone(),
                            message: format!(
                                "first-hit layer {name} differs from another input's: these are not ranges of one render"
                            ),
                        });
                    }
                } else {
                    first_sample_layers.insert(name.clone(), values.clone());
                }
            }
        }
    }
    for name in &names {
        let (layer, suffix) = split_channel(name);
        let k = kind(layer);
        if k == Kind::FirstSample {
            continue;
        }
        let values: Vec<&[f32]> = inputs.iter().map(|i| i.channel(name).expect("same layers")).collect();
        let merged: Vec<f32> = match k {
            Kind::Spp | Kind::Sum => {
                (0..pixels).map(|p| values.iter().map(|v| v[p] as f64).sum::<f64>() as f32).collect()
            }
            _ if suffix == "N" => (0..pixels).map(|p| values.iter().map(|v| v[p] as f64).sum::<f64>() as f32).collect(),
            Kind::PerSample => (0..pixels)
                .map(|p| {
                    let s: f64 = values.iter().zip(&spp).map(|(v, n)| v[p] as f64 * n[p] as f64).sum();
                    if n_total[p] > 0.0 {
                        (s / n_total[p]) as f32
                    } else {
                        0.0
                    }
                })
                .collect(),
            Kind::Counted => {
                let count_name = format!("{layer}.N");
                let counts: Vec<&[f32]> = inputs.iter().map(|i| i.channel(&count_name).unwrap_or(&[])).collect();
                if counts.iter().any(|c| c.len() != pixels) {
                    return Err(OutputError {
                        path: first.path.clone(),
                        message: format!("layer {layer} has no {count_name} channel: cannot be merged"),
                    });
                }
                // The MIS audit's G is a running maximum, not a mean.
                let maximum = layer == "mis_audit" && suffix == "G";
                (0..pixels)
                    .map(|p| {
                        if maximum {
                            return values.iter().map(|v| v[p]).fold(0.0f32, f32::max);
                        }
                        let c: f64 = counts.iter().map(|c| c[p] as f64).sum();
                        let s: f64 = values.iter().zip(&counts).map(|(v, c)| v[p] as f64 * c[p] as f64).sum();
                        if c > 0.0 {
                            (s / c) as f32
                        } else {
                            0.0
                        }
                    })
                    .collect()
            }
            Kind::Variance => {
                let channel = match suffix {
                    "R" => "R",
                    "G" => "G",
                    _ => "B",
                };
                let means: Vec<&[f32]> = inputs.iter().map(|i| i.channel(channel).expect("beauty")).collect();
                (0..pixels)
                    .map(|p| {
                        let n = n_total[p];
                        if n < 2.0 {
                            return 0.0;
                        }
                        let m: f64 = means.iter().zip(&spp).map(|(v, c)| v[p] as f64 * c[p] as f64).sum::<f64>() / n;
                        let m2: f64 = values
                            .iter()
                            .zip(&means)
                            .zip(&spp)
                            .map(|((v, mi), c)| {
                                let (ni, mi) = (c[p] as f64, mi[p] as f64);
                                (v[p] as f64) * (ni - 1.0).max(0.0) + ni * (mi - m) * (mi - m)
                            })
                            .sum();
                        (m2 / (n - 1.0)) as f32
                    })
                    .collect()
            }
            Kind::Half => {
                // half0.R/G/B: its mean; half0.A: its count.
                let counts: Vec<&[f32]> = inputs.iter().map(|i| i.channel("half0.A").expect("half0")).collect();
                (0..pixels)
                    .map(|p| {
                        if suffix == "A" {
                            return counts.iter().map(|c| c[p] as f64).sum::<f64>() as f32;
                        }
                        let c: f64 = counts.iter().map(|c| c[p] as f64).sum();
                        let s: f64 = values.iter().zip(&counts).map(|(v, c)| v[p] as f64 * c[p] as f64).sum();
                        if c > 0.0 {
                            (s / c) as f32
                        } else {
                            0.0
                        }
                    })
                    .collect()
            }
            Kind::FirstSample => unreachable!(),
        };
        out_channels.insert(name.clone(), merged);
    }
    out_channels.extend(first_sample_layers);
    let get = |n: &str| out_channels.get(n).cloned().unwrap_or_else(|| vec![0.0; pixels]);
    let (r, g, b) = (get("R"), get("G"), get("B"));
    let beauty =
        Image { width: first.width, height: first.height, pixels: (0..pixels).map(|p| [r[p], g[p], b[p]]).collect() };
    let mut devices: Vec<String> = Vec::new();
    for d in inputs.iter().filter_map(|i| i.header.get(DEVICE)) {
        if !devices.contains(d) {
            devices.push(d.clone());
        }
    }
    let mut header: Vec<(String, String)> = first
        .header
        .iter()
        .filter(|(k, _)| [VERSION, SCENE_HASH, SETTINGS, SEED].contains(&k.as_str()))
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    header.push((DEVICE.into(), devices.join(", ")));
    header.push((SAMPLES.into(), format_ranges(&ranges)));
    let seconds: f64 = inputs.iter().filter_map(|i| i.header.get(RENDER_SECONDS)?.parse::<f64>().ok()).sum();
    header.push((RENDER_SECONDS.into(), format!("{seconds}")));
    let names: Vec<String> = inputs
        .iter()
        .map(|i| i.path.file_name().map_or_else(|| i.path.display().to_string(), |f| f.to_string_lossy().into_owned()))
        .collect();
    header.push((MERGED_FROM.into(), names.join(",")));
    Ok(Merged { beauty, channels: out_channels.into_iter().collect(), header, missing, ranges, devices })
}
