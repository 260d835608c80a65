//! Inputs driven from outside the system, by sample index k (t_k = k·h), so that no
//! floating-point rounding of time can move an event. Values are given in a stated unit
//! and converted to the FMU's SI unit at the boundary.

use std::f64::consts::PI;

/// How a stimulus varies with the sample index.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    Constant(f64),
    /// `levels[min(k / every, len - 1)]`.
    Steps {
        levels: Vec<f64>,
        every: usize,
    },
    /// The sum of the pulses with from ≤ k < to (0 elsewhere).
    Pulses(Vec<(usize, usize, f64)>),
    /// The `derivative`-th time derivative (0…3) of amplitude·cos(2π t / period) + offset.
    Sinusoid {
        amplitude: f64,
        offset: f64,
        period: f64,
        derivative: u8,
    },
    /// One value per sample; the last holds after the end.
    Samples(Vec<f64>),
    /// `values[i]` from sample `at[i]` on (ascending), `before` until the first.
    Table {
        at: Vec<usize>,
        values: Vec<f64>,
        before: f64,
    },
    /// `initial` up to sample `from`, linear to `last` at sample `to`, `last` after.
    Ramp {
        from: usize,
        to: usize,
        initial: f64,
        last: f64,
    },
}

impl Shape {
    /// The value at sample k (t = k·h), in the stimulus's own unit.
    pub fn value(&self, k: usize, t: f64) -> f64 {
        match self {
            Shape::Constant(v) => *v,
            Shape::Steps { levels, every } => {
                let i = (k / (*every).max(1)).min(levels.len().saturating_sub(1));
                levels.get(i).copied().unwrap_or(0.0)
            }
            Shape::Pulses(p) => p
                .iter()
                .filter(|(a, b, _)| (*a..*b).contains(&k))
                .map(|p| p.2)
                .sum(),
            Shape::Sinusoid {
                amplitude: a,
                offset,
                period,
                derivative,
            } => {
                let w = 2.0 * PI / period;
                match derivative {
                    0 => a * (w * t).cos() + offset,
                    1 => -a * w * (w * t).sin(),
                    2 => -a * w * w * (w * t).cos(),
                    _ => a * w * w * w * (w * t).sin(),
                }
            }
            Shape::Samples(v) => v.get(k).or(v.last()).copied().unwrap_or(0.0),
            Shape::Table { at, values, before } => at
                .iter()
                .zip(values)
                .take_while(|(a, _)| **a <= k)
                .last()
                .map_or(*before, |(_, v)| *v),
            Shape::Ramp {
                from,
                to,
                initial,
                last,
            } => {
                if k <= *from {
                    *initial
                } else if k >= *to {
                    *last
                } else {
                    // by sample index, so both ends are exact
                    initial + (last - initial) * ((k - from) as f64 / (to - from) as f64)
                }
            }
        }
    }

