//! Replay of recorded readings from CSV: a pure parser and the replay state machine.
//!
//! # Format
//! A header, then one reading per row, columns separated by commas (spaces around
//! values are ignored):
//!
//! ```text
//! t_s,intensity        intensity
//! 0.0,1.25             1.25
//! 0.1,1.31             1.31
//! ```
//!
//! - With `t_s` (seconds from the start of the replay, finite, >= 0, non-decreasing),
//!   each row is published once, at its time after the node starts; the configured
//!   rate is not used.
//! - With `intensity` only, one row is published per period at the configured rate.
//!
//! Intensities must be finite numbers; a value `<= 0` parses but is skipped and counted
//! when it comes up (like a non-positive reading of any source). After the last row the
//! replay stops ([`AtEnd::Stop`]) or starts again ([`AtEnd::Loop`]; timed rows restart
//! one period after the last row's time).

use crate::config::AtEnd;

/// A parsed replay file.
#[derive(Debug, Clone, PartialEq)]
pub enum ReplayTrack {
    /// `t_s,intensity` rows: `(t_s, intensity)`, times non-decreasing.
    Timed(Vec<(f64, f64)>),
    /// `intensity` rows, played at the configured rate.
    Paced(Vec<f64>),
}

impl ReplayTrack {
    /// Number of rows.
    #[must_use]
    pub fn len(&self) -> usize {
        match self {
            ReplayTrack::Timed(r) => r.len(),
            ReplayTrack::Paced(r) => r.len(),
        }
    }

    /// Whether there are no rows (never true for a parsed track).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Why a replay CSV was refused. `line` is 1-based and counts the header as line 1.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReplayParseError {
    /// The header is not `t_s,intensity` or `intensity`.
    #[error("replay CSV header must be `t_s,intensity` or `intensity`, found `{found}`")]
    BadHeader {
        /// The header as read.
        found: String,
    },
    /// No data rows.
    #[error("replay CSV has no readings")]
    Empty,
    /// A row has the wrong number of fields or is not CSV.
    #[error("replay CSV line {line}: {reason}")]
    BadRow {
        /// Line number.
        line: u64,
        /// What is wrong.
        reason: String,
    },
    /// A field is not a finite number.
    #[error("replay CSV line {line}: {column} `{text}` is not a finite number")]
    BadNumber {
        /// Line number.
        line: u64,
        /// `t_s` or `intensity`.
        column: &'static str,
        /// The text found.
        text: String,
    },
    /// `t_s` is negative or smaller than the previous row's.
    #[error("replay CSV line {line}: t_s = {t_s} is negative or goes back in time")]
    TimeGoesBack {
        /// Line number.
        line: u64,
        /// The time found, seconds.
        t_s: f64,
    },
}

fn number(text: &str, line: u64, column: &'static str) -> Result<f64, ReplayParseError> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(ReplayParseError::BadNumber { line, column, text: text.to_owned() }),
    }
}

/// Parses replay CSV text (pure; see the module docs for the format).
///
/// # Errors
/// [`ReplayParseError`] for a bad header, no rows, a malformed row, a non-finite number
/// or a time going back.
///
/// ```
/// use sensor::replay::{parse_replay_csv, ReplayTrack};
/// let t = parse_replay_csv("t_s,intensity\n0,1.5\n0.5,2\n").unwrap();
/// assert_eq!(t, ReplayTrack::Timed(vec![(0.0, 1.5), (0.5, 2.0)]));
/// assert_eq!(parse_replay_csv("intensity\n3\n").unwrap(), ReplayTrack::Paced(vec![3.0]));
/// ```
pub fn parse_replay_csv(text: &str) -> Result<ReplayTrack, ReplayParseError> {
    let mut reader = csv::ReaderBuilder::new().trim(csv::Trim::All).has_headers(true).from_reader(text.as_bytes());
    let header = reader.headers().map_err(|e| ReplayParseError::BadRow { line: 1, reason: e.to_string() })?.clone();
    let fields: Vec<&str> = header.iter().collect();
    let timed = match fields.as_slice() {
        ["t_s", "intensity"] => true,
        ["intensity"] => false,
        _ => {
            return Err(ReplayParseError::BadHeader { found: fields.join(",") });
        }
    };
    let mut timed_rows = Vec::new();
    let mut paced_rows = Vec::new();
    let mut last_t = 0.0_f64;
    for record in reader.records() {
        let record = record.map_err(|e| ReplayParseError::BadRow {
            line: e.position().map_or(0, csv::Position::line),
            reason: e.to_string(),
        })?;
        let line = record.position().map_or(0, csv::Position::line);
        if timed {
            let t_s = number(&record[0], line, "t_s")?;
            let intensity = number(&record[1], line, "intensity")?;
            if t_s < last_t {
                return Err(ReplayParseError::TimeGoesBack { line, t_s });
            }
            last_t = t_s;
            timed_rows.push((t_s, intensity));
        } else {
            paced_rows.push(number(&record[0], line, "intensity")?);
        }
    }
    let track = if timed { ReplayTrack::Timed(timed_rows) } else { ReplayTrack::Paced(paced_rows) };
    if track.is_empty() {
        return Err(ReplayParseError::Empty);
    }
    Ok(track)
}

