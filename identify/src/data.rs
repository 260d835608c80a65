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
//! | time (ms), converted to s | `time_ms`, `t_ms` |
//! | time (µs), converted to s | `time_us`, `t_us` |
//! | current (A) | `current`, `i`, `current_a`, `u` |
//! | angle (deg) | `angle`, `theta`, `angle_deg`, `theta_deg` |
//! | angle (rad), converted to deg | `angle_rad`, `theta_rad` |
//!
//! Checks, in this order, each naming the line: the header has the three columns; every
//! row has a finite number in each of them; time increases; the current lies in
//! [0, i_max] (with [`Checks::clip_negative`], small negative readings, a current
//! sensor's offset at 0 A, are set to 0 and reported); the steps are even (each within a
//! relative tolerance, 1e-6 by default, of the median step; with [`Checks::resample`],
//! jitter up to a quarter of the step is resampled onto the uniform grid and reported);
//! the sample time lies in [`Checks::ts_range`] (a 200 Hz-class rig samples every few
//! ms: a time column in ms under a seconds header gives Ts = 5 s, and is refused naming
//! that cause); and an angle declared in degrees does not look like radians:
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
/// Plausible sample times (s) of a rig like the project's (200 Hz, Ts = 5 ms): 0.1 ms
/// to 50 ms. Outside it the time column is almost surely in another unit, and the
/// identification filter (λ = 10 rad/s) no longer spans many samples.
pub const TS_RANGE: (f64, f64) = (1e-4, 0.05);
/// Largest timestamp jitter [`Checks::resample`] resamples, relative to the step: more
/// is a dropped or repeated sample, which interpolation would hide.
pub const RESAMPLE_MAX_JITTER: f64 = 0.25;

/// What a recording must satisfy.
#[derive(Clone, Copy, Debug)]
pub struct Checks {
    /// The current must lie in [0, i_max] (A).
    pub i_max: f64,
    /// Allowed deviation of each time step from the median step, relative.
    pub sampling_rtol: f64,
    /// Negative currents down to −clip_negative (A) are set to 0 (0: refused).
    pub clip_negative: f64,
    /// Resample uneven steps (jitter up to [`RESAMPLE_MAX_JITTER`] of the step) onto
    /// the uniform grid: the current held from the last sample, the angle interpolated.
    pub resample: bool,
    /// Accepted sample times (s), see [`TS_RANGE`].
    pub ts_range: (f64, f64),
}

