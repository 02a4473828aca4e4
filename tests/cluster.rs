//! The cluster recipes of deploy/ (issue 27, docs/cluster.md) run as a cluster runs them:
//! a real single-node Slurm (munged, slurmctld, slurmd from Debian) takes the array of four
//! shards of the default scene and the dependent merge job, and the merge equals the one-process
//! render; the Kubernetes manifests pass their schema (kubernetes-validate) and their shard
//! command runs with JOB_COMPLETION_INDEX set as an Indexed Job sets it, its merge command
//! after. Each part needs its tools (`common::external_tool`): CI installs them all.
mod common;

use common::*;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn neelab_bin() -> &'static str {
    env!("CARGO_BIN_EXE_neelab")
}

fn run(cmd: &mut Command) -> String {
    let o = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "{cmd:?} failed:\n{text}");
    text
}

const SIZE: &str = "32";

/// `neelab render` of all `spp` samples of the default scene in one process.
fn one_process_render(dir: &Path, spp: u32) -> PathBuf {
    let out = dir.join("single.exr");
    run(Command::new(neelab_bin())
        .args(["render", "--spp", &spp.to_string(), "--width", SIZE, "--height", SIZE])
        .args(["--aov", "spp,variance", "-q", "-o", out.to_str().unwrap()]));
    out
}

fn header(path: &Path, key: &str) -> String {
    let (_, h) = neelab::output::read_exr_with_header(path).unwrap();
    h.into_iter().find(|(k, _)| k == key).map(|(_, v)| v).unwrap_or_else(|| panic!("{key} in {}", path.display()))
}

