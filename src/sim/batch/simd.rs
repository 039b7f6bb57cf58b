//! The choice of vector extension for the lane kernels: which extensions there are, which this
//! CPU has, and the copies of the point-mass kernel compiled for each.

use super::{BatchOutput, Job, LaneGroup};
use crate::sim::env::Action;

/// The vector extension the batched core's lane arithmetic runs on. The block step is compiled
/// once for each, and a batch takes the widest this CPU has: the same operations in the same order,
/// so the same results, in fewer instructions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VectorExtension {
    /// The target's baseline (SSE2 on x86-64).
    Portable,
    /// x86-64 AVX2.
    Avx2,
    /// x86-64 AVX-512 (foundation).
    Avx512,
}

/// [`BatchEnv::set_vector_extension`](super::BatchEnv::set_vector_extension) with an extension this CPU lacks.
#[derive(Debug, thiserror::Error)]
#[error("this CPU has no {}", .0.name())]
pub struct UnavailableExtension(pub VectorExtension);

impl VectorExtension {
    /// The widest extension this CPU has.
    pub fn best() -> VectorExtension {
        [VectorExtension::Avx512, VectorExtension::Avx2]
            .into_iter()
            .find(|e| e.is_available())
            .unwrap_or(VectorExtension::Portable)
    }

    /// Whether this CPU has the extension.
    pub fn is_available(self) -> bool {
        match self {
            VectorExtension::Portable => true,
            #[cfg(target_arch = "x86_64")]
            VectorExtension::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            VectorExtension::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            VectorExtension::Portable => "portable",
            VectorExtension::Avx2 => "avx2",
            VectorExtension::Avx512 => "avx512",
        }
    }
}

impl Job<'_> {
    /// Steps a contiguous run of lane groups; `actions` and `out` cover their real envs.
    pub(super) fn step_lanes(
        &self,
        groups: &mut [LaneGroup],
        actions: &[Action],
        out: BatchOutput<'_>,
    ) {
        match self.extension {
            // SAFETY: a batch only takes an extension this CPU has (`is_available`).
            #[cfg(target_arch = "x86_64")]
            VectorExtension::Avx512 => unsafe { self.step_lanes_avx512(groups, actions, out) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            VectorExtension::Avx2 => unsafe { self.step_lanes_avx2(groups, actions, out) },
            _ => self.step_lanes_portable(groups, actions, out),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn step_lanes_avx512(
        &self,
        groups: &mut [LaneGroup],
        actions: &[Action],
        out: BatchOutput<'_>,
    ) {
        self.step_lanes_portable(groups, actions, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn step_lanes_avx2(&self, groups: &mut [LaneGroup], actions: &[Action], out: BatchOutput<'_>) {
        self.step_lanes_portable(groups, actions, out)
    }
}
