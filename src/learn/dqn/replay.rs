//! Uniform experience replay (Mnih et al. 2015) as a fixed-capacity ring.
//!
//! Observations are stored flat (`capacity * obs_dim` floats for `obs` and
//! again for `next_obs`) so pushing and sampling are plain slice copies.
//! Only `terminated` is stored: a transition cut off by the time limit
//! (truncated) is still bootstrapped from its next observation, so for the
//! learner it is an ordinary non-terminal transition.

use faer::{Mat, MatRef};
use rand::Rng;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use thiserror::Error;

/// The largest replay capacity (transitions): about 3 GB at 8 pursuers. A config or checkpoint
/// asking for more is refused instead of failing to allocate.
pub const MAX_CAPACITY: usize = 10_000_000;

/// A replay snapshot whose parts do not fit together.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum ReplayError {
    /// Zero capacity or observation size.
    #[error("replay capacity and observation size must be positive (capacity {capacity}, obs_dim {obs_dim})")]
    Empty {
        /// Capacity given.
        capacity: usize,
        /// Observation size given.
        obs_dim: usize,
    },
    /// More transitions than capacity, or a write position outside the ring.
    #[error("replay snapshot holds {len} transitions with write position {head} in a ring of {capacity}")]
    Position {
        /// Stored transitions.
        len: usize,
        /// Next write slot.
        head: usize,
        /// Ring size.
        capacity: usize,
    },
    /// A capacity beyond [`MAX_CAPACITY`].
    #[error("replay capacity {capacity} exceeds the largest this build allows ({MAX_CAPACITY})")]
    TooLarge {
        /// Capacity given.
        capacity: usize,
    },
    /// A stored action that is not one of the game's.
    #[error("replay snapshot holds action {action}, the game has {count}")]
    Action {
        /// The action index found.
        action: u32,
        /// The number of actions.
        count: usize,
    },
    /// A stored column of the wrong length.
    #[error("replay snapshot field `{field}` has {got} values, expected {expected}")]
    FieldLength {
        /// Field name.
        field: &'static str,
        /// Length implied by the stored count.
        expected: usize,
        /// Length found.
        got: usize,
    },
    /// A stored observation or reward that is NaN or infinite.
    #[error("replay snapshot field `{field}` holds {value}, which no game gives")]
    NonFinite {
        /// Field name.
        field: &'static str,
        /// The first such value, as written.
        value: String,
    },
}

/// Fixed-capacity ring buffer of transitions `(s, a, r, s', terminated)`.
///
/// When full, each push overwrites the oldest transition. Serialises (only
/// its filled slots) for checkpoints; deserialising validates the parts.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayBuffer {
    capacity: usize,
    obs_dim: usize,
    /// Number of filled slots (`<= capacity`).
    len: usize,
    /// Slot the next push writes.
    head: usize,
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    actions: Vec<u32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
}

impl ReplayBuffer {
    /// An empty ring for `capacity` transitions of `obs_dim`-long
    /// observations. All storage is allocated here.
    ///
    /// # Panics
    /// If `capacity` or `obs_dim` is zero.
    pub fn new(capacity: usize, obs_dim: usize) -> Self {
        assert!(
            capacity > 0 && obs_dim > 0,
            "replay capacity and observation size must be positive"
        );
        Self {
            capacity,
            obs_dim,
            len: 0,
            head: 0,
            obs: vec![0.0; capacity * obs_dim],
            next_obs: vec![0.0; capacity * obs_dim],
            actions: vec![0; capacity],
            rewards: vec![0.0; capacity],
            terminated: vec![false; capacity],
        }
    }