    /// The shape as a person reads it, with sample indices as times at step `ts` and
    /// values in `unit` ("" for none): "steps 20, 30, 10 deg, 10 s each".
    pub fn describe(&self, ts: f64, unit: &str) -> String {
        let t = |k: usize| {
            let s = (k as f64 * ts * 1e9).round() / 1e9;
            format!("{s} s")
        };
        let u = if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        };
        let list = |v: &[f64]| {
            v.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        };
        match self {
            Shape::Constant(v) => format!("constant {v}{u}"),
            Shape::Steps { levels, every } => {
                format!("steps {}{u}, {} each", list(levels), t(*every))
            }
            Shape::Pulses(p) => {
                let parts: Vec<String> = p
                    .iter()
                    .map(|(a, b, v)| format!("{v}{u} from {} to {}", t(*a), t(*b)))
                    .collect();
                format!("pulses: {} (0 elsewhere)", parts.join("; "))
            }
            Shape::Sinusoid {
                amplitude,
                offset,
                period,
                derivative,
            } => {
                let f = format!("{amplitude}·cos(2π t / {period} s) + {offset}");
                match derivative {
                    0 => format!("{f}{u}"),
                    n => format!("derivative {n} of {f}{u}"),
                }
            }
            Shape::Samples(v) => format!("{} samples, one per step{u}", v.len()),
            Shape::Table { at, values, before } => {
                let mut parts: Vec<String> = Vec::new();
                if at.first().is_some_and(|&a| a > 0) {
                    parts.push(format!("{before}{u} before {}", t(at[0])));
                }
                parts.extend(
                    at.iter()
                        .zip(values)
                        .map(|(a, v)| format!("{v}{u} from {}", t(*a))),
                );
                format!("table: {}", parts.join(", "))
            }
            Shape::Ramp {
                from,
                to,
                initial,
                last,
            } => format!(
                "ramp from {initial}{u} at {} to {last}{u} at {} (held before and after)",
                t(*from),
                t(*to)
            ),
        }
    }

    pub fn check(&self) -> Result<(), String> {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        match self {
            Shape::Constant(v) if !v.is_finite() => Err("the value must be finite".into()),
            Shape::Steps { levels, every } => {
                if levels.is_empty() || *every == 0 || !finite(levels) {
                    Err("steps need at least one finite level and a step length of at least one sample".into())
                } else {
                    Ok(())
                }
            }
            Shape::Pulses(p) => {
                for (a, b, v) in p {
                    if a >= b || !v.is_finite() {
                        return Err(format!(
                            "pulse from sample {a} to {b} with value {v}: needs from < to and a finite value"
                        ));
                    }
                }
                Ok(())
            }
            Shape::Sinusoid {
                amplitude,
                offset,
                period,
                derivative,
            } => {
                if !(amplitude.is_finite()
                    && offset.is_finite()
                    && period.is_finite()
                    && *period > 0.0)
                {
                    Err("a sinusoid needs a finite amplitude and offset and a period > 0".into())
                } else if *derivative > 3 {
                    Err(format!("derivative = {derivative}: use 0, 1, 2 or 3"))
                } else {
                    Ok(())
                }
            }
            Shape::Samples(v) if v.is_empty() || !finite(v) => {
                Err("samples must be a non-empty list of finite values".into())
            }
            Shape::Table { at, values, before } => {
                if at.len() != values.len() || at.is_empty() {
                    Err("a table needs as many times as values (at least one)".into())
                } else if at.windows(2).any(|w| w[0] >= w[1]) {
                    Err("a table's times must increase".into())
                } else if !finite(values) || !before.is_finite() {
                    Err("a table's values must be finite".into())
                } else {
                    Ok(())
                }
            }
            Shape::Ramp {
                from,
                to,
                initial,
                last,
            } => {
                if from >= to {
                    Err(format!(
                        "a ramp needs from < to (from sample {from} to sample {to})"
                    ))
                } else if !(initial.is_finite() && last.is_finite()) {
                    Err("a ramp's initial and final values must be finite".into())
                } else {
                    Ok(())
                }
            }
            _ => Ok(()),
        }
    }
}

/// An input (or tunable parameter) of a component, driven by a shape in a unit.
#[derive(Clone, Debug, PartialEq)]
pub struct Stimulus {
    /// `component.variable`.
    pub target: String,
    pub shape: Shape,
    /// The unit the shape's values are in (None: the variable's own unit).
    pub unit: Option<String>,
}

impl Stimulus {
    pub fn new(target: &str, shape: Shape, unit: Option<&str>) -> Self {
        Stimulus {
            target: target.into(),
            shape,
            unit: unit.map(str::to_owned),
        }
    }
}

