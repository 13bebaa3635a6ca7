//! The `alpha` command end to end: the happy path, and a clear error with a non-zero exit for
//! every kind of malformed input.

use std::path::Path;

mod common;
use common::{ONE_CELL_LOOP_MAP, alpha, fails, succeeds, write};

const MAP: &str = "type octile\nheight 3\nwidth 4\nmap\n....\n.@@.\n....\n";

#[test]
fn a_first_session_works() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).display().to_string();
    for kind in ["room", "room-tree", "random", "warehouse", "maze"] {
        alpha()
            .args([
                "map",
                "gen",
                "--kind",
                kind,
                "--size",
                "24",
                "--seed",
                "3",
                "-o",
                &d("m.map"),
            ])
            .assert()
            .success();
    }
    alpha()
        .args([
            "map",
            "gen",
            "--kind",
            "room",
            "--size",
            "24",
            "--seed",
            "3",
            "-o",
            &d("m.map"),
        ])
        .assert()
        .success();
    let info = alpha().args(["map", "info", &d("m.map")]).output().unwrap();
    assert!(info.status.success());
    let info = String::from_utf8_lossy(&info.stdout);
    assert!(info.contains("free space connected"), "{info}");
    assert!(
        info.contains("mean detour ") && info.contains("(2000 random pairs of free cells, seed 0)"),
        "{info}"
    );
    alpha()
        .args(["map", "show", &d("m.map"), "-o", &d("m.svg")])
        .assert()
        .success();
    alpha()
        .args([
            "scen",
            "gen",
            "--map",
            &d("m.map"),
            "--agents",
            "6",
            "--seed",
            "2",
            "-o",
            &d("m.scen"),
        ])
        .assert()
        .success();
    let out = alpha()
        .args([
            "sim",
            "--map",
            &d("m.map"),
            "--scen",
            &d("m.scen"),
            "--agents",
            "6",
            "--record",
            &d("ep.json"),
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("MS ") && stdout.contains("AR ") && stdout.contains("SR "),
        "{stdout}"
    );
    assert!(stdout.contains("executed collisions 0"), "{stdout}");
    alpha()
        .args(["render", &d("ep.json"), "-o", &d("ep.gif")])
        .assert()
        .success();
    assert!(std::fs::metadata(d("ep.gif")).unwrap().len() > 0);

    // Many sampled instances, as JSON.
    let out = alpha()
        .args([
            "sim",
            "--map",
            &d("m.map"),
            "--instances",
            "3",
            "--seed",
            "5",
            "--agents",
            "4",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["summary"]["episodes"], 3);
    assert_eq!(json["episodes"].as_array().unwrap().len(), 3);
}

#[test]
fn malformed_maps_name_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("truncated.map", "type octile\nheight 3\n", "truncated.map:"),
        (
            "width.map",
            "type octile\nheight 3\nwidth 4\nmap\n....\n...\n....\n",
            "width.map:6:",
        ),
        (
            "char.map",
            "type octile\nheight 3\nwidth 4\nmap\n....\n.x@.\n....\n",
            "char.map:6:",
        ),
    ];
    for (name, text, expected) in cases {
        let path = write(dir.path(), name, text);
        let stderr = fails(&["map", "info", &path]);
        assert!(stderr.contains(expected), "{name}: {stderr}");
    }
    let stderr = fails(&["map", "info", &dir.path().join("missing.map").display().to_string()]);
    assert!(stderr.contains("missing.map"), "{stderr}");
}

