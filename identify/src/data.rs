//! Recordings: a CSV of time (s), current (A) and angle (deg), read by hand and checked
//! row by row. Every refusal names the line of the file it is about.
//!
//! Format: comma separated; blank lines and lines that start with `#` are skipped; the
//! first other line is the header. Column names are matched without regard to case,
//! surrounding spaces or double quotes; other columns are ignored. Accepted names:
//!
//! | quantity | names |
//! |---|---|
//! | time (s) | `time`, `t`, `time_s` |
//! | current (A) | `current`, `i`, `current_a`, `u` |
//! | angle (deg) | `angle`, `theta`, `angle_deg`, `theta_deg` |
//! | angle (rad), converted to deg | `angle_rad`, `theta_rad` |
//!
//! Checks, in this order, each naming the line: the header has the three columns; every
//! row has a finite number in each of them; time increases; the current lies in
//! [0, i_max]; the steps are even (each within a relative tolerance, 1e-6 by default,
//! of the median step); and an angle declared in degrees does not look like radians:
//! if the current stays at or above [`HARD_CURRENT`] for [`HARD_SECONDS`] in a row (which
//! heats the wire through its transformation and flexes the finger by tens of degrees)
//! while no |angle| reaches [`RADIAN_LIMIT`], the column is refused.

use std::path::Path;

/// Current (A) that, held long enough, heats the wire well past its austenite finish.
pub const HARD_CURRENT: f64 = 0.2;
/// How long (s) the current must stay at or above [`HARD_CURRENT`] to count as driving
/// the plant hard (about two thermal time constants).
pub const HARD_SECONDS: f64 = 2.0;
/// Below this largest |angle|, a hard-driven recording declared in degrees is taken for
/// radians (the finger's full travel, about 51°, is 0.89 rad).
pub const RADIAN_LIMIT: f64 = 1.2;
/// Rounding slack allowed on the current range (A).
pub const CURRENT_SLACK: f64 = 1e-9;

/// What a recording must satisfy.
#[derive(Clone, Copy, Debug)]
pub struct Checks {
    /// The current must lie in [0, i_max] (A).
    pub i_max: f64,
    /// Allowed deviation of each time step from the median step, relative.
    pub sampling_rtol: f64,
}

impl Default for Checks {
    fn default() -> Self {
        Checks {
            i_max: 0.4,
            sampling_rtol: 1e-6,
        }
    }
}

/// A checked, uniformly sampled recording.
#[derive(Clone, Debug, PartialEq)]
pub struct Recording {
    /// Where it came from (a file name), for messages.
    pub source: String,
    pub time: Vec<f64>,
    pub current: Vec<f64>,
    /// Degrees.
    pub angle: Vec<f64>,
    /// The line of the file each sample came from (1-based).
    pub lines: Vec<usize>,
    /// The sample time (s): the duration over the number of steps.
    pub ts: f64,
}

#[derive(Clone, Copy, PartialEq)]
enum Col {
    Time,
    Current,
    AngleDeg,
    AngleRad,
}

fn column(name: &str) -> Option<Col> {
    let n = name.trim().trim_matches('"').trim().to_ascii_lowercase();
    match n.as_str() {
        "time" | "t" | "time_s" => Some(Col::Time),
        "current" | "i" | "current_a" | "u" => Some(Col::Current),
        "angle" | "theta" | "angle_deg" | "theta_deg" => Some(Col::AngleDeg),
        "angle_rad" | "theta_rad" => Some(Col::AngleRad),
        _ => None,
    }
}

const NAMES: &str = "time (or t, time_s), current (or i, current_a, u) and angle in deg \
                     (or theta, angle_deg, theta_deg; angle_rad or theta_rad for radians)";