/// The conversion from `unit` to the FMU unit `si` (the variable's declared unit).
/// Angles use Rust's to_radians (x·π/180), so a value converted here has the same bits
/// as one converted by any master that multiplies by π/180.
pub fn to_si(unit: &str, si: Option<&str>) -> Result<fn(f64) -> f64, String> {
    fn id(x: f64) -> f64 {
        x
    }
    fn rad(x: f64) -> f64 {
        x.to_radians()
    }
    fn kelvin(x: f64) -> f64 {
        x + model_description::units::ZERO_CELSIUS
    }
    fn milli(x: f64) -> f64 {
        x / 1000.0
    }
    fn mega(x: f64) -> f64 {
        x * 1e6
    }
    fn giga(x: f64) -> f64 {
        x * 1e9
    }
    let si = si.unwrap_or("");
    let f: fn(f64) -> f64 = match (unit, si) {
        (u, s) if u == s => id,
        ("", _) | ("1", "") => id,
        ("deg", "rad") | ("deg/s", "rad/s") | ("deg/s2", "rad/s2") | ("deg/s3", "rad/s3") => rad,
        ("degC", "K") => kelvin,
        ("mm", "m") | ("g", "kg") | ("ms", "s") | ("mN.m", "N.m") | ("mm/s", "m/s") | ("mA", "A") => milli,
        ("MPa", "Pa") | ("MPa/K", "Pa/K") => mega,
        ("GPa", "Pa") => giga,
        _ => {
            return Err(format!(
                "unit \"{unit}\" does not convert to the variable's unit \"{si}\" (known: deg, deg/s, deg/s2, deg/s3 \
                 to rad..., degC to K, mm, g, ms, mN.m, mm/s, mA, MPa, MPa/K, GPa, or the variable's own unit)"
            ))
        }
    };
    Ok(f)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_by_sample_index() {
        let s = Shape::Steps {
            levels: vec![10.0, 20.0],
            every: 100,
        };
        assert_eq!(
            (s.value(99, 0.0), s.value(100, 0.0), s.value(5000, 0.0)),
            (10.0, 20.0, 20.0)
        );
        let p = Shape::Pulses(vec![(10, 20, 0.05), (15, 30, 1.0)]);
        assert_eq!(
            (
                p.value(9, 0.0),
                p.value(10, 0.0),
                p.value(15, 0.0),
                p.value(30, 0.0)
            ),
            (0.0, 0.05, 1.05, 0.0)
        );
        let t = Shape::Table {
            at: vec![0, 10],
            values: vec![1.0, 2.0],
            before: -1.0,
        };
        assert_eq!(
            (t.value(0, 0.0), t.value(9, 0.0), t.value(10, 0.0)),
            (1.0, 1.0, 2.0)
        );
        let sn = Shape::Sinusoid {
            amplitude: 7.5,
            offset: 12.5,
            period: 25.0,
            derivative: 0,
        };
        assert_eq!(sn.value(0, 0.0), 20.0);
        assert!(Shape::Pulses(vec![(5, 5, 1.0)]).check().is_err());
        assert_eq!(
            to_si("deg", Some("rad")).unwrap()(180.0),
            std::f64::consts::PI
        );
        assert!(to_si("deg", Some("K")).is_err());
    }
}

#[cfg(test)]
mod describe_tests {
    use super::Shape;

    #[test]
    fn shapes_read_as_people_write_them() {
        let ts = 0.005;
        let steps = Shape::Steps {
            levels: vec![20.0, 30.0, 10.0],
            every: 2000,
        };
        assert_eq!(steps.describe(ts, "deg"), "steps 20, 30, 10 deg, 10 s each");
        let table = Shape::Table {
            at: vec![0, 2000, 4000],
            values: vec![0.15, 0.2, 0.0],
            before: 0.0,
        };
        assert_eq!(
            table.describe(ts, "A"),
            "table: 0.15 A from 0 s, 0.2 A from 10 s, 0 A from 20 s"
        );
        let pulses = Shape::Pulses(vec![(2000, 4000, 0.05)]);
        assert_eq!(
            pulses.describe(ts, "kg"),
            "pulses: 0.05 kg from 10 s to 20 s (0 elsewhere)"
        );
        assert_eq!(Shape::Constant(3.0).describe(ts, ""), "constant 3");
        let ramp = Shape::Ramp {
            from: 400,
            to: 2400,
            initial: 0.0,
            last: 20.0,
        };
        assert_eq!(
            ramp.describe(ts, "deg"),
            "ramp from 0 deg at 2 s to 20 deg at 12 s (held before and after)"
        );
    }

    #[test]
    fn a_ramp_is_exact_at_its_ends_and_linear_between() {
        let r = Shape::Ramp {
            from: 10,
            to: 20,
            initial: 1.0,
            last: 3.0,
        };
        let v: Vec<f64> = [0, 10, 15, 20, 99]
            .iter()
            .map(|&k| r.value(k, 0.0))
            .collect();
        assert_eq!(v, [1.0, 1.0, 2.0, 3.0, 3.0]);
        assert!(r.check().is_ok());
        let back = Shape::Ramp {
            from: 20,
            to: 20,
            initial: 1.0,
            last: 3.0,
        };
        assert!(back.check().is_err());
    }
}
