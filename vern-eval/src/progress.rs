//! A small text progress bar for the examples' long jobs (dataset generation, training,
//! evaluation). It writes to any [`std::io::Write`] the caller hands it (the examples give it
//! stderr), so library code never prints on its own.

use std::io::Write;
use std::time::Instant;

/// A progress bar: `label [#####.....] done/total  rate/s  eta`.
///
/// It redraws at most ten times a second, on one line (carriage return), and ends with a
/// newline when done. Write errors are ignored: a broken terminal must not stop the work.
///
/// # Examples
/// ```
/// let mut out = Vec::new();
/// let mut bar = vern_eval::progress::ProgressBar::new("tiles", 4);
/// for k in 1..=4 {
///     bar.set(k, &mut out);
/// }
/// let text = String::from_utf8(out).unwrap();
/// assert!(text.contains("4/4") && text.ends_with('\n'));
/// ```
#[derive(Clone, Debug)]
pub struct ProgressBar {
    label: String,
    total: usize,
    started: Instant,
    last_draw: Option<Instant>,
    finished: bool,
}

impl ProgressBar {
    /// A bar for `total` steps.
    pub fn new(label: impl Into<String>, total: usize) -> Self {
        Self {
            label: label.into(),
            total,
            started: Instant::now(),
            last_draw: None,
            finished: false,
        }
    }

    /// The number of steps the bar counts to.
    pub fn total(&self) -> usize {
        self.total
    }

    /// Records that `done` steps are complete and redraws when due.
    pub fn set(&mut self, done: usize, out: &mut impl Write) {
        let now = Instant::now();
        let last = done >= self.total;
        if self.finished
            || (!last
                && self
                    .last_draw
                    .is_some_and(|t| now.duration_since(t).as_secs_f64() < 0.1))
        {
            return;
        }
        self.last_draw = Some(now);
        let _ = out.write_all(self.line(done.min(self.total), now).as_bytes());
        if last {
            self.finished = true;
            let _ = out.write_all(b"\n");
        }
        let _ = out.flush();
    }

    fn line(&self, done: usize, now: Instant) -> String {
        const WIDTH: usize = 30;
        let frac = if self.total == 0 {
            1.0
        } else {
            done as f64 / self.total as f64
        };
        let filled = (frac * WIDTH as f64).round() as usize;
        let secs = now.duration_since(self.started).as_secs_f64();
        let rate = if secs > 0.0 { done as f64 / secs } else { 0.0 };
        let eta = if rate > 0.0 {
            (self.total - done) as f64 / rate
        } else {
            0.0
        };
        format!(
            "\r{} [{}{}] {}/{}  {:.1}/s  {}    ",
            self.label,
            "#".repeat(filled),
            ".".repeat(WIDTH - filled),
            done,
            self.total,
            rate,
            if done >= self.total {
                format!("{secs:.1} s")
            } else {
                format!("eta {eta:.0} s")
            }
        )
    }
}