#[test]
fn malformed_scenarios_name_the_file_line_and_agent() {
    let dir = tempfile::tempdir().unwrap();
    let map = write(dir.path(), "m.map", MAP);
    let line = |sx: u32, sy: u32, gx: u32, gy: u32| format!("0\tm.map\t4\t3\t{sx}\t{sy}\t{gx}\t{gy}\t3.00000000\n");
    let off = write(
        dir.path(),
        "off.scen",
        &format!("version 1\n{}{}", line(0, 0, 3, 0), line(9, 0, 0, 2)),
    );
    let wall = write(
        dir.path(),
        "wall.scen",
        &format!("version 1\n{}{}", line(0, 0, 3, 0), line(1, 1, 0, 2)),
    );
    let good = write(
        dir.path(),
        "good.scen",
        &format!("version 1\n{}{}", line(0, 0, 3, 0), line(0, 2, 3, 2)),
    );

    let stderr = fails(&["sim", "--map", &map, "--scen", &off, "--agents", "2"]);
    assert!(stderr.contains("off.scen:3:"), "{stderr}");
    let stderr = fails(&["sim", "--map", &map, "--scen", &wall, "--agents", "2"]);
    assert!(
        stderr.contains("wall.scen:3:") && stderr.contains("obstacle"),
        "{stderr}"
    );
    let stderr = fails(&["sim", "--map", &map, "--scen", &good, "--agents", "3"]);
    assert!(
        stderr.contains("good.scen") && stderr.contains("2 agents, 3 asked"),
        "{stderr}"
    );
    alpha()
        .args(["sim", "--map", &map, "--scen", &good, "--agents", "2"])
        .assert()
        .success();
}

#[test]
fn bad_flags_and_records_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let map = write(dir.path(), "m.map", MAP);
    let out = dir.path().join("x.map").display().to_string();
    let stderr = fails(&["map", "gen", "--kind", "castle", "--size", "20", "-o", &out]);
    assert!(stderr.contains("castle"), "{stderr}");
    assert!(!Path::new(&out).exists());
    fails(&["map", "gen", "--kind", "room", "--size", "3", "-o", &out]);
    assert!(!Path::new(&out).exists(), "nothing half-written");
    let stderr = fails(&[
        "map",
        "show",
        &map,
        "-o",
        &dir.path().join("m.bmp").display().to_string(),
    ]);
    assert!(stderr.contains("m.bmp"), "{stderr}");
    let junk = write(dir.path(), "junk.json", "{not json");
    let stderr = fails(&["render", &junk, "-o", &dir.path().join("x.gif").display().to_string()]);
    assert!(stderr.contains("junk.json"), "{stderr}");
    let stderr = fails(&[
        "sim",
        "--map",
        &map,
        "--agents",
        "1",
        "--instances",
        "2",
        "--record",
        &dir.path().join("e.json").display().to_string(),
    ]);
    assert!(stderr.contains("--record"), "{stderr}");
}

#[test]
fn help_teaches() {
    let out = alpha().arg("--help").output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    for word in ["map gen", "scen gen", "sim", "render"] {
        assert!(text.contains(word), "--help lacks {word}: {text}");
    }
}

