//! What a finished run writes besides `episodes.csv`: `summary.md`, `summary.json`, the plots
//! and the GIFs of failed episodes; joining shards (`merge`); and a suite's instances as MovingAI
//! files (`instances`).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde_json::json;

use super::episodes::{self, EpisodeRow};
use super::policy::LoadedPolicy;
use super::run::{EPISODES_FILE, EvalError, RunInfo, record_episode, sort_rows};
use super::suite::{INSTANCE_MARK, Suite};
use super::summary::{self, CellSummary};
use crate::episode::EpisodeRecord;
use crate::file::{self, FileError};
use crate::movingai::{MovingAiMap, Scenario};
use crate::plot::{self, Figure, Panel, PlotOptions, Series, XScale, YRange};
use crate::render::{AnimationOptions, Trajectory};

/// One plot of a run.
struct PlotSpec {
    /// File name in the run folder.
    file: &'static str,
    /// The y axis' label.
    y_label: &'static str,
    /// The plotted value of a cell.
    value: fn(&CellSummary) -> f64,
    /// The y axis' range.
    y_range: YRange,
}

/// The plots of a run: SR, AR and MS.
const PLOTS: [PlotSpec; 3] = [
    PlotSpec {
        file: "success_rate.svg",
        y_label: "success rate (SR)",
        value: |c| c.success_rate,
        y_range: YRange::Fixed { min: 0.0, max: 1.0 },
    },
    PlotSpec {
        file: "arrival_rate.svg",
        y_label: "arrival rate (AR)",
        value: |c| c.arrival_rate,
        y_range: YRange::Fixed { min: 0.0, max: 1.0 },
    },
    PlotSpec {
        file: "makespan.svg",
        y_label: "mean makespan (MS)",
        value: |c| c.makespan,
        y_range: YRange::Data { include_zero: true },
    },
];

/// Writes `success_rate.svg`, `arrival_rate.svg` and `makespan.svg` into `dir`, as the paper's
/// figures: the metric against team size, a line per policy, a panel per block. Returns the
/// files written.
pub fn write_plots(dir: &Path, cells: &[CellSummary]) -> Result<Vec<PathBuf>, EvalError> {
    let mut blocks: Vec<&str> = Vec::new();
    let mut policies: Vec<&str> = Vec::new();
    for c in cells {
        if !blocks.contains(&c.block.as_str()) {
            blocks.push(&c.block);
        }
        if !policies.contains(&c.policy.as_str()) {
            policies.push(&c.policy);
        }
    }
    let mut written = Vec::new();
    for PlotSpec {
        file: name,
        y_label,
        value,
        y_range,
    } in PLOTS
    {
        let panels = blocks
            .iter()
            .map(|block| Panel {
                title: (*block).to_owned(),
                series: policies
                    .iter()
                    .map(|policy| Series {
                        label: (*policy).to_owned(),
                        points: cells
                            .iter()
                            .filter(|c| c.block == *block && c.policy == *policy && c.episodes > 0)
                            .map(|c| (c.agents as f64, value(c)))
                            .collect(),
                    })
                    .collect(),
            })
            .collect();
        let figure = Figure {
            x_label: "agents".to_owned(),
            y_label: y_label.to_owned(),
            panels,
        };
        let options = PlotOptions {
            x_scale: XScale::Log2,
            y_range,
            max_label_chars: 48,
            ..PlotOptions::default()
        };
        let path = dir.join(name);
        let svg = plot::svg(&figure, &options).map_err(|e| EvalError::RunFile {
            path: path.clone(),
            message: e.to_string(),
        })?;
        file::write(&path, svg.as_bytes())?;
        written.push(path);
    }
    Ok(written)
}

/// Writes `summary.md` and `summary.json` into `dir`; returns the cells.
pub fn write_tables(dir: &Path, suite: &str, rows: &[EpisodeRow]) -> Result<Vec<CellSummary>, EvalError> {
    let cells = summary::cells(rows);
    file::write(&dir.join("summary.md"), summary::markdown(suite, &cells).as_bytes())?;
    let json = json!({
        "suite": suite,
        "episodes": rows.len(),
        "executed_collisions": cells.iter().map(|c| c.executed_collisions).sum::<usize>(),
        "cells": cells,
    });
    let text = serde_json::to_string_pretty(&json).map_err(|e| EvalError::RunFile {
        path: dir.join("summary.json"),
        message: e.to_string(),
    })?;
    file::write(&dir.join("summary.json"), text.as_bytes())?;
    Ok(cells)
}

