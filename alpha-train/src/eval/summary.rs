//! The tables of a run: per (policy, block, team size) cell the paper's SR, AR and MS and the
//! rest of the metrics, as Markdown in the paper's layout and as JSON.

use std::fmt::Write as _;

use serde::Serialize;

use super::episodes::{EpisodeOutcome, EpisodeRow};
use super::policy::PolicySpec;
use crate::shield::Shield;

/// The means of one (policy, block, team size) cell.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CellSummary {
    /// The policy's label.
    pub policy: String,
    /// The block.
    pub block: String,
    /// Team size.
    pub agents: usize,
    /// Episodes that count in the means.
    pub episodes: usize,
    /// Episodes the policy could not run (left out of the means).
    pub unsupported: usize,
    /// SR: fraction of episodes solved.
    pub success_rate: f64,
    /// AR: mean fraction of agents on their goals at the end.
    pub arrival_rate: f64,
    /// MS: mean makespan, the step limit for a failure.
    pub makespan: f64,
    /// Mean sum of costs over its lower bound, over the solved episodes (`None` if none).
    pub soc_ratio: Option<f64>,
    /// Executed collisions, summed: must be 0.
    pub executed_collisions: usize,
    /// The simulator's resolver stops, summed (0 expected under the `veto` and `pibt` shields).
    pub agent_stops: usize,
    /// Mean vetoes of the robots' checker per agent-step.
    pub vetoes_per_agent_step: f64,
    /// Mean wall time of the policy per agent-step, microseconds.
    pub policy_us_per_agent_step: f64,
    /// Mean wall time of the simulator per agent-step, microseconds.
    pub sim_us_per_agent_step: f64,
    /// Mean wall time of the PIBT shield per agent-step, microseconds (part of the policy's).
    pub shield_us_per_agent_step: f64,
    /// Mean planner time of an expert, seconds.
    pub planner_s: f64,
    /// Episodes whose planner ran out of time (counted as failures).
    pub planner_timeouts: usize,
}

/// Groups rows into cells, in the order policies, blocks and team sizes first appear.
pub fn cells(rows: &[EpisodeRow]) -> Vec<CellSummary> {
    let mut keys: Vec<(String, String, usize)> = Vec::new();
    for row in rows {
        let key = (row.policy.clone(), row.block.clone(), row.agents);
        if !keys.contains(&key) {
            keys.push(key);
        }
    }
    keys.into_iter()
        .map(|(policy, block, agents)| {
            let all: Vec<&EpisodeRow> = rows
                .iter()
                .filter(|r| r.policy == policy && r.block == block && r.agents == agents)
                .collect();
            summarise(policy, block, agents, &all)
        })
        .collect()
}

fn summarise(policy: String, block: String, agents: usize, all: &[&EpisodeRow]) -> CellSummary {
    let counted: Vec<&&EpisodeRow> = all.iter().filter(|r| r.outcome.counts()).collect();
    let n = counted.len().max(1) as f64;
    let mean = |f: &dyn Fn(&EpisodeRow) -> f64| counted.iter().map(|r| f(r)).sum::<f64>() / n;
    let solved: Vec<f64> = counted.iter().filter(|r| r.success).map(|r| r.soc_ratio).collect();
    CellSummary {
        policy,
        block,
        agents,
        episodes: counted.len(),
        unsupported: all.len() - counted.len(),
        success_rate: mean(&|r| f64::from(u8::from(r.success))),
        arrival_rate: mean(&|r| r.arrival_rate),
        makespan: mean(&|r| r.makespan as f64),
        soc_ratio: (!solved.is_empty()).then(|| solved.iter().sum::<f64>() / solved.len() as f64),
        executed_collisions: counted.iter().map(|r| r.executed_collisions).sum(),
        agent_stops: counted.iter().map(|r| r.agent_stops).sum(),
        vetoes_per_agent_step: mean(&|r| r.vetoes_per_agent_step),
        policy_us_per_agent_step: mean(&|r| r.policy_us_per_agent_step),
        sim_us_per_agent_step: mean(&|r| r.sim_us_per_agent_step),
        shield_us_per_agent_step: mean(&|r| r.shield_us_per_agent_step),
        planner_s: mean(&|r| r.planner_s),
        planner_timeouts: counted
            .iter()
            .filter(|r| r.outcome == EpisodeOutcome::PlannerTimeout)
            .count(),
    }
}

/// Values in first-appearance order.
fn unique<T: PartialEq + Clone>(items: impl Iterator<Item = T>) -> Vec<T> {
    let mut out: Vec<T> = Vec::new();
    for item in items {
        if !out.contains(&item) {
            out.push(item);
        }
    }
    out
}

