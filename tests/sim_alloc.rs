//! A simulator step allocates nothing: counted with a global allocator over many steps.

use evasion::scenario::{Scenario, StrategyKind};
use evasion::sim::{Action, Env};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // Only this thread's allocations inside the measured window count.
        if COUNTING.with(|c| c.get()) {
            COUNT.with(|n| n.set(n.get() + 1));
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn steps_resets_and_observations_allocate_nothing() {
    for strategy in [
        StrategyKind::Pure,
        StrategyKind::Intercept,
        StrategyKind::Encircle,
        StrategyKind::Voronoi,
    ] {
        for n in [3, 8] {
            let mut s = Scenario::load("fast-3").unwrap().with_pursuers(n).unwrap();
            s.strategy = strategy;
            let mut env = Env::new(&s);
            let mut obs = vec![0.0f32; env.observation_size()];
            let mut seed = 0;
            COUNT.with(|c| c.set(0));
            COUNTING.with(|c| c.set(true));
            for i in 0..20_000usize {
                if env.is_done() {
                    seed += 1;
                    env.reset(seed);
                }
                env.step(Action::from_index(i % 5));
                env.observe(&mut obs);
            }
            COUNTING.with(|c| c.set(false));
            let count = COUNT.with(|c| c.get());
            assert!(seed > 5, "several episodes were played");
            assert_eq!(count, 0, "{strategy:?} n={n}: {count} allocations");
        }
    }
}
