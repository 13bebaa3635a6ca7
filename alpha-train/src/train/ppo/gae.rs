//! Generalised advantage estimation (Schulman et al., ICLR 2016) along one agent's trajectory.

/// One step of a trajectory: the reward received and the critic's value of the state it was
/// taken in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// The reward of the step.
    pub reward: f32,
    /// The critic's estimate V(s_t) of the state before it.
    pub value: f32,
}

/// The advantages and returns of a trajectory `steps`, with `bootstrap` the value of the state
/// after its last step: 0 when the episode ended there (every agent on its goal), V(s_T) when
/// the step limit cut it.
///
/// δ_t = r_t + γ V(s_{t+1}) − V(s_t), A_t = δ_t + γλ A_{t+1} (A_T = 0), and the return that
/// the critic learns is G_t = A_t + V(s_t). Computed in f64 from the last step back and rounded
/// to f32 once per output; with λ = 1 the returns are the discounted rewards plus γ^(T−t) times
/// the bootstrap.
pub fn advantages(steps: &[Step], bootstrap: f32, gamma: f64, lambda: f64) -> (Vec<f32>, Vec<f32>) {
    let mut advantages = vec![0.0; steps.len()];
    let mut returns = vec![0.0; steps.len()];
    let mut next_value = f64::from(bootstrap);
    let mut next_advantage = 0.0;
    for (t, step) in steps.iter().enumerate().rev() {
        let value = f64::from(step.value);
        let delta = f64::from(step.reward) + gamma * next_value - value;
        let advantage = delta + gamma * lambda * next_advantage;
        advantages[t] = advantage as f32;
        returns[t] = (advantage + value) as f32;
        next_value = value;
        next_advantage = advantage;
    }
    (advantages, returns)
}
