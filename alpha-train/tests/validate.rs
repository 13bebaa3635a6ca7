//! The plan validator: valid hand plans, one invalid plan per error, metrics, labels, and
//! replaying a plan in the simulator.

use alpha_core::{Action, Cell, HostGrid};
use alpha_train::episode::run_episode;
use alpha_train::expert::Plan;
use alpha_train::expert::plan_policy::PlanPolicy;
use alpha_train::expert::validate::{PlanError, PlanMetrics, action_labels, metrics, validate};
use alpha_train::instance::Instance;

mod common;
use common::grid_from;

/// ```text
/// ....
/// ..@.
/// ....
/// ```
fn grid() -> HostGrid {
    grid_from(&["....", "..@.", "...."])
}

fn path(cells: &[(u16, u16)]) -> Vec<Cell> {
    cells.iter().map(|&c| Cell::from(c)).collect()
}

fn plan(paths: &[&[(u16, u16)]]) -> Plan {
    Plan {
        paths: paths.iter().map(|p| path(p)).collect(),
    }
}

/// The instance a plan's first and last cells describe.
fn instance_of(plan: &Plan) -> Instance {
    Instance::new(
        &grid(),
        plan.paths.iter().map(|p| p[0]).collect(),
        plan.paths.iter().map(|p| *p.last().unwrap()).collect(),
    )
    .unwrap()
}

fn check(plan: &Plan) -> Result<(), PlanError> {
    validate(&grid(), &instance_of(plan), plan)
}

/// A leaves its goal (0,1) and comes back at t = 3; B arrives at t = 1; C detours round the
/// obstacle (4 steps where Manhattan says 2).
fn detour_plan() -> Plan {
    plan(&[
        &[(0, 0), (0, 1), (0, 0), (0, 1), (0, 1)],
        &[(2, 0), (2, 1), (2, 1), (2, 1), (2, 1)],
        &[(0, 2), (0, 3), (1, 3), (2, 3), (2, 2)],
    ])
}

/// Four agents rotating round the 2 × 2 block in the top-left corner.
fn rotation_plan() -> Plan {
    plan(&[
        &[(0, 0), (0, 1)],
        &[(0, 1), (1, 1)],
        &[(1, 1), (1, 0)],
        &[(1, 0), (0, 0)],
    ])
}

fn following_plan() -> Plan {
    plan(&[&[(0, 0), (0, 1), (0, 2)], &[(0, 1), (0, 2), (0, 3)]])
}

#[test]
fn valid_plans_pass() {
    let parallel = plan(&[&[(0, 0), (0, 1), (0, 2), (0, 3)], &[(2, 0), (2, 1), (2, 2), (2, 3)]]);
    for p in [parallel, detour_plan(), rotation_plan(), following_plan()] {
        assert_eq!(check(&p), Ok(()), "{p:?}");
    }
    // Single-cell paths (every agent already on its goal) and the empty team.
    assert_eq!(check(&plan(&[&[(0, 0)], &[(2, 3)]])), Ok(()));
    assert_eq!(check(&plan(&[])), Ok(()));
}

#[test]
fn following_is_valid() {
    assert_eq!(check(&following_plan()), Ok(()));
}

#[test]
fn vertex_conflict() {
    let p = plan(&[&[(0, 0), (0, 1), (1, 1)], &[(0, 2), (0, 1), (0, 0)]]);
    assert_eq!(
        check(&p),
        Err(PlanError::VertexConflict {
            first: 0,
            second: 1,
            time: 1,
            cell: Cell::new(0, 1)
        })
    );
}

#[test]
fn swap_conflict() {
    let p = plan(&[&[(2, 0), (2, 0), (2, 1)], &[(2, 1), (2, 1), (2, 0)]]);
    assert_eq!(
        check(&p),
        Err(PlanError::SwapConflict {
            first: 0,
            second: 1,
            time: 1,
            a: Cell::new(2, 0),
            b: Cell::new(2, 1)
        })
    );
}

#[test]
fn jump() {
    let p = plan(&[&[(0, 0), (0, 1), (1, 0)]]);
    assert_eq!(
        check(&p),
        Err(PlanError::Jump {
            agent: 0,
            time: 1,
            from: Cell::new(0, 1),
            to: Cell::new(1, 0)
        })
    );
}

#[test]
fn wrong_start_and_wrong_end() {
    let p = plan(&[&[(0, 0), (0, 1)], &[(2, 0), (2, 1)]]);
    let instance = Instance::new(&grid(), path(&[(0, 0), (2, 3)]), path(&[(0, 1), (2, 1)])).unwrap();
    assert_eq!(
        validate(&grid(), &instance, &p),
        Err(PlanError::WrongStart {
            agent: 1,
            cell: Cell::new(2, 0),
            start: Cell::new(2, 3)
        })
    );
    let instance = Instance::new(&grid(), path(&[(0, 0), (2, 0)]), path(&[(0, 3), (2, 1)])).unwrap();
    assert_eq!(
        validate(&grid(), &instance, &p),
        Err(PlanError::WrongEnd {
            agent: 0,
            cell: Cell::new(0, 1),
            goal: Cell::new(0, 3)
        })
    );
}