impl Default for Checks {
    fn default() -> Self {
        Checks {
            i_max: 0.4,
            sampling_rtol: 1e-6,
            clip_negative: 0.0,
            resample: false,
            ts_range: TS_RANGE,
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
    /// What was done to the data on reading (clipping, resampling), for the report.
    pub notes: Vec<String>,
}

#[derive(Clone, Copy, PartialEq)]
enum Col {
    /// Seconds per unit of the column.
    Time(f64),
    Current,
    AngleDeg,
    AngleRad,
}

fn column(name: &str) -> Option<Col> {
    let n = name.trim().trim_matches('"').trim().to_ascii_lowercase();
    match n.as_str() {
        "time" | "t" | "time_s" => Some(Col::Time(1.0)),
        "time_ms" | "t_ms" => Some(Col::Time(1e-3)),
        "time_us" | "t_us" => Some(Col::Time(1e-6)),
        "current" | "i" | "current_a" | "u" => Some(Col::Current),
        "angle" | "theta" | "angle_deg" | "theta_deg" => Some(Col::AngleDeg),
        "angle_rad" | "theta_rad" => Some(Col::AngleRad),
        _ => None,
    }
}

const NAMES: &str = "time (or t, time_s; time_ms or time_us for ms or µs), current (or i, current_a, u) and angle in deg \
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
        let mut time_unit = 1.0;
        for (j, f) in fields.iter().enumerate() {
            let Some(c) = column(f) else { continue };
            let slot = match c {
                Col::Time(u) => {
                    time_unit = u;
                    0
                }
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
            notes: Vec::new(),
        };
        // Negative readings set to 0: how many, the lowest, its line.
        let mut clipped = (0usize, 0.0f64, 0usize);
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
            let t = t * time_unit;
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
            let clip = i < -CURRENT_SLACK && i >= -checks.clip_negative;
            if clip {
                clipped.0 += 1;
                if i < clipped.1 {
                    clipped = (clipped.0, i, ln);
                }
            } else if !(-CURRENT_SLACK..=checks.i_max + CURRENT_SLACK).contains(&i) {
                let hint = if i < 0.0 && checks.clip_negative > 0.0 {
                    format!(
                        " and below the clipping tolerance −{} A",
                        checks.clip_negative
                    )
                } else if i < 0.0 && i > -0.05 * checks.i_max {
                    format!(
                        " (a current sensor's offset at 0 A? `--clip-negative {}` sets readings down to that many A below 0 to 0)",
                        (-i * 1e3).ceil() / 1e3
                    )
                } else {
                    String::new()
                };
                return Err(err(
                    ln,
                    format!(
                        "current = {i} A is outside the plant's range [0, {}] A{hint}",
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
        if clipped.0 > 0 {
            rec.notes.push(format!(
                "{} negative current reading(s) set to 0 A (tolerance {} A; the lowest {} A, line {})",
                clipped.0, checks.clip_negative, clipped.1, clipped.2
            ));
        }
        rec.check_sampling(checks)?;
        rec.check_ts(checks.ts_range, time_unit)?;
        if !radians {
            rec.check_degrees()?;
        }
        Ok(rec)
    }

    fn check_sampling(&mut self, checks: &Checks) -> Result<(), String> {
        let rtol = checks.sampling_rtol;
        let mut steps: Vec<f64> = self.time.windows(2).map(|w| w[1] - w[0]).collect();
        steps.sort_by(f64::total_cmp);
        let median = steps[steps.len() / 2];
        // The grid's step from the whole duration: a median of jittered steps is off by
        // enough to drift a quarter step over a few thousand samples.
        let grid = (self.time[self.len() - 1] - self.time[0]) / (self.len() - 1) as f64;
        let mut worst = 0.0f64;
        for k in 1..self.len() {
            let dt = self.time[k] - self.time[k - 1];
            let dev = (dt - median).abs();
            // Jitter: how far a timestamp lies from the uniform grid, relative to the step.
            let at = (self.time[k] - self.time[0]) / grid;
            let jitter = (at - at.round()).abs();
            // A dropped sample keeps the grid but doubles a step: never resampled.
            let jitter_only =
                jitter <= RESAMPLE_MAX_JITTER && dev <= 2.0 * RESAMPLE_MAX_JITTER * median;
            let resamplable = checks.resample && jitter_only;
            if dev > rtol * median && !resamplable {
                let hint = if !checks.resample && jitter_only {
                    format!(
                        "; timestamp jitter below {} of the step can be resampled onto the uniform grid with `--resample`",
                        RESAMPLE_MAX_JITTER
                    )
                } else if checks.resample {
                    format!(
                        "; more than the jitter `--resample` takes ({} of a step off the grid; this one is {jitter:.2}, with a step {:.2} times the median): a dropped or repeated sample",
                        RESAMPLE_MAX_JITTER, dt / median
                    )
                } else {
                    String::new()
                };
                return Err(format!(
                    "{}, line {}: uneven sampling: the step from line {} is {dt} s, but the \
                     recording's median step is {median} s (tolerance {rtol} relative){hint}",
                    self.source,
                    self.lines[k],
                    self.lines[k - 1]
                ));
            }
            if dev > rtol * median {
                worst = worst.max(jitter);
            }
        }
        if worst > 0.0 {
            self.resample_uniform(grid, worst);
        }
        self.ts = (self.time[self.len() - 1] - self.time[0]) / (self.len() - 1) as f64;
        Ok(())
    }

    /// Onto t0 + k·ts: the current as it drove the plant (held from the last sample at
    /// or before), the angle linearly interpolated.
    fn resample_uniform(&mut self, ts: f64, worst: f64) {
        let t0 = self.time[0];
        let n = ((self.time[self.len() - 1] - t0) / ts).round() as usize + 1;
        let (mut time, mut current, mut angle, mut lines) = (vec![], vec![], vec![], vec![]);
        let mut j = 0;
        for k in 0..n {
            let t = t0 + k as f64 * ts;
            while j + 2 < self.len() && self.time[j + 1] <= t {
                j += 1;
            }
            let (ta, tb) = (self.time[j], self.time[j + 1]);
            let w = ((t - ta) / (tb - ta)).clamp(0.0, 1.0);
            time.push(t);
            current.push(if t >= tb {
                self.current[j + 1]
            } else {
                self.current[j]
            });
            angle.push(self.angle[j] + w * (self.angle[j + 1] - self.angle[j]));
            lines.push(if w < 0.5 {
                self.lines[j]
            } else {
                self.lines[j + 1]
            });
        }
        self.notes.push(format!(
            "resampled onto a uniform {ts} s grid ({} rows to {n} samples): the largest timestamp jitter was {worst:.3} of a step; current held, angle interpolated",
            self.len()
        ));
        (self.time, self.current, self.angle, self.lines) = (time, current, angle, lines);
    }

    /// A sample time outside the range of a rig like this one, with its likely cause.
    fn check_ts(&self, (lo, hi): (f64, f64), unit: f64) -> Result<(), String> {
        let ts = self.ts;
        if (lo..=hi).contains(&ts) {
            return Ok(());
        }
        let inside = |x: f64| (lo..=hi).contains(&x);
        let cause = if unit == 1.0 && inside(ts * 1e-3) {
            format!(
                "the time column looks like milliseconds (Ts = {} ms): name it time_ms, or give it in s",
                ts
            )
        } else if unit == 1.0 && inside(ts * 1e-6) {
            format!(
                "the time column looks like microseconds (Ts = {} µs): name it time_us, or give it in s",
                ts
            )
        } else if ts > hi {
            "is the time column in seconds, and is the rig sampled that slowly? The identification filter needs many samples per filter time constant".to_string()
        } else {
            "is the time column in seconds?".to_string()
        };
        Err(format!(
            "{}, line {} (the second row): implausible sampling, Ts = {ts} s, outside the [{lo}, {hi}] s of a 200 Hz-class rig (5 ms): {cause}",
            self.source, self.lines[1]
        ))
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
            notes: Vec::new(),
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