    /// Maximum number of transitions held.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Observation length.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Number of transitions held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no transition has been pushed.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Stores one transition, overwriting the oldest when full, and returns the slot it went
    /// into. No allocation.
    ///
    /// `terminated` means the episode really ended at `next_obs` (capture,
    /// escape): its target does not bootstrap. Pass `false` for a time-limit
    /// cut-off.
    ///
    /// # Panics
    /// If an observation has the wrong length.
    pub fn push(
        &mut self,
        obs: &[f32],
        action: u32,
        reward: f32,
        next_obs: &[f32],
        terminated: bool,
    ) -> usize {
        assert_eq!(obs.len(), self.obs_dim, "obs length must equal obs_dim");
        assert_eq!(
            next_obs.len(),
            self.obs_dim,
            "next_obs length must equal obs_dim"
        );
        let slot = self.head;
        let span = slot * self.obs_dim..(slot + 1) * self.obs_dim;
        self.obs[span.clone()].copy_from_slice(obs);
        self.next_obs[span].copy_from_slice(next_obs);
        self.actions[slot] = action;
        self.rewards[slot] = reward;
        self.terminated[slot] = terminated;
        self.head = (slot + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
        slot
    }

    /// Transition in ring slot `slot` as `(obs, action, reward, next_obs, terminated)`.
    ///
    /// # Panics
    /// If `slot >= len()`.
    pub fn get(&self, slot: usize) -> (&[f32], u32, f32, &[f32], bool) {
        assert!(
            slot < self.len,
            "slot {slot} is not filled (len {})",
            self.len
        );
        let span = slot * self.obs_dim..(slot + 1) * self.obs_dim;
        (
            &self.obs[span.clone()],
            self.actions[slot],
            self.rewards[slot],
            &self.next_obs[span],
            self.terminated[slot],
        )
    }

    /// Fills `out` with `batch_size` transitions drawn uniformly, with
    /// replacement, from the filled slots, using `rng` (so a seeded rng gives
    /// the same batch every time). No allocation.
    ///
    /// # Panics
    /// If the buffer is empty, `batch_size > out.max_batch()`, or `out` was
    /// made for another observation size.
    pub fn sample_into(&self, rng: &mut impl Rng, batch_size: usize, out: &mut Batch) {
        assert!(self.len > 0, "cannot sample from an empty replay buffer");
        self.check_batch(batch_size, out);
        out.len = batch_size;
        for j in 0..batch_size {
            let slot = rng.random_range(0..self.len);
            self.copy_into(slot, j, out);
        }
    }

    /// Fills `out` with the transitions in `slots`, in order (prioritized replay picks the
    /// slots). No allocation.
    ///
    /// # Panics
    /// If a slot is not filled, there are more slots than `out.max_batch()`, or `out` was made
    /// for another observation size.
    pub fn gather_into(&self, slots: &[usize], out: &mut Batch) {
        self.check_batch(slots.len(), out);
        out.len = slots.len();
        for (j, &slot) in slots.iter().enumerate() {
            assert!(
                slot < self.len,
                "slot {slot} is not filled (len {})",
                self.len
            );
            self.copy_into(slot, j, out);
        }
    }

    fn check_batch(&self, batch_size: usize, out: &Batch) {
        assert_eq!(
            out.obs.nrows(),
            self.obs_dim,
            "batch made for another obs_dim"
        );
        assert!(
            batch_size <= out.max_batch(),
            "batch {batch_size} exceeds capacity {}",
            out.max_batch()
        );
    }

    /// Copies the transition in `slot` into column `j` of `out`.
    fn copy_into(&self, slot: usize, j: usize, out: &mut Batch) {
        let span = slot * self.obs_dim..(slot + 1) * self.obs_dim;
        out.obs
            .col_as_slice_mut(j)
            .copy_from_slice(&self.obs[span.clone()]);
        out.next_obs
            .col_as_slice_mut(j)
            .copy_from_slice(&self.next_obs[span]);
        out.actions[j] = self.actions[slot];
        out.rewards[j] = self.rewards[slot];
        out.terminated[j] = self.terminated[slot];
        out.indices[j] = slot;
    }
}

/// A sampled minibatch, preallocated for up to `max_batch` transitions.
/// Observations are laid out one sample per column, the MLP's input layout.
#[derive(Debug, Clone)]
pub struct Batch {
    len: usize,
    obs: Mat<f32>,
    next_obs: Mat<f32>,
    actions: Vec<u32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    indices: Vec<usize>,
}

impl Batch {
    /// Storage for up to `max_batch` transitions of `obs_dim`-long observations.
    pub fn new(obs_dim: usize, max_batch: usize) -> Self {
        Self {
            len: 0,
            obs: Mat::zeros(obs_dim, max_batch),
            next_obs: Mat::zeros(obs_dim, max_batch),
            actions: vec![0; max_batch],
            rewards: vec![0.0; max_batch],
            terminated: vec![false; max_batch],
            indices: vec![0; max_batch],
        }
    }

    /// Number of transitions in the last sample.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing has been sampled yet (or the last sample was empty).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Largest batch this storage holds.
    pub fn max_batch(&self) -> usize {
        self.actions.len()
    }

    /// Observations, `obs_dim x len`, one sample per column.
    pub fn obs(&self) -> MatRef<'_, f32> {
        self.obs.as_ref().subcols(0, self.len)
    }

