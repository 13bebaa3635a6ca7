//! [`LabelStats`]: the label distribution of a set of samples, shared by `alpha data gen` and
//! `alpha data info`.

use alpha_core::Action;

use super::format::{Label, Sample};

/// Counts over samples: actions, agents on their goal, labels the robot cannot carry out, and
/// blocking labels.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LabelStats {
    /// Samples counted.
    pub samples: u64,
    /// Samples per expert action, indexed by [`Action::index`].
    pub actions: [u64; 5],
    /// Samples whose agent stands on its goal.
    pub on_goal: u64,
    /// Samples whose expert action is not in the valid-action mask.
    pub invalid: u64,
    /// Samples whose expert action follows another agent into the cell it leaves.
    pub follow: u64,
    /// Samples whose expert action steps back into the cell just left.
    pub back_step: u64,
    /// Samples the robot cannot carry out: invalid or follow ([`Label::executable`] false).
    pub not_executable: u64,
    /// Samples with a blocking label.
    pub blocking_labelled: u64,
    /// Samples whose blocking label is true.
    pub blocking_positive: u64,
}

impl LabelStats {
    /// Counts one sample's label; `on_goal` says whether its agent stands on its goal.
    pub fn add(&mut self, label: &Label, on_goal: bool) {
        self.samples += 1;
        self.actions[label.action.index()] += 1;
        self.on_goal += u64::from(on_goal);
        self.invalid += u64::from(!label.valid);
        self.follow += u64::from(label.follow);
        self.back_step += u64::from(label.back_step);
        self.not_executable += u64::from(!label.executable());
        self.blocking_labelled += u64::from(label.blocking.is_some());
        self.blocking_positive += u64::from(label.blocking == Some(true));
    }

    /// Counts one decoded sample.
    pub fn add_sample(&mut self, sample: &Sample) {
        self.add(&sample.label, sample.cell == sample.goal);
    }

    /// Adds the counts of `other`.
    pub fn merge(&mut self, other: &LabelStats) {
        self.samples += other.samples;
        for (a, b) in self.actions.iter_mut().zip(other.actions) {
            *a += b;
        }
        self.on_goal += other.on_goal;
        self.invalid += other.invalid;
        self.follow += other.follow;
        self.back_step += other.back_step;
        self.not_executable += other.not_executable;
        self.blocking_labelled += other.blocking_labelled;
        self.blocking_positive += other.blocking_positive;
    }

    /// Samples whose expert action is a move (not a wait).
    pub fn moves(&self) -> u64 {
        self.samples - self.actions[Action::Wait.index()]
    }

    /// The lines of a text report: action distribution, non-executable labels as fractions of
    /// the samples and of the moves, blocking labels.
    pub fn report(&self) -> Vec<String> {
        let pct = |n: u64, d: u64| 100.0 * n as f64 / d.max(1) as f64;
        let (s, m) = (self.samples, self.moves());
        let actions: Vec<String> = Action::ALL
            .iter()
            .map(|a| format!("{a:?} {:.1}%", pct(self.actions[a.index()], s)))
            .collect();
        vec![
            format!(
                "samples {s}  on goal {:.1}%  moves {:.1}%",
                pct(self.on_goal, s),
                pct(m, s)
            ),
            format!("expert actions: {}", actions.join("  ")),
            format!(
                "not executable by the robot: {:.2}% of samples ({:.2}% of moves): follow moves {:.2}% of moves, \
                 back-steps {:.2}% of moves, outside the valid-action mask {:.2}% of samples",
                pct(self.not_executable, s),
                pct(self.not_executable, m),
                pct(self.follow, m),
                pct(self.back_step, m),
                pct(self.invalid, s)
            ),
            format!(
                "blocking labels: {} samples ({:.1}%), {:.1}% of them blocking",
                self.blocking_labelled,
                pct(self.blocking_labelled, s),
                pct(self.blocking_positive, self.blocking_labelled)
            ),
        ]
    }
}