/// Writes GIFs of the first `per_cell` failed episodes of every (policy, block, team size) cell
/// into `dir/gifs/`, each episode run again with its steps recorded; returns the files written.
pub fn write_gifs(
    dir: &Path,
    suite: &Suite,
    policies: &[LoadedPolicy],
    rows: &[EpisodeRow],
    per_cell: usize,
) -> Result<Vec<PathBuf>, EvalError> {
    let specs = suite.episodes();
    let mut taken: HashMap<(&str, &str, usize), usize> = HashMap::new();
    let mut written = Vec::new();
    let gifs = dir.join("gifs");
    for row in rows.iter().filter(|r| !r.success && r.outcome.counts()) {
        let count = taken.entry((&row.policy, &row.block, row.agents)).or_default();
        if *count >= per_cell {
            continue;
        }
        let (Some(spec), Some(policy)) = (specs.get(row.episode), policies.iter().find(|p| p.label == row.policy))
        else {
            continue;
        };
        let (_, Some(recorded)) = record_episode(suite, *spec, policy)? else {
            continue;
        };
        *count += 1;
        std::fs::create_dir_all(&gifs).map_err(|source| FileError {
            path: gifs.clone(),
            op: "create",
            source,
        })?;
        let name = format!(
            "{}-{}-{}-{}.gif",
            slug(&row.policy),
            slug(&row.block),
            row.agents,
            slug(&row.instance)
        );
        let path = gifs.join(name);
        let record = EpisodeRecord {
            map_name: row.block.clone(),
            map: MovingAiMap::from_grid(&recorded.grid).rows(),
            starts: recorded.instance.starts().to_vec(),
            goals: recorded.instance.goals().to_vec(),
            policy: row.policy.clone(),
            steps: recorded.steps,
            metrics: recorded.metrics,
        };
        let states = record.replay().map_err(|e| EvalError::RunFile {
            path: path.clone(),
            message: e.to_string(),
        })?;
        let trajectory = Trajectory {
            grid: &recorded.grid,
            goals: recorded.instance.goals(),
            states: &states,
        };
        trajectory
            .write(&path, &AnimationOptions::default())
            .map_err(|e| EvalError::RunFile {
                path: path.clone(),
                message: e.to_string(),
            })?;
        written.push(path);
    }
    Ok(written)
}

/// A file-name-safe form of a label: letters, digits, `.` and `-`; everything else becomes `_`.
fn slug(label: &str) -> String {
    label
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Joins the run folders `dirs` (shards of one run, or runs of other policies on the same
/// suite): their suites must be equal; a policy label must mean the same blob and time limit
/// everywhere; a job present twice must have equal rows apart from timings. Returns the joined
/// run's info, its rows sorted, and how many jobs of the suite × policies are still missing.
pub fn merge(dirs: &[PathBuf]) -> Result<(RunInfo, Vec<EpisodeRow>, usize), EvalError> {
    let mut info: Option<RunInfo> = None;
    let mut rows: Vec<EpisodeRow> = Vec::new();
    let mut seen: HashMap<(usize, String), usize> = HashMap::new();
    for dir in dirs {
        let folder = |message: String| EvalError::Folder {
            dir: dir.clone(),
            message,
        };
        let this = RunInfo::read(dir)?;
        match &mut info {
            None => {
                info = Some(RunInfo {
                    shard: None,
                    ..this.clone()
                })
            }
            Some(joined) => {
                if joined.suite != this.suite {
                    return Err(folder(format!(
                        "holds a run of suite {} with other blocks or instances than {}",
                        this.suite.name,
                        dirs[0].display()
                    )));
                }
                for policy in this.policies {
                    match joined.policies.iter().find(|p| p.label == policy.label) {
                        Some(old) if *old != policy => {
                            return Err(folder(format!(
                                "policy {} ran with blob {} / {} s here, {} / {} s elsewhere",
                                policy.label, policy.checksum, policy.time_limit_s, old.checksum, old.time_limit_s
                            )));
                        }
                        Some(_) => {}
                        None => joined.policies.push(policy),
                    }
                }
            }
        }
        for row in episodes::read_rows(&dir.join(EPISODES_FILE))? {
            let key = (row.episode, row.policy.clone());
            match seen.get(&key) {
                Some(&k) if rows[k].without_timings() != row.without_timings() => {
                    return Err(folder(format!(
                        "episode {} of {} differs from the same episode in another folder",
                        row.episode, row.policy
                    )));
                }
                Some(_) => {}
                None => {
                    seen.insert(key, rows.len());
                    rows.push(row);
                }
            }
        }
    }
    let Some(info) = info else {
        return Err(EvalError::Folder {
            dir: PathBuf::from("."),
            message: "merge needs at least one run folder".to_owned(),
        });
    };
    let labels: Vec<&str> = info.policies.iter().map(|p| p.label.as_str()).collect();
    sort_rows(&mut rows, &labels);
    let missing = info.suite.episodes().len() * info.policies.len()
        - rows.len().min(info.suite.episodes().len() * info.policies.len());
    Ok((info, rows, missing))
}

/// Writes every instance of `suite` into `dir` as MovingAI files: a `.map` per map and a `.scen`
/// per (map, team size), named `BLOCK.iK.map` and `BLOCK.iK-AGENTS.scen` (a `dir:` suite of
/// that folder runs exactly these instances, in the same blocks, each scenario with all its
/// lines). Returns the number of scenario files.
pub fn write_instances(suite: &Suite, dir: &Path) -> Result<usize, EvalError> {
    std::fs::create_dir_all(dir).map_err(|source| FileError {
        path: dir.to_path_buf(),
        op: "create",
        source,
    })?;
    let mut scens = 0;
    for spec in suite.episodes() {
        let block = &suite.blocks[spec.block];
        let (grid, instance) = spec.build(suite)?;
        let stem = format!("{}{INSTANCE_MARK}{:03}", slug(&block.name), spec.instance);
        let map_path = dir.join(format!("{stem}.map"));
        let map_name = format!("{stem}.map");
        if !map_path.exists() {
            MovingAiMap::from_grid(&grid).write(&map_path)?;
        }
        let fields = crate::policy::GoalFields::new(&grid, instance.goals()).map_err(|e| EvalError::RunFile {
            path: map_path.clone(),
            message: e.to_string(),
        })?;
        let lengths: Vec<f64> = fields
            .path_lengths(&grid, instance.starts())
            .into_iter()
            .map(f64::from)
            .collect();
        let scen = Scenario::from_instance(&instance, &map_name, &grid, &lengths)?;
        scen.write(&dir.join(format!("{stem}-{}.scen", spec.agents)))?;
        scens += 1;
    }
    Ok(scens)
}