/// Plays a [`ReplayTrack`]: which row is due at a time, and when the next one is.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplaySource {
    track: ReplayTrack,
    at_end: AtEnd,
    period_s: f64,
    /// Index of the next row.
    next: usize,
    /// Start of the current pass, seconds since the run's start.
    pass_start_s: f64,
    /// Start of the next paced row, seconds since the run's start.
    paced_due_s: f64,
    finished: bool,
}

impl ReplaySource {
    /// A replay starting at time 0 of the run; `period_s` paces [`ReplayTrack::Paced`]
    /// rows and separates passes of a looping timed track.
    #[must_use]
    pub fn new(track: ReplayTrack, at_end: AtEnd, period_s: f64) -> Self {
        let finished = track.is_empty();
        ReplaySource { track, at_end, period_s, next: 0, pass_start_s: 0.0, paced_due_s: 0.0, finished }
    }

    /// When the next row is due, seconds since the run's start; `None` once a stopping
    /// replay has played its last row.
    #[must_use]
    pub fn next_due_s(&self) -> Option<f64> {
        if self.finished {
            return None;
        }
        Some(match &self.track {
            ReplayTrack::Timed(rows) => self.pass_start_s + rows[self.next].0,
            ReplayTrack::Paced(_) => self.paced_due_s,
        })
    }