    /// Next observations, `obs_dim x len`, one sample per column.
    pub fn next_obs(&self) -> MatRef<'_, f32> {
        self.next_obs.as_ref().subcols(0, self.len)
    }

    /// Actions taken.
    pub fn actions(&self) -> &[u32] {
        &self.actions[..self.len]
    }

    /// Rewards received.
    pub fn rewards(&self) -> &[f32] {
        &self.rewards[..self.len]
    }

    /// Whether each transition ended its episode (no bootstrapping).
    pub fn terminated(&self) -> &[bool] {
        &self.terminated[..self.len]
    }

    /// Ring slots the transitions came from.
    pub fn indices(&self) -> &[usize] {
        &self.indices[..self.len]
    }
}

/// Borrowed view written by `Serialize`: only the filled slots, so a
/// checkpoint of a young buffer stays small. Slots `0..len` are always the
/// filled ones (the ring fills from slot 0 and never empties).
#[derive(Serialize)]
struct ReplayView<'a> {
    capacity: usize,
    obs_dim: usize,
    head: usize,
    obs: &'a [f32],
    next_obs: &'a [f32],
    actions: &'a [u32],
    rewards: &'a [f32],
    terminated: &'a [bool],
}

/// Owned counterpart of [`ReplayView`] read by `Deserialize`.
#[derive(Deserialize)]
struct ReplaySnapshot {
    capacity: usize,
    obs_dim: usize,
    head: usize,
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    actions: Vec<u32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
}

impl Serialize for ReplayBuffer {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let filled = self.len * self.obs_dim;
        ReplayView {
            capacity: self.capacity,
            obs_dim: self.obs_dim,
            head: self.head,
            obs: &self.obs[..filled],
            next_obs: &self.next_obs[..filled],
            actions: &self.actions[..self.len],
            rewards: &self.rewards[..self.len],
            terminated: &self.terminated[..self.len],
        }
        .serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for ReplayBuffer {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let snapshot = ReplaySnapshot::deserialize(deserializer)?;
        ReplayBuffer::try_from(snapshot).map_err(serde::de::Error::custom)
    }
}

impl TryFrom<ReplaySnapshot> for ReplayBuffer {
    type Error = ReplayError;

