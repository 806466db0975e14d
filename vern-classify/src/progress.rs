//! A small text progress bar for long jobs on the command line (training, dataset generation,
//! evaluation). It writes to any [`std::io::Write`] the caller hands it (the examples give it
//! stderr), so library code never prints on its own.

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// How a [`ProgressBar`] shows itself.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// One line redrawn in place (carriage return) at most ten times a second: for a terminal.
    Redraw,
    /// A line of its own when another tenth of the work is done, at most one every
    /// `every`, and the last one: for a log file or CI output, where a carriage return
    /// does not go back.
    Lines {
        /// The shortest time between two lines.
        every: Duration,
    },
}

impl Style {
    /// [`Style::Redraw`] when stderr is a terminal, else lines at most every 5 s.
    pub fn for_stderr() -> Self {
        if std::io::stderr().is_terminal() {
            Style::Redraw
        } else {
            Style::Lines {
                every: Duration::from_secs(5),
            }
        }
    }
}

/// A progress bar: `label [#####.....] done/total  rate/s  eta`.
///
/// Write errors are ignored: a broken terminal or a closed pipe must not stop the work.
///
/// # Examples
/// ```
/// use vern_classify::progress::{ProgressBar, Style};
/// let mut out = Vec::new();
/// let mut bar = ProgressBar::with_style("tiles", 4, Style::Redraw);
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
    style: Style,
    started: Instant,
    last_draw: Option<Instant>,
    /// The tenths of the work done at the last line ([`Style::Lines`]).
    last_tenth: usize,
    finished: bool,
}

impl ProgressBar {
    /// A bar for `total` steps, styled for stderr ([`Style::for_stderr`]).
    pub fn new(label: impl Into<String>, total: usize) -> Self {
        Self::with_style(label, total, Style::for_stderr())
    }

    /// A bar for `total` steps in `style`.
    pub fn with_style(label: impl Into<String>, total: usize, style: Style) -> Self {
        Self {
            label: label.into(),
            total,
            style,
            started: Instant::now(),
            last_draw: None,
            last_tenth: 0,
            finished: false,
        }
    }

    /// The number of steps the bar counts to.
    pub fn total(&self) -> usize {
        self.total
    }

    /// Records that `done` steps are complete and draws when due.
    pub fn set(&mut self, done: usize, out: &mut (impl Write + ?Sized)) {
        if self.finished {
            return;
        }
        let now = Instant::now();
        let last = done >= self.total;
        let since = self.last_draw.map(|t| now.duration_since(t));
        let due = match self.style {
            Style::Redraw => since.is_none_or(|d| d >= Duration::from_millis(100)),
            Style::Lines { every } => {
                let tenth = (10 * done.min(self.total))
                    .checked_div(self.total)
                    .unwrap_or(10);
                let more = tenth > self.last_tenth;
                if more && since.is_none_or(|d| d >= every) {
                    self.last_tenth = tenth;
                    true
                } else {
                    false
                }
            }
        };
        if !(last || due) {
            return;
        }
        self.last_draw = Some(now);
        let line = self.line(done.min(self.total), now);
        let _ = match self.style {
            Style::Redraw => write!(out, "\r{line}    "),
            Style::Lines { .. } => writeln!(out, "{line}"),
        };
        if last {
            self.finished = true;
            if self.style == Style::Redraw {
                let _ = out.write_all(b"\n");
            }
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
            "{} [{}{}] {}/{}  {:.1}/s  {}",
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_come_without_carriage_returns_a_tenth_at_a_time_and_at_the_end() {
        let mut out = Vec::new();
        let mut bar = ProgressBar::with_style(
            "trials",
            100,
            Style::Lines {
                every: Duration::ZERO,
            },
        );
        for k in 1..=100 {
            bar.set(k, &mut out);
        }
        let text = String::from_utf8(out).unwrap();
        assert!(!text.contains('\r'));
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 10, "{text}");
        assert!(lines[0].contains("10/100") && lines[9].contains("100/100"));
    }

    #[test]
    fn lines_wait_their_interval_but_the_last_one_always_comes() {
        let mut out = Vec::new();
        let mut bar = ProgressBar::with_style(
            "trials",
            10,
            Style::Lines {
                every: Duration::from_secs(3600),
            },
        );
        for k in 1..=10 {
            bar.set(k, &mut out);
        }
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 2, "{text}");
        assert!(lines[0].contains("1/10") && lines[1].contains("10/10"));
    }

    #[test]
    fn a_redrawn_bar_ends_with_one_newline() {
        let mut out = Vec::new();
        let mut bar = ProgressBar::with_style("tiles", 3, Style::Redraw);
        for k in 1..=3 {
            bar.set(k, &mut out);
        }
        bar.set(3, &mut out);
        let text = String::from_utf8(out).unwrap();
        assert!(text.starts_with('\r') && text.contains("3/3"));
        assert_eq!(text.matches('\n').count(), 1);
    }
}