#[test]
fn slurm_array_and_merge_job_equal_the_one_process_render() {
    let is_root = Command::new("id").arg("-u").output().is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
    if !external_tool(
        "slurm-wlm and munge (slurmctld, slurmd, munged, sbatch)",
        Command::new("sh")
            .args(["-c", "command -v slurmctld && command -v slurmd && command -v munged && command -v sbatch"]),
    ) {
        return;
    }
    if !is_root {
        assert!(
            std::env::var("NEELAB_REQUIRE_EXTERNAL_TOOLS").as_deref() != Ok("1"),
            "the Slurm test needs root (slurmd starts the jobs)"
        );
        eprintln!("skipped: the Slurm test needs root (slurmd starts the jobs)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let work = dir.path().join("slurm");
    let spp = 16;
    let text = run(Command::new(root().join("deploy/slurm/ci-test.sh")).env("NEELAB", neelab_bin()).arg(&work).args([
        "4",
        "default",
        &spp.to_string(),
        "--width",
        SIZE,
        "--height",
        SIZE,
    ]));
    println!("{text}");
    assert!(text.contains("merge") && text.contains("COMPLETED"), "{text}");
    // Each task rendered its own shard, read from SLURM_ARRAY_TASK_ID.
    for k in 0..4u32 {
        let (a, b) = neelab::cli::shard_range(k, 4, spp, 1);
        assert_eq!(
            header(&work.join(format!("out/shard-{k}.exr")), neelab::output::merge::SAMPLES),
            format!("{a}..{b}")
        );
    }
    let merged = work.join("merged.exr");
    assert_eq!(header(&merged, neelab::output::merge::SAMPLES), format!("0..{spp}"));
    let single = one_process_render(dir.path(), spp);
    assert_exr_matches(&single, &merged, &["R", "G", "B", "spp.R", "variance.R", "variance.G", "variance.B"], spp);
}

/// A manifest's fields the test needs, read by PyYAML (kubernetes-validate's own dependency).
fn manifest_fields(path: &Path) -> serde_json::Value {
    let script = r#"
import json, sys, yaml
job = yaml.safe_load(open(sys.argv[1]))
spec = job["spec"]
container = spec["template"]["spec"]["containers"][0]
env = {e["name"]: e.get("value") for e in container.get("env", [])}
print(json.dumps({"completionMode": spec.get("completionMode"), "completions": spec.get("completions"),
                  "command": container["command"], "env": env}))
"#;
    let text = run(Command::new("python3").args(["-c", script]).arg(path));
    serde_json::from_str(text.trim()).unwrap()
}

#[test]
fn kubernetes_manifests_validate_and_their_shards_merge_into_the_one_process_render() {
    if !external_tool(
        "kubernetes-validate (pip install kubernetes-validate)",
        Command::new("kubernetes-validate").arg("--version"),
    ) {
        return;
    }
    let manifests = [root().join("deploy/kubernetes/render-job.yaml"), root().join("deploy/kubernetes/merge-job.yaml")];
    for m in &manifests {
        run(Command::new("kubernetes-validate").args(["--strict", "--quiet"]).arg(m));
    }
    let render = manifest_fields(&manifests[0]);
    assert_eq!(render["completionMode"], "Indexed", "the render Job must be Indexed (JOB_COMPLETION_INDEX)");
    let n = render["completions"].as_u64().expect("completions");
    let n_shards: u64 = render["env"]["N_SHARDS"].as_str().expect("N_SHARDS").parse().unwrap();
    assert_eq!(n, n_shards, "completions and N_SHARDS disagree: shards would be missed or rendered twice");
    assert_eq!(render["command"][0], "/usr/local/bin/neelab-shard");
    let out_dir = render["env"]["OUT_DIR"].as_str().unwrap().to_string();

    // The pods, one after another, as the Job runs them: the image's neelab-shard with the
    // manifest's environment, its scene, samples and folder made local and small.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let spp = 12u32;
    for k in 0..n {
        run(Command::new(root().join("deploy/container/neelab-shard"))
            .env("JOB_COMPLETION_INDEX", k.to_string())
            .env("N_SHARDS", n_shards.to_string())
            .env("SCENE", "default")
            .env("SPP", spp.to_string())
            .env("OUT_DIR", &out)
            .env(
                "EXTRA_FLAGS",
                format!("{} --width {SIZE} --height {SIZE}", render["env"]["EXTRA_FLAGS"].as_str().unwrap()),
            )
            .env("NEELAB", neelab_bin()));
        let (a, b) = neelab::cli::shard_range(k as u32, n as u32, spp, 1);
        assert_eq!(header(&out.join(format!("shard-{k}.exr")), neelab::output::merge::SAMPLES), format!("{a}..{b}"));
    }
    // Without the index the shard command refuses to guess.
    let o =
        Command::new(root().join("deploy/container/neelab-shard")).env_remove("JOB_COMPLETION_INDEX").output().unwrap();
    assert!(!o.status.success());

    // The merge Job's command line, its folder made local and `neelab` on the PATH.
    let merge = manifest_fields(&manifests[1]);
    let command: Vec<String> = merge["command"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap().replace(&out_dir, out.to_str().unwrap()))
        .collect();
    let bin = dir.path().join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    std::os::unix::fs::symlink(neelab_bin(), bin.join("neelab")).unwrap();
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default());
    run(Command::new(&command[0]).args(&command[1..]).env("PATH", path));
    let merged = out.join("merged.exr");
    assert_eq!(header(&merged, neelab::output::merge::SAMPLES), format!("0..{spp}"));
    // The manifest's EXTRA_FLAGS (--error-estimate) change the sequence: the one-process
    // render takes them too.
    let single = dir.path().join("single.exr");
    run(Command::new(neelab_bin())
        .args(["render", "--spp", &spp.to_string(), "--width", SIZE, "--height", SIZE, "--aov", "spp,variance", "-q"])
        .args(render["env"]["EXTRA_FLAGS"].as_str().unwrap().split_whitespace())
        .arg("-o")
        .arg(&single));
    assert_exr_matches(&single, &merged, &["R", "G", "B", "spp.R", "variance.G"], spp);
}
