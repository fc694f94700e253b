//! The `dreamr` binary's SUMO provisioning as a user meets it: locate, install, wrong versions.

use std::path::Path;
use std::process::Command;

fn dreamr() -> Command {
    crate::support::dreamr(None)
}

/// A fake `sumo` that reports another version, in a directory put first on PATH.
fn fake_sumo(dir: &Path, version_line: &str) {
    use std::os::unix::fs::PermissionsExt as _;
    let p = dir.join("sumo");
    std::fs::write(&p, format!("#!/bin/sh\necho '{version_line}'\n")).expect("write fake sumo");
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).expect("chmod");
}

fn path_with(dir: &Path) -> std::ffi::OsString {
    let old = std::env::var_os("PATH").unwrap_or_default();
    let mut paths = vec![dir.to_path_buf()];
    paths.extend(std::env::split_paths(&old));
    std::env::join_paths(paths).expect("join PATH")
}

#[test]
fn locate_finds_the_pinned_sumo() {
    let Some(s) = crate::support::sumo() else {
        return;
    };
    assert!(s.version.starts_with("1.28."), "version {}", s.version);
    let out = dreamr()
        .args(["sumo", "locate"])
        .env("SUMO_HOME", &s.home)
        .output()
        .expect("run dreamr");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("version   1.28."), "{stdout}");
    assert!(stdout.contains("found via SUMO_HOME"), "{stdout}");
}

#[test]
fn install_is_idempotent_when_sumo_is_present() {
    let Some(s) = crate::support::sumo() else {
        return;
    };
    let out = dreamr()
        .args(["sumo", "install"])
        .env("SUMO_HOME", &s.home)
        .output()
        .expect("run dreamr");
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("nothing to install"), "{stderr}");
}

#[test]
fn wrong_sumo_version_on_path_is_a_clear_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    fake_sumo(dir.path(), "Eclipse SUMO sumo 1.19.0");
    let out = dreamr()
        .args(["sumo", "locate"])
        .env_remove("SUMO_HOME")
        .env_remove("DREAMR_ALLOW_ANY_SUMO")
        .env("PATH", path_with(dir.path()))
        .output()
        .expect("run dreamr");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "stderr: {stderr}");
    assert!(stderr.contains("found SUMO 1.19.0"), "{stderr}");
    assert!(stderr.contains("needs 1.28.x"), "{stderr}");
    assert!(stderr.contains("--allow-any-sumo-version"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");

    let ok = dreamr()
        .args(["sumo", "locate", "--allow-any-sumo-version"])
        .env_remove("SUMO_HOME")
        .env("PATH", path_with(dir.path()))
        .output()
        .expect("run dreamr");
    assert!(
        ok.status.success(),
        "override refused: {}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert!(String::from_utf8_lossy(&ok.stdout).contains("version   1.19.0"));
}

#[test]
fn sumo_home_without_sumo_names_the_variable() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dreamr()
        .args(["sumo", "locate"])
        .env("SUMO_HOME", dir.path())
        .output()
        .expect("run dreamr");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "stderr: {stderr}");
    assert!(stderr.contains("SUMO_HOME="), "{stderr}");
    assert!(stderr.contains("has no bin/sumo"), "{stderr}");
}

#[test]
fn garbage_version_output_is_an_error_not_a_panic() {
    let dir = tempfile::tempdir().expect("tempdir");
    fake_sumo(dir.path(), "segmentation fault");
    let out = dreamr()
        .args(["sumo", "locate"])
        .env_remove("SUMO_HOME")
        .env("PATH", path_with(dir.path()))
        .output()
        .expect("run dreamr");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "stderr: {stderr}");
    assert!(stderr.contains("could not read the version"), "{stderr}");
}

fn python3() -> Option<std::path::PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join("python3"))
        .find(|p| p.is_file())
}

/// `dreamr sumo install` on a machine where neither SUMO nor a registry can be reached.
fn install_in_empty_cache(extra_env: &[(&str, &str)]) -> std::process::Output {
    let cache = tempfile::tempdir().expect("tempdir");
    let mut cmd = dreamr();
    cmd.args(["sumo", "install"])
        .env_remove("SUMO_HOME")
        .env("PATH", "/usr/bin:/bin")
        .env("DREAMR_CACHE_DIR", cache.path())
        .env("PIP_INDEX_URL", "http://127.0.0.1:9/simple")
        .env("PIP_RETRIES", "0")
        .env("PIP_TIMEOUT", "2")
        .env("PIP_NO_CACHE_DIR", "1");
    for (k, v) in extra_env {
        cmd.env(k, v);
    }
    cmd.output().expect("run dreamr")
}

