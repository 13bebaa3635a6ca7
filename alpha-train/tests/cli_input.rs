//! The `alpha` command refuses nonsense flags with a message that says what is allowed, and its
//! errors name what went wrong and where (issue 9, "bad input that still gets through").

use std::path::Path;

mod common;
use common::{alpha, fails, succeeds, write};

/// A 3-cell corridor: two agents that must swap ends have no solution.
const CORRIDOR: &str = "type octile\nheight 1\nwidth 3\nmap\n...\n";
/// A corridor cut in two by an obstacle: a goal beyond it cannot be reached.
const SPLIT: &str = "type octile\nheight 1\nwidth 3\nmap\n.@.\n";

/// A `.scen` line on a 1 × 3 map called `map`: start (x `sx`, row 0), goal (x `gx`, row 0).
fn scen_line(map: &str, sx: u32, gx: u32) -> String {
    format!("0\t{map}\t3\t1\t{sx}\t0\t{gx}\t0\t2\n")
}

/// A generated room map and a scenario of 4 agents on it, in `dir`.
fn room(dir: &Path) -> (String, String) {
    let map = dir.join("m.map").display().to_string();
    let scen = dir.join("m.scen").display().to_string();
    succeeds(&[
        "map", "gen", "--kind", "room", "--size", "20", "--seed", "1", "-o", &map,
    ]);
    succeeds(&[
        "scen", "gen", "--map", &map, "--agents", "4", "--seed", "1", "-o", &scen,
    ]);
    (map, scen)
}

#[test]
fn zero_counts_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (map, scen) = room(dir.path());
    let out = dir.path().join("z.scen").display().to_string();
    let cases: [&[&str]; 7] = [
        &["sim", "--map", &map, "--agents", "0"],
        &["sim", "--map", &map, "--agents", "2", "--instances", "0"],
        &["sim", "--map", &map, "--agents", "2", "--max-steps", "0"],
        &["solve", "--map", &map, "--scen", &scen, "--agents", "0"],
        &["features", "--map", &map, "--scen", &scen, "--agents", "0"],
        &["scen", "gen", "--map", &map, "--agents", "0", "-o", &out],
        &["sweep", "--maps-dir", dir.path().to_str().unwrap(), "--agents", "4,0"],
    ];
    for args in cases {
        let stderr = fails(args);
        assert!(stderr.contains("at least 1"), "{args:?}: {stderr}");
    }
    assert!(!Path::new(&out).exists());
}

#[test]
fn eps_below_one_or_not_finite_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (map, scen) = room(dir.path());
    for eps in ["0", "-1", "0.5", "NaN", "inf"] {
        let stderr = fails(&["solve", "--map", &map, "--scen", &scen, "--agents", "4", "--eps", eps]);
        assert!(stderr.contains("at least 1.0"), "--eps {eps}: {stderr}");
    }
    let stderr = fails(&["sweep", "--maps-dir", dir.path().to_str().unwrap(), "--eps", "0"]);
    assert!(stderr.contains("at least 1.0"), "{stderr}");
    let text = succeeds(&[
        "solve", "--map", &map, "--scen", &scen, "--agents", "4", "--solver", "odrm", "--eps", "1",
    ]);
    assert!(text.contains("sum of costs"), "{text}");
}

#[test]
fn instances_and_scen_exclude_each_other() {
    let dir = tempfile::tempdir().unwrap();
    let (map, scen) = room(dir.path());
    let stderr = fails(&[
        "sim",
        "--map",
        &map,
        "--scen",
        &scen,
        "--instances",
        "2",
        "--agents",
        "4",
    ]);
    assert!(stderr.contains("--instances") && stderr.contains("--scen"), "{stderr}");
}

#[test]
fn time_limit_needs_a_policy_that_plans() {
    let dir = tempfile::tempdir().unwrap();
    let (map, scen) = room(dir.path());
    let blob = dir.path().join("m.blob").display().to_string();
    succeeds(&["model", "init", "--seed", "1", "-o", &blob]);
    let model = format!("model:{blob}");
    let cases: [&[&str]; 3] = [
        &[
            "sim",
            "--map",
            &map,
            "--scen",
            &scen,
            "--agents",
            "4",
            "--time-limit",
            "1s",
        ],
        &[
            "sim",
            "--map",
            &map,
            "--scen",
            &scen,
            "--agents",
            "4",
            "--policy",
            &model,
            "--time-limit",
            "1s",
        ],
        &[
            "features",
            "--map",
            &map,
            "--scen",
            &scen,
            "--agents",
            "4",
            "--time-limit",
            "1s",
        ],
    ];
    for args in cases {
        let stderr = fails(args);
        assert!(
            stderr.contains("--time-limit") && stderr.contains("expert:lacam"),
            "{args:?}: {stderr}"
        );
    }
    let text = succeeds(&[
        "sim",
        "--map",
        &map,
        "--scen",
        &scen,
        "--agents",
        "4",
        "--policy",
        "expert:lacam",
        "--time-limit",
        "1s",
    ]);
    assert!(text.contains("SR 1.000") && !text.contains("planner failed"), "{text}");
}

