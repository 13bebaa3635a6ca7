//! The evaluation harness: the same table whatever the thread count, after a kill and a resume,
//! or from shards joined by merge; rows equal to `alpha sim`'s; `dir:` suites and their bad
//! inputs; the two protocols of a learned policy.

use std::path::{Path, PathBuf};
use std::time::Duration;

use alpha_core::nn::Precision;
use alpha_core::robot::{ActionChoice, Fallback, Unstick};
use alpha_core::{NetConfig, PriorityTieBreak, Ties};
use alpha_train::eval::outputs::{merge, write_instances};
use alpha_train::eval::run::{EPISODES_FILE, RunOptions, Shard};
use alpha_train::eval::{EpisodeOutcome, EpisodeRow, LoadedPolicy, PibtOptions, PolicySpec, Suite, episodes, run};
use alpha_train::model;
use alpha_train::shield::{DEFAULT_ESCAPE_PERIOD, DEFAULT_ESCAPE_RADIUS, DEFAULT_ESCAPE_STILL, EscapeSettings, Shield};

mod common;
use common::{fails, maps_dir, succeeds, write};

/// A small suite: generated room maps at side 20 with 4 and 8 agents, and the fixture map with
/// two of its MovingAI scenarios.
fn small_suite(dir: &Path) -> Suite {
    let maps = maps_dir();
    let text = format!(
        r#"
name = "small"

[[block]]
kind = "room"
size = 20
instances = 3
seed = 5
agents = [4, 8]

[[block]]
map = "{maps}/room-32-32-4.map"
scens = ["{maps}/room-32-32-4-random-1.scen", "{maps}/room-32-32-4-random-2.scen"]
agents = [8]
"#,
        maps = maps.display()
    );
    let path = write(dir, "small.toml", &text);
    Suite::read(Path::new(&path)).unwrap()
}

/// A random-weight model blob in `dir`.
fn random_model(dir: &Path) -> PathBuf {
    let path = dir.join("random.blob");
    let bytes = model::random_blob(&NetConfig::default(), 3, Precision::F32).unwrap();
    model::write(&path, &bytes).unwrap();
    path
}

fn policies(specs: &[&str]) -> Vec<LoadedPolicy> {
    specs
        .iter()
        .map(|s| LoadedPolicy::load(PolicySpec::parse(s).unwrap(), Duration::from_secs(5)).unwrap())
        .collect()
}

fn options(out: &Path, threads: usize) -> RunOptions {
    RunOptions {
        out: out.to_path_buf(),
        threads,
        resume: false,
        shard: None,
        progress: false,
    }
}

fn untimed(rows: &[EpisodeRow]) -> Vec<EpisodeRow> {
    rows.iter().map(EpisodeRow::without_timings).collect()
}

const POLICIES: [&str; 3] = ["shortest-path", "pibt", "expert:lacam"];

#[test]
fn thread_count_resume_and_shards_give_one_table() {
    let tmp = tempfile::tempdir().unwrap();
    let suite = small_suite(tmp.path());
    let policies = policies(&POLICIES);
    let jobs = suite.episodes().len() * policies.len();
    assert_eq!(jobs, (3 * 2 + 2) * 3);

    let one = run(&suite, &policies, &options(&tmp.path().join("one"), 1)).unwrap();
    let two = run(&suite, &policies, &options(&tmp.path().join("two"), 2)).unwrap();
    assert_eq!(one.len(), jobs);
    assert_eq!(untimed(&one), untimed(&two), "1 and 2 threads give the same rows");
    assert!(one.iter().any(|r| r.success) && one.iter().any(|r| !r.success));
    assert!(one.iter().all(|r| r.executed_collisions == 0));

    // A killed run: some finished rows, then half a row without its newline.
    let killed = tmp.path().join("killed");
    run(&suite, &policies, &options(&killed, 2)).unwrap();
    let csv = killed.join(EPISODES_FILE);
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let kept = lines[..10].join("\n");
    let half = &lines[10][..lines[10].len() / 2];
    std::fs::write(&csv, format!("{kept}\n{half}")).unwrap();
    let again = run(&suite, &policies, &options(&killed, 2));
    assert!(
        again.is_err(),
        "a folder with a run is not overwritten without --resume"
    );
    let resumed = run(
        &suite,
        &policies,
        &RunOptions {
            resume: true,
            ..options(&killed, 2)
        },
    )
    .unwrap();
    assert_eq!(untimed(&resumed), untimed(&one), "kill and resume give the same rows");
    let kept_rows = episodes::read_rows(&csv).unwrap();
    assert_eq!(kept_rows.len(), jobs);

    // Three shards, merged.
    let shards: Vec<PathBuf> = (0..3).map(|i| tmp.path().join(format!("shard-{i}"))).collect();
    for (i, dir) in shards.iter().enumerate() {
        let rows = run(
            &suite,
            &policies,
            &RunOptions {
                shard: Some(Shard { index: i, count: 3 }),
                ..options(dir, 1)
            },
        )
        .unwrap();
        assert_eq!(rows.len(), jobs / 3);
    }
    let (_, merged, missing) = merge(&shards).unwrap();
    assert_eq!(missing, 0);
    assert_eq!(untimed(&merged), untimed(&one), "shards merged give the same rows");
    let (_, partial, missing) = merge(&shards[..2]).unwrap();
    assert_eq!(missing, jobs / 3);
    assert_eq!(partial.len(), jobs - jobs / 3);
}

