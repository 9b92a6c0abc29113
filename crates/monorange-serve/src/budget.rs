//! The bytes of request bodies being received at once. A body takes its declared
//! length (or the largest body, when it declares none) from the budget before it is
//! read and gives it back when its request ends, so that the memory uploads can
//! hold is bounded however many connections send them, while a small upload is
//! never kept out by large ones still trickling in unless they fill the budget.

use std::sync::Arc;

use tokio::sync::{OwnedSemaphorePermit, Semaphore};

/// The budget's unit: a permit is a KiB, so that budgets of many GiB fit.
const UNIT_BYTES: usize = 1024;

#[derive(Debug)]
pub struct ByteBudget {
    units: Arc<Semaphore>,
    total_units: u32,
}

/// Bytes taken from the budget, given back when dropped.
#[derive(Debug)]
pub struct Taken(#[allow(dead_code)] OwnedSemaphorePermit);

impl ByteBudget {
    pub fn new(total_bytes: usize) -> ByteBudget {
        let total_units = u32::try_from(total_bytes.div_ceil(UNIT_BYTES).max(1)).unwrap_or(u32::MAX >> 3);
        ByteBudget {
            units: Arc::new(Semaphore::new(total_units as usize)),
            total_units,
        }
    }

    /// `bytes` taken at once, or `None` when the budget has not that many left.
    pub fn take(&self, bytes: usize) -> Option<Taken> {
        let units = u32::try_from(bytes.div_ceil(UNIT_BYTES).max(1))
            .unwrap_or(u32::MAX)
            .min(self.total_units);
        self.units.clone().try_acquire_many_owned(units).ok().map(Taken)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_come_back_when_dropped_and_small_bodies_fit_beside_large_ones() {
        let budget = ByteBudget::new(3 << 20);
        let large = budget.take(2 << 20).unwrap();
        assert!(budget.take(2 << 20).is_none(), "no room for a second large body");
        let small = budget.take(88).expect("a small body fits beside the large one");
        drop(large);
        assert!(budget.take(2 << 20).is_some());
        drop(small);
    }

    #[test]
    fn a_body_larger_than_the_whole_budget_takes_all_of_it() {
        let budget = ByteBudget::new(1 << 20);
        let all = budget.take(10 << 20).expect("the whole budget");
        assert!(budget.take(1).is_none());
        drop(all);
        assert!(budget.take(1).is_some());
    }
}