impl Recording {
    /// Read and check a CSV file.
    pub fn load(path: &Path, checks: &Checks) -> Result<Recording, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Recording::parse(&text, &path.display().to_string(), checks)
    }

    /// Parse and check CSV text; `source` names it in messages.
    pub fn parse(text: &str, source: &str, checks: &Checks) -> Result<Recording, String> {
        let err = |line: usize, msg: String| format!("{source}, line {line}: {msg}");
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let (hl, header) = lines
            .next()
            .ok_or_else(|| format!("{source}: no header and no data (the file is empty)"))?;
        let fields: Vec<&str> = header.split(',').collect();
        let mut idx: [Option<usize>; 3] = [None; 3];
        let mut radians = false;
        for (j, f) in fields.iter().enumerate() {
            let Some(c) = column(f) else { continue };
            let slot = match c {
                Col::Time => 0,
                Col::Current => 1,
                Col::AngleDeg | Col::AngleRad => 2,
            };
            if let Some(prev) = idx[slot] {
                return Err(err(
                    hl,
                    format!(
                        "the header names the same quantity twice (columns {} \"{}\" and {} \"{}\")",
                        prev + 1,
                        fields[prev].trim(),
                        j + 1,
                        f.trim()
                    ),
                ));
            }
            idx[slot] = Some(j);
            radians |= c == Col::AngleRad;
        }
        if idx.iter().any(Option::is_none) {
            let looks_numeric = fields.iter().all(|f| f.trim().parse::<f64>().is_ok());
            let missing: Vec<&str> = ["time", "current", "angle"]
                .iter()
                .zip(&idx)
                .filter(|(_, i)| i.is_none())
                .map(|(n, _)| *n)
                .collect();
            return Err(err(
                hl,
                if looks_numeric {
                    format!("this is data, not a header: the first line that is not a comment must name the columns {NAMES}")
                } else {
                    format!(
                        "the header \"{header}\" lacks the column(s) {}; the columns are {NAMES}",
                        missing.join(", ")
                    )
                },
            ));
        }
        let idx = idx.map(Option::unwrap);
        let need = idx.iter().max().unwrap() + 1;
        let what = ["time", "current", "angle"];
        let mut rec = Recording {
            source: source.to_owned(),
            time: Vec::new(),
            current: Vec::new(),
            angle: Vec::new(),
            lines: Vec::new(),
            ts: 0.0,
        };
        for (ln, line) in lines {
            let f: Vec<&str> = line.split(',').collect();
            if f.len() < need {
                return Err(err(
                    ln,
                    format!(
                        "missing value: {} field(s), but the header's columns need {need}",
                        f.len()
                    ),
                ));
            }
            let mut v = [0.0; 3];
            for q in 0..3 {
                let s = f[idx[q]].trim().trim_matches('"').trim();
                if s.is_empty() {
                    return Err(err(
                        ln,
                        format!("missing value: the {} field is empty", what[q]),
                    ));
                }
                let x: f64 = s
                    .parse()
                    .map_err(|_| err(ln, format!("{} = \"{s}\" is not a number", what[q])))?;
                if !x.is_finite() {
                    return Err(err(
                        ln,
                        format!("{} = {s}: every value must be a finite number", what[q]),
                    ));
                }
                v[q] = x;
            }
            let [t, i, a] = v;
            if let Some(&tp) = rec.time.last() {
                if t <= tp {
                    return Err(err(
                        ln,
                        format!(
                            "time {t} s does not increase (line {} is at {tp} s)",
                            rec.lines.last().unwrap()
                        ),
                    ));
                }
            }
            if !(-CURRENT_SLACK..=checks.i_max + CURRENT_SLACK).contains(&i) {
                return Err(err(
                    ln,
                    format!(
                        "current = {i} A is outside the plant's range [0, {}] A",
                        checks.i_max
                    ),
                ));
            }
            rec.time.push(t);
            rec.current.push(i.clamp(0.0, checks.i_max));
            rec.angle.push(if radians { a.to_degrees() } else { a });
            rec.lines.push(ln);
        }
        if rec.len() < 3 {
            return Err(format!(
                "{source}: {} data row(s): a recording needs at least 3",
                rec.len()
            ));
        }
        rec.check_sampling(checks.sampling_rtol)?;
        if !radians {
            rec.check_degrees()?;
        }
        Ok(rec)
    }

    fn check_sampling(&mut self, rtol: f64) -> Result<(), String> {
        let mut steps: Vec<f64> = self.time.windows(2).map(|w| w[1] - w[0]).collect();
        steps.sort_by(f64::total_cmp);
        let median = steps[steps.len() / 2];
        for k in 1..self.len() {
            let dt = self.time[k] - self.time[k - 1];
            if (dt - median).abs() > rtol * median {
                return Err(format!(
                    "{}, line {}: uneven sampling: the step from line {} is {dt} s, but the \
                     recording's median step is {median} s (tolerance {rtol} relative)",
                    self.source,
                    self.lines[k],
                    self.lines[k - 1]
                ));
            }
        }
        self.ts = (self.time[self.len() - 1] - self.time[0]) / (self.len() - 1) as f64;
        Ok(())
    }

    fn check_degrees(&self) -> Result<(), String> {
        let need = (HARD_SECONDS / self.ts).round() as usize;
        let mut run = 0usize;
        let mut hard_at = None;
        for k in 0..self.len() {
            run = if self.current[k] >= HARD_CURRENT {
                run + 1
            } else {
                0
            };
            if run > need {
                hard_at = Some(k);
                break;
            }
        }
        let Some(k) = hard_at else { return Ok(()) };
        let (kmax, amax) = self
            .angle
            .iter()
            .enumerate()
            .map(|(j, a)| (j, a.abs()))
            .fold((0, 0.0), |b, x| if x.1 > b.1 { x } else { b });
        if amax < RADIAN_LIMIT {
            return Err(format!(
                "{}, line {}: the angle looks like radians, not degrees: by this line the current \
                 has been at or above {HARD_CURRENT} A for {HARD_SECONDS} s, which flexes the finger \
                 by tens of degrees, yet the largest |angle| is {amax} (line {}), below {RADIAN_LIMIT}. \
                 Give the angle in degrees, or name the column angle_rad",
                self.source, self.lines[k], self.lines[kmax]
            ));
        }
        Ok(())
    }

    /// A recording from columns already in memory (lines numbered as in [`Recording::to_csv`]).
    pub fn from_columns(
        source: &str,
        time: Vec<f64>,
        current: Vec<f64>,
        angle: Vec<f64>,
    ) -> Recording {
        let n = time.len();
        let ts = if n > 1 {
            (time[n - 1] - time[0]) / (n - 1) as f64
        } else {
            0.0
        };
        Recording {
            source: source.to_owned(),
            lines: (2..n + 2).collect(),
            time,
            current,
            angle,
            ts,
        }
    }

    pub fn len(&self) -> usize {
        self.time.len()
    }

    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// Duration from the first to the last sample (s).
    pub fn duration(&self) -> f64 {
        self.time[self.len() - 1] - self.time[0]
    }

    /// Refuse a recording shorter than `min` seconds, naming its last line.
    pub fn require_duration(&self, min: f64, what: &str) -> Result<(), String> {
        let d = self.duration();
        if d < min {
            return Err(format!(
                "{}, line {} (the last row): the run lasts {d} s, too short for {what}: it needs at least {min} s",
                self.source,
                self.lines[self.len() - 1]
            ));
        }
        Ok(())
    }

    /// The recording as CSV text with `# ` comment lines first.
    pub fn to_csv(&self, comments: &[&str]) -> String {
        let mut s = String::new();
        for c in comments {
            s.push_str("# ");
            s.push_str(c);
            s.push('\n');
        }
        s.push_str("time,current,angle\n");
        for k in 0..self.len() {
            s.push_str(&format!(
                "{},{},{}\n",
                self.time[k], self.current[k], self.angle[k]
            ));
        }
        s
    }
}