#[test]
fn unreachable_registry_is_a_one_line_error() {
    let Some(py) = python3() else {
        crate::support::skipped("no python3 on PATH");
        return;
    };
    let out = install_in_empty_cache(&[("DREAMR_PYTHON", py.to_str().expect("utf-8 path"))]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "stderr: {stderr}");
    assert!(
        stderr
            .lines()
            .any(|l| l
                .starts_with("error: installing SUMO: pip could not install eclipse-sumo==1.28.0")),
        "{stderr}"
    );
    let last = stderr.lines().last().unwrap_or("");
    assert!(
        last.starts_with("fix: ") && last.contains("registry is reachable"),
        "{last}"
    );
}

#[test]
fn missing_python_is_a_one_line_error() {
    let out = install_in_empty_cache(&[("DREAMR_PYTHON", "/nonexistent/python3")]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "stderr: {stderr}");
    assert!(
        stderr.contains("error: ") && stderr.contains("no python 3 found"),
        "{stderr}"
    );
    let last = stderr.lines().last().unwrap_or("");
    assert!(
        last.starts_with("fix: ") && last.contains("python3-venv"),
        "{last}"
    );
}

#[test]
fn out_of_range_alpha_or_beta_is_refused_before_any_work() {
    for (flag, args) in [
        ("--alpha", &["run", "--alpha", "2"][..]),
        (
            "--alpha",
            &["policies", "build", "--alpha=-0.1", "--beta", "0.75"],
        ),
        ("--alpha", &["simulate", "--alpha", "nan"]),
        ("--beta", &["run", "--beta", "1.5"]),
        (
            "--beta",
            &["policies", "build", "--alpha", "0.5", "--beta", "0.75,-1"],
        ),
        ("--beta", &["simulate", "--beta", "x"]),
    ] {
        let out = dreamr().args(args).output().expect("run dreamr");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains("invalid value") && stderr.contains(flag),
            "{args:?}: {stderr}"
        );
    }
}

#[test]
fn bad_parameters_are_refused_before_sumo_starts() {
    let dir = tempfile::tempdir().expect("temp dir");
    let params = dir.path().join("params.toml");
    std::fs::write(&params, "betas = [1.5]\n").expect("write params");
    // An empty cache and no SUMO on the path: reaching SUMO would install it or fail on it.
    let out = dreamr()
        .args(["run", "--params"])
        .arg(&params)
        .env("DREAMR_CACHE_DIR", dir.path().join("cache"))
        .env("SUMO_HOME", dir.path().join("no-sumo"))
        .output()
        .expect("run dreamr");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("betas"), "{stderr}");
    assert!(
        !dir.path().join("cache").exists(),
        "no cache work: {stderr}"
    );
}

/// Runs `dreamr args` on an empty cache with no SUMO to be had: any work beyond the
/// validation step would create the cache or fail on SUMO.
fn before_any_work(args: &[&str], env: &[(&str, Option<&str>)]) -> (Option<i32>, String) {
    let dir = tempfile::tempdir().expect("temp dir");
    let cache = dir.path().join("cache");
    let mut cmd = dreamr();
    cmd.args(args)
        .current_dir(dir.path())
        .env("DREAMR_CACHE_DIR", &cache)
        .env("SUMO_HOME", dir.path().join("no-sumo"));
    for (k, v) in env {
        match v {
            Some(v) => cmd.env(k, v),
            None => cmd.env_remove(k),
        };
    }
    let out = cmd.output().expect("run dreamr");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    assert!(
        !cache.exists(),
        "{args:?} did work before failing: {stderr}"
    );
    (out.status.code(), stderr)
}

#[test]
fn non_finite_or_absurd_numbers_are_refused_on_the_command_line() {
    for args in [
        &["run", "--goal", "nan,nan"][..],
        &["run", "--start", "nan,0"],
        &["run", "--goal", "1e309,0"],
        &["run", "--start", "0,1e300"],
        &["run", "--minutes", "inf"],
        &["run", "--minutes", "0"],
        &["run", "--epoch", "nan"],
        &["run", "--warmup=-1"],
        &["run", "--waypoint-spacing", "inf"],
        &["run", "--pickup-stop", "nan"],
        &["export-episode", "--goal", "inf,0"],
        &["simulate", "--replan-period", "nan"],
    ] {
        let (code, stderr) = before_any_work(args, &[]);
        assert_eq!(code, Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains("invalid value"), "{args:?}: {stderr}");
        assert!(
            stderr.contains("finite") || stderr.contains("not a number"),
            "{args:?}: {stderr}"
        );
    }
}

