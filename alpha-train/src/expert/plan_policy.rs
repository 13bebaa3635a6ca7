//! [`PlanPolicy`]: replays a validated expert plan in the simulator.

use alpha_core::{Action, HostGrid};

use super::Plan;
use super::validate::{PlanError, action_labels, validate};
use crate::instance::Instance;
use crate::policy::{Policy, PolicyError};
use crate::sim::Simulator;

/// A policy that executes a plan: at simulator step `t` agent `i` takes `labels[t][i]` (see
/// [`action_labels`]), and waits once the plan has ended. A valid plan replayed from the
/// instance's starts reaches every goal with no blocked move.
#[derive(Debug, Clone)]
pub struct PlanPolicy {
    plan: Plan,
    labels: Vec<Vec<Action>>,
}

impl PlanPolicy {
    /// Validates `plan` against `instance` on `grid` and precomputes its labels.
    pub fn new(grid: &HostGrid, instance: &Instance, plan: Plan) -> Result<Self, PlanError> {
        validate(grid, instance, &plan)?;
        let labels = action_labels(&plan)?;
        Ok(PlanPolicy { plan, labels })
    }

    /// The plan being executed.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }
}

impl Policy for PlanPolicy {
    /// Fails if the simulator's team size differs from the plan's, or if its positions have
    /// left the plan (the plan is replayed from the instance's starts only).
    fn act(&mut self, sim: &Simulator, actions: &mut [Action]) -> Result<(), PolicyError> {
        let t = sim.steps();
        if actions.len() != self.plan.paths.len() || sim.positions().len() != self.plan.paths.len() {
            return Err(PolicyError::TeamSize {
                policy: self.plan.paths.len(),
                agents: sim.positions().len(),
                actions: actions.len(),
            });
        }
        for (i, (path, &cell)) in self.plan.paths.iter().zip(sim.positions()).enumerate() {
            let planned = path.get(t).or(path.last()).copied();
            if planned != Some(cell) {
                return Err(PolicyError::OffPlan {
                    step: t,
                    agent: i,
                    cell,
                    planned,
                });
            }
        }
        let row = self.labels.get(t);
        for (i, action) in actions.iter_mut().enumerate() {
            *action = row.and_then(|r| r.get(i)).copied().unwrap_or(Action::Wait);
        }
        Ok(())
    }
}
