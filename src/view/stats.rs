//! Live statistics of the viewer's frames: the last frame's numbers and a rolling window of GPU
//! times (timestamp queries; wall time where the adapter has none) for the side panel's plot.

use crate::backend::Frame;
use std::collections::VecDeque;

/// Frames the rolling plot holds.
pub const HISTORY: usize = 300;

/// What one displayed frame cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameStats {
    pub width: u32,
    pub height: u32,
    /// 1 at full resolution, else the preview's divisor of each side.
    pub divisor: u32,
    pub gpu_ms: Option<f64>,
    pub wall_ms: f64,
    pub samples: u64,
    pub rays: u64,
    pub terminated: u64,
    /// Skip-structure build time, when this frame rebuilt it.
    pub skip_build_ms: Option<f64>,
}

impl FrameStats {
    pub fn of(f: &Frame, divisor: u32) -> FrameStats {
        FrameStats {
            width: f.width,
            height: f.height,
            divisor,
            gpu_ms: f.gpu_time_ms,
            wall_ms: f.wall_time_ms,
            samples: f.counters.samples,
            rays: f.counters.rays,
            terminated: f.counters.terminated,
            skip_build_ms: f.skip_build_ms,
        }
    }

    /// GPU time where measured, else wall time.
    pub fn ms(&self) -> f64 {
        self.gpu_ms.unwrap_or(self.wall_ms)
    }
}

#[derive(Debug, Default)]
pub struct Stats {
    pub last: Option<FrameStats>,
    /// The last full-resolution frame (the preview rule's estimate).
    pub last_full: Option<FrameStats>,
    /// The last skip-structure rebuild: build time in ms.
    pub last_skip_build_ms: Option<f64>,
    pub history: VecDeque<f64>,
    pub frames: u64,
}

impl Stats {
    pub fn push(&mut self, s: FrameStats) {
        if s.divisor == 1 {
            self.last_full = Some(s);
        }
        if s.skip_build_ms.is_some() {
            self.last_skip_build_ms = s.skip_build_ms;
        }
        self.last = Some(s);
        self.frames += 1;
        if self.history.len() == HISTORY {
            self.history.pop_front();
        }
        self.history.push_back(s.ms());
    }
}

/// The preview rule's frame budget: while the user interacts, frames should take at most this.
pub const INTERACTIVE_BUDGET_MS: f64 = 50.0;
/// Input is "interacting" until this long after the last camera or TF gesture.
pub const SETTLE_MS: u64 = 250;
/// Largest preview divisor of each side (1/64 of the pixels).
pub const MAX_DIVISOR: u32 = 8;

/// The preview rule: while interacting, each side of the image is divided by the smallest
/// power of two `d <= MAX_DIVISOR` for which the last full-resolution frame's time (GPU ms from
/// timestamp queries, else wall ms) over `d^2` fits `INTERACTIVE_BUDGET_MS` (a fast adapter
/// keeps d = 1); at rest, d = 1.
pub fn preview_divisor(last_full_ms: Option<f64>, interacting: bool) -> u32 {
    let Some(t) = last_full_ms.filter(|_| interacting) else { return 1 };
    let mut d = 1;
    while d < MAX_DIVISOR && t / (d * d) as f64 > INTERACTIVE_BUDGET_MS {
        d *= 2;
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_preview_divisor_fits_the_budget_or_stops_at_the_largest() {
        assert_eq!(preview_divisor(Some(400.0), false), 1);
        assert_eq!(preview_divisor(None, true), 1);
        assert_eq!(preview_divisor(Some(20.0), true), 1);
        assert_eq!(preview_divisor(Some(150.0), true), 2);
        assert_eq!(preview_divisor(Some(800.0), true), 4);
        assert_eq!(preview_divisor(Some(1e6), true), MAX_DIVISOR);
    }
}