    fn try_from(s: ReplaySnapshot) -> Result<Self, ReplayError> {
        let (capacity, obs_dim) = (s.capacity, s.obs_dim);
        if capacity == 0 || obs_dim == 0 {
            return Err(ReplayError::Empty { capacity, obs_dim });
        }
        if capacity > MAX_CAPACITY {
            return Err(ReplayError::TooLarge { capacity });
        }
        let count = crate::sim::Action::COUNT;
        if let Some(&action) = s.actions.iter().find(|&&a| a as usize >= count) {
            return Err(ReplayError::Action { action, count });
        }
        let len = s.actions.len();
        // A partly filled ring writes right after its last transition; a full
        // one may write anywhere.
        let head_ok = if len < capacity {
            s.head == len
        } else {
            s.head < capacity
        };
        if len > capacity || !head_ok {
            return Err(ReplayError::Position {
                len,
                head: s.head,
                capacity,
            });
        }
        for (field, got, expected) in [
            ("obs", s.obs.len(), len * obs_dim),
            ("next_obs", s.next_obs.len(), len * obs_dim),
            ("rewards", s.rewards.len(), len),
            ("terminated", s.terminated.len(), len),
        ] {
            if got != expected {
                return Err(ReplayError::FieldLength {
                    field,
                    expected,
                    got,
                });
            }
        }
        // The game's observations and rewards are finite; a NaN stored here would reach every
        // TD target it is sampled into.
        for (field, values) in [
            ("obs", &s.obs),
            ("next_obs", &s.next_obs),
            ("rewards", &s.rewards),
        ] {
            if let Some(v) = values.iter().find(|v| !v.is_finite()) {
                return Err(ReplayError::NonFinite {
                    field,
                    value: v.to_string(),
                });
            }
        }
        let mut buffer = ReplayBuffer::new(capacity, obs_dim);
        buffer.len = len;
        buffer.head = s.head;
        buffer.obs[..len * obs_dim].copy_from_slice(&s.obs);
        buffer.next_obs[..len * obs_dim].copy_from_slice(&s.next_obs);
        buffer.actions[..len].copy_from_slice(&s.actions);
        buffer.rewards[..len].copy_from_slice(&s.rewards);
        buffer.terminated[..len].copy_from_slice(&s.terminated);
        Ok(buffer)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Transition number `k`: obs (k, -k), next (k + 0.5, 0), action k % 3,
    /// reward 10 k, terminated every 4th.
    fn push_numbered(buffer: &mut ReplayBuffer, k: u32) {
        let x = k as f32;
        buffer.push(
            &[x, -x],
            k % 3,
            10.0 * x,
            &[x + 0.5, 0.0],
            k.is_multiple_of(4),
        );
    }

    #[test]
    fn ring_overwrites_oldest_when_full() {
        let mut buffer = ReplayBuffer::new(3, 2);
        assert!(buffer.is_empty());
        for k in 0..3 {
            push_numbered(&mut buffer, k);
        }
        assert_eq!(buffer.len(), 3);
        // The fourth and fifth transitions replace the first and second.
        push_numbered(&mut buffer, 3);
        push_numbered(&mut buffer, 4);
        assert_eq!(buffer.len(), 3);
        let stored: Vec<f32> = (0..3).map(|slot| buffer.get(slot).0[0]).collect();
        assert_eq!(stored, [3.0, 4.0, 2.0]);
        let (obs, action, reward, next, terminated) = buffer.get(1);
        assert_eq!(
            (obs, action, reward, next, terminated),
            (&[4.0, -4.0][..], 1, 40.0, &[4.5, 0.0][..], true)
        );
    }

    #[test]
    fn sampling_is_deterministic_for_a_seed_and_uses_filled_slots_only() {
        let mut buffer = ReplayBuffer::new(100, 2);
        for k in 0..7 {
            push_numbered(&mut buffer, k);
        }
        let mut a = Batch::new(2, 64);
        let mut b = Batch::new(2, 64);
        buffer.sample_into(&mut ChaCha8Rng::seed_from_u64(9), 64, &mut a);
        buffer.sample_into(&mut ChaCha8Rng::seed_from_u64(9), 64, &mut b);
        assert_eq!(a.indices(), b.indices());
        assert_eq!(a.obs().to_owned(), b.obs().to_owned());

        let mut c = Batch::new(2, 64);
        buffer.sample_into(&mut ChaCha8Rng::seed_from_u64(10), 64, &mut c);
        assert_ne!(a.indices(), c.indices());

        // Only the 7 filled slots of 100, and each row matches its slot.
        assert!(a.indices().iter().all(|&i| i < 7));
        let mut seen = [false; 7];
        for j in 0..a.len() {
            let k = a.indices()[j];
            seen[k] = true;
            let x = k as f32;
            assert_eq!((a.obs()[(0, j)], a.obs()[(1, j)]), (x, -x));
            assert_eq!(a.next_obs()[(0, j)], x + 0.5);
            assert_eq!(a.actions()[j], k as u32 % 3);
            assert_eq!(a.rewards()[j], 10.0 * x);
            assert_eq!(a.terminated()[j], k.is_multiple_of(4));
        }
        // 64 uniform draws over 7 slots miss one with probability < 1e-3.
        assert!(
            seen.iter().all(|&s| s),
            "uniform sampling should reach every slot"
        );
    }

    #[test]
    fn snapshot_roundtrips_partial_and_full_rings() {
        let mut buffer = ReplayBuffer::new(4, 2);
        for k in 0..3 {
            push_numbered(&mut buffer, k);
        }
        let json = serde_json::to_string(&buffer).unwrap();
        let restored: ReplayBuffer = serde_json::from_str(&json).unwrap();
        assert_eq!(restored, buffer);

        for k in 3..6 {
            push_numbered(&mut buffer, k);
        }
        let json = serde_json::to_string(&buffer).unwrap();
        let mut restored: ReplayBuffer = serde_json::from_str(&json).unwrap();
        assert_eq!(restored, buffer);
        // The restored ring keeps overwriting in the same order.
        push_numbered(&mut buffer, 6);
        push_numbered(&mut restored, 6);
        assert_eq!(restored, buffer);
    }

    #[test]
    fn inconsistent_snapshot_is_rejected() {
        let mut buffer = ReplayBuffer::new(4, 2);
        push_numbered(&mut buffer, 1);
        let json = serde_json::to_string(&buffer).unwrap();
        let broken = json.replace("\"head\":1", "\"head\":3");
        let err = serde_json::from_str::<ReplayBuffer>(&broken).unwrap_err();
        assert!(err.to_string().contains("write position 3"), "{err}");
        // Well-formed, but with a reward no game gives (bincode, as a checkpoint holds it).
        let mut snapshot: ReplaySnapshot =
            bincode::deserialize(&bincode::serialize(&buffer).unwrap()).unwrap();
        snapshot.rewards[0] = f32::NAN;
        assert_eq!(
            ReplayBuffer::try_from(snapshot).unwrap_err().to_string(),
            "replay snapshot field `rewards` holds NaN, which no game gives"
        );
    }
}