#[test]
fn a_failed_expert_planner_is_reported_with_its_reason() {
    let dir = tempfile::tempdir().unwrap();
    let corridor = write(dir.path(), "c.map", CORRIDOR);
    let swap = write(
        dir.path(),
        "c.scen",
        &format!("version 1\n{}{}", scen_line("c.map", 0, 2), scen_line("c.map", 2, 0)),
    );
    let split = write(dir.path(), "s.map", SPLIT);
    let cut_off = write(
        dir.path(),
        "s.scen",
        &format!("version 1\n{}", scen_line("s.map", 0, 2)),
    );
    let cases = [
        (&corridor, &swap, "2", "expert:odrm", "10s", "no solution"),
        (&corridor, &swap, "2", "expert:lacam", "10s", "no solution"),
        (&corridor, &swap, "2", "expert:lacam", "0s", "timeout"),
    ];
    for (map, scen, agents, policy, limit, reason) in cases {
        let args = [
            "sim",
            "--map",
            map,
            "--scen",
            scen,
            "--agents",
            agents,
            "--policy",
            policy,
            "--time-limit",
            limit,
        ];
        let text = succeeds(&args);
        assert!(
            text.contains("the planner failed") && text.contains("SR 0.000"),
            "{text}"
        );
        let expected = match reason {
            "timeout" => "time limit of",
            _ => "no solution exists",
        };
        assert!(text.contains(expected), "{policy} {limit}: {text}");
        let out = alpha().args(args).arg("--json").output().unwrap();
        let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(json["planner_failures"], 1, "{json}");
        assert_eq!(json["episodes"][0]["planner_failure"]["reason"], reason, "{json}");
    }
    let text = succeeds(&["sim", "--map", &corridor, "--scen", &swap, "--agents", "2"]);
    assert!(!text.contains("planner"), "shortest-path plans nothing: {text}");
    // An instance whose goal is cut off from its start is refused when the scenario is read,
    // before any planner runs, naming the scenario line.
    let stderr = fails(&[
        "sim",
        "--map",
        &split,
        "--scen",
        &cut_off,
        "--agents",
        "1",
        "--policy",
        "expert:lacam-star",
    ]);
    assert!(
        stderr.contains("s.scen:2") && stderr.contains("cannot be reached from start (row 0, col 0)"),
        "{stderr}"
    );
}

#[test]
fn render_blames_a_malformed_embedded_map_on_the_record() {
    let dir = tempfile::tempdir().unwrap();
    let (map, scen) = room(dir.path());
    let record = dir.path().join("ep.json");
    let record_arg = record.display().to_string();
    succeeds(&[
        "sim",
        "--map",
        &map,
        "--scen",
        &scen,
        "--agents",
        "4",
        "--record",
        &record_arg,
    ]);
    let mut json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    json["map"][3] = serde_json::Value::from("...");
    std::fs::write(&record, json.to_string()).unwrap();
    let gif = dir.path().join("ep.gif").display().to_string();
    let stderr = fails(&["render", &record_arg, "-o", &gif]);
    assert!(
        stderr.contains("ep.json") && stderr.contains("embedded") && stderr.contains("malformed"),
        "{stderr}"
    );
    assert!(!stderr.contains("m.map"), "the map on disk is not to blame: {stderr}");
}

#[test]
fn maps_beyond_the_node_capacity_name_the_file_and_the_count() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).display().to_string();
    let capacity = alpha_core::capacity::MAX_MAP_NODES.to_string();
    let out = alpha()
        .args([
            "map",
            "gen",
            "--kind",
            "maze",
            "--size",
            "192",
            "--seed",
            "1",
            "-o",
            &d("maze.map"),
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let warning = String::from_utf8_lossy(&out.stderr);
    assert!(
        warning.contains("warning") && warning.contains("maze.map") && warning.contains(&capacity),
        "{warning}"
    );
    let small = alpha()
        .args(["map", "gen", "--kind", "room", "--size", "20", "-o", &d("room.map")])
        .output()
        .unwrap();
    assert!(small.stderr.is_empty(), "{}", String::from_utf8_lossy(&small.stderr));
    succeeds(&[
        "scen",
        "gen",
        "--map",
        &d("maze.map"),
        "--agents",
        "4",
        "-o",
        &d("maze.scen"),
    ]);
    succeeds(&["model", "init", "--seed", "1", "-o", &d("m.blob")]);
    let model = format!("model:{}", d("m.blob"));
    let cases: [&[&str]; 3] = [
        &["map", "show", &d("maze.map"), "--nodes", "-o", &d("maze.png")],
        &[
            "features",
            "--map",
            &d("maze.map"),
            "--scen",
            &d("maze.scen"),
            "--agents",
            "4",
        ],
        &[
            "sim",
            "--map",
            &d("maze.map"),
            "--scen",
            &d("maze.scen"),
            "--agents",
            "4",
            "--policy",
            &model,
        ],
    ];
    for args in cases {
        let stderr = fails(args);
        assert!(
            stderr.contains("maze.map")
                && stderr.contains(" graph nodes, more than the capacity")
                && stderr.contains(&format!("({capacity}, MAX_MAP_NODES)"))
                && has_node_count(&stderr),
            "{args:?}: {stderr}"
        );
    }
}

/// Whether `message` says how many graph nodes the map has ("has N graph nodes").
fn has_node_count(message: &str) -> bool {
    message
        .split("has ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .is_some_and(|n| n.parse::<usize>().is_ok_and(|n| n > 1024))
}

#[test]
fn an_io_error_prints_its_cause_once() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.map").display().to_string();
    let stderr = fails(&["map", "info", &missing]);
    assert!(
        stderr.contains("missing.map") && stderr.contains("cannot read"),
        "{stderr}"
    );
    assert_eq!(stderr.matches("(os error 2)").count(), 1, "{stderr}");
}
