//! The DQN held towards a guide (`dqn.guide`, [`super::super::guide`]): installing the guide,
//! and its margin loss added to an update's gradient.

use super::*;
use crate::learn::dqn::guide::margin_loss;

impl Dqn {
    /// The guide (`dqn.guide`): a network of the same game, its outputs read through `head`,
    /// whose greedy choices the margin loss holds this learner towards from the next update on.
    pub fn set_guide(&mut self, net: QNet, head: QHead) -> Result<(), String> {
        let Some(config) = self.config.guide.clone() else {
            return Err("these settings have no [dqn.guide] table".into());
        };
        if net.n_inputs() != self.online.n_inputs()
            || head.outputs(Action::COUNT) != net.n_outputs()
        {
            return Err(format!(
                "the guide's network is {:?}, this learner observes {} numbers and chooses among {} actions",
                net.sizes(),
                self.online.n_inputs(),
                Action::COUNT
            ));
        }
        self.guide = Some(Guide::new(
            config,
            head,
            net,
            self.config.batch_size,
            Action::COUNT,
        ));
        Ok(())
    }

    /// The guide's margin loss (`super::guide`) on the batch the TD loss has just run on, its
    /// gradient added to dL/d(output): on Q itself for the plain head, spread evenly over an
    /// action's quantiles for the quantile head (Q is their mean).
    pub(super) fn add_guide_margin(&mut self) {
        let Some(guide) = &mut self.guide else {
            return;
        };
        let weight = guide.config().weight_at(self.env_steps);
        if weight == 0.0 {
            return;
        }
        let margin = guide.config().margin;
        let expert = guide.choose(self.batch.obs());
        let q = self
            .head
            .q_batch(self.online_ws.output(), &mut self.q_online);
        match self.head {
            QHead::Plain => {
                margin_loss(q, expert, margin, weight, self.d_q.as_mut());
            }
            QHead::Quantile(n) => {
                self.d_guide.fill(0.0);
                margin_loss(q, expert, margin, weight, self.d_guide.as_mut());
                let b = self.d_guide.ncols().min(q.ncols());
                for j in 0..b {
                    for a in 0..Action::COUNT {
                        let d = self.d_guide[(a, j)] / n as f32;
                        if d != 0.0 {
                            for i in 0..n {
                                self.d_output[(a * n + i, j)] += d;
                            }
                        }
                    }
                }
            }
            QHead::Dueling => unreachable!("dqn.guide is refused with a dueling head"),
        }
    }
}