#[test]
fn features_dump_has_every_documented_field() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).display().to_string();
    alpha()
        .args([
            "map",
            "gen",
            "--kind",
            "room",
            "--size",
            "20",
            "--seed",
            "4",
            "-o",
            &d("m.map"),
        ])
        .assert()
        .success();
    alpha()
        .args([
            "scen",
            "gen",
            "--map",
            &d("m.map"),
            "--agents",
            "5",
            "--seed",
            "1",
            "-o",
            &d("m.scen"),
        ])
        .assert()
        .success();
    for skeleton in ["medial", "zhang-suen"] {
        let out = alpha()
            .args([
                "features",
                "--map",
                &d("m.map"),
                "--scen",
                &d("m.scen"),
                "--agents",
                "5",
                "--agent",
                "2",
            ])
            .args(["--steps", "3", "--skeleton", skeleton, "--json"])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let nodes = json["nodes"].as_array().unwrap();
        assert!(nodes.len() >= 2);
        for key in ["row", "col", "na", "dg", "od"] {
            assert!(nodes.iter().all(|n| n[key].is_u64()), "node field {key}");
        }
        assert!(json["ego"].as_u64().unwrap() < nodes.len() as u64);
        assert!(json["goal"].as_u64().unwrap() < nodes.len() as u64);
        let intents = json["intents"].as_array().unwrap();
        assert_eq!(intents.len(), 5);
        assert_eq!(intents[0]["id"], 2, "the agent's own record first");
        for key in [
            "row", "col", "mean_row", "mean_col", "var_row", "var_col", "dir_row", "dir_col", "mag",
        ] {
            assert!(intents.iter().all(|r| r[key].is_number()), "intent field {key}");
        }
        let fov = json["fov"].as_array().unwrap();
        assert_eq!(fov.len(), 4);
        assert!(
            fov.iter()
                .all(|c| c.as_array().unwrap().len() == 9 && c[0].as_array().unwrap().len() == 9)
        );
        assert_eq!(fov[0][4][4], 1, "the agent itself at the centre");
        assert_eq!(json["vector"].as_array().unwrap().len(), 4);
        assert!(json["valid_actions"].as_array().unwrap().iter().any(|a| a == "wait"));
    }
    let stderr = fails(&[
        "features",
        "--map",
        &d("m.map"),
        "--scen",
        &d("m.scen"),
        "--agents",
        "5",
        "--agent",
        "5",
    ]);
    assert!(stderr.contains("--agent 5"), "{stderr}");
    let out = alpha()
        .args(["map", "show", &d("m.map"), "--nodes", "-o", &d("nodes.png")])
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("nodes)"));
}

