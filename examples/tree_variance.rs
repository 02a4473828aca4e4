//! How close light selection comes to the ideal at surface points of a room: for points on
//! the floor and the four walls of an axis-aligned box (normals facing in), the NEE variance
//! factor Σ s_i² / pmf_i of the light tree and of the power sampler, where s_i is light i's
//! share of the point's unshadowed direct light (luminance × area × both cosines / d², at the
//! triangle's centroid). 1 is the ideal (pmf ∝ share); a factor F means F times the variance
//! of that ideal for the same shadow rays. Occlusion is left out: it is not the selection's job.
//!
//! `cargo run --release --example tree_variance -- SCENE.toml X0,Y0,Z0 X1,Y1,Z1 [POINTS]`
//! (docs/next-event-estimation.md, "Light selection (`--light-sampler`)": the 10k rooms' middle room is
//! `-2,0,-2 2,3,2`).
use glam::Vec3;
use neelab::lights::{luminance, Light, LightList, LightTree};
use std::path::Path;
use std::process::ExitCode;

fn parse_point(s: &str) -> Result<Vec3, String> {
    let v: Vec<f32> =
        s.split(',').map(|c| c.trim().parse::<f32>()).collect::<Result<_, _>>().map_err(|e| format!("{s}: {e}"))?;
    match v[..] {
        [x, y, z] => Ok(Vec3::new(x, y, z)),
        _ => Err(format!("{s}: expected x,y,z")),
    }
}

fn summary(mut v: Vec<f64>) -> String {
    v.sort_by(|a, b| a.total_cmp(b));
    let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
    format!("mean {mean:.2}, median {:.2}, max {:.2}", v[v.len() / 2], v[v.len() - 1])
}

fn run(args: &[String]) -> Result<(), String> {
    let [scene, lo, hi, rest @ ..] = args else {
        return Err("usage: tree_variance SCENE.toml X0,Y0,Z0 X1,Y1,Z1 [POINTS]".into());
    };
    let (lo, hi) = (parse_point(lo)?, parse_point(hi)?);
    let points: usize = rest.first().map_or(Ok(200), |n| n.parse().map_err(|e| format!("{n}: {e}")))?;
    let scene = neelab::scene::Scene::load(Path::new(scene)).map_err(|e| e.to_string())?;
    let list = LightList::build(&scene);
    let tree = LightTree::build(&list.lights, &list.powers);
    let total_power: f64 = list.powers.iter().sum();
    let mut rng = neelab::sampling::rng::Rng::new(1, 2, 3);
    let (mut tree_factors, mut power_factors) = (Vec::new(), Vec::new());
    // Points just inside the faces (1 mm), so that a face's own lights are not on its plane.
    let inset = 1e-3;
    for k in 0..points {
        let (u, v) = (rng.next_f32(), rng.next_f32());
        let at = |a: f32, b: f32, t: f32| a + (b - a) * t;
        let (p, n) = match k % 5 {
            0 => (Vec3::new(at(lo.x, hi.x, u), lo.y + inset, at(lo.z, hi.z, v)), Vec3::Y),
            1 => (Vec3::new(lo.x + inset, at(lo.y, hi.y, v), at(lo.z, hi.z, u)), Vec3::X),
            2 => (Vec3::new(hi.x - inset, at(lo.y, hi.y, v), at(lo.z, hi.z, u)), -Vec3::X),
            3 => (Vec3::new(at(lo.x, hi.x, u), at(lo.y, hi.y, v), lo.z + inset), Vec3::Z),
            _ => (Vec3::new(at(lo.x, hi.x, u), at(lo.y, hi.y, v), hi.z - inset), -Vec3::Z),
        };
        let shares: Vec<f64> = list
            .lights
            .iter()
            .map(|l| {
                let Light::Triangle { v0, v1, v2, normal, area, emission, .. } = l else { return 0.0 };
                let d = (*v0 + *v1 + *v2) / 3.0 - p;
                let d2 = d.length_squared();
                let w = d / d2.sqrt();
                ((-w).dot(*normal).max(0.0) * w.dot(n).max(0.0) * luminance(*emission) * area / d2) as f64
            })
            .collect();
        let sum: f64 = shares.iter().sum();
        if sum <= 0.0 || sum.is_nan() {
            continue;
        }
        let (mut f_tree, mut f_power) = (0.0, 0.0);
        for (i, s) in shares.iter().enumerate().filter(|(_, s)| **s > 0.0) {
            let s = s / sum;
            f_tree += s * s / tree.pmf(p, n, i) as f64;
            f_power += s * s / (list.powers[i] / total_power);
        }
        tree_factors.push(f_tree);
        power_factors.push(f_power);
    }
    println!("{} points lit by triangle lights", tree_factors.len());
    println!("tree:  {}", summary(tree_factors));
    println!("power: {}", summary(power_factors));
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tree_variance: {e}");
            ExitCode::FAILURE
        }
    }
}
