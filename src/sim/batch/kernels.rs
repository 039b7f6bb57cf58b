//! The lane kernels of a batched step: a run of point-mass lane groups, or of robot games, stepped
//! with their actions and next-step autoresets, their results written into the caller's rows.

use super::{BatchOutput, Job, LaneGroup, Slot};
use crate::sim::block::{Stepped, Workspace};
use crate::sim::env::Action;
use crate::sim::lanes::WIDTH;

impl Job<'_> {
    #[inline(always)]
    pub(super) fn step_lanes_portable(
        &self,
        groups: &mut [LaneGroup],
        actions: &[Action],
        mut out: BatchOutput<'_>,
    ) {
        let mut scratch = self.rules.placeholder_state();
        let mut workspace = Workspace::new();
        for (g, lanes) in groups.iter_mut().enumerate() {
            let first = g * WIDTH;
            let real = actions.len().saturating_sub(first).min(WIDTH);
            let mut group_actions = [Action::Idle; WIDTH];
            group_actions[..real].copy_from_slice(&actions[first..first + real]);
            let Stepped { rewards, outcomes } = lanes.block.step(
                self.rules,
                self.strategy,
                self.weights,
                &group_actions,
                &mut workspace,
            );
            for (lane, outcome) in outcomes.into_iter().enumerate() {
                let i = first + lane;
                let stream = &mut lanes.streams[lane];
                if stream.needs_reset {
                    let seed = stream.next_episode();
                    lanes.reset_lane(self.rules, &mut scratch, lane, seed);
                    if lane < real {
                        out.put_reset(i);
                    }
                } else {
                    stream.needs_reset = outcome.is_some();
                    if lane < real {
                        out.put_step(i, rewards.0[lane], outcome);
                    }
                }
            }
            let rows = &mut out.observations[first * self.size..(first + real) * self.size];
            lanes.block.observe_rows(self.rules, rows, self.size, real);
        }
    }

    /// Steps a contiguous run of robot envs, one by one.
    pub(super) fn step_robots(
        &self,
        slots: &mut [Slot],
        actions: &[Action],
        mut out: BatchOutput<'_>,
    ) {
        let mut strategy = self.strategy;
        for (i, (slot, &action)) in slots.iter_mut().zip(actions).enumerate() {
            if slot.stream.needs_reset {
                let seed = slot.stream.next_episode();
                self.rules
                    .reset(&mut slot.state, Some(&mut slot.robots), seed);
                out.put_reset(i);
            } else {
                let r = self.rules.step(
                    &mut slot.state,
                    &mut strategy,
                    Some(&mut slot.robots),
                    action,
                    None,
                );
                slot.stream.needs_reset = r.terminated;
                out.put_step(i, r.reward.total, r.outcome);
            }
            let row = &mut out.observations[i * self.size..(i + 1) * self.size];
            self.rules.observe(&slot.state, row);
        }
    }
}
