//! The inspector in a real window: `neelab view --frames N` under Xvfb with lavapipe and
//! validation on. The overlay is drawn, `--set` changes the image (and the same command gives
//! the same image), the probe JSON of a floor pixel obeys each integrator's MIS bookkeeping,
//! and resizes and a minimise leave validation clean.
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// An Xvfb server of this test, on a display number no other test of this run uses.
struct Xvfb {
    child: Child,
    display: String,
}

impl Xvfb {
    fn start() -> Xvfb {
        static NEXT: AtomicU32 = AtomicU32::new(0);
        for _ in 0..20 {
            let n = 200 + (std::process::id() % 300) * 10 + NEXT.fetch_add(1, Ordering::SeqCst) % 10;
            let socket = PathBuf::from(format!("/tmp/.X11-unix/X{n}"));
            if socket.exists() {
                continue;
            }
            let child = Command::new("Xvfb")
                .args([&format!(":{n}"), "-screen", "0", "1280x1024x24", "-nolisten", "tcp"])
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .spawn()
                .expect("Xvfb is needed for the window tests (Debian: apt-get install xvfb)");
            let start = Instant::now();
            while !socket.exists() && start.elapsed() < Duration::from_secs(10) {
                std::thread::sleep(Duration::from_millis(20));
            }
            assert!(socket.exists(), "Xvfb :{n} did not start");
            return Xvfb { child, display: format!(":{n}") };
        }
        panic!("no free X display number");
    }