#[test]
fn a_killed_run_resumes_to_the_same_table() {
    let tmp = tempfile::tempdir().unwrap();
    let blob = random_model(tmp.path());
    let text =
        "name = \"kill\"\nstep_limit = 48\n\n[[block]]\nkind = \"room\"\nsize = 20\ninstances = 6\nagents = [8, 16]\n";
    let suite_file = write(tmp.path(), "kill.toml", text);
    let policy = format!("model:{}@f32", blob.display());
    let args = |out: &Path| {
        vec![
            "eval".to_owned(),
            "--suite-file".to_owned(),
            suite_file.clone(),
            "--policy".to_owned(),
            policy.clone(),
            "--policy".to_owned(),
            "shortest-path".to_owned(),
            "--threads".to_owned(),
            "1".to_owned(),
            "--out".to_owned(),
            out.display().to_string(),
        ]
    };
    let whole = tmp.path().join("whole");
    let killed = tmp.path().join("killed");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_alpha"))
        .args(args(&killed))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let csv = killed.join(EPISODES_FILE);
    let lines = || std::fs::read_to_string(&csv).map_or(0, |t| t.lines().count());
    while lines() < 6 {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it could be killed"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let before = episodes::read_rows(&csv).unwrap().len();
    assert!(before < 24, "killed before the end ({before} rows)");
    let mut resume = args(&killed);
    resume.push("--resume".to_owned());
    let resume: Vec<&str> = resume.iter().map(String::as_str).collect();
    succeeds(&resume);
    let whole_args = args(&whole);
    succeeds(&whole_args.iter().map(String::as_str).collect::<Vec<_>>());
    let a = episodes::read_rows(&csv).unwrap();
    let b = episodes::read_rows(&whole.join(EPISODES_FILE)).unwrap();
    assert_eq!(a.len(), 24);
    assert_eq!(untimed(&a), untimed(&b), "kill and resume give the table of one run");
    let summary = |dir: &Path| {
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
        json["cells"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| {
                (
                    c["success_rate"].clone(),
                    c["arrival_rate"].clone(),
                    c["makespan"].clone(),
                )
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(summary(&killed), summary(&whole));
}

#[test]
fn resume_refuses_another_suite() {
    let tmp = tempfile::tempdir().unwrap();
    let mut suite = small_suite(tmp.path());
    let policies = policies(&["shortest-path"]);
    let out = tmp.path().join("run");
    run(&suite, &policies, &options(&out, 1)).unwrap();
    suite.truncate_instances(1);
    let err = run(
        &suite,
        &policies,
        &RunOptions {
            resume: true,
            ..options(&out, 1)
        },
    )
    .unwrap_err();
    assert!(err.to_string().contains("another suite"), "{err}");
}

#[test]
fn written_instances_run_back_and_rows_equal_alpha_sim() {
    let tmp = tempfile::tempdir().unwrap();
    let suite = small_suite(tmp.path());
    let instances = tmp.path().join("instances");
    let scens = write_instances(&suite, &instances).unwrap();
    assert_eq!(scens, suite.episodes().len());
    let dir_suite = Suite::named(&format!("dir:{}", instances.display()), &maps_dir(), None).unwrap();
    assert_eq!(dir_suite.blocks.len(), 2, "the maps of a block form one block again");
    assert_eq!(
        dir_suite.episodes().len(),
        suite.episodes().len(),
        "every scenario runs once"
    );
    let policy = policies(&["shortest-path"]);
    let rows = run(&dir_suite, &policy, &options(&tmp.path().join("run"), 2)).unwrap();
    let original = run(&suite, &policy, &options(&tmp.path().join("orig"), 2)).unwrap();
    let outcome = |r: &EpisodeRow| {
        (
            r.agents,
            r.success,
            r.makespan,
            r.sum_of_costs,
            r.lower_bound,
            r.agent_stops,
        )
    };
    let mut a: Vec<_> = rows.iter().map(outcome).collect();
    let mut b: Vec<_> = original.iter().map(outcome).collect();
    a.sort_unstable();
    b.sort_unstable();
    assert_eq!(a, b, "the written instances are the suite's instances");

    for row in rows.iter().step_by(3) {
        let (stem, _) = row.instance.rsplit_once('-').unwrap();
        let map = instances.join(format!("{stem}.map"));
        let scen = instances.join(&row.instance);
        let out = succeeds(&[
            "sim",
            "--map",
            map.to_str().unwrap(),
            "--scen",
            scen.to_str().unwrap(),
            "--agents",
            &row.agents.to_string(),
            "--json",
        ]);
        let json: serde_json::Value = serde_json::from_str(&out).unwrap();
        let m = &json["episodes"][0]["metrics"];
        assert_eq!(
            m["makespan"].as_u64().unwrap() as usize,
            row.makespan,
            "{}",
            row.instance
        );
        assert_eq!(m["steps"].as_u64().unwrap() as usize, row.steps);
        assert_eq!(m["success"].as_bool().unwrap(), row.success);
        assert_eq!(m["sum_of_costs"].as_u64().unwrap() as usize, row.sum_of_costs);
        assert_eq!(m["agent_stops"].as_u64().unwrap() as usize, row.agent_stops);
        assert_eq!(
            m["attempted_collisions"].as_u64().unwrap() as usize,
            row.attempted_collisions
        );
        assert!((m["arrival_rate"].as_f64().unwrap() - row.arrival_rate).abs() < 1e-12);
    }
}

#[test]
fn the_veto_leaves_the_resolver_nothing_to_stop_on_dense_maps() {
    let tmp = tempfile::tempdir().unwrap();
    let blob = random_model(tmp.path());
    let text = "name = \"dense\"\nstep_limit = 40\n\n[[block]]\nkind = \"room\"\nsize = 20\ninstances = 3\nagents = [64, 128]\n";
    let suite = Suite::read(Path::new(&write(tmp.path(), "dense.toml", text))).unwrap();
    let specs = [
        "shortest-path@veto".to_owned(),
        "shortest-path".to_owned(),
        format!("model:{}@veto", blob.display()),
    ];
    let policies: Vec<LoadedPolicy> = specs
        .iter()
        .map(|s| LoadedPolicy::load(PolicySpec::parse(s).unwrap(), Duration::ZERO).unwrap())
        .collect();
    let rows = run(&suite, &policies, &options(&tmp.path().join("run"), 2)).unwrap();
    for row in &rows {
        if row.policy.ends_with("@veto") {
            assert_eq!(
                row.agent_stops, 0,
                "{} {} agents {}",
                row.policy, row.agents, row.instance
            );
            assert!(row.vetoes > 0);
        }
    }
    let unshielded: usize = rows
        .iter()
        .filter(|r| r.policy == "shortest-path")
        .map(|r| r.agent_stops)
        .sum();
    assert!(unshielded > 0, "without the veto the resolver has collisions to stop");
}

#[test]
fn a_model_row_notes_its_unstick_draws() {
    let tmp = tempfile::tempdir().unwrap();
    let blob = random_model(tmp.path());
    let text =
        "name = \"jam\"\nstep_limit = 30\n\n[[block]]\nkind = \"room\"\nsize = 20\ninstances = 2\nagents = [32]\n";
    let suite = Suite::read(Path::new(&write(tmp.path(), "jam.toml", text))).unwrap();
    let specs = [
        format!("model:{}@none", blob.display()),
        format!("model:{}@none@unstick:1:3", blob.display()),
    ];
    let policies: Vec<LoadedPolicy> = specs
        .iter()
        .map(|s| LoadedPolicy::load(PolicySpec::parse(s).unwrap(), Duration::ZERO).unwrap())
        .collect();
    let rows = run(&suite, &policies, &options(&tmp.path().join("run"), 2)).unwrap();
    assert_eq!(rows.len(), 4);
    for row in &rows {
        let noted = row.note.contains("unstick draws: 0.");
        assert_eq!(
            noted,
            row.policy.ends_with("@unstick:1:3"),
            "{}: {:?}",
            row.policy,
            row.note
        );
    }
}

#[test]
fn learned_policy_protocols() {
    let tmp = tempfile::tempdir().unwrap();
    let blob = random_model(tmp.path());
    let text = r#"
name = "tiny"
step_limit = 24

[[block]]
kind = "room"
size = 20
instances = 2
agents = [16]
"#;
    let suite = Suite::read(Path::new(&write(tmp.path(), "tiny.toml", text))).unwrap();
    // `@paper` and `@onboard` are the old names of `@none` and `@veto`.
    let specs = [
        format!("model:{}@paper", blob.display()),
        format!("model:{}@onboard", blob.display()),
        format!("model:{}@pibt", blob.display()),
        format!("model:{}@sampled:3@pibt", blob.display()),
        "shortest-path@veto".to_owned(),
        "shortest-path@pibt".to_owned(),
    ];
    let policies: Vec<LoadedPolicy> = specs
        .iter()
        .map(|s| LoadedPolicy::load(PolicySpec::parse(s).unwrap(), Duration::ZERO).unwrap())
        .collect();
    let labels: Vec<&str> = policies.iter().map(|p| p.label.as_str()).collect();
    let name = blob.display();
    assert_eq!(
        labels,
        [
            format!("model:{name}@int8@greedy@none"),
            format!("model:{name}@int8@greedy@veto"),
            format!("model:{name}@int8@greedy@pibt"),
            format!("model:{name}@int8@sampled:3@pibt"),
            "shortest-path@veto".to_owned(),
            "pibt".to_owned(),
        ]
    );
    let rows = run(&suite, &policies, &options(&tmp.path().join("run"), 2)).unwrap();
    let of = |suffix: &str| -> Vec<&EpisodeRow> { rows.iter().filter(|r| r.policy.ends_with(suffix)).collect() };
    let (none, veto, pibt) = (of("greedy@none"), of("greedy@veto"), of("@pibt"));
    assert_eq!((none.len(), veto.len(), pibt.len()), (2, 2, 4));
    assert!(
        none.iter().all(|r| r.vetoes == 0),
        "the robots' checker never ran under `none`"
    );
    assert!(
        none.iter().map(|r| r.agent_stops).sum::<usize>() > 0,
        "random weights collide, and the simulator stopped them"
    );
    assert!(
        veto.iter().all(|r| r.agent_stops == 0),
        "under `veto` the robots stop every collision"
    );
    assert!(veto.iter().map(|r| r.vetoes).sum::<usize>() > 0);
    assert!(
        pibt.iter()
            .all(|r| r.agent_stops == 0 && r.vetoes == 0 && r.executed_collisions == 0),
        "under `pibt` the shield plans collision-free moves: nothing to stop, nothing vetoed"
    );
    assert!(pibt.iter().all(|r| r.shield_us_per_agent_step > 0.0));
    let sp_veto = of("shortest-path@veto");
    assert!(sp_veto.iter().all(|r| r.agent_stops == 0));
    assert!(
        rows.iter()
            .filter(|r| r.policy.starts_with("model:"))
            .all(|r| r.checksum.len() == 8)
    );
    let summary = alpha_train::eval::summary::markdown("tiny", &alpha_train::eval::summary::cells(&rows));
    assert!(!summary.contains("BUG"), "{summary}");
}

#[test]
fn a_model_on_more_agents_than_a_robot_hears_is_reported_not_run() {
    let tmp = tempfile::tempdir().unwrap();
    let blob = random_model(tmp.path());
    let text =
        "name = \"big\"\nstep_limit = 8\n\n[[block]]\nkind = \"random\"\nsize = 20\ninstances = 1\nagents = [130]\n";
    let suite = Suite::read(Path::new(&write(tmp.path(), "big.toml", text))).unwrap();
    let specs = [format!("model:{}", blob.display()), "pibt".to_owned()];
    let policies: Vec<LoadedPolicy> = specs
        .iter()
        .map(|s| LoadedPolicy::load(PolicySpec::parse(s).unwrap(), Duration::ZERO).unwrap())
        .collect();
    let out = tmp.path().join("run");
    let rows = run(&suite, &policies, &options(&out, 1)).unwrap();
    assert_eq!(rows[0].outcome, EpisodeOutcome::Unsupported);
    assert!(rows[0].note.contains("130 agents"), "{}", rows[0].note);
    assert_eq!(rows[1].outcome, EpisodeOutcome::Failed);
    let cells = alpha_train::eval::outputs::write_tables(&out, "big", &rows).unwrap();
    assert_eq!((cells[0].episodes, cells[0].unsupported), (0, 1));
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("| n/a |"), "{summary}");
    assert!(summary.contains("episodes the policy cannot run"), "{summary}");
}

#[test]
fn dir_suites_refuse_broken_folders() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    write(dir, "a.map", "type octile\nheight 2\nwidth 3\nmap\n...\n...\n");
    write(
        dir,
        "a-1.scen",
        "version 1\n0\ta.map\t3\t2\t0\t0\t2\t1\t3\n0\ta.map\t3\t2\t2\t0\t0\t1\t3\n",
    );
    let suite = Suite::named(&format!("dir:{}", dir.display()), Path::new("."), None).unwrap();
    assert_eq!(suite.blocks.len(), 1);
    assert_eq!(
        suite.blocks[0].agents,
        vec![2],
        "without --agents, every line of the scenario"
    );

    write(dir, "orphan-1.scen", "version 1\n");
    let err = Suite::named(&format!("dir:{}", dir.display()), Path::new("."), None).unwrap_err();
    assert!(err.to_string().contains("orphan-1.scen"), "{err}");
    std::fs::remove_file(dir.join("orphan-1.scen")).unwrap();

    write(dir, "b.map", "type octile\nheight 2\nwidth 3\nmap\n..\n...\n");
    write(dir, "b.scen", "version 1\n");
    let err = Suite::named(&format!("dir:{}", dir.display()), Path::new("."), None).unwrap_err();
    assert!(err.to_string().contains("b.map"), "{err}");
}

#[test]
fn cli_runs_a_suite_and_writes_its_tables() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let maps = maps_dir();
    let stdout = succeeds(&[
        "eval",
        "--suite",
        "movingai",
        "--maps-dir",
        maps.to_str().unwrap(),
        "--agents",
        "8",
        "--instances",
        "2",
        "--policy",
        "shortest-path",
        "--policy",
        "pibt",
        "--out",
        out.to_str().unwrap(),
        "--threads",
        "2",
        "--gifs",
        "1",
    ]);
    assert!(stdout.contains("| `pibt` |"), "{stdout}");
    assert!(stdout.contains("## den312d"), "{stdout}");
    for file in ["episodes.csv", "summary.md", "summary.json", "run.json"] {
        assert!(out.join(file).is_file(), "{file} missing");
    }
    let rows = episodes::read_rows(&out.join(EPISODES_FILE)).unwrap();
    assert_eq!(rows.len(), 5 * 2 * 2);
    let gifs = std::fs::read_dir(out.join("gifs")).map(|d| d.count()).unwrap_or(0);
    let failed_cells = {
        let mut cells: Vec<(String, String)> = rows
            .iter()
            .filter(|r| !r.success)
            .map(|r| (r.policy.clone(), r.block.clone()))
            .collect();
        cells.sort();
        cells.dedup();
        cells.len()
    };
    assert_eq!(gifs, failed_cells, "one GIF per cell with a failure");
    for plot in ["success_rate.svg", "arrival_rate.svg", "makespan.svg"] {
        let text = std::fs::read_to_string(out.join(plot)).unwrap();
        let svg = roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{plot}: {e}"));
        let lines = |panel: &str| {
            svg.descendants()
                .filter(|n| n.has_tag_name("polyline") && n.attribute("data-panel") == Some(panel))
                .count()
        };
        assert_eq!(lines("0"), 2, "{plot}: one line per policy in the first panel");
        assert_eq!(lines("4"), 2, "{plot}: one line per policy in the last panel");
    }

    let err = fails(&[
        "eval",
        "--suite",
        "movingai",
        "--maps-dir",
        maps.to_str().unwrap(),
        "--policy",
        "shortest-path",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(err.contains("--resume"), "{err}");
    let err = fails(&["eval", "--policy", "model:", "--out", "x"]);
    assert!(err.contains("blob file"), "{err}");
    let err = fails(&["eval", "--policy", "pibt", "--out", "x", "--shard", "3/3"]);
    assert!(err.contains("shard"), "{err}");
    let err = fails(&["eval", "--suite", "nope", "--policy", "pibt", "--out", "x"]);
    assert!(err.contains("unknown suite"), "{err}");
}

#[test]
fn a_sampling_temperature_parses_prints_back_and_is_checked() {
    let spec = PolicySpec::parse("model:a.blob@sampled:4:0.5@pibt").unwrap();
    let PolicySpec::Model(model) = &spec else {
        panic!("not a model policy: {spec:?}")
    };
    assert_eq!(
        model.choice,
        ActionChoice::Sampled {
            seed: 4,
            temperature: 0.5
        }
    );
    assert_eq!(spec.to_string(), "model:a.blob@int8@sampled:4:0.5@pibt");
    let plain = PolicySpec::parse("model:a.blob@sampled:4").unwrap();
    assert_eq!(
        plain.to_string(),
        "model:a.blob@int8@sampled:4@veto",
        "temperature 1 is not written"
    );
    for bad in ["0", "-1", "inf", "NaN", "x", ""] {
        let e = PolicySpec::parse(&format!("model:a.blob@sampled:4:{bad}")).unwrap_err();
        assert!(e.contains("positive temperature"), "{bad}: {e}");
    }
}

#[test]
fn a_horizon_parses_prints_back_and_is_checked() {
    let spec = PolicySpec::parse("model:a.blob@horizon:5@pibt").unwrap();
    let PolicySpec::Model(model) = &spec else {
        panic!("not a model policy: {spec:?}")
    };
    assert_eq!(model.horizon, 5);
    assert_eq!(spec.to_string(), "model:a.blob@int8@greedy@pibt@horizon:5");
    assert_eq!(PolicySpec::parse(&spec.to_string()).unwrap(), spec);
    let default = PolicySpec::parse("model:a.blob@horizon:10@pibt").unwrap();
    assert_eq!(
        default.to_string(),
        "model:a.blob@int8@greedy@pibt",
        "the default horizon is not written"
    );
    for bad in ["0", "33", "x", ""] {
        let e = PolicySpec::parse(&format!("model:a.blob@horizon:{bad}")).unwrap_err();
        assert!(e.contains("@horizon:N"), "{bad}: {e}");
    }
}

#[test]
fn a_patience_parses_prints_back_and_is_checked() {
    let spec = PolicySpec::parse("model:a.blob@patience:3@pibt").unwrap();
    let PolicySpec::Model(model) = &spec else {
        panic!("not a model policy: {spec:?}")
    };
    assert_eq!(model.patience, 3);
    assert_eq!(spec.to_string(), "model:a.blob@int8@greedy@pibt@patience:3");
    assert_eq!(
        PolicySpec::parse(&spec.to_string()).unwrap(),
        spec,
        "the printed name parses back"
    );
    let plain = PolicySpec::parse("model:a.blob@pibt").unwrap();
    assert_eq!(
        plain.to_string(),
        "model:a.blob@int8@greedy@pibt",
        "no patience is not written"
    );
    for bad in ["0", "-1", "x", "", "70000"] {
        let e = PolicySpec::parse(&format!("model:a.blob@patience:{bad}")).unwrap_err();
        assert!(e.contains("@patience:N"), "{bad}: {e}");
    }
}

#[test]
fn a_fallback_parses_prints_back_and_is_checked() {
    let spec = PolicySpec::parse("model:a.blob@fallback:distance@pibt@patience:3").unwrap();
    let PolicySpec::Model(model) = &spec else {
        panic!("not a model policy: {spec:?}")
    };
    assert_eq!(model.fallback, Fallback::Distance);
    assert_eq!(
        spec.to_string(),
        "model:a.blob@int8@greedy@pibt@patience:3@fallback:distance"
    );
    assert_eq!(PolicySpec::parse(&spec.to_string()).unwrap(), spec);
    let plain = PolicySpec::parse("model:a.blob@pibt@fallback:policy").unwrap();
    assert_eq!(
        plain.to_string(),
        "model:a.blob@int8@greedy@pibt",
        "the default is not written"
    );
    let e = PolicySpec::parse("model:a.blob@fallback:random").unwrap_err();
    assert!(
        e.contains("@fallback:random") && e.contains("@fallback:distance"),
        "{e}"
    );
}

#[test]
fn ties_parse_print_back_and_are_checked() {
    let spec = PolicySpec::parse("model:a.blob@ties:free@pibt@fallback:distance").unwrap();
    let PolicySpec::Model(model) = &spec else {
        panic!("not a model policy: {spec:?}")
    };
    assert_eq!(model.ties, Ties::Free);
    assert_eq!(
        spec.to_string(),
        "model:a.blob@int8@greedy@pibt@fallback:distance@ties:free"
    );
    assert_eq!(PolicySpec::parse(&spec.to_string()).unwrap(), spec);
    let plain = PolicySpec::parse("model:a.blob@pibt@ties:random").unwrap();
    assert_eq!(
        plain.to_string(),
        "model:a.blob@int8@greedy@pibt",
        "the default is not written"
    );
    let pibt = PolicySpec::parse("pibt@ties:free").unwrap();
    assert_eq!(
        pibt,
        PolicySpec::Pibt(PibtOptions {
            escape: None,
            ties: Ties::Free,
            priority: PriorityTieBreak::Index,
        })
    );
    assert_eq!(pibt.to_string(), "pibt@ties:free");
    let both = PolicySpec::parse("pibt@ties:free@escape:128").unwrap();
    assert_eq!(both.to_string(), "pibt@escape:128@ties:free");
    assert_eq!(PolicySpec::parse(&both.to_string()).unwrap(), both);
    for bad in ["model:a.blob@ties:vacant", "pibt@ties:vacant", "pibt@ties:free@veto"] {
        let e = PolicySpec::parse(bad).unwrap_err();
        assert!(e.contains(bad) && e.contains("ties"), "{bad}: {e}");
    }
}

#[test]
fn priority_orders_parse_print_back_and_need_the_pibt_shield() {
    let pibt = PolicySpec::parse("pibt@priority:distance@ties:free").unwrap();
    assert_eq!(
        pibt,
        PolicySpec::Pibt(PibtOptions {
            escape: None,
            ties: Ties::Free,
            priority: PriorityTieBreak::StartDistance,
        })
    );
    assert_eq!(pibt.to_string(), "pibt@ties:free@priority:distance");
    assert_eq!(
        PolicySpec::parse("pibt@priority:index").unwrap(),
        PolicySpec::Pibt(PibtOptions::default())
    );
    let model = PolicySpec::parse("model:a.blob@pibt@priority:distance@escape:128").unwrap();
    let PolicySpec::Model(spec) = &model else {
        panic!("{model:?} is not a model");
    };
    assert_eq!(spec.priority, PriorityTieBreak::StartDistance);
    assert_eq!(
        model.to_string(),
        "model:a.blob@int8@greedy@pibt@escape:128@priority:distance"
    );
    assert_eq!(PolicySpec::parse(&model.to_string()).unwrap(), model);
    for (bad, says) in [
        ("pibt@priority:far", "priority"),
        ("model:a.blob@pibt@priority:far", "priority"),
        ("model:a.blob@priority:distance", "@pibt"),
        ("model:a.blob@none@priority:distance", "@pibt"),
    ] {
        let e = PolicySpec::parse(bad).unwrap_err();
        assert!(e.contains(bad) && e.contains(says), "{bad}: {e}");
    }
}

#[test]
fn a_confidence_parses_prints_back_and_is_checked() {
    let spec = PolicySpec::parse("model:a.blob@confidence:0.9@pibt@fallback:distance").unwrap();
    let PolicySpec::Model(model) = &spec else {
        panic!("not a model policy: {spec:?}")
    };
    assert_eq!(model.confidence, 0.9);
    assert_eq!(
        spec.to_string(),
        "model:a.blob@int8@greedy@pibt@fallback:distance@confidence:0.9"
    );
    assert_eq!(PolicySpec::parse(&spec.to_string()).unwrap(), spec);
    let plain = PolicySpec::parse("model:a.blob@pibt@confidence:0").unwrap();
    assert_eq!(plain.to_string(), "model:a.blob@int8@greedy@pibt", "0 is the default");
    for bad in ["1.5", "-0.1", "x", "", "NaN"] {
        let policy = format!("model:a.blob@confidence:{bad}");
        let e = PolicySpec::parse(&policy).unwrap_err();
        assert!(e.contains(&policy) && e.contains("probability"), "{bad}: {e}");
    }
}

#[test]
fn an_unstick_parses_prints_back_and_is_checked() {
    let spec = PolicySpec::parse("model:a.blob@unstick:1:3@sampled:1@none").unwrap();
    let PolicySpec::Model(model) = &spec else {
        panic!("not a model policy: {spec:?}")
    };
    assert_eq!(
        model.unstick,
        Unstick {
            after: 1,
            temperature: 3.0,
            stalled: 0,
        }
    );
    assert_eq!(spec.to_string(), "model:a.blob@int8@sampled:1@none@unstick:1:3");
    assert_eq!(PolicySpec::parse(&spec.to_string()).unwrap(), spec);
    let stalled = PolicySpec::parse("model:a.blob@unstick:1:3:32@sampled:1@none").unwrap();
    let PolicySpec::Model(model) = &stalled else {
        panic!("not a model policy: {stalled:?}")
    };
    assert_eq!(model.unstick.stalled, 32);
    assert_eq!(stalled.to_string(), "model:a.blob@int8@sampled:1@none@unstick:1:3:32");
    assert_eq!(PolicySpec::parse(&stalled.to_string()).unwrap(), stalled);
    let plain = PolicySpec::parse("model:a.blob@none").unwrap();
    assert_eq!(plain.to_string(), "model:a.blob@int8@greedy@none", "off is the default");
    for bad in [
        "0:3", "1:0", "1:-2", "1:inf", "1", "x:3", "1:3:x", "1:3:-1", "1:3:4:5", "",
    ] {
        let policy = format!("model:a.blob@unstick:{bad}");
        let e = PolicySpec::parse(&policy).unwrap_err();
        assert!(e.contains(&policy) && e.contains("temperature"), "{bad}: {e}");
    }
}

#[test]
fn an_escape_parses_prints_back_and_is_checked() {
    let spec = PolicySpec::parse("model:a.blob@escape:12@pibt").unwrap();
    let PolicySpec::Model(model) = &spec else {
        panic!("not a model policy: {spec:?}")
    };
    assert_eq!(
        model.escape,
        Some(EscapeSettings {
            after: 12,
            radius: DEFAULT_ESCAPE_RADIUS,
            still: DEFAULT_ESCAPE_STILL,
            period: DEFAULT_ESCAPE_PERIOD,
        })
    );
    assert_eq!(spec.to_string(), "model:a.blob@int8@greedy@pibt@escape:12");
    assert_eq!(PolicySpec::parse(&spec.to_string()).unwrap(), spec);

    let pibt = PolicySpec::parse("pibt@escape:16:10").unwrap();
    assert_eq!(
        pibt,
        PolicySpec::Pibt(PibtOptions {
            escape: Some(EscapeSettings {
                after: 16,
                radius: 10,
                still: DEFAULT_ESCAPE_STILL,
                period: DEFAULT_ESCAPE_PERIOD,
            }),
            ties: Ties::Random,
            priority: PriorityTieBreak::Index,
        })
    );
    assert_eq!(pibt.to_string(), "pibt@escape:16:10");
    assert_eq!(pibt.shield(), Some(Shield::Pibt));
    assert_eq!(PolicySpec::parse("shortest-path@pibt@escape:16:10").unwrap(), pibt);
    let still = PolicySpec::parse("pibt@escape:16:10:4").unwrap();
    assert_eq!(
        still,
        PolicySpec::Pibt(PibtOptions {
            escape: Some(EscapeSettings {
                after: 16,
                radius: 10,
                still: 4,
                period: DEFAULT_ESCAPE_PERIOD,
            }),
            ties: Ties::Random,
            priority: PriorityTieBreak::Index,
        })
    );
    assert_eq!(still.to_string(), "pibt@escape:16:10:4");
    let period = PolicySpec::parse("pibt@escape:16:24:32:0").unwrap();
    assert_eq!(
        period,
        PolicySpec::Pibt(PibtOptions {
            escape: Some(EscapeSettings {
                after: 16,
                radius: DEFAULT_ESCAPE_RADIUS,
                still: DEFAULT_ESCAPE_STILL,
                period: 0,
            }),
            ties: Ties::Random,
            priority: PriorityTieBreak::Index,
        })
    );
    assert_eq!(period.to_string(), "pibt@escape:16:24:32:0");
    assert_eq!(PolicySpec::parse(&period.to_string()).unwrap(), period);

    for (bad, says) in [
        ("model:a.blob@escape:12", "@pibt"),
        ("model:a.blob@veto@escape:12", "@pibt"),
        ("model:a.blob@pibt@escape:0", "@escape:N"),
        ("model:a.blob@pibt@escape:8:32", "radius"),
        ("pibt@escape:x", "@escape:N"),
        ("pibt@escape:16:10:x", "stand-still"),
        ("pibt@escape:16:10:4:1", "livelock period"),
        ("pibt@escape:16:10:4:257", "livelock period"),
        ("pibt@escape:16:10:4:x", "livelock period"),
        ("pibt@escape:16:10:4:8:1", "at most N:R:S:P"),
        ("pibt@veto", "@escape"),
    ] {
        let e = PolicySpec::parse(bad).unwrap_err();
        assert!(e.contains(bad) && e.contains(says), "{bad}: {e}");
    }
}
