//! The receding-horizon candidate search: a fixed list of plans, each holding one heading (or the
//! idle action) for a while, optionally a second heading for a while more, then `flee` to the
//! horizon. The list runs coarse to fine (single segments over 4 headings, then the 4 between
//! them, and so on; then two-segment plans in the same order), so a budget that cuts it short
//! has still tried every direction at the resolution it reached.

use super::config::CandidateConfig;
use super::rollout::{Move, Plan};
use super::search::Search;
use crate::sim::Vec2;

/// The number of headings tried at each level of refinement: 4, 8, ... up to `all` (fewer if
/// `all` is below 4).
fn levels(all: usize) -> impl Iterator<Item = usize> {
    std::iter::successors(Some(all.min(4)), move |&l| (l < all).then_some(l * 2))
}

/// Whether heading `i` of `all` is among the first `level` (every `all / level`-th).
fn in_level(i: usize, all: usize, level: usize) -> bool {
    i.is_multiple_of(all / level)
}

/// Whether heading `i` joins at `level` (it was not among the previous level's).
fn joins_at(i: usize, all: usize, level: usize) -> bool {
    in_level(i, all, level) && (level <= all.min(4) || !in_level(i, all, level / 2))
}

/// Decisions a segment that begins at step `from` holds for `k`: `k`, or with `aligned` up to
/// the next whole multiple of `k`.
fn hold(aligned: bool, from: u32, k: u32) -> u32 {
    if aligned {
        (from / k + 1) * k - from
    } else {
        k
    }
}

/// Rolls the list out, in order, until the search is done. With `aligned`, segments end on whole
/// multiples of their hold (in episode steps) rather than that many decisions after they begin:
/// a plan found now is in the next decision's list too (less its first step), so a search made
/// afresh at every decision keeps finding it (`teacher`).
pub(crate) fn search(s: &mut Search<'_>, c: &CandidateConfig, headings: &[Vec2], aligned: bool) {
    let now = s.now.step;
    let all = headings.len();
    let moves = |i: usize| Move::Heading(headings[i]);
    let first = |k: u32| hold(aligned, now, k);
    if c.idle {
        for &k in &c.hold_steps {
            s.consider(Plan::flee().then(now, Move::Idle, first(k)));
        }
    }
    for level in levels(all) {
        for i in (0..all).filter(|&i| joins_at(i, all, level)) {
            for &k in &c.hold_steps {
                if s.consider(Plan::flee().then(now, moves(i), first(k)))
                    .is_none()
                {
                    return;
                }
            }
        }
    }
    for level in levels(all) {
        for i in (0..all).filter(|&i| in_level(i, all, level)) {
            for j in (0..all).filter(|&j| in_level(j, all, level)) {
                if i == j || !(joins_at(i, all, level) || joins_at(j, all, level)) {
                    continue;
                }
                for &after in &c.second_after {
                    for &second in &c.second_hold_steps {
                        let k = first(after);
                        let plan = Plan::flee().then(now, moves(i), k).then(
                            now,
                            moves(j),
                            hold(aligned, now + k, second),
                        );
                        if s.consider(plan).is_none() {
                            return;
                        }
                    }
                }
            }
        }
    }
}

/// The candidates whose first segment holds heading `i` (`choices`): its single segments, then
/// its two-segment plans with every other heading second, coarse to fine, until the search is
/// done.
pub(crate) fn search_from(
    s: &mut Search<'_>,
    c: &CandidateConfig,
    headings: &[Vec2],
    aligned: bool,
    i: usize,
) {
    let now = s.now.step;
    let all = headings.len();
    let first = |k: u32| hold(aligned, now, k);
    let heading = Move::Heading(headings[i]);
    for &k in &c.hold_steps {
        if s.consider(Plan::flee().then(now, heading, first(k)))
            .is_none()
        {
            return;
        }
    }
    for level in levels(all) {
        for j in (0..all).filter(|&j| j != i && joins_at(j, all, level)) {
            for &after in &c.second_after {
                for &second in &c.second_hold_steps {
                    let k = first(after);
                    let plan = Plan::flee().then(now, heading, k).then(
                        now,
                        Move::Heading(headings[j]),
                        hold(aligned, now + k, second),
                    );
                    if s.consider(plan).is_none() {
                        return;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each heading joins once, at the coarsest level that has it; pairs are counted once each.
    #[test]
    fn every_heading_and_pair_is_listed_once() {
        for all in [1usize, 2, 4, 8, 32] {
            let mut joined = vec![0; all];
            let mut pairs = 0;
            for level in levels(all) {
                for (i, j) in joined.iter_mut().enumerate() {
                    *j += usize::from(joins_at(i, all, level));
                }
                for i in 0..all {
                    for j in 0..all {
                        let both = in_level(i, all, level) && in_level(j, all, level);
                        let new = joins_at(i, all, level) || joins_at(j, all, level);
                        pairs += usize::from(i != j && both && new);
                    }
                }
            }
            assert!(joined.iter().all(|&n| n == 1), "{all}: {joined:?}");
            assert_eq!(pairs, all * (all - 1), "{all}");
        }
        assert_eq!(levels(32).collect::<Vec<_>>(), [4, 8, 16, 32]);
        // The first four are the axes (0, 8, 16, 24 of 32), the next four the diagonals.
        let first: Vec<usize> = (0..32).filter(|&i| joins_at(i, 32, 4)).collect();
        assert_eq!(first, [0, 8, 16, 24]);
        let second: Vec<usize> = (0..32).filter(|&i| joins_at(i, 32, 8)).collect();
        assert_eq!(second, [4, 12, 20, 28]);
    }

    /// Aligned holds end on whole multiples: from step 13, a hold of 8 lasts 3 (to 16), of 1 one
    /// step, of 13 thirteen (to 26); unaligned, each lasts its own length.
    #[test]
    fn aligned_holds_end_on_multiples() {
        assert_eq!([8, 1, 13].map(|k| hold(true, 13, k)), [3, 1, 13]);
        assert_eq!([8, 1, 13].map(|k| hold(false, 13, k)), [8, 1, 13]);
        assert_eq!(hold(true, 16, 8), 8);
    }
}