    /// The next row's intensity if it is due at `now_s` (seconds since the run's start),
    /// advancing past it; `None` if nothing is due or the replay is finished. Call it
    /// until `None` to catch up after a stall (timed rows are never dropped; paced rows
    /// resume from `now_s` rather than bursting).
    ///
    /// ```
    /// use sensor::config::AtEnd;
    /// use sensor::replay::{ReplaySource, ReplayTrack};
    /// let mut r = ReplaySource::new(ReplayTrack::Timed(vec![(0.5, 2.0)]), AtEnd::Stop, 0.1);
    /// assert_eq!(r.next_reading(0.4), None);
    /// assert_eq!(r.next_reading(0.5), Some(2.0));
    /// assert_eq!(r.next_due_s(), None);
    /// ```
    pub fn next_reading(&mut self, now_s: f64) -> Option<f64> {
        let due = self.next_due_s()?;
        if now_s < due {
            return None;
        }
        let (value, last_time_s) = match &self.track {
            ReplayTrack::Timed(rows) => (rows[self.next].1, rows[rows.len() - 1].0),
            ReplayTrack::Paced(rows) => (rows[self.next], 0.0),
        };
        if let ReplayTrack::Paced(_) = self.track {
            // One period after this row's slot, or after now if we stalled for longer.
            self.paced_due_s = if now_s - due >= self.period_s { now_s + self.period_s } else { due + self.period_s };
        }
        self.next += 1;
        if self.next == self.track.len() {
            match self.at_end {
                AtEnd::Stop => self.finished = true,
                AtEnd::Loop => {
                    self.next = 0;
                    self.pass_start_s += last_time_s + self.period_s;
                }
            }
        }
        Some(value)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timed_csv_with_spaces_is_parsed() {
        let t = parse_replay_csv("t_s, intensity\n0.0, 1.25\n 0.1 ,1.31\n").unwrap();
        assert_eq!(t, ReplayTrack::Timed(vec![(0.0, 1.25), (0.1, 1.31)]));
    }

    #[test]
    fn paced_csv_is_parsed() {
        let t = parse_replay_csv("intensity\n1\n2\n3\n").unwrap();
        assert_eq!(t, ReplayTrack::Paced(vec![1.0, 2.0, 3.0]));
    }

    #[test]
    fn wrong_header_is_refused() {
        assert_eq!(
            parse_replay_csv("time,value\n0,1\n"),
            Err(ReplayParseError::BadHeader { found: "time,value".into() })
        );
    }

    #[test]
    fn header_only_is_empty() {
        assert_eq!(parse_replay_csv("t_s,intensity\n"), Err(ReplayParseError::Empty));
        assert!(matches!(parse_replay_csv(""), Err(ReplayParseError::BadHeader { .. })));
    }

    #[test]
    fn garbage_number_is_refused_with_its_line() {
        assert_eq!(
            parse_replay_csv("t_s,intensity\n0,1\n0.1,bright\n"),
            Err(ReplayParseError::BadNumber { line: 3, column: "intensity", text: "bright".into() })
        );
        assert!(matches!(parse_replay_csv("intensity\nnan\n"), Err(ReplayParseError::BadNumber { line: 2, .. })));
    }

    #[test]
    fn short_row_is_refused() {
        assert!(matches!(parse_replay_csv("t_s,intensity\n0,1\n0.1\n"), Err(ReplayParseError::BadRow { .. })));
    }

    #[test]
    fn time_going_back_is_refused() {
        assert_eq!(
            parse_replay_csv("t_s,intensity\n1,1\n0.5,1\n"),
            Err(ReplayParseError::TimeGoesBack { line: 3, t_s: 0.5 })
        );
        assert!(matches!(
            parse_replay_csv("t_s,intensity\n-1,1\n"),
            Err(ReplayParseError::TimeGoesBack { line: 2, .. })
        ));
    }

    #[test]
    fn non_positive_intensity_parses_and_is_left_to_the_core() {
        let t = parse_replay_csv("intensity\n0\n-1\n").unwrap();
        assert_eq!(t, ReplayTrack::Paced(vec![0.0, -1.0]));
    }

    #[test]
    fn timed_rows_come_out_at_their_times_and_stop() {
        let track = ReplayTrack::Timed(vec![(0.0, 1.0), (0.2, 2.0), (0.2, 3.0)]);
        let mut r = ReplaySource::new(track, AtEnd::Stop, 1.0);
        assert_eq!(r.next_due_s(), Some(0.0));
        assert_eq!(r.next_reading(0.0), Some(1.0));
        assert_eq!(r.next_reading(0.1), None);
        assert_eq!(r.next_due_s(), Some(0.2));
        // Two rows share t = 0.2 s: both are due.
        assert_eq!(r.next_reading(0.25), Some(2.0));
        assert_eq!(r.next_reading(0.25), Some(3.0));
        assert_eq!(r.next_reading(9.0), None);
        assert_eq!(r.next_due_s(), None);
    }

    #[test]
    fn looping_timed_track_restarts_one_period_after_its_last_row() {
        // Last row at 0.5 s, period 0.25 s: the second pass starts at 0.75 s.
        let track = ReplayTrack::Timed(vec![(0.0, 1.0), (0.5, 2.0)]);
        let mut r = ReplaySource::new(track, AtEnd::Loop, 0.25);
        assert_eq!(r.next_reading(0.0), Some(1.0));
        assert_eq!(r.next_reading(0.5), Some(2.0));
        assert_eq!(r.next_due_s(), Some(0.75));
        assert_eq!(r.next_reading(0.75), Some(1.0));
        assert_eq!(r.next_due_s(), Some(1.25));
    }

    #[test]
    fn paced_rows_come_one_per_period_and_loop() {
        let mut r = ReplaySource::new(ReplayTrack::Paced(vec![5.0, 6.0]), AtEnd::Loop, 0.5);
        assert_eq!(r.next_reading(0.0), Some(5.0));
        assert_eq!(r.next_reading(0.0), None);
        assert_eq!(r.next_due_s(), Some(0.5));
        assert_eq!(r.next_reading(0.5), Some(6.0));
        assert_eq!(r.next_reading(1.0), Some(5.0));
    }

    #[test]
    fn paced_rows_after_a_stall_resume_without_a_burst() {
        let mut r = ReplaySource::new(ReplayTrack::Paced(vec![1.0, 2.0, 3.0]), AtEnd::Stop, 0.1);
        assert_eq!(r.next_reading(0.0), Some(1.0));
        // Stalled until 1 s: one row now, the next one a period later.
        assert_eq!(r.next_reading(1.0), Some(2.0));
        assert_eq!(r.next_reading(1.0), None);
        assert_eq!(r.next_due_s(), Some(1.1));
    }
}