#[test]
fn solve_writes_a_plan_that_the_simulator_executes() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).display().to_string();
    alpha()
        .args([
            "map",
            "gen",
            "--kind",
            "room",
            "--size",
            "20",
            "--seed",
            "2",
            "-o",
            &d("m.map"),
        ])
        .assert()
        .success();
    alpha()
        .args([
            "scen",
            "gen",
            "--map",
            &d("m.map"),
            "--agents",
            "6",
            "--seed",
            "3",
            "-o",
            &d("m.scen"),
        ])
        .assert()
        .success();
    for solver in ["lacam", "lacam-star", "lacam-lns", "odrm"] {
        let out = alpha()
            .args([
                "solve",
                "--anytime-log",
                "--map",
                &d("m.map"),
                "--scen",
                &d("m.scen"),
                "--agents",
                "6",
                "--solver",
                solver,
            ])
            .args(["--time-limit", "300ms", "--json", &d("plan.json")])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{solver}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(stdout.contains("sum of costs"), "{solver}");
        // The anytime log: `time_s sum_of_costs` rows, each better than the one before, the last
        // one the plan's.
        let log: Vec<(f64, u64)> = stdout
            .lines()
            .skip_while(|l| *l != "time_s sum_of_costs")
            .skip(1)
            .map_while(|l| {
                let (t, c) = l.split_once(' ')?;
                Some((t.parse().ok()?, c.parse().ok()?))
            })
            .collect();
        assert!(!log.is_empty(), "{solver}: no anytime log in {stdout}");
        assert!(
            log.windows(2).all(|w| w[0].0 <= w[1].0 && w[1].1 < w[0].1),
            "{solver}: {log:?}"
        );
        let last = log[log.len() - 1].1;
        assert!(stdout.contains(&format!("sum of costs {last} ")), "{solver}: {stdout}");
        let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d("plan.json")).unwrap()).unwrap();
        assert_eq!(json["solved"], true);
        let paths = json["paths"].as_array().unwrap();
        assert_eq!(paths.len(), 6);
        let len = paths[0].as_array().unwrap().len();
        assert!(
            paths.iter().all(|p| p.as_array().unwrap().len() == len),
            "padded to the makespan"
        );
        assert_eq!(paths[0][0].as_array().unwrap().len(), 2, "cells as [row, col]");
    }
    let out = alpha()
        .args([
            "sim",
            "--map",
            &d("m.map"),
            "--scen",
            &d("m.scen"),
            "--agents",
            "6",
            "--policy",
            "expert:lacam-star",
        ])
        .args(["--time-limit", "200ms"])
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("SR 1.000"),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let stderr = fails(&[
        "solve",
        "--map",
        &d("m.map"),
        "--scen",
        &d("m.scen"),
        "--agents",
        "6",
        "--time-limit",
        "ten",
    ]);
    assert!(stderr.contains("ten"), "{stderr}");
    // LaCAM's switches: the solve echoes the setting it used; a bad value is named.
    let instance = ["--map", &d("m.map"), "--scen", &d("m.scen"), "--agents", "6"];
    let out = alpha()
        .arg("solve")
        .args(instance)
        .args(["--solver", "lacam", "--scatter", "off", "--monte-carlo", "3"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.contains("--scatter off --monte-carlo 3"),
        "{stdout}"
    );
    let mut lns = vec!["solve", "--solver", "lacam-lns", "--time-limit", "200ms"];
    lns.extend_from_slice(&instance);
    let stdout = succeeds(&lns);
    assert!(
        stdout.contains("--scatter off --monte-carlo 1 --scatter-second on --replanner astar --threads 1"),
        "lacam-lns's defaults: {stdout}"
    );
    lns.extend_from_slice(&["--replanner", "sipp", "--threads", "2", "--scatter-second", "off"]);
    let stdout = succeeds(&lns);
    assert!(
        stdout.contains("--scatter-second off --replanner sipp --threads 2"),
        "{stdout}"
    );
    // The refinement's threads are lacam-lns's: another planner refuses them, naming them.
    let mut lacam = vec!["solve", "--solver", "lacam", "--threads", "2"];
    lacam.extend_from_slice(&instance);
    let stderr = fails(&lacam);
    assert!(
        stderr.contains("--threads 2") && stderr.contains("lacam-lns"),
        "{stderr}"
    );
    for flag in ["--replanner", "--scatter-second"] {
        let value = if flag == "--replanner" { "sipp" } else { "on" };
        let stderr = fails(&["data", "gen", flag, value, "-o", &d("x.demo")]);
        assert!(stderr.contains(flag), "{stderr}");
    }
    for (flag, bad) in [
        ("--scatter", "maybe"),
        ("--monte-carlo", "0"),
        ("--replanner", "dijkstra"),
        ("--threads", "0"),
        ("--scatter-second", "sometimes"),
    ] {
        let mut args = vec!["solve", flag, bad];
        args.extend_from_slice(&instance);
        let stderr = fails(&args);
        assert!(stderr.contains(bad) && stderr.contains(flag), "{stderr}");
    }
}

