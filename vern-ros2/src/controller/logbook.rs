//! The controller's log: bounded in lines and in text, and each kind of line on each input
//! rate-limited, so that nothing a peer sends makes the log grow faster than the clock.

use super::Input;

/// How loud a log line is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// Something the operator wants to know (a goal taken, reached).
    Info,
    /// Input refused or a cycle that could not plan.
    Warn,
}

/// A line for the node's log. The library prints nothing; the binary writes these to stderr.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LogLine {
    /// Its level.
    pub level: Level,
    /// The text.
    pub text: String,
}

/// The longest line kept, in characters.
pub const MAX_TEXT: usize = 320;
/// Lines kept until the node takes them; beyond, the oldest go and are counted.
const MAX_LINES: usize = 256;
/// Kinds of line tracked; every (input, kind) pair is a fixed name, so this is never reached
/// by the node's own kinds, and guards the bound.
const MAX_KINDS: usize = 128;

#[derive(Clone, Copy, Debug)]
struct Kind {
    input: Option<Input>,
    kind: &'static str,
    last: f64,
    since: usize,
}

/// Lines waiting for the node, with the rate limit of each kind.
#[derive(Clone, Debug, Default)]
pub(crate) struct LogBook {
    kinds: Vec<Kind>,
    lines: std::collections::VecDeque<LogLine>,
    lost: usize,
}

impl LogBook {
    /// A line of `kind` about `input` at `now`: logged the first time, then at most once in
    /// `repeat` seconds, with how many were held back. `text` is only made when logged.
    pub(crate) fn note(
        &mut self,
        level: Level,
        input: Option<Input>,
        kind: &'static str,
        now: f64,
        repeat: f64,
        text: impl FnOnce() -> String,
    ) {
        let found = self
            .kinds
            .iter()
            .position(|k| k.input == input && k.kind == kind);
        let line = match found {
            Some(i) => {
                let k = &mut self.kinds[i];
                k.since += 1;
                // A clock that went back starts the interval again rather than waiting.
                if now - k.last < repeat && now >= k.last {
                    return;
                }
                let held = k.since - 1;
                k.last = now;
                k.since = 0;
                if held > 0 {
                    format!("{} ({held} more like it since the last)", text())
                } else {
                    text()
                }
            }
            None if self.kinds.len() < MAX_KINDS => {
                self.kinds.push(Kind {
                    input,
                    kind,
                    last: now,
                    since: 0,
                });
                text()
            }
            None => return,
        };
        self.push(level, line);
    }

    /// A line logged whatever came before (operator events the node bounds itself).
    pub(crate) fn push(&mut self, level: Level, mut text: String) {
        if let Some((i, _)) = text.char_indices().nth(MAX_TEXT) {
            text.truncate(i);
            text.push_str("...");
        }
        if self.lines.len() >= MAX_LINES {
            self.lines.pop_front();
            self.lost += 1;
        }
        self.lines.push_back(LogLine { level, text });
    }

    /// The lines since the last call (a note of those lost first, if any).
    pub(crate) fn take(&mut self) -> Vec<LogLine> {
        let mut out = Vec::with_capacity(self.lines.len() + 1);
        if self.lost > 0 {
            out.push(LogLine {
                level: Level::Warn,
                text: format!("{} log lines lost: the log was not read in time", self.lost),
            });
            self.lost = 0;
        }
        out.extend(self.lines.drain(..));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_kind_repeats_at_most_once_an_interval_with_its_count() {
        let mut book = LogBook::default();
        for k in 0..100 {
            let t = f64::from(k) * 0.1;
            book.note(
                Level::Warn,
                Some(Input::Points),
                "empty cloud",
                t,
                5.0,
                || "empty".into(),
            );
        }
        let lines = book.take();
        // At 0 s, and at 5 s with the 49 held back.
        assert_eq!(lines.len(), 2, "{lines:?}");
        assert!(lines[1].text.contains("49 more"), "{}", lines[1].text);
        // Another kind or input is logged at once.
        book.note(
            Level::Warn,
            Some(Input::Image),
            "empty cloud",
            9.9,
            5.0,
            || "x".into(),
        );
        book.note(Level::Warn, Some(Input::Points), "layout", 9.9, 5.0, || {
            "y".into()
        });
        assert_eq!(book.take().len(), 2);
    }

    #[test]
    fn lines_and_text_are_bounded() {
        let mut book = LogBook::default();
        for _ in 0..1000 {
            book.push(Level::Info, "z".repeat(100_000));
        }
        let lines = book.take();
        assert_eq!(lines.len(), MAX_LINES + 1);
        assert!(
            lines[0].text.contains("744 log lines lost"),
            "{}",
            lines[0].text
        );
        assert!(lines.iter().all(|l| l.text.chars().count() <= MAX_TEXT + 3));
        assert!(book.take().is_empty());
    }
}