#[test]
fn obstacle_and_off_map() {
    let p = plan(&[&[(0, 2), (1, 2), (2, 2)]]);
    assert_eq!(
        check(&p),
        Err(PlanError::Obstacle {
            agent: 0,
            time: 1,
            cell: Cell::new(1, 2)
        })
    );
    let p = plan(&[&[(0, 3), (0, 4), (0, 3)]]);
    assert_eq!(
        check(&p),
        Err(PlanError::OffMap {
            agent: 0,
            time: 1,
            cell: Cell::new(0, 4)
        })
    );
}

#[test]
fn unequal_lengths_and_empty_path() {
    let p = plan(&[&[(0, 0), (0, 1)], &[(2, 0), (2, 1), (2, 2)]]);
    assert_eq!(
        check(&p),
        Err(PlanError::UnequalLength {
            agent: 1,
            len: 3,
            expected: 2
        })
    );
    let p = plan(&[&[(0, 0)], &[]]);
    let instance = Instance::new(&grid(), path(&[(0, 0), (2, 0)]), path(&[(0, 0), (2, 0)])).unwrap();
    assert_eq!(validate(&grid(), &instance, &p), Err(PlanError::EmptyPath { agent: 1 }));
}

#[test]
fn wrong_agent_count() {
    let p = plan(&[&[(0, 0), (0, 1)]]);
    let instance = Instance::new(&grid(), path(&[(0, 0), (2, 0)]), path(&[(0, 1), (2, 1)])).unwrap();
    assert_eq!(
        validate(&grid(), &instance, &p),
        Err(PlanError::AgentCount { agents: 2, paths: 1 })
    );
}

#[test]
fn metrics_count_the_last_arrival() {
    let p = detour_plan();
    assert_eq!(
        metrics(&grid(), &instance_of(&p), &p),
        Ok(PlanMetrics {
            sum_of_costs: 3 + 1 + 4,
            makespan: 4,
            soc_lower_bound: 1 + 1 + 4,
            makespan_lower_bound: 4,
        })
    );
    // Invalid plans are refused.
    let bad = plan(&[&[(0, 0), (0, 2)]]);
    assert!(metrics(&grid(), &instance_of(&bad), &bad).is_err());
}

#[test]
fn labels_round_trip() {
    let labels = action_labels(&following_plan()).unwrap();
    assert_eq!(
        labels,
        vec![vec![Action::Right, Action::Right], vec![Action::Right, Action::Right]]
    );
    for p in [detour_plan(), rotation_plan(), following_plan()] {
        let labels = action_labels(&p).unwrap();
        assert_eq!(labels.len(), p.paths[0].len() - 1);
        let mut state: Vec<Cell> = p.paths.iter().map(|path| path[0]).collect();
        let mut replayed = vec![state.clone()];
        for row in &labels {
            assert_eq!(row.len(), p.paths.len());
            state = state.iter().zip(row).map(|(c, a)| a.apply(*c).unwrap()).collect();
            replayed.push(state.clone());
        }
        for (i, path) in p.paths.iter().enumerate() {
            let agent: Vec<Cell> = replayed.iter().map(|s| s[i]).collect();
            assert_eq!(&agent, path);
        }
    }
    assert_eq!(action_labels(&plan(&[&[(0, 0)]])).unwrap(), Vec::<Vec<Action>>::new());
    assert!(matches!(
        action_labels(&plan(&[&[(0, 0), (1, 1)]])),
        Err(PlanError::Jump { agent: 0, time: 0, .. })
    ));
}

#[test]
fn plan_policy_reaches_every_goal_without_collisions() {
    for p in [detour_plan(), rotation_plan(), following_plan()] {
        let instance = instance_of(&p);
        let m = metrics(&grid(), &instance, &p).unwrap();
        let mut policy = PlanPolicy::new(&grid(), &instance, p.clone()).unwrap();
        let episode = run_episode(&grid(), &instance, &mut policy, 64, false).unwrap();
        assert!(episode.metrics.success, "{p:?}");
        assert_eq!(episode.metrics.attempted_collisions, 0);
        assert_eq!(episode.metrics.executed_collisions, 0);
        assert_eq!(episode.metrics.makespan, m.makespan);
    }
}

#[test]
fn plan_policy_refuses_invalid_plans() {
    let p = plan(&[&[(0, 0), (0, 1)], &[(0, 1), (0, 0)]]);
    assert!(matches!(
        PlanPolicy::new(&grid(), &instance_of(&p), p),
        Err(PlanError::SwapConflict { .. })
    ));
}
