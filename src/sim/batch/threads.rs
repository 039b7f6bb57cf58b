//! A batched step split over threads: contiguous chunks of whole units (lane groups, or robot
//! games), the calling thread stepping the first and the batch's rayon pool the others.

use super::{BatchOutput, Games, Job};
use crate::sim::env::Action;

/// Steps every game with its action on `threads` threads (the calling one and `pool`'s), writing
/// the results into `out`.
pub(super) fn step_shared(
    pool: &rayon::ThreadPool,
    threads: usize,
    games: &mut Games,
    job: &Job<'_>,
    actions: &[Action],
    out: BatchOutput<'_>,
) {
    let (n, size) = (actions.len(), job.size);
    // Contiguous chunks of whole units (lane groups, or robot games), one per thread: the
    // calling thread steps the first while the pool's threads step the others, so a round
    // waits for no wake-up of its own.
    let unit = games.unit();
    let units_per_thread = n.div_ceil(unit).div_ceil(threads);
    let envs = units_per_thread * unit;
    let chunks = out
        .observations
        .chunks_mut(envs * size)
        .zip(out.rewards.chunks_mut(envs))
        .zip(out.terminated.chunks_mut(envs))
        .zip(out.truncated.chunks_mut(envs))
        .zip(out.outcomes.chunks_mut(envs))
        .zip(actions.chunks(envs))
        .map(
            |(((((observations, rewards), terminated), truncated), outcomes), actions)| {
                let out = BatchOutput {
                    observations,
                    rewards,
                    terminated,
                    truncated,
                    outcomes,
                };
                (actions, out)
            },
        );
    match games {
        Games::Blocks(groups) => share_out(pool, groups, units_per_thread, chunks, |g, a, o| {
            job.step_lanes(g, a, o)
        }),
        Games::Robots(slots) => share_out(pool, slots, envs, chunks, |g, a, o| {
            job.step_robots(g, a, o)
        }),
    }
}

/// Steps `units` in chunks of `per_chunk`, each with its actions and output rows from `outputs`:
/// the calling thread the first chunk, `pool` the others at the same time.
fn share_out<'a, T: Send>(
    pool: &rayon::ThreadPool,
    units: &'a mut [T],
    per_chunk: usize,
    outputs: impl Iterator<Item = (&'a [Action], BatchOutput<'a>)>,
    step: impl Fn(&mut [T], &[Action], BatchOutput<'_>) + Sync,
) {
    let mut work = units.chunks_mut(per_chunk).zip(outputs);
    let first = work.next();
    let step = &step;
    pool.in_place_scope(|s| {
        for (units, (actions, out)) in work {
            s.spawn(move |_| step(units, actions, out));
        }
        if let Some((units, (actions, out))) = first {
            step(units, actions, out);
        }
    });
}