#[test]
fn sweep_prints_one_row_per_map_and_team_size() {
    let fixtures = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures");
    let out = alpha()
        .args([
            "sweep",
            "--maps-dir",
            fixtures,
            "--solver",
            "lacam",
            "--agents",
            "4,8",
            "--scens",
            "1",
        ])
        .args(["--time-limit", "1s"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    let rows: Vec<&str> = text.lines().filter(|l| l.starts_with("| room-32-32-4 |")).collect();
    assert_eq!(rows.len(), 2, "{text}");
    assert!(rows.iter().all(|r| r.contains("| 100% |")), "{text}");
    let stderr = fails(&["sweep", "--maps-dir", fixtures, "--maps", "nowhere", "--scens", "1"]);
    assert!(stderr.contains("nowhere.map"), "{stderr}");
}

#[test]
fn sim_runs_the_pibt_baseline() {
    let fixtures = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures");
    let map = format!("{fixtures}/room-32-32-4.map");
    let scen = format!("{fixtures}/room-32-32-4-random-1.scen");
    let run = |seed: &str| {
        let out = alpha()
            .args([
                "sim", "--map", &map, "--scen", &scen, "--agents", "32", "--policy", "pibt",
            ])
            .args(["--seed", seed, "--json"])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        json["episodes"][0]["metrics"].clone()
    };
    let metrics = run("3");
    assert_eq!(metrics["success"], true, "{metrics}");
    assert_eq!(metrics["executed_collisions"], 0, "{metrics}");
    assert_eq!(
        run("3")["makespan"],
        metrics["makespan"],
        "the same seed, the same episode"
    );
    let stderr = fails(&["sim", "--map", &map, "--agents", "2", "--policy", "pibbt"]);
    assert!(stderr.contains("pibt"), "the error lists the policies: {stderr}");
}

#[test]
fn record_robot_reproduces_the_firmware_golden_vectors() {
    let fixtures = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures");
    let dir = tempfile::tempdir().unwrap();
    let (stream, expected) = (dir.path().join("robot.stream"), dir.path().join("robot.expected"));
    let map = format!("{fixtures}/room-32-32-4.map");
    let scen = format!("{fixtures}/room-32-32-4-random-1.scen");
    let blob = format!("{fixtures}/models/alpha-room.blob");
    let common = [
        "record-robot",
        "--map",
        &map,
        "--scen",
        &scen,
        "--agents",
        "16",
        "--blob",
        &blob,
        "--steps",
        "50",
    ];
    let out = alpha()
        .args(common)
        .arg("-o")
        .arg(&stream)
        .arg("--expected")
        .arg(&expected)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let golden = |name: &str| std::fs::read(format!("{fixtures}/firmware/{name}")).unwrap();
    assert!(
        std::fs::read(&stream).unwrap() == golden("int8-16.stream"),
        "the stream differs"
    );
    assert_eq!(
        String::from_utf8(std::fs::read(&expected).unwrap()).unwrap(),
        String::from_utf8(golden("int8-16.expected")).unwrap()
    );
    let out_path = stream.display().to_string();
    let stderr = fails(&[&common[..], &["--shield", "pibt", "-o", &out_path]].concat());
    assert!(stderr.contains("pibt shield"), "{stderr}");
    // The robots' patience and confidence change the team's episode and go into the header.
    let text = succeeds(
        &[
            &common[..],
            &["--patience", "1", "--confidence", "0.9", "-o", &out_path],
        ]
        .concat(),
    );
    assert!(text.contains("wrote"), "{text}");
    assert!(std::fs::read(&stream).unwrap() != golden("int8-16.stream"));
    let stderr = fails(&[&common[..], &["--confidence", "1.5", "-o", &out_path]].concat());
    assert!(stderr.contains("--confidence"), "{stderr}");
}

#[cfg(not(feature = "torch"))]
#[test]
fn train_without_the_torch_feature_says_how_to_build_it() {
    let dir = tempfile::tempdir().unwrap();
    let config = write(dir.path(), "c.toml", "seed = 1\n");
    let out = dir.path().join("run").display().to_string();
    let err = fails(&["train", "--config", &config, "--out", &out]);
    assert!(err.contains("--features torch"), "{err}");
}

#[test]
fn export_writes_a_checkpoints_weights_at_either_precision() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    for step in [5, 9] {
        let checkpoint = alpha_train::run_folder::checkpoint_dir(&run, step);
        std::fs::create_dir_all(&checkpoint).unwrap();
        let blob =
            alpha_train::model::random_blob(&alpha_core::NetConfig::default(), step, alpha_core::nn::Precision::F32)
                .unwrap();
        std::fs::write(checkpoint.join(alpha_train::run_folder::WEIGHTS_FILE), &blob).unwrap();
        std::fs::write(checkpoint.join(alpha_train::run_folder::STATE_FILE), "{}").unwrap();
    }
    let d = |n: &str| dir.path().join(n).display().to_string();
    let run_arg = run.display().to_string();
    let out = succeeds(&["export", &run_arg, "-o", &d("m.blob")]);
    assert!(out.contains("int8") && out.contains("step-00000009"), "{out}");
    let f32_out = succeeds(&[
        "export",
        &run_arg,
        "--checkpoint",
        "5",
        "--precision",
        "f32",
        "-o",
        &d("f.blob"),
    ]);
    assert!(f32_out.contains("step-00000005"), "{f32_out}");
    let int8 = alpha_train::model::load(&dir.path().join("m.blob")).unwrap();
    let f32 = alpha_train::model::load(&dir.path().join("f.blob")).unwrap();
    assert!(int8.len() < f32.len());
    let err = fails(&["export", &d("nothing"), "-o", &d("x.blob")]);
    assert!(err.contains("no checkpoint"), "{err}");
}

#[test]
fn sim_escape_solves_a_head_on_meeting_on_a_loop_and_needs_the_pibt_shield() {
    // A loop one cell wide; the two agents meet nose to nose, each with its goal behind the
    // other (MovingAI scenarios give x = column, y = row).
    let dir = tempfile::tempdir().unwrap();
    let map = ONE_CELL_LOOP_MAP;
    let scen = write(
        dir.path(),
        "loop.scen",
        "version 1\n0\tone-cell-loop.map\t12\t9\t1\t3\t1\t5\t2\n0\tone-cell-loop.map\t12\t9\t1\t4\t1\t2\t2\n",
    );
    let base = [
        "sim",
        "--map",
        map,
        "--scen",
        &scen,
        "--agents",
        "2",
        "--max-steps",
        "200",
    ];
    let mut plain = base.to_vec();
    plain.extend(["--policy", "pibt"]);
    assert!(succeeds(&plain).contains("SR 0.000"));
    let mut escaping = plain.clone();
    escaping.extend(["--escape", "16"]);
    let text = succeeds(&escaping);
    assert!(
        text.contains(
            "escape after 16 steps within 24 steps, or after 32 steps standing still, or in a loop of at most 32 steps"
        ) && text.contains("escapes: 1 planned"),
        "{text}"
    );
    let mut without_stand_still = escaping.clone();
    without_stand_still.extend(["--escape-still", "0"]);
    let text = succeeds(&without_stand_still);
    assert!(!text.contains("standing still") && text.contains("SR 1.000"), "{text}");
    assert!(
        text.contains("SR 1.000") && text.contains("executed collisions 0"),
        "{text}"
    );
    // The agents go round in a loop of 8 steps: without progress for 1,000 steps the escape
    // comes from the livelock trigger alone, and without that one never.
    let mut by_loop = plain.clone();
    by_loop.extend(["--escape", "1000", "--escape-still", "0", "--escape-period", "16"]);
    let text = succeeds(&by_loop);
    assert!(
        text.contains("or in a loop of at most 16 steps") && text.contains("SR 1.000"),
        "{text}"
    );
    let mut without_loop = plain.clone();
    without_loop.extend(["--escape", "1000", "--escape-still", "0", "--escape-period", "0"]);
    let text = succeeds(&without_loop);
    assert!(!text.contains("in a loop") && text.contains("SR 0.000"), "{text}");
    for bad in ["1", "257", "x"] {
        let mut wrong = plain.clone();
        wrong.extend(["--escape", "16", "--escape-period", bad]);
        let stderr = fails(&wrong);
        assert!(stderr.contains("livelock period"), "{bad}: {stderr}");
    }

    let mut unshielded = base.to_vec();
    unshielded.extend(["--escape", "16"]);
    let stderr = fails(&unshielded);
    assert!(stderr.contains("--escape needs the PIBT shield"), "{stderr}");
    let mut wide = escaping.clone();
    wide.extend(["--escape-radius", "40"]);
    let stderr = fails(&wide);
    assert!(stderr.contains("--escape-radius"), "{stderr}");
}