/// One `error:` line naming the problem, then the `fix:` as the last line.
fn assert_error_then_fix(stderr: &str, needle: &str, fix: &str) {
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 2, "{stderr}");
    assert!(
        lines[0].starts_with("error: ") && lines[0].contains(needle),
        "{stderr}"
    );
    assert!(
        lines[1].starts_with("fix: ") && lines[1].contains(fix),
        "{stderr}"
    );
}

#[test]
fn out_paths_display_and_parameters_are_checked_before_any_work() {
    let dir = tempfile::tempdir().expect("temp dir");
    let file = dir.path().join("a-file");
    std::fs::write(&file, "x").expect("write");
    let file = file.to_str().expect("utf-8");
    let (code, stderr) = before_any_work(&["run", "--out", file], &[]);
    assert_eq!(code, Some(1), "{stderr}");
    assert_error_then_fix(
        &stderr,
        "is a file, not a directory",
        "give --out a directory",
    );
    let under = format!("{file}/out");
    let (code, stderr) = before_any_work(&["run", "--out", &under], &[]);
    assert_eq!(code, Some(1), "{stderr}");
    assert_error_then_fix(&stderr, "is a file", "give --out a directory");
    let d = dir.path().to_str().expect("utf-8");
    let (code, stderr) = before_any_work(&["export-episode", "--out", d], &[]);
    assert_eq!(code, Some(1), "{stderr}");
    assert_error_then_fix(&stderr, "is a directory, not a file", "a file name");
    let (code, stderr) = before_any_work(
        &["run", "--gui"],
        &[("DISPLAY", None), ("WAYLAND_DISPLAY", None)],
    );
    assert_eq!(code, Some(1), "{stderr}");
    assert_error_then_fix(
        &stderr,
        "--gui needs a display: set DISPLAY or run under xvfb-run",
        "xvfb-run -a",
    );
    // A parameter file with an unknown key or a wrong type: the cause once, the fix last.
    for (text, needle) in [
        ("betass = [0.5]\n", "unknown field `betass`"),
        ("timestep = \"x\"\n", "invalid type"),
        ("timestep = nan\n", "found NaN"),
    ] {
        let params = dir.path().join("params.toml");
        std::fs::write(&params, text).expect("write params");
        let p = params.to_str().expect("utf-8");
        for args in [
            &["run", "--params", p][..],
            &[
                "policies", "build", "--alpha", "0.5", "--beta", "0.75", "--params", p,
            ],
        ] {
            let (code, stderr) = before_any_work(args, &[]);
            assert_eq!(code, Some(1), "{stderr}");
            assert_error_then_fix(&stderr, needle, "parameter file");
            assert_eq!(stderr.matches(needle).count(), 1, "said twice: {stderr}");
        }
    }
}

#[test]
fn a_bad_episode_file_is_refused_before_the_solve_naming_file_epoch_and_car() {
    let dir = tempfile::tempdir().expect("temp dir");
    let file = dir.path().join("back.json");
    std::fs::write(
        &file,
        "{\"num_epochs\":1,\"start_pos\":[0,0],\"goal_pos\":[0.5,0.5],\"epochs\":{\"0\":{\"time\":0,\
         \"car-info\":{\"c-1\":{\"pos\":[0,0],\"route\":{\"9\":[[0.1,0],30.0],\"10\":[[0.2,0],20.0]}}}}}}",
    )
    .expect("write episode");
    let f = file.to_str().expect("utf-8");
    let (code, stderr) = before_any_work(&["simulate", "--episode", f], &[]);
    assert_eq!(code, Some(1), "{stderr}");
    assert_error_then_fix(
        &stderr,
        "back.json: epoch 0, car c-1: ETAs decrease",
        "episode",
    );
    std::fs::write(
        &file,
        "{\"num_epochs\":1,\"start_pos\":[1e300,0],\"goal_pos\":[0.5,0.5],\"epochs\":{}}",
    )
    .expect("write episode");
    let (code, stderr) = before_any_work(&["simulate", "--episode", f], &[]);
    assert_eq!(code, Some(1), "{stderr}");
    assert_error_then_fix(&stderr, "start_pos [1e300, 0] is not a position", "episode");
}
