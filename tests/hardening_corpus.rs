//! Issue 15's corpus: hostile and unlucky inputs, made at test time from the fixtures,
//! each run through every command that reads it, as a child process under a memory limit
//! (RLIMIT_AS 1 GiB) and a time limit. For every run: no panic and no abort (no signal,
//! no "panicked", no "memory allocation"), the outcome expected (a failure whose message
//! names the file and the line or the key, or a success), peak RSS under 256 MB and,
//! for inputs under 1 MB, under 5 s. The figures are printed (`--nocapture`).

mod cli_support;

use cli_support::fixture;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Address-space limit of every run, bytes.
const AS_LIMIT: u64 = 1 << 30;
/// Peak RSS allowed, bytes.
const RSS_LIMIT: u64 = 256 * 1000 * 1000;
/// Wall time allowed for an input under 1 MB.
const TIME_LIMIT: Duration = Duration::from_secs(5);
/// Hard stop of a run (a hang fails the test rather than the suite).
const KILL_AFTER: Duration = Duration::from_secs(30);

/// What a run did.
struct Run {
    code: Option<i32>,
    signal: Option<i32>,
    stderr: String,
    stdout: String,
    rss_bytes: u64,
    wall: Duration,
}

/// Runs the binary with `args` under the limits; waits with `wait4` for its own rusage.
fn run(args: &[String], dir: &Path) -> Run {
    use std::os::unix::process::CommandExt;
    let out_path = dir.join(".stdout");
    let err_path = dir.join(".stderr");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_moodcast"));
    cmd.args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(fs::File::create(&out_path).unwrap())
        .stderr(fs::File::create(&err_path).unwrap());
    // SAFETY: setrlimit is async-signal-safe; nothing else runs between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            let lim = libc::rlimit {
                rlim_cur: AS_LIMIT,
                rlim_max: AS_LIMIT,
            };
            if libc::setrlimit(libc::RLIMIT_AS, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let started = Instant::now();
    let child = cmd.spawn().unwrap();
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    loop {
        // SAFETY: plain wait4 on our own child, with valid out-pointers.
        let r = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut usage) };
        if r == pid {
            break;
        }
        assert!(r == 0, "wait4: {}", std::io::Error::last_os_error());
        if started.elapsed() > KILL_AFTER {
            unsafe { libc::kill(pid, libc::SIGKILL) };
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let wall = started.elapsed();
    std::mem::forget(child);
    let (code, signal) = if libc::WIFEXITED(status) {
        (Some(libc::WEXITSTATUS(status)), None)
    } else {
        (None, Some(libc::WTERMSIG(status)))
    };
    Run {
        code,
        signal,
        stderr: fs::read_to_string(&err_path).unwrap_or_default(),
        stdout: fs::read_to_string(&out_path).unwrap_or_default(),
        rss_bytes: usage.ru_maxrss as u64 * 1024,
        wall,
    }
}

/// What a run must do.
enum Expect {
    /// Exit non-zero with a message holding every one of these.
    Fails(Vec<String>),
    /// Exit 0, stderr holding every one of these (warnings).
    Succeeds(Vec<String>),
}

struct Case {
    name: String,
    args: Vec<String>,
    input_bytes: u64,
    expect: Expect,
}

impl Case {
    fn new(name: impl Into<String>, args: Vec<String>, input_bytes: u64, expect: Expect) -> Case {
        Case {
            name: name.into(),
            args,
            input_bytes,
            expect,
        }
    }
}