/// `summary.md`: the paper's layout, a block per map, a row per policy, a column per team size
/// with `SR / AR / MS`; then per block the sum of costs over its bound and the time per
/// agent-step, and the vetoes and the PIBT shield's time per agent-step; then the checks
/// (executed collisions, resolver stops under the `veto` and `pibt` shields, planner timeouts,
/// unsupported episodes).
pub fn markdown(suite: &str, cells: &[CellSummary]) -> String {
    let mut out = String::new();
    let policies = unique(cells.iter().map(|c| c.policy.clone()));
    let blocks = unique(cells.iter().map(|c| c.block.clone()));
    let _ = writeln!(out, "# Evaluation of suite `{suite}`\n");
    let _ = writeln!(
        out,
        "Each cell: SR / AR / MS (success rate, arrival rate, mean makespan; a failure counts the step \
         limit). Second table: mean sum of costs over its lower bound on the solved episodes · wall time \
         of policy + simulator per agent-step. Third table: vetoes per agent-step · wall time of the PIBT \
         shield per agent-step (part of the policy's).\n"
    );
    for block in &blocks {
        let teams = unique(cells.iter().filter(|c| &c.block == block).map(|c| c.agents));
        let cell = |policy: &str, agents: usize| {
            cells
                .iter()
                .find(|c| c.policy == policy && &c.block == block && c.agents == agents)
                .map(|c| (c.episodes > 0).then_some(c))
        };
        let episodes = cells
            .iter()
            .filter(|c| &c.block == block)
            .map(|c| c.episodes + c.unsupported)
            .max()
            .unwrap_or(0);
        let _ = writeln!(out, "## {block} ({episodes} instances per cell)\n");
        table(&mut out, &policies, &teams, &cell, |c| {
            format!("{:.2} / {:.2} / {:.1}", c.success_rate, c.arrival_rate, c.makespan)
        });
        table(&mut out, &policies, &teams, &cell, |c| {
            let soc = c.soc_ratio.map_or_else(|| "–".to_owned(), |r| format!("{r:.2}"));
            format!("{soc} · {:.2} µs", c.policy_us_per_agent_step + c.sim_us_per_agent_step)
        });
        table(&mut out, &policies, &teams, &cell, |c| {
            format!("{:.3} · {:.3} µs", c.vetoes_per_agent_step, c.shield_us_per_agent_step)
        });
    }
    checks(&mut out, cells);
    out
}

/// A table of a row per policy and a column per team size; `cell` gives `None` where the policy
/// has no such cell, `Some(None)` where it could run none of its episodes (`n/a`).
fn table<'a>(
    out: &mut String,
    policies: &[String],
    teams: &[usize],
    cell: &dyn Fn(&str, usize) -> Option<Option<&'a CellSummary>>,
    text: impl Fn(&CellSummary) -> String,
) {
    header(out, teams);
    for policy in policies {
        let _ = write!(out, "| `{policy}` |");
        for &agents in teams {
            match cell(policy, agents) {
                Some(Some(c)) => {
                    let _ = write!(out, " {} |", text(c));
                }
                Some(None) => out.push_str(" n/a |"),
                None => out.push_str(" |"),
            }
        }
        out.push('\n');
    }
    out.push('\n');
}

/// The header rows of a [`table`].
fn header(out: &mut String, teams: &[usize]) {
    out.push_str("| policy |");
    for agents in teams {
        let _ = write!(out, " {agents} agents |");
    }
    out.push_str("\n|---|");
    for _ in teams {
        out.push_str("---:|");
    }
    out.push('\n');
}

/// The checks section of `summary.md`.
fn checks(out: &mut String, cells: &[CellSummary]) {
    out.push_str("## Checks\n\n");
    let collisions: usize = cells.iter().map(|c| c.executed_collisions).sum();
    if collisions == 0 {
        out.push_str("- Executed collisions: 0.\n");
    } else {
        let _ = writeln!(
            out,
            "- **BUG: {collisions} executed collisions** (the simulator's resolver let agents collide)."
        );
    }
    for c in cells.iter().filter(|c| shielded(&c.policy) && c.agent_stops > 0) {
        let _ = writeln!(
            out,
            "- **BUG: `{}` on {} with {} agents: the simulator had to stop {} collisions** that the \
             shield let through.",
            c.policy, c.block, c.agents, c.agent_stops
        );
    }
    for c in cells.iter().filter(|c| c.planner_timeouts > 0) {
        let _ = writeln!(
            out,
            "- `{}` on {} with {} agents: {} planner timeouts (counted as failures); mean planner time {:.2} s.",
            c.policy, c.block, c.agents, c.planner_timeouts, c.planner_s
        );
    }
    for c in cells.iter().filter(|c| c.unsupported > 0) {
        let _ = writeln!(
            out,
            "- `{}` on {} with {} agents: {} episodes the policy cannot run (see `note` in episodes.csv).",
            c.policy, c.block, c.agents, c.unsupported
        );
    }
}

/// The shield of a row's policy, from its label.
fn shield_of(label: &str) -> Option<Shield> {
    PolicySpec::parse(label).ok().and_then(|spec| spec.shield())
}

/// Whether a row's shield must stop every collision itself (`veto` and `pibt`).
fn shielded(label: &str) -> bool {
    matches!(shield_of(label), Some(Shield::Veto | Shield::Pibt))
}