    fn neelab(&self, dir: &Path, args: &[&str]) -> Output {
        let o = Command::new(env!("CARGO_BIN_EXE_neelab"))
            .current_dir(dir)
            .args(args)
            .env("DISPLAY", &self.display)
            .env_remove("WAYLAND_DISPLAY")
            .env("NEELAB_VALIDATION", "1")
            .env("NEELAB_REQUIRE_VALIDATION", "1")
            .output()
            .expect("run neelab");
        assert!(
            o.status.success(),
            "neelab {args:?} failed: {}\n{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        o
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The `view:` summary line the inspector prints at the end of a headless run.
struct Summary {
    image_rect: [u32; 4],
    spp: u32,
}

fn summary(o: &Output) -> Summary {
    let text = String::from_utf8_lossy(&o.stdout);
    let line = text.lines().find(|l| l.starts_with("view: ")).unwrap_or_else(|| panic!("no summary in {text}"));
    let field = |name: &str| -> String {
        let mut words = line.split_whitespace();
        while let Some(w) = words.next() {
            if w == name {
                return words.next().unwrap().to_string();
            }
        }
        panic!("no {name} in {line}")
    };
    let r: Vec<u32> = field("image_rect").split(',').map(|v| v.parse().unwrap()).collect();
    Summary { image_rect: [r[0], r[1], r[2], r[3]], spp: field("spp").parse().unwrap() }
}

struct Png {
    width: u32,
    height: u32,
    rgba: Vec<u8>,
}

fn png(path: &Path) -> Png {
    let img = image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).to_rgba8();
    Png { width: img.width(), height: img.height(), rgba: img.into_raw() }
}

impl Png {
    fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = ((y * self.width + x) * 4) as usize;
        [self.rgba[i], self.rgba[i + 1], self.rgba[i + 2], self.rgba[i + 3]]
    }

    fn region(&self, r: [u32; 4]) -> Vec<[u8; 4]> {
        (r[1]..r[1] + r[3])
            .flat_map(|y| (r[0]..r[0] + r[2]).map(move |x| (x, y)))
            .map(|(x, y)| self.pixel(x, y))
            .collect()
    }
}

const WINDOW: &str = "560x360";

fn shot(x: &Xvfb, dir: &Path, name: &str, extra: &[&str]) -> (Png, Summary) {
    // Until the 1-spp target is in, however many frames that takes on this machine (on a busy
    // 2-core machine 12 frames were not always enough).
    let mut args = vec!["view", "--until-spp", "1", "--window", WINDOW, "--set", "spp=1", "--screenshot", name];
    args.extend_from_slice(extra);
    let o = x.neelab(dir, &args);
    let s = summary(&o);
    assert_eq!(s.spp, 1, "the 1-spp target is reached: {}", String::from_utf8_lossy(&o.stdout));
    (png(&dir.join(name)), s)
}

#[test]
fn overlay_is_drawn_and_settings_change_the_image() {
    let x = Xvfb::start();
    let dir = tempfile::tempdir().unwrap();
    let (mis, s) = shot(&x, dir.path(), "mis.png", &[]);
    let (again, s2) = shot(&x, dir.path(), "again.png", &[]);
    let (bsdf, s3) = shot(&x, dir.path(), "bsdf.png", &["--set", "integrator=bsdf"]);
    let (bare, s4) = shot(&x, dir.path(), "bare.png", &["--set", "overlay=false"]);
    assert_eq!((mis.width, mis.height), (560, 360));
    assert_eq!(s.image_rect, s2.image_rect);
    assert_eq!(s.image_rect, s3.image_rect);
    let [ix, _, iw, ih] = s.image_rect;
    assert!(ix > 100 && iw > 100 && ih == 360, "the panel is left of the image: {:?}", s.image_rect);
    // The same command renders the same image (so a difference below is the setting's).
    assert_eq!(mis.region(s.image_rect), again.region(s.image_rect), "same command, same image");
    let differing = mis.region(s.image_rect).iter().zip(bsdf.region(s.image_rect)).filter(|(a, b)| **a != *b).count();
    assert!(differing > (iw * ih / 4) as usize, "--set integrator=bsdf changed {differing} pixels only");
    // The panel: egui's panel grey where the overlay is, the render where it is off.
    let panel = [0, 0, ix, 360];
    let grey = |p: &[u8; 4]| p[0] == p[1] && p[1] == p[2] && (20..=35).contains(&p[0]);
    let share = |img: &Png| img.region(panel).iter().filter(|p| grey(p)).count() as f64 / (ix * 360) as f64;
    assert!(share(&mis) > 0.5, "panel fill in {:.0} % of the panel", 100.0 * share(&mis));
    assert!(share(&bare) < 0.05, "without the overlay the image fills the window");
    assert_eq!(s4.image_rect, [0, 0, 560, 360]);
    let text = mis.region(panel).iter().filter(|p| p[0] > 150).count();
    assert!(text > 500, "the panel has text ({text} bright pixels)");
}

fn probe_json(x: &Xvfb, dir: &Path, integrator: &str) -> serde_json::Value {
    let name = format!("{integrator}.json");
    x.neelab(
        dir,
        &[
            "view",
            "--frames",
            "3",
            "--window",
            WINDOW,
            "--size",
            "64x64",
            "--set",
            "spp=1",
            "--set",
            &format!("integrator={integrator}"),
            "--probe",
            "16,60",
            "--probe-samples",
            "64",
            "--probe-json",
            &name,
        ],
    );
    serde_json::from_str(&std::fs::read_to_string(dir.join(name)).unwrap()).unwrap()
}

fn floor_vertices(p: &serde_json::Value) -> Vec<&serde_json::Value> {
    let samples = p["samples"].as_array().unwrap();
    assert_eq!(samples.len(), 64);
    let first = &samples[0]["vertices"][0];
    assert!(first["position"][1].as_f64().unwrap().abs() < 1e-3, "pixel (16, 60) is the floor: {first}");
    samples.iter().flat_map(|s| s["vertices"].as_array().unwrap()).collect()
}

#[test]
fn probe_json_of_a_floor_pixel() {
    let x = Xvfb::start();
    let dir = tempfile::tempdir().unwrap();
    let mis = probe_json(&x, dir.path(), "mis");
    assert_eq!(mis["pixel"], serde_json::json!([16, 60]));
    let nee: Vec<_> = floor_vertices(&mis).into_iter().filter(|v| !v["nee"].is_null()).map(|v| &v["nee"]).collect();
    assert!(nee.len() >= 64);
    for e in &nee {
        let sum = e["weight"].as_f64().unwrap() + e["weight_bsdf_side"].as_f64().unwrap();
        assert!((sum - 1.0).abs() < 1e-4, "weights add to {sum}: {e}");
        for field in ["light", "pmf", "pdf_light_solid_angle", "pdf_bsdf_solid_angle", "visible", "contribution"] {
            assert!(!e[field].is_null(), "{field} in {e}");
        }
    }
    let double = probe_json(&x, dir.path(), "nee+bsdf");
    let vertices = floor_vertices(&double);
    assert!(vertices.iter().filter(|v| !v["nee"].is_null()).all(|v| v["nee"]["weight"] == 1.0));
    // Emitters found by BSDF rays are counted too, with weight 1: in the detailed samples
    // (when one found the light) and in the light totals over 256 samples (a floor pixel does
    // not see the light directly, so all of that is BSDF-hit emission).
    for v in vertices.iter().filter(|v| !v["emitter_hit"].is_null() && !v["emitter_hit"]["light"].is_null()) {
        assert_eq!(v["emitter_hit"]["weight"], 1.0, "{v}");
    }
    let hit_energy = |p: &serde_json::Value| -> f64 {
        p["light_totals"]["top_by_pmf"]
            .as_array()
            .unwrap()
            .iter()
            .map(|l| l["emitter_hit_contribution"].as_f64().unwrap())
            .sum()
    };
    assert!(hit_energy(&double) > 0.0, "BSDF rays found the light and it counted");
    let nee_only = probe_json(&x, dir.path(), "nee");
    assert_eq!(hit_energy(&nee_only), 0.0, "`nee` counts no BSDF-found emission");
}

#[test]
fn resize_and_minimise_stay_clean() {
    let x = Xvfb::start();
    let dir = tempfile::tempdir().unwrap();
    let o = x.neelab(
        dir.path(),
        &[
            "view",
            "--frames",
            "16",
            "--window",
            "480x320",
            "--set",
            "spp=2",
            "--resize-at",
            "3:400x300",
            "--resize-at",
            "6:0x0",
            "--resize-at",
            "10:520x360",
            "--screenshot",
            "r.png",
        ],
    );
    let shot = png(&dir.path().join("r.png"));
    assert_eq!((shot.width, shot.height), (520, 360), "the last resize took effect");
    let s = summary(&o);
    assert_eq!(s.image_rect[3], 360);
}

/// The race in a real window (docs/inspector.md, "Race"): three configurations from
/// `--race`, each at the `--until-spp` target, their curves drawn in the panel and the leader
/// named there and in the summary.
#[test]
fn race_is_drawn_with_its_leader() {
    let x = Xvfb::start();
    let dir = tempfile::tempdir().unwrap();
    let race = "bsdf,mis · power · area · power,mis · tree";
    let o = x.neelab(
        dir.path(),
        &[
            "view",
            "--race",
            race,
            "--size",
            "48x48",
            "--until-spp",
            "32",
            "--window",
            "1280x800",
            "--screenshot",
            "race.png",
        ],
    );
    let text = String::from_utf8_lossy(&o.stdout);
    let racers: Vec<&str> = text.lines().filter(|l| l.starts_with("racer: ")).collect();
    assert_eq!(racers.len(), 3, "{text}");
    for line in &racers {
        let spp: u32 = line.split(" spp ").nth(1).and_then(|s| s.split_whitespace().next()).unwrap().parse().unwrap();
        assert!(spp >= 32, "{line}");
        assert!(!line.ends_with("rel_mse none"), "{line}");
    }
    let race_line = text.lines().find(|l| l.starts_with("race: leader ")).unwrap_or_else(|| panic!("{text}"));
    assert!(race_line.contains("× lower relMSE than"), "{race_line}");
    assert!(!race_line.starts_with("race: leader bsdf:"), "bsdf does not lead on the box: {race_line}");
    // The panel holds the headline (green) and three curves and their legend: far more
    // saturated pixels than the panel without a race, which is greys and a blue accent.
    let shot = png(&dir.path().join("race.png"));
    let s = summary(&o);
    let panel = [0, 0, s.image_rect[0], 800];
    let colourful = |img: &Png| {
        img.region(panel)
            .iter()
            .filter(|p| p.iter().take(3).max().unwrap() - p.iter().take(3).min().unwrap() > 80)
            .count()
    };
    let o2 = x.neelab(
        dir.path(),
        &["view", "--size", "48x48", "--until-spp", "1", "--window", "1280x800", "--screenshot", "plain.png"],
    );
    let plain = png(&dir.path().join("plain.png"));
    let (with_race, without) = (colourful(&shot), colourful(&plain));
    assert!(
        with_race > 1500 && with_race > 5 * without.max(1),
        "saturated panel pixels: race {with_race}, plain {without}"
    );
    assert_eq!(summary(&o2).image_rect, s.image_rect);
}