/// Runs every case; checks and prints each; panics listing all that failed.
fn check_all(cases: Vec<Case>, dir: &Path) {
    let mut failures = Vec::new();
    println!(
        "{:<58} {:>5} {:>8} {:>8}",
        "case (command)", "exit", "RSS MB", "ms"
    );
    for case in cases {
        let r = run(&case.args, dir);
        println!(
            "{:<58} {:>5} {:>8.1} {:>8}",
            format!("{} ({})", case.name, case.args[0]),
            r.code
                .map_or(format!("sig{}", r.signal.unwrap_or(0)), |c| c.to_string()),
            r.rss_bytes as f64 / 1e6,
            r.wall.as_millis()
        );
        let mut problems = Vec::new();
        if let Some(s) = r.signal {
            problems.push(format!("killed by signal {s}"));
        }
        for bad in ["panicked", "memory allocation", "RUST_BACKTRACE"] {
            if r.stderr.contains(bad) {
                problems.push(format!("stderr has {bad:?}"));
            }
        }
        if r.rss_bytes >= RSS_LIMIT {
            problems.push(format!("peak RSS {} MB", r.rss_bytes / 1_000_000));
        }
        if case.input_bytes < 1_000_000 && r.wall >= TIME_LIMIT {
            problems.push(format!("took {:?}", r.wall));
        }
        let (want_ok, needles) = match &case.expect {
            Expect::Fails(n) => (false, n),
            Expect::Succeeds(n) => (true, n),
        };
        if r.signal.is_none() && (r.code == Some(0)) != want_ok {
            problems.push(format!(
                "exit {:?}, expected {}",
                r.code,
                if want_ok { "success" } else { "failure" }
            ));
        }
        for n in needles {
            if !r.stderr.contains(n.as_str()) {
                problems.push(format!("stderr lacks {n:?}"));
            }
        }
        if !problems.is_empty() {
            failures.push(format!(
                "{} {:?}: {}\n--- stderr:\n{}\n--- stdout:\n{}",
                case.name,
                case.args,
                problems.join("; "),
                tail(&r.stderr),
                tail(&r.stdout)
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

fn tail(s: &str) -> String {
    let lines: Vec<&str> = s.lines().collect();
    lines[lines.len().saturating_sub(8)..].join("\n")
}

fn strings(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| s.to_string()).collect()
}

/// Every command that reads a motion file, on `input` (outputs go into `dir`).
fn every_command(input: &Path, dir: &Path) -> Vec<Vec<String>> {
    let i = input.display().to_string();
    let o = |name: &str| dir.join(name).display().to_string();
    vec![
        strings(&["inspect", &i]),
        strings(&["convert", &i, &o("out.mcr"), "--force"]),
        strings(&[
            "stylize",
            &i,
            "--emotion",
            "angry",
            "--out",
            &o("styl.mcr"),
            "--force",
        ]),
        strings(&[
            "extend",
            &i,
            "--duration",
            "10s",
            "--out",
            &o("ext.mcr"),
            "--force",
        ]),
        strings(&["features", &i]),
        strings(&[
            "render",
            &i,
            "--out",
            &o("r.png"),
            "--frames",
            "2",
            "--force",
        ]),
        strings(&[
            "stream",
            "--source",
            &i,
            "--speed",
            "0",
            "--no-status",
            "--emotion",
            "angry",
            "--osc",
            &format!("127.0.0.1:{}", cli_support::free_port()),
        ]),
    ]
}

/// Cases of every command on `input`, each expected to fail with `needles`.
fn all_fail(name: &str, input: &Path, dir: &Path, needles: &[&str]) -> Vec<Case> {
    let bytes = fs::metadata(input).map(|m| m.len()).unwrap_or(0);
    every_command(input, dir)
        .into_iter()
        .map(|args| {
            Case::new(
                name.to_string(),
                args,
                bytes,
                Expect::Fails(strings(needles)),
            )
        })
        .collect()
}

fn kinect_text() -> String {
    fs::read_to_string(fixture("kinect-v2/Ges01_wavehand.csv")).unwrap()
}

fn bvh_text() -> String {
    fs::read_to_string(fixture("bandai-namco/dataset-1_walk-left_normal_001.bvh")).unwrap()
}

/// The Kinect fixture with line `k`'s timestamp replaced by `f(old)`.
fn kinect_with_tick(k: usize, f: impl Fn(i64) -> String) -> String {
    let mut out = String::new();
    for (i, line) in kinect_text().lines().enumerate() {
        if i == k {
            let (tick, rest) = line.split_once(',').unwrap();
            out += &format!("{},{rest}\n", f(tick.parse().unwrap()));
        } else {
            out += line;
            out.push('\n');
        }
    }
    out
}

/// The Kinect fixture with every line from `k` on shifted by `ticks`.
fn kinect_shifted_from(k: usize, ticks: i64) -> String {
    let mut out = String::new();
    for (i, line) in kinect_text().lines().enumerate() {
        let (tick, rest) = line.split_once(',').unwrap();
        let t: i64 = tick.parse().unwrap();
        let t = if i >= k { t + ticks } else { t };
        out += &format!("{t},{rest}\n");
    }
    out
}

/// The fixture converted to `.mcr` by the binary, as text.
fn recording_text(dir: &Path) -> String {
    let p = dir.join("base.mcr");
    let _ = fs::remove_file(&p);
    let out = Command::new(env!("CARGO_BIN_EXE_moodcast"))
        .args(["convert", &fixture("kinect-v2/Ges01_wavehand.csv")])
        .arg(&p)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    fs::read_to_string(&p).unwrap()
}

fn write(dir: &Path, name: &str, text: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    fs::write(&p, text).unwrap();
    p
}

#[test]
fn rates_gaps_and_timestamps_that_would_overflow() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let bvh = bvh_text();
    let mut cases = Vec::new();
    // Item 2: a BVH Frame Time of 1e-300, 1e-6 and 1e-5 s; an .mcr rate of 1e300 Hz.
    for (name, ft) in [
        ("ft-1e-300.bvh", "1e-300"),
        ("ft-1e-6.bvh", "0.000001"),
        ("ft-1e-5.bvh", "0.00001"),
    ] {
        let i = bvh.find("Frame Time:").unwrap();
        let end = i + bvh[i..].find('\n').unwrap();
        let line = bvh[..i].lines().count() + 1;
        let text = format!("{}Frame Time: {ft}{}", &bvh[..i], &bvh[end..]);
        let p = write(dir, name, text);
        let at = format!("{}:{line}: Frame Time:", p.display());
        cases.extend(all_fail(name, &p, dir, &[&at, "expected at most 10000"]));
    }
    let rec = recording_text(dir);
    let header_end = rec.find('\n').unwrap();
    let header = rec[..header_end].replace("\"rate_hz\":30.0", "\"rate_hz\":1e300");
    assert_ne!(header, rec[..header_end]);
    let p = write(dir, "rate.mcr", format!("{header}{}", &rec[header_end..]));
    let at = format!("{}:1: rate_hz is 1e300", p.display());
    cases.extend(all_fail("rate-1e300.mcr", &p, dir, &[&at]));

    // Item 3: one timestamp 10^16 ticks ahead (skipped: the next line comes back), and
    // every line after 40 shifted by 10^16 ticks (31 years) or one hour.
    let p = write(
        dir,
        "jump.csv",
        kinect_with_tick(40, |t| (t + 10_000_000_000_000_000).to_string()),
    );
    let warn = format!("{}:41: timestamp", p.display());
    for args in every_command(&p, dir) {
        // `extend` refuses the wave (not a cyclic action) as it does the fixture itself.
        let expect = if args[0] == "extend" {
            Expect::Fails(vec![warn.clone(), "no clear period".into()])
        } else {
            Expect::Succeeds(vec![warn.clone(), "a bad timestamp, line skipped".into()])
        };
        cases.push(Case::new("one-tick-1e16.csv", args, 115_000, expect));
    }
    for (name, ticks) in [
        ("gap-31y.csv", 10_000_000_000_000_000i64),
        ("gap-1h.csv", 36_000_000_000),
    ] {
        let p = write(dir, name, kinect_shifted_from(40, ticks));
        let label = p.display().to_string();
        for args in every_command(&p, dir) {
            // Reading and replaying such a file is fine; anything that resamples it onto a
            // uniform grid must refuse, naming the file and the gap.
            let expect = match args[0].as_str() {
                "stylize" | "extend" => Expect::Fails(vec![label.clone(), "s apart".into()]),
                _ => Expect::Succeeds(vec![]),
            };
            cases.push(Case::new(name, args, 115_000, expect));
        }
    }
    // The .mcr with a 31-year gap.
    let mut gap = String::new();
    for (k, line) in rec.lines().enumerate() {
        if k > 40 {
            let i = line.find("\"time_us\":").unwrap() + 10;
            let j = i + line[i..].find(',').unwrap();
            let t: i64 = line[i..j].parse().unwrap();
            gap += &format!(
                "{}{}{}\n",
                &line[..i],
                t + 1_000_000_000_000_000,
                &line[j..]
            );
        } else {
            gap += line;
            gap.push('\n');
        }
    }
    let p = write(dir, "gap-31y.mcr", gap);
    let label = p.display().to_string();
    for args in every_command(&p, dir) {
        let expect = match args[0].as_str() {
            "stylize" | "extend" => Expect::Fails(vec![label.clone(), "s apart".into()]),
            _ => Expect::Succeeds(vec![]),
        };
        cases.push(Case::new("gap-31y.mcr", args, 400_000, expect));
    }
    check_all(cases, dir);
}

#[test]
fn absurd_timestamps_lose_one_line_not_the_rest() {
    // Item 7: one timestamp of i64::MAX keeps 153 of the 154 frames.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let p = write(
        dir,
        "max.csv",
        kinect_with_tick(40, |_| i64::MAX.to_string()),
    );
    let out = dir.join("max.mcr");
    let r = run(
        &strings(&[
            "convert",
            &p.display().to_string(),
            &out.display().to_string(),
        ]),
        dir,
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(
        r.stderr
            .contains(&format!("{}:41: timestamp {}", p.display(), i64::MAX)),
        "{}",
        r.stderr
    );
    let frames = fs::read_to_string(&out).unwrap().lines().count() - 1;
    println!("i64::MAX timestamp: {frames} of 154 frames kept");
    assert_eq!(frames, 153);
}

#[test]
fn huge_hierarchies_and_crowds_are_refused_quickly() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let mut cases = Vec::new();
    // Item 10: 5,000 End Sites under one joint; a 100,000-deep hierarchy.
    let mut s = String::from(
        "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n",
    );
    for _ in 0..5000 {
        s += "End Site\n{\nOFFSET 0 1 0\n}\n";
    }
    s += "}\nMOTION\nFrames: 2\nFrame Time: 0.0333\n0 0 0 0 0 0\n0 0 0 0 0 0\n";
    let p = write(dir, "ends.bvh", s);
    let at = format!("{}:{}: more than 1024 joints", p.display(), 6 + 4 * 1023);
    cases.extend(all_fail("5000-end-sites.bvh", &p, dir, &[&at]));
    let depth = 100_000;
    let mut s = String::from(
        "HIERARCHY\nROOT J0\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n",
    );
    for i in 1..depth {
        s += &format!("JOINT J{i}\n{{\nOFFSET 0 1 0\n");
    }
    s += "End Site\n{\nOFFSET 0 1 0\n}\n";
    s += &"}\n".repeat(depth);
    s += "MOTION\nFrames: 1\nFrame Time: 0.0333\n0 0 0\n";
    let p = write(dir, "deep.bvh", s);
    let at = format!("{}:{}: more than 1024 joints", p.display(), 6 + 3 * 1023);
    cases.extend(all_fail("100000-deep.bvh", &p, dir, &[&at]));

    // 10^6 bodies in one frame: an .mcr of a one-joint skeleton, and a wide CSV.
    let mut s = String::from(
        "{\"format\":\"moodcast-recording\",\"version\":1,\"skeleton\":{\"kind\":\"kinect-v2\",\"name\":\"one\",\"joints\":[{\"name\":\"SpineBase\",\"parent\":null,\"kinect\":\"SpineBase\"}]},\"rate_hz\":30.0,\"units\":\"m\",\"source\":\"x\",\"start_unix_us\":null}\n{\"time_us\":0,\"seq\":0,\"style\":{\"emotion\":null,\"intensity\":1.0},\"bodies\":[",
    );
    for id in 0..1_000_000 {
        if id > 0 {
            s.push(',');
        }
        s += &format!("{{\"id\":{id},\"positions\":[[0,1,2]],\"confidences\":[1],\"states\":[2]}}");
    }
    s += "]}\n";
    let p = write(dir, "crowd.mcr", s);
    let at = format!(
        "{}:2: not a recording frame: more than 64 bodies in one frame",
        p.display()
    );
    cases.extend(all_fail("10^6-bodies.mcr", &p, dir, &[&at]));
    let mut s = String::from("time_s,body,SpineBase.x,SpineBase.y,SpineBase.z\n");
    for id in 0..1_000_000 {
        s += &format!("0,{id},0,1,2\n");
    }
    let p = write(dir, "crowd.csv", s);
    let at = format!("{}:66: more than 64 bodies", p.display());
    cases.extend(all_fail("10^6-bodies.csv", &p, dir, &[&at]));
    check_all(cases, dir);
}

#[test]
fn fifos_devices_and_huge_files_are_refused_without_reading_them() {
    // Items 11 and 13: a FIFO, /dev/zero behind a link and a sparse 2 GiB file, as motion
    // files, as --config, --joint-map, --emotion FILE and learn --pairs.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let fifo = dir.join("f.bvh");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let zero = dir.join("z.bvh");
    std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
    let big = dir.join("big.csv");
    fs::File::create(&big).unwrap().set_len(2 << 30).unwrap();
    let mut cases = Vec::new();
    cases.extend(all_fail(
        "fifo.bvh",
        &fifo,
        dir,
        &[&format!(
            "{}: a FIFO (named pipe); expected a regular file",
            fifo.display()
        )],
    ));
    cases.extend(all_fail(
        "dev-zero.bvh",
        &zero,
        dir,
        &[&format!(
            "{}: a character device; expected a regular file",
            zero.display()
        )],
    ));
    for c in all_fail(
        "sparse-2GiB.csv",
        &big,
        dir,
        &[&format!(
            "{}: the file is 2 GiB, over the 256 MiB limit for motion files (raise it with --max-input-mb)",
            big.display()
        )],
    ) {
        cases.push(Case {
            input_bytes: 0,
            ..c
        });
    }
    let wave = fixture("kinect-v2/Ges01_wavehand.csv");
    let links: Vec<(&str, PathBuf)> = vec![("fifo", fifo.clone()), ("dev-zero", zero.clone())];
    for (what, target) in links {
        let small = |ext: &str| {
            let p = dir.join(format!("{what}-small.{ext}"));
            if !p.exists() {
                std::os::unix::fs::symlink(&target, &p).unwrap();
            }
            p.display().to_string()
        };
        let kind = if what == "fifo" {
            "a FIFO"
        } else {
            "a character device"
        };
        let conf = small("toml");
        cases.push(Case::new(
            format!("{what} as --config"),
            strings(&["inspect", &wave, "--config", &conf]),
            0,
            Expect::Fails(vec![conf.clone(), format!("{kind}")]),
        ));
        let map = small("toml");
        cases.push(Case::new(
            format!("{what} as --joint-map"),
            strings(&[
                "inspect",
                &fixture("bandai-namco/dataset-1_bow_normal_001.bvh"),
                "--joint-map",
                &map,
            ]),
            0,
            Expect::Fails(vec![map.clone(), format!("{kind}")]),
        ));
        let model = small("json");
        cases.push(Case::new(
            format!("{what} as --emotion FILE"),
            strings(&[
                "stylize",
                &wave,
                "--emotion",
                &model,
                "--out",
                &dir.join("s.mcr").display().to_string(),
            ]),
            0,
            Expect::Fails(vec![model.clone(), format!("{kind}")]),
        ));
        let pairs = small("toml");
        cases.push(Case::new(
            format!("{what} as learn --pairs"),
            strings(&[
                "learn",
                "--pairs",
                &pairs,
                "--out",
                &dir.join("m.json").display().to_string(),
            ]),
            0,
            Expect::Fails(vec![pairs.clone(), format!("{kind}")]),
        ));
    }
    // A config over the 16 MiB limit (sparse).
    let big_conf = dir.join("big.toml");
    fs::File::create(&big_conf)
        .unwrap()
        .set_len(100 << 20)
        .unwrap();
    cases.push(Case::new(
        "100 MiB --config",
        strings(&[
            "inspect",
            &wave,
            "--config",
            &big_conf.display().to_string(),
        ]),
        0,
        Expect::Fails(vec![
            big_conf.display().to_string(),
            "the file is 100 MiB, over the 16 MiB limit".into(),
        ]),
    ));
    // The motion limit is configurable: 1 MiB refuses the 1.1 MB fixture... of 115 KB, not.
    cases.push(Case::new(
        "--max-input-mb 1 on a 115 KB file",
        strings(&["inspect", &wave, "--max-input-mb", "1"]),
        115_000,
        Expect::Succeeds(vec![]),
    ));
    let two = dir.join("two.csv");
    fs::File::create(&two).unwrap().set_len(2 << 20).unwrap();
    cases.push(Case::new(
        "--max-input-mb 1 on a 2 MiB file",
        strings(&["inspect", &two.display().to_string(), "--max-input-mb", "1"]),
        0,
        Expect::Fails(vec![format!(
            "{}: the file is 2 MiB, over the 1 MiB limit",
            two.display()
        )]),
    ));
    check_all(cases, dir);
}

#[test]
fn speeds_and_trims_that_cannot_be_timed_are_refused_by_their_flag() {
    // Item 4 and the messages: --speed 1e-300, 300-digit numbers, a trim past the end.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let wave = fixture("kinect-v2/Ges01_wavehand.csv");
    let mut cases = Vec::new();
    for speed in ["1e-300", "1e300", "-1", "NaN"] {
        cases.push(Case::new(
            format!("--speed {speed}"),
            strings(&["stream", "--source", &wave, "--speed", speed, "--no-status"]),
            115_000,
            Expect::Fails(vec!["stream.speed".into()]),
        ));
    }
    cases.push(Case::new(
        "--trim-start past the end",
        strings(&[
            "stream",
            "--source",
            &wave,
            "--speed",
            "0",
            "--no-status",
            "--trim-start",
            "9",
        ]),
        115_000,
        Expect::Fails(vec![format!(
            "{wave}: no frames between 9 s and the end (the clip lasts 5."
        )]),
    ));
    let conf = write(dir, "huge.toml", "[style]\nwindow_s = 1e300\n");
    cases.push(Case::new(
        "window_s = 1e300",
        strings(&[
            "--config",
            conf.to_str().unwrap(),
            "stream",
            "--speed",
            "0",
            "--no-status",
        ]),
        0,
        Expect::Fails(vec![format!(
            "{}: key `style.window_s`: found 1e300, expected",
            conf.display()
        )]),
    ));
    let conf = write(dir, "nosink.toml", "[[sink]]\nschema = \"vmc\"\n");
    cases.push(Case::new(
        "[[sink]] without target",
        strings(&["--config", conf.to_str().unwrap(), "inspect", &wave]),
        0,
        Expect::Fails(vec![format!(
            "{}: key `sink[0].target`: found nothing",
            conf.display()
        )]),
    ));
    let conf = write(
        dir,
        "nodir.toml",
        "[control]\nstyles_dir = \"/no/such/folder\"\n",
    );
    cases.push(Case::new(
        "control.styles_dir missing",
        strings(&["--config", conf.to_str().unwrap(), "inspect", &wave]),
        0,
        Expect::Fails(vec![format!(
            "{}: key `control.styles_dir`",
            conf.display()
        )]),
    ));
    cases.push(Case::new(
        "osc:0",
        strings(&["stream", "--source", "osc:0", "--no-status"]),
        0,
        Expect::Fails(vec!["osc:0: expected a UDP port number (1..65535)".into()]),
    ));
    check_all(cases, dir);
    // No message holds a number of more than 20 digits.
    let r = run(
        &strings(&[
            "stream",
            "--source",
            &wave,
            "--speed",
            "1e300",
            "--no-status",
        ]),
        dir,
    );
    let digits = r
        .stderr
        .split(|c: char| !c.is_ascii_digit())
        .map(str::len)
        .max()
        .unwrap_or(0);
    assert!(digits <= 20, "{}", r.stderr);
}

#[test]
fn byte_order_marks_and_duplicate_bodies() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let mut cases = Vec::new();
    let p = write(dir, "bom.csv", format!("\u{feff}{}", kinect_text()));
    cases.push(Case::new(
        "BOM in Kinect CSV",
        strings(&["inspect", &p.display().to_string()]),
        115_000,
        Expect::Succeeds(vec![]),
    ));
    let rec = recording_text(dir);
    let p = write(dir, "bom.mcr", format!("\u{feff}{rec}"));
    cases.push(Case::new(
        "BOM in .mcr",
        strings(&["inspect", &p.display().to_string()]),
        400_000,
        Expect::Succeeds(vec![]),
    ));
    // Line 3 holding body 0 twice.
    let mut lines: Vec<String> = rec.lines().map(String::from).collect();
    let i = lines[2].find("\"bodies\":[").unwrap() + 10;
    let end = lines[2].rfind("]}").unwrap();
    let body = lines[2][i..end].to_string();
    lines[2] = format!("{}{body},{body}]}}", &lines[2][..i]);
    let p = write(dir, "dup.mcr", lines.join("\n") + "\n");
    cases.push(Case::new(
        "duplicate body id in .mcr",
        strings(&["inspect", &p.display().to_string()]),
        400_000,
        Expect::Fails(vec![format!(
            "{}:3: body 0 appears twice in the frame",
            p.display()
        )]),
    ));
    check_all(cases, dir);
}

#[test]
fn failed_writes_leave_no_truncated_output() {
    // Item 9: a convert that fails leaves an existing output as it was and no temporary
    // file; one that succeeds replaces it whole.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let bvh = bvh_text().replacen("JOINT Spine", "JOINT Spine,1", 1);
    assert!(bvh.contains("Spine,1"));
    let input = write(dir, "comma.bvh", bvh);
    let out = write(dir, "keep.csv", "precious\n");
    let r = run(
        &strings(&[
            "convert",
            &input.display().to_string(),
            &out.display().to_string(),
            "--force",
        ]),
        dir,
    );
    assert_ne!(r.code, Some(0));
    assert!(
        r.stderr.contains(&out.display().to_string()),
        "{}",
        r.stderr
    );
    assert_eq!(fs::read_to_string(&out).unwrap(), "precious\n");
    let left = temporaries(dir);
    assert!(left.is_empty(), "{left:?}");
    let r = run(
        &strings(&[
            "convert",
            &fixture("kinect-v2/Ges01_wavehand.csv"),
            &out.display().to_string(),
            "--force",
        ]),
        dir,
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(
        fs::read_to_string(&out)
            .unwrap()
            .starts_with("time_s,body,")
    );
}

#[test]
fn record_never_replaces_an_existing_recording_unless_forced() {
    // Item 6.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let out = write(dir, "s.mcr", "precious\n");
    let styl = write(dir, "t.stylized.mcr", "also precious\n");
    let port = cli_support::free_port().to_string();
    let src = format!("osc:{port}");
    let record = |out: &Path, more: &[&str]| {
        let out = out.display().to_string();
        let mut args = strings(&["record", "--source", &src, "--out", &out]);
        args.extend(strings(more));
        args.extend(strings(&["--duration", "0.3", "--no-status"]));
        args
    };
    // The stylized file beside a new --out is checked before anything is created, and
    // stream --out too.
    let t = dir.join("t.mcr");
    let wave = fixture("kinect-v2/Ges01_wavehand.csv");
    let out_text = out.display().to_string();
    let stream = strings(&[
        "stream",
        "--source",
        &wave,
        "--speed",
        "0",
        "--no-status",
        "--out",
        &out_text,
    ]);
    let cases = vec![
        failing(
            "record over a recording",
            record(&out, &[]),
            &[&format!("{} already exists", out.display()), "--force"],
        ),
        failing(
            "record beside a stylized recording",
            record(&t, &["--stylized"]),
            &[&format!("{} already exists", styl.display())],
        ),
        failing("stream --out over a recording", stream, &["already exists"]),
    ];
    check_all(cases, dir);
    assert!(!t.exists());
    assert_eq!(fs::read_to_string(&styl).unwrap(), "also precious\n");
    assert_eq!(fs::read_to_string(&out).unwrap(), "precious\n");
    // --force replaces.
    let r = run(&record(&out, &["--force"]), dir);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(
        fs::read_to_string(&out)
            .unwrap()
            .starts_with("{\"format\":\"moodcast-recording\"")
    );
}

/// The temporary files (`*.tmp`) left in `dir`.
fn temporaries(dir: &Path) -> Vec<String> {
    fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect()
}

// Issue 22: round two.

/// `learn` of the bow's angry style from the fixtures' pair, to `out`, with `more`.
fn learn_bow(out: &str, more: &[&str]) -> Vec<String> {
    let bow = fixture("bandai-namco/dataset-1_bow_normal_001.bvh");
    let angry = fixture("bandai-namco/dataset-1_bow_angry_001.bvh");
    let mut args = strings(&[
        "learn",
        "--name",
        "x",
        "--styled",
        &angry,
        "--neutral",
        &bow,
        "--out",
        out,
    ]);
    args.extend(strings(more));
    args
}

/// `stream --source SOURCE --speed 0 --no-status --osc <a free port>`, then `more`.
fn fast_stream(source: &str, more: &[&str]) -> Vec<String> {
    let osc = format!("127.0.0.1:{}", cli_support::free_port());
    let mut args = strings(&[
        "stream",
        "--source",
        source,
        "--speed",
        "0",
        "--no-status",
        "--osc",
        &osc,
    ]);
    args.extend(strings(more));
    args
}

/// A run on no input file, expected to fail with `needles`.
fn failing(name: &str, args: Vec<String>, needles: &[&str]) -> Case {
    Case::new(name, args, 0, Expect::Fails(strings(needles)))
}

/// The BVH fixture `name` with channel 1 (the root's height, cm) of frame `frame` set to
/// `value`.
fn bvh_with_root_height(name: &str, frame: usize, value: &str) -> String {
    let text = fs::read_to_string(fixture(&format!("bandai-namco/{name}"))).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let at = lines
        .iter()
        .position(|l| l.starts_with("Frame Time"))
        .unwrap()
        + 1
        + frame;
    let mut values: Vec<String> = lines[at].split_whitespace().map(String::from).collect();
    values[1] = value.to_string();
    lines[at] = values.join(" ");
    lines.join("\n") + "\n"
}

/// The farthest any joint of any frame of `path` is from the origin, metres.
fn farthest_joint_m(path: &Path) -> f64 {
    let (clip, _) = moodcast::formats::read_clip(path, &Default::default()).unwrap();
    clip.frames
        .iter()
        .flat_map(|f| &f.bodies)
        .flat_map(|b| &b.joints)
        .map(|j| j.position.abs().max_element())
        .fold(0.0, f64::max)
}

#[test]
fn arguments_that_would_grow_without_bound_are_refused() {
    // Items 3, 4, 5, the --bvh-unit of the small list, and item 6's 250 MiB CSV.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let bow = fixture("bandai-namco/dataset-1_bow_normal_001.bvh");
    let walk = fixture("bandai-namco/dataset-1_walk-left_normal_001.bvh");
    let pairs = fixture("../config/styles/bandai-pairs.toml");
    let m = dir.join("m.json").display().to_string();
    let learn = |flag: &str, value: &str| learn_bow(&m, &[flag, value]);
    let mut cases = Vec::new();
    let mut fails = |name: &str, args, needles: &[&str]| cases.push(failing(name, args, needles));
    fails(
        "learn --rate 1e300",
        learn("--rate", "1e300"),
        &["--rate 1e300", "at most 1000"],
    );
    fails(
        "learn --rate 1e6",
        learn("--rate", "1e6"),
        &["--rate 1000000", "at most 1000"],
    );
    fails(
        "learn --window-s 1e300",
        learn("--window-s", "1e300"),
        &["--window-s 1e300", "at most 16384 samples"],
    );
    fails(
        "learn --window-s 1e6",
        learn("--window-s", "1e6"),
        &["--window-s 1000000", "at most 16384 samples"],
    );
    fails(
        "evaluate --window-s 1e300",
        strings(&["evaluate", "--pairs", &pairs, "--window-s", "1e300"]),
        &["--window-s 1e300", "at most 16384 samples"],
    );
    fails(
        "extend --duration 10000000s",
        strings(&[
            "extend",
            &walk,
            "--duration",
            "10000000s",
            "--out",
            &dir.join("e.mcr").display().to_string(),
        ]),
        &["--duration", "expected at most"],
    );
    fails(
        "stream --preview-seconds 1e9",
        strings(&[
            "stream",
            "--source",
            &bow,
            "--speed",
            "0",
            "--loop",
            "--trim-end",
            "1",
            "--no-status",
            "--preview",
            &dir.join("p.png").display().to_string(),
            "--preview-seconds",
            "1000000000",
            "--osc",
            &format!("127.0.0.1:{}", cli_support::free_port()),
        ]),
        &["--preview-seconds 1e9", "at most 60"],
    );
    fails(
        "convert --bvh-unit 1e300",
        strings(&[
            "convert",
            &walk,
            &dir.join("c.mcr").display().to_string(),
            "--bvh-unit",
            "1e300",
        ]),
        &["--bvh-unit 1e300", "from 0.000001 to 1000"],
    );
    // A 250 MiB Kinect CSV (3.25 h, within --max-input-mb 256): refused before it is
    // read, with what it would need.
    let big = dir.join("long.csv");
    {
        use std::io::Write;
        let lines: Vec<String> = kinect_text().lines().map(String::from).collect();
        let first: i64 = lines[0].split_once(',').unwrap().0.parse().unwrap();
        let last: i64 = lines[lines.len() - 1]
            .split_once(',')
            .unwrap()
            .0
            .parse()
            .unwrap();
        let span = last - first + 333_333;
        let mut out = std::io::BufWriter::new(fs::File::create(&big).unwrap());
        let (mut bytes, mut k) = (0usize, 0i64);
        while bytes < 250 << 20 {
            for l in &lines {
                let (tick, rest) = l.split_once(',').unwrap();
                let line = format!("{},{rest}\n", tick.parse::<i64>().unwrap() + k * span);
                bytes += line.len();
                out.write_all(line.as_bytes()).unwrap();
            }
            k += 1;
        }
    }
    let big_text = big.display().to_string();
    cases.push(Case::new(
        "stylize of a 250 MiB CSV",
        strings(&[
            "stylize",
            &big_text,
            "--emotion",
            "angry",
            "--out",
            &dir.join("long-angry.mcr").display().to_string(),
        ]),
        250 << 20,
        Expect::Fails(strings(&[
            &big_text,
            "would need about 2.9 GiB",
            "--max-memory-mb",
        ])),
    ));
    // A 16 MiB Kinect CSV of short numbers (the wave at one decimal place): small enough
    // by its size for --max-memory-mb 256 (12 times it is 192 MiB), not by its 4.3
    // million numbers (about 88 bytes each).
    let compact = dir.join("compact.csv");
    {
        use std::io::Write;
        let mut out = std::io::BufWriter::new(fs::File::create(&compact).unwrap());
        let (mut bytes, mut tick) = (0usize, 89_810_293_609i64);
        while bytes < 16 << 20 {
            for l in kinect_text().lines() {
                let values: Vec<String> = l
                    .split(',')
                    .skip(1)
                    .map(|v| match v.parse::<f64>() {
                        Ok(x) => format!("{x:.1}"),
                        Err(_) => v.to_string(),
                    })
                    .collect();
                let line = format!("{tick},{}\n", values.join(","));
                bytes += line.len();
                tick += 333_333;
                out.write_all(line.as_bytes()).unwrap();
            }
        }
    }
    let compact_text = compact.display().to_string();
    cases.push(Case::new(
        "stylize of a 16 MiB CSV of short numbers",
        strings(&[
            "stylize",
            &compact_text,
            "--emotion",
            "angry",
            "--max-memory-mb",
            "256",
            "--out",
            &dir.join("compact-angry.mcr").display().to_string(),
        ]),
        16 << 20,
        Expect::Fails(strings(&[
            &compact_text,
            "numbers in its 16 MiB, about 88 bytes each",
            "--max-memory-mb 256",
        ])),
    ));
    check_all(cases, dir);
    assert!(!dir.join("long-angry.mcr").exists());
    assert!(!dir.join("compact-angry.mcr").exists());
    // Messages cut what they echo: a 100 kB TOML line, a 300-digit number.
    let long = write(
        dir,
        "long.toml",
        format!("[stream]\nspeed = \"{}\"\n", "x".repeat(100_000)),
    );
    let r = run(
        &strings(&["inspect", &bow, "--config", &long.display().to_string()]),
        dir,
    );
    assert_ne!(r.code, Some(0));
    assert!(
        r.stderr.len() < 2000,
        "{} bytes: {}",
        r.stderr.len(),
        &r.stderr[..300]
    );
    assert!(r.stderr.contains("... (100014 characters)"), "{}", r.stderr);
    let r = run(&learn("--rate", &"9".repeat(300)), dir);
    assert!(
        r.stderr.len() < 400 && r.stderr.contains("--rate 1e300"),
        "{}",
        r.stderr
    );
    // Every flag that takes a number echoes a 300-digit one it refuses as 1e300 (a flag
    // that takes any large value, with a minus sign only).
    let wave = fixture("kinect-v2/Ges01_wavehand.csv");
    let out = |n: &str| dir.join(n).display().to_string();
    let (e, s, g, q, p) = (
        out("e.mcr"),
        out("s.mcr"),
        out("r.gif"),
        out("q.sqlite"),
        out("p.png"),
    );
    let stylize = ["stylize", &wave, "--emotion", "angry", "--out", &s];
    let extend = ["extend", &walk, "--duration", "30s", "--out", &e];
    let render = ["render", &wave, "--out", &g];
    let plot = [
        "plot",
        "style",
        "angry",
        "--joint",
        "WristRight",
        "--out",
        &p,
    ];
    let fidelity = ["stream-fidelity", &bow, "--emotion", "happy"];
    let evaluate = [
        "evaluate",
        "--pairs",
        &pairs,
        "--no-loao",
        "--action-kept",
        &wave,
    ];
    let study = ["study", "new", "--clips", &wave, "--out", &q];
    let record = ["record", "--source", "osc:9", "--out", &e];
    let (both, minus) = (&["", "-"][..], &["-"][..]);
    let commands: [(&[&str], &str, &[&str]); 13] = [
        (&stylize, "--intensity", both),
        (&extend, "--min-score", both),
        (&extend, "--crossfade", both),
        (&render, "--fps", both),
        (&render, "--seconds", minus),
        (&plot, "--max-hz", minus),
        (&fidelity, "--window", both),
        (&fidelity, "--intensity", both),
        (&fidelity, "--max-gain", minus),
        (&evaluate, "--intensity", both),
        (&study, "--intensity", both),
        (&study, "--fps", both),
        (&record, "--duration", minus),
    ];
    let mut long = Vec::new();
    for (args, flag, signs) in commands {
        for sign in signs {
            let mut a = strings(args);
            a.push(format!("{flag}={sign}{}", "9".repeat(300)));
            let r = run(&a, dir);
            let shown = format!("{flag} {sign}1e300");
            if r.code == Some(0) || r.stderr.len() > 400 || !r.stderr.contains(&shown) {
                long.push(format!("{} {shown}: {}", args[0], tail(&r.stderr)));
            }
        }
    }
    assert!(long.is_empty(), "{long:#?}");
}

#[test]
fn no_file_is_replaced_without_force_and_an_input_never() {
    // Item 8, and item 7's failed render (a full disk, where a 64 KiB tmpfs can be
    // mounted).
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let d = |n: &str| dir.join(n).display().to_string();
    let wave = fixture("kinect-v2/Ges01_wavehand.csv");
    assert_eq!(
        run(&strings(&["convert", &wave, &d("s.mcr")]), dir).code,
        Some(0)
    );
    let raw = fs::read(dir.join("s.mcr")).unwrap();
    let stylize_onto_itself = |force: bool| {
        let mut a = strings(&[
            "stylize",
            &d("s.mcr"),
            "--emotion",
            "sad",
            "--out",
            &d("s.mcr"),
        ]);
        if force {
            a.push("--force".into());
        }
        a
    };
    let existing = write(dir, "old.png", "old");
    let model = write(dir, "old.json", "old");
    let mut cases = Vec::new();
    let mut fails = |name: &str, args, needles: &[&str]| cases.push(failing(name, args, needles));
    fails(
        "convert onto an existing file",
        strings(&["convert", &wave, &d("s.mcr")]),
        &["already exists", "--force"],
    );
    fails(
        "stylize onto its input",
        stylize_onto_itself(false),
        &["is the input"],
    );
    fails(
        "stylize onto its input, --force",
        stylize_onto_itself(true),
        &["is the input"],
    );
    let e = existing.display().to_string();
    fails(
        "render onto an existing file",
        strings(&["render", &wave, "--out", &e]),
        &["--out", "already exists"],
    );
    fails(
        "plot onto an existing file",
        strings(&["plot", "features", &wave, "--out", &e]),
        &["--out", "already exists"],
    );
    fails(
        "stylize --preview onto an existing file",
        strings(&[
            "stylize",
            &wave,
            "--emotion",
            "sad",
            "--out",
            &d("n.mcr"),
            "--preview",
            &e,
        ]),
        &["--preview", "already exists"],
    );
    let mjson = model.display().to_string();
    fails(
        "learn --out onto an existing model",
        learn_bow(&mjson, &[]),
        &["--out", "already exists"],
    );
    fails(
        "stream --stats-json onto an existing file",
        fast_stream(&wave, &["--stats-json", &mjson]),
        &["--stats-json", "already exists"],
    );
    fails(
        "stream --out onto its source, --force",
        fast_stream(&d("s.mcr"), &["--out", &d("s.mcr"), "--force"]),
        &["--out", "is the input"],
    );
    check_all(cases, dir);
    assert_eq!(
        fs::read(dir.join("s.mcr")).unwrap(),
        raw,
        "the recording is as it was"
    );
    assert_eq!(fs::read_to_string(&existing).unwrap(), "old");
    assert_eq!(fs::read_to_string(&model).unwrap(), "old");
    assert!(!dir.join("n.mcr").exists(), "refused before any work");
    // With --force, an existing output is replaced.
    let r = run(&strings(&["convert", &wave, &d("s.mcr"), "--force"]), dir);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    // On a full disk, a failed render, learn or summary keeps the old file and leaves no
    // temporary one.
    let Some(disk) = cli_support::SmallDisk::mount() else {
        return;
    };
    let on_disk = |n: &str| {
        let p = disk.path.join(n);
        fs::write(&p, "old").unwrap();
        p.display().to_string()
    };
    let (gif, json, stats) = (on_disk("r.gif"), on_disk("m.json"), on_disk("stats.json"));
    // Leave about 1 KiB free, so that even the summary does not fit.
    let filler = disk.path.join("filler");
    let _ = fs::write(&filler, vec![0u8; 60 << 10]);
    for args in [
        strings(&["render", &wave, "--out", &gif, "--force"]),
        learn_bow(&json, &["--force"]),
        fast_stream(&wave, &["--force", "--stats-json", &stats]),
    ] {
        let r = run(&args, dir);
        println!(
            "full disk, {}: exit {:?}, {}",
            args[0],
            r.code,
            tail(&r.stderr)
        );
        assert_ne!(r.code, Some(0), "{}", r.stderr);
        assert!(r.stderr.contains("No space left on device"), "{}", r.stderr);
    }
    for p in [&gif, &json, &stats] {
        assert_eq!(fs::read_to_string(p).unwrap(), "old", "{p}");
    }
    let left = temporaries(&disk.path);
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn one_absurd_sample_is_held_offline_and_reported() {
    // Items 9 and 10: a root height of 1e10 cm (and 1e6 cm) in frame 43 of 138; the
    // styled clip of a pair with one sample of 1e308.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let d = |n: &str| dir.join(n).display().to_string();
    for (value, name) in [("1e10", "spike-1e10.bvh"), ("1e6", "spike-1e6.bvh")] {
        let p = write(
            dir,
            name,
            bvh_with_root_height("dataset-1_bow_normal_001.bvh", 43, value),
        );
        let p = p.display().to_string();
        let r = run(&strings(&["inspect", &p]), dir);
        assert_eq!(r.code, Some(0), "{}", r.stderr);
        let line = r
            .stdout
            .lines()
            .find(|l| l.starts_with("outliers:"))
            .unwrap()
            .to_string();
        assert!(line.contains("first at frame 43"), "{line}");
        for mode in ["v2", "positions", "thesis"] {
            let out = d(&format!("{name}-{mode}.mcr"));
            let r = run(
                &strings(&[
                    "stylize",
                    &p,
                    "--emotion",
                    "angry",
                    "--mode",
                    mode,
                    "--out",
                    &out,
                ]),
                dir,
            );
            assert_eq!(r.code, Some(0), "{}", r.stderr);
            assert!(r.stderr.contains("held as impossible"), "{}", r.stderr);
            let far = farthest_joint_m(Path::new(&out));
            println!("{name} {mode}: farthest joint {far:.2} m; {line}");
            assert!(far < 5.0, "{mode}: {far} m");
        }
        // Live, the same rule: held at its last place, inferred.
        let out = d(&format!("{name}-live.mcr"));
        let r = run(
            &fast_stream(&p, &["--emotion", "angry", "--out", &out]),
            dir,
        );
        assert_eq!(r.code, Some(0), "{}", r.stderr);
        let far = farthest_joint_m(Path::new(&out));
        let (sent, _) = moodcast::formats::read_clip(Path::new(&out), &Default::default()).unwrap();
        let held = &sent.frames[43].bodies[0].joints;
        println!("{name} live: farthest joint {far:.2} m");
        assert!(far < 5.0, "live: {far} m");
        assert!(
            held.iter()
                .all(|j| j.state == moodcast::skeleton::TrackingState::Inferred),
            "{held:?}"
        );
    }
    let styled = write(
        dir,
        "angry-1e308.bvh",
        bvh_with_root_height("dataset-1_bow_angry_001.bvh", 20, "1e308"),
    );
    let model = d("m.json");
    let r = run(
        &strings(&[
            "learn",
            "--name",
            "x",
            "--styled",
            &styled.display().to_string(),
            "--neutral",
            &fixture("bandai-namco/dataset-1_bow_normal_001.bvh"),
            "--out",
            &model,
        ]),
        dir,
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let r = run(
        &strings(&[
            "stylize",
            &fixture("bandai-namco/dataset-1_bow_normal_001.bvh"),
            "--emotion",
            &model,
            "--out",
            &d("with-learned.mcr"),
        ]),
        dir,
    );
    assert_eq!(r.code, Some(0), "the learned model loads: {}", r.stderr);
}

#[test]
fn a_delayed_stream_sends_only_the_bodies_its_input_had() {
    // Item 11: 1-3 of 6 bodies, chosen at random each frame, streamed at d = 4.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let rec = recording_text(dir);
    let mut lines = rec.lines();
    let mut text = format!("{}\n", lines.next().unwrap());
    let mut seed = 22u64;
    let mut next = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 33) as usize
    };
    let mut body_frames = 0;
    for line in lines {
        let mut frame: serde_json::Value = serde_json::from_str(line).unwrap();
        let body = frame["bodies"][0].clone();
        let mut ids: Vec<u64> = (1..=6).collect();
        let n = 1 + next() % 3;
        let mut bodies = Vec::new();
        for _ in 0..n {
            let id = ids.remove(next() % ids.len());
            let mut b = body.clone();
            b["id"] = id.into();
            bodies.push(b);
        }
        body_frames += bodies.len();
        frame["bodies"] = bodies.into();
        text += &format!("{frame}\n");
    }
    let input = write(dir, "flicker.mcr", text);
    let (inp, _) = moodcast::formats::read_clip(&input, &Default::default()).unwrap();
    for d in [0usize, 4] {
        let out = dir.join(format!("sent-{d}.mcr"));
        let r = run(
            &fast_stream(
                &input.display().to_string(),
                &[
                    "--emotion",
                    "angry",
                    "--latency",
                    &d.to_string(),
                    "--out",
                    &out.display().to_string(),
                ],
            ),
            dir,
        );
        assert_eq!(r.code, Some(0), "{}", r.stderr);
        let (sent, _) = moodcast::formats::read_clip(&out, &Default::default()).unwrap();
        let (mut total, mut absent) = (0, 0);
        for (t, f) in sent.frames.iter().enumerate() {
            let had: Vec<u32> = t
                .checked_sub(d)
                .and_then(|i| inp.frames.get(i))
                .map(|f| f.bodies.iter().map(|b| b.id).collect())
                .unwrap_or_default();
            total += f.bodies.len();
            absent += f.bodies.iter().filter(|b| !had.contains(&b.id)).count();
        }
        println!(
            "d = {d}: {body_frames} body-frames in, {total} out, {absent} absent from the input"
        );
        assert_eq!(absent, 0, "d = {d}");
        assert!(
            total + 8 >= body_frames,
            "d = {d}: {total} of {body_frames}"
        );
    }
}

#[test]
fn a_study_report_replaces_no_file_and_a_full_disk_keeps_the_old_one() {
    // Item 7's rule for `study report --csv` (written in place before): refused onto an
    // existing file without --force; with it, on a full disk, the old file is kept.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let study = dir.join("s.sqlite").display().to_string();
    let wave = fixture("kinect-v2/Ges01_wavehand.csv");
    let r = run(
        &strings(&[
            "study",
            "new",
            "--clips",
            &wave,
            "--styles",
            "angry,neutral",
            "--modes",
            "thesis",
            "--size",
            "64x128",
            "--fps",
            "5",
            "--attention",
            "0",
            "--out",
            &study,
        ]),
        dir,
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let old = write(dir, "answers.csv", "old").display().to_string();
    let r = run(&strings(&["study", "report", &study, "--csv", &old]), dir);
    assert_ne!(r.code, Some(0));
    assert!(
        r.stderr.contains("--csv") && r.stderr.contains("already exists"),
        "{}",
        r.stderr
    );
    assert_eq!(fs::read_to_string(&old).unwrap(), "old");
    let r = run(
        &strings(&["study", "report", &study, "--csv", &old, "--force"]),
        dir,
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(
        fs::read_to_string(&old)
            .unwrap()
            .starts_with("participant,")
    );
    let Some(disk) = cli_support::SmallDisk::mount() else {
        return;
    };
    let csv = disk.path.join("answers.csv");
    fs::write(&csv, "old").unwrap();
    let _ = fs::write(disk.path.join("filler"), vec![0u8; 64 << 10]);
    let csv_text = csv.display().to_string();
    let r = run(
        &strings(&["study", "report", &study, "--csv", &csv_text, "--force"]),
        dir,
    );
    println!(
        "full disk, study report: exit {:?}, {}",
        r.code,
        tail(&r.stderr)
    );
    assert_ne!(r.code, Some(0), "{}", r.stderr);
    assert!(r.stderr.contains("No space left on device"), "{}", r.stderr);
    assert_eq!(fs::read_to_string(&csv).unwrap(), "old");
    let left = temporaries(&disk.path);
    assert!(left.is_empty(), "{left:?}");
}
