//! relMSE of EXR images against a reference, the bench's measure (`neelab::stats::rel_mse`:
//! mean over pixels and channels of (x − ref)² / (ref² + 0.01)), and how concentrated it is:
//! the share the worst 1 %, 10 % and 50 % of pixels carry.
//!
//! `cargo run --release --example relmse -- [--worst N] [--denom D.exr] REF.exr IMAGE.exr…`
//!
//! `--worst N` also lists the N pixels of largest error: where it is concentrated.
//!
//! With `--denom`, the denominator is D's instead of the reference's: scoring one part of the
//! light (e.g. the direct light against its own reference) in the units of the whole image's
//! relMSE (docs/benchmarks/notebook-2026-12.md, "Many lights": how much of the error is the first hit's direct light).
//! Nothing here subtracts the reference's own noise, as the bench does.
use std::path::Path;
use std::process::ExitCode;

use neelab::output::{read_exr, Image};

fn run(args: &[String]) -> Result<(), String> {
    let read = |p: &str| read_exr(Path::new(p)).map_err(|e| e.to_string());
    let (worst, args) = match args {
        [flag, n, rest @ ..] if flag == "--worst" => {
            (n.parse::<usize>().map_err(|e| format!("--worst {n}: {e}"))?, rest)
        }
        _ => (0, args),
    };
    let (denominator, rest) = match args {
        [flag, d, rest @ ..] if flag == "--denom" => (Some(read(d)?), rest),
        _ => (None, args),
    };
    let [reference, images @ ..] = rest else {
        return Err("usage: relmse [--worst N] [--denom D.exr] REF.exr IMAGE.exr…".into());
    };
    let reference = read(reference)?;
    let denominator = denominator.unwrap_or_else(|| reference.clone());
    let size = |i: &Image| (i.width, i.height);
    if size(&denominator) != size(&reference) {
        return Err(format!("--denom is {:?}, the reference {:?}", size(&denominator), size(&reference)));
    }
    for path in images {
        let image = read(path)?;
        if size(&image) != size(&reference) {
            return Err(format!("{path}: {:?}, the reference is {:?}", size(&image), size(&reference)));
        }
        let mut per_pixel: Vec<f64> = image
            .pixels
            .iter()
            .zip(&reference.pixels)
            .zip(&denominator.pixels)
            .map(|((x, r), d)| {
                (0..3).map(|c| (x[c] as f64 - r[c] as f64).powi(2) / ((d[c] as f64).powi(2) + 0.01)).sum::<f64>() / 3.0
            })
            .collect();
        let n = per_pixel.len().max(1);
        let total: f64 = per_pixel.iter().sum();
        let mut order: Vec<usize> = (0..per_pixel.len()).collect();
        order.sort_by(|&a, &b| per_pixel[b].total_cmp(&per_pixel[a]));
        for &i in order.iter().take(worst) {
            let (x, y) = (i as u32 % image.width, i as u32 / image.width);
            println!(
                "  pixel ({x}, {y}): {:.2} % of the total, image {:?}, reference {:?}",
                100.0 * per_pixel[i] / total,
                image.pixels[i],
                reference.pixels[i]
            );
        }
        per_pixel.sort_by(|a, b| b.total_cmp(a));
        let share = |f: f64| per_pixel[..((n as f64 * f) as usize).max(1)].iter().sum::<f64>() / total;
        println!(
            "{path}: relMSE {:.4e}  worst 1 % of pixels {:.2}, 10 % {:.2}, 50 % {:.2}",
            total / n as f64,
            share(0.01),
            share(0.1),
            share(0.5)
        );
    }
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("relmse: {e}");
            ExitCode::FAILURE
        }
    }
}
