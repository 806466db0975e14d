//! How old an input is: by its stamp or by its arrival, decided once a topic.

use crate::msg::Time;
use crate::params::{Freshness, Rates};

/// How a topic's messages are dated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dating {
    /// By `header.stamp`, never later than the arrival.
    Stamp,
    /// By the node's clock when the message was taken.
    Arrival,
}

/// The latest accepted message of one input: when it counts as taken, and how often the
/// input went stale while the robot needed it (a missed deadline).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Received {
    dating: Option<Dating>,
    at: Option<f64>,
    stale: bool,
    missed: usize,
}

impl Received {
    /// A message stamped `stamp` was accepted at `now` (the node's clock, s).
    pub(crate) fn take(&mut self, stamp: Time, now: f64, rates: &Rates) {
        let dating = *self.dating.get_or_insert_with(|| decide(stamp, now, rates));
        self.at = Some(match dating {
            // A stamp from a clock that runs ahead must not keep a message fresh.
            Dating::Stamp => stamp.as_secs_f64().min(now),
            Dating::Arrival => now,
        });
    }

    /// The last message was refused: there is none until the next one.
    pub(crate) fn clear(&mut self) {
        self.at = None;
    }

    /// How old the last message is at `now`, `None` before the first.
    pub(crate) fn age(&self, now: f64) -> Option<f64> {
        self.at.map(|t| (now - t).max(0.0))
    }

    /// `Ok` while the last message is at most `limit` old at `now`; else its age (`None`:
    /// none yet). A change from fresh to stale counts as a missed deadline.
    pub(crate) fn check(&mut self, now: f64, limit: f64) -> Result<(), Option<f64>> {
        match self.age(now) {
            Some(a) if a <= limit => {
                self.stale = false;
                Ok(())
            }
            a => {
                if !self.stale && a.is_some() {
                    self.missed += 1;
                }
                self.stale = true;
                Err(a)
            }
        }
    }

    /// How the topic's messages are dated, once the first has come.
    pub(crate) fn dating(&self) -> Option<Dating> {
        self.dating
    }

    /// Times the input went stale while it was needed.
    pub(crate) fn missed(&self) -> usize {
        self.missed
    }
}

fn decide(stamp: Time, now: f64, rates: &Rates) -> Dating {
    match rates.freshness {
        Freshness::Stamp => Dating::Stamp,
        Freshness::Arrival => Dating::Arrival,
        Freshness::Auto => {
            let comparable =
                !stamp.is_zero() && (now - stamp.as_secs_f64()).abs() <= rates.max_clock_offset_s;
            if comparable {
                Dating::Stamp
            } else {
                Dating::Arrival
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const NOW: f64 = 1.8e9;

    fn at(t: f64) -> Time {
        Time::from_secs_f64(t)
    }

    #[test]
    fn a_lagging_stamp_is_old_and_a_stamp_ahead_is_no_newer_than_its_arrival() {
        let rates = Rates::default();
        let mut r = Received::default();
        r.take(at(NOW - 2.0), NOW, &rates);
        assert_eq!(r.dating(), Some(Dating::Stamp));
        assert!((r.age(NOW).unwrap() - 2.0).abs() < 1e-3);
        assert_eq!(r.check(NOW, 0.5).map_err(|a| a.is_some()), Err(true));
        assert_eq!(r.missed(), 1);
        // Still stale: the same period, not a second miss.
        assert!(r.check(NOW + 0.1, 0.5).is_err());
        assert_eq!(r.missed(), 1);
        r.take(at(NOW + 5.0), NOW + 1.0, &rates);
        assert!(r.check(NOW + 1.0, 0.5).is_ok());
        assert!((r.age(NOW + 1.4).unwrap() - 0.4).abs() < 1e-3);
        assert!(r.check(NOW + 1.6, 0.5).is_err());
        assert_eq!(r.missed(), 2);
    }

    #[test]
    fn zero_stamps_and_stamps_on_another_clock_are_dated_by_arrival() {
        let rates = Rates::default();
        for stamp in [Time::default(), at(120.0)] {
            let mut r = Received::default();
            r.take(stamp, NOW, &rates);
            assert_eq!(r.dating(), Some(Dating::Arrival), "{stamp:?}");
            assert_eq!(r.age(NOW + 0.2).map(|a| (a * 10.0).round()), Some(2.0));
        }
        // Forced: a zero stamp is as old as the epoch.
        let stamp = Rates {
            freshness: Freshness::Stamp,
            ..rates
        };
        let mut r = Received::default();
        r.take(Time::default(), NOW, &stamp);
        assert!(r.check(NOW, 0.5).is_err());
    }

    #[test]
    fn the_dating_is_decided_by_the_first_message() {
        let rates = Rates::default();
        let mut r = Received::default();
        r.take(at(NOW), NOW, &rates);
        // A later zero stamp on a topic dated by stamps is as old as the epoch: stale.
        r.take(Time::default(), NOW + 0.1, &rates);
        assert!(r.check(NOW + 0.1, 0.5).is_err());
        r.clear();
        assert_eq!(r.check(NOW, 0.5), Err(None));
    }
}
