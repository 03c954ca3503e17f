//! Slicing a step over many items (one sample of every pixel, one iteration of every chain) so
//! that a viewer can stop inside it: how far the step in progress has come, and what to run next.

/// The step in progress: `done` of `total` items have run it.
#[derive(Clone, Copy, Debug)]
pub struct Sweep {
    pub done: u32,
    pub total: u32,
}

/// What to run for a number of paths.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Slice {
    /// Whole steps of every item (at a step's start, when the paths cover at least one).
    Steps(u32),
    /// Items first..first + count of the step in progress.
    Items { first: u32, count: u32 },
}

impl Sweep {
    pub fn new(total: u32) -> Self {
        Sweep { done: 0, total }
    }

    /// What about `paths` paths (at least one item) should run next.
    pub fn plan(&self, paths: u32) -> Slice {
        if self.done == 0 && paths >= self.total {
            Slice::Steps(paths / self.total)
        } else {
            Slice::Items { first: self.done, count: paths.clamp(1, self.total - self.done) }
        }
    }

    /// Records that `count` more items ran; true when that completed the step.
    pub fn advance(&mut self, count: u32) -> bool {
        self.done += count;
        if self.done >= self.total {
            self.done = 0;
            return true;
        }
        false
    }

    /// The step in progress as a fraction.
    pub fn fraction(&self) -> f64 {
        self.done as f64 / self.total.max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slices_cover_each_step_once_whatever_their_size() {
        let mut s = Sweep::new(10);
        assert_eq!(s.plan(25), Slice::Steps(2));
        assert_eq!(s.plan(4), Slice::Items { first: 0, count: 4 });
        assert!(!s.advance(4));
        // Inside a step: never past its end, and at least one item.
        assert_eq!(s.plan(25), Slice::Items { first: 4, count: 6 });
        assert_eq!(s.plan(0), Slice::Items { first: 4, count: 1 });
        assert!((s.fraction() - 0.4).abs() < 1e-12);
        assert!(s.advance(6));
        assert_eq!(s.done, 0);
    }
}
