//! Numerically hard configurations stay finite: no NaN/Inf sample (the shader's counter is
//! asserted zero by `render`), no validation message, for every integrator, triangle sampling
//! mode and offset mode.
mod common;

use common::*;
use neelab::render::{Integrator, OffsetMode, RenderSettings, TriangleSampling};
use neelab::scene::{ObjWriter, Scene};

/// A floor with a light standing on it edge-on (grazing for every floor point), a tiny far
/// light, a light lying in the floor's plane next to the camera's view, a micro-triangle light
/// touching the floor and a mirror facing a light head-on.
fn hard_scene(dir: &std::path::Path) -> Scene {
    let mut obj = ObjWriter::default();
    obj.object("floor", "floor");
    obj.quad([[-3.0, 0.0, -3.0], [3.0, 0.0, -3.0], [3.0, 0.0, 3.0], [-3.0, 0.0, 3.0]], [0.0, 1.0, 0.0]);
    obj.object("standing_light", "lamp");
    obj.quad([[-0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [0.5, 0.6, 0.0], [-0.5, 0.6, 0.0]], [0.0, 0.0, 1.0]);
    obj.object("coplanar_light", "lamp");
    obj.quad([[1.0, 0.0, 0.5], [1.5, 0.0, 0.5], [1.5, 0.0, 1.0], [1.0, 0.0, 1.0]], [0.0, 1.0, 0.0]);
    obj.object("tiny_far_light", "lamp");
    obj.triangle([[0.0, 50.0, -50.0], [1e-4, 50.0, -50.0], [0.0, 50.0 + 1e-4, -50.0]]);
    obj.object("micro_light", "lamp");
    obj.triangle([[0.2, 1e-5, 0.8], [0.2003, 1e-5, 0.8], [0.2, 1e-5, 0.8003]]);
    obj.object("mirror", "mirror");
    obj.quad([[-1.5, 0.0, -1.0], [-1.5, 0.0, 1.0], [-1.5, 1.0, 1.0], [-1.5, 1.0, -1.0]], [1.0, 0.0, 0.0]);
    write(dir, "hard.obj", &obj.finish("", "hard.mtl"));
    write(
        dir,
        "hard.mtl",
        "newmtl floor\nKd 0.7 0.7 0.7\nnewmtl lamp\nKd 0.5 0.5 0.5\nKe 20 20 20\nnewmtl mirror\nKs 1 1 1\nillum 3\n",
    );
    let toml = write(
        dir,
        "hard.toml",
        "[camera]\nfrom = [0.0, 1.2, 2.5]\nto = [0.0, 0.0, 0.0]\nvfov = 70\n[[mesh]]\npath = \"hard.obj\"\n\
         [[light]]\ntype = \"point\"\nposition = [0.3, 1e-6, 0.3]\nintensity = [1, 1, 1]\n\
         [environment]\ncolor = [0.1, 0.1, 0.1]\n",
    );
    Scene::load(&toml).unwrap()
}

#[test]
fn hard_cases_stay_finite_for_every_technique() {
    let dir = tempfile::tempdir().unwrap();
    let scene = hard_scene(dir.path());
    for integrator in Integrator::ALL {
        for triangle_sampling in [TriangleSampling::Area, TriangleSampling::SolidAngle] {
            for offset_mode in [OffsetMode::Fixed, OffsetMode::Robust] {
                let s = RenderSettings {
                    width: 24,
                    height: 24,
                    spp: 8,
                    max_bounces: 6,
                    integrator,
                    triangle_sampling,
                    offset_mode,
                    ..RenderSettings::default()
                };
                // `render` asserts zero non-finite samples and zero validation messages.
                let (image, _) = render(&scene, s);
                assert!(
                    image.pixels.iter().flatten().all(|c| c.is_finite() && *c >= 0.0),
                    "{integrator:?} {triangle_sampling:?} {offset_mode:?}"
                );
            }
        }
    }
}
