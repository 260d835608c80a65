//! Bad recordings are refused with a message that names the line of the file.

use identify::data::{Checks, Recording};
use identify::nominal::{identify, Options};
use identify::plant::{Plant, TS};
use identify::synth::{identification_run, Encoder};

/// 12 s of the identification current (period 8 s, so it drives the plant hard), as
/// CSV text with one comment line: data rows start at line 3.
fn good_csv() -> String {
    let rec = identification_run(&Plant::new(), 8.0, 12.0, TS, Encoder::EXACT, 0).unwrap();
    rec.to_csv(&["a comment"])
}

fn lines(text: &str) -> Vec<String> {
    text.lines().map(str::to_owned).collect()
}

fn join(l: &[String]) -> String {
    l.join("\n") + "\n"
}

fn parse(text: &str) -> Result<Recording, String> {
    Recording::parse(text, "rig.csv", &Checks::default())
}

fn refused(text: &str, line: usize, what: &str) {
    let e = parse(text).expect_err("must be refused");
    eprintln!("{e}");
    assert!(e.contains(&format!("rig.csv, line {line}:")), "{e}");
    assert!(e.contains(what), "{e}");
}

#[test]
fn a_good_recording_is_read_with_comments_skipped() {
    let r = parse(&good_csv()).unwrap();
    assert_eq!(r.len(), 2401);
    assert!((r.ts - TS).abs() < 1e-15);
    assert_eq!(r.lines[0], 3);
    assert!(r.angle.iter().cloned().fold(0.0, f64::max) > 40.0);
}

#[test]
fn aliases_and_extra_columns_are_accepted_and_radians_converted() {
    let r = parse(&good_csv()).unwrap();
    let mut s = String::from("# other columns are ignored\nT_wire, \"t\" ,I,theta_rad\n");
    for k in 0..r.len() {
        s += &format!(
            "300,{},{},{}\n",
            r.time[k],
            r.current[k],
            r.angle[k].to_radians()
        );
    }
    let q = parse(&s).unwrap();
    for k in 0..r.len() {
        assert!((q.angle[k] - r.angle[k]).abs() < 1e-12);
    }
}

#[test]
fn nan_is_refused() {
    let mut l = lines(&good_csv());
    l[99] = "0.485,0.1,NaN".into();
    refused(
        &join(&l),
        100,
        "angle = NaN: every value must be a finite number",
    );
}

#[test]
fn missing_values_are_refused() {
    let mut l = lines(&good_csv());
    l[49] = l[49].rsplit_once(',').unwrap().0.to_owned() + ",";
    refused(&join(&l), 50, "missing value: the angle field is empty");
    let mut l = lines(&good_csv());
    l[59] = l[59].rsplit_once(',').unwrap().0.to_owned();
    refused(&join(&l), 60, "missing value: 2 field(s)");
    let mut l = lines(&good_csv());
    l[69] = "0.34,abc,1".into();
    refused(&join(&l), 70, "current = \"abc\" is not a number");
}

#[test]
fn time_that_does_not_increase_is_refused() {
    let mut l = lines(&good_csv());
    let prev_time = l[199].split(',').next().unwrap().to_owned();
    let rest = l[200].split_once(',').unwrap().1.to_owned();
    l[200] = format!("{prev_time},{rest}");
    refused(&join(&l), 201, "does not increase (line 200");
}

#[test]
fn uneven_sampling_is_refused() {
    let mut l = lines(&good_csv());
    // One sample 0.1 ms late: 2 % of the step.
    let (t, rest) = l[300].split_once(',').unwrap();
    let t: f64 = t.parse().unwrap();
    l[300] = format!("{},{}", t + 1e-4, rest);
    refused(&join(&l), 301, "uneven sampling");
    // A dropped sample.
    let mut l = lines(&good_csv());
    l.remove(400);
    refused(
        &join(&l),
        401,
        "uneven sampling: the step from line 400 is 0.01",
    );
    // Jitter within the tolerance (1e-6 relative) is accepted.
    let mut l = lines(&good_csv());
    let (t, rest) = l[300].split_once(',').unwrap();
    let (t, rest): (f64, String) = (t.parse().unwrap(), rest.to_owned());
    l[300] = format!("{},{}", t + 1e-9, rest);
    parse(&join(&l)).unwrap();
}

#[test]
fn a_run_too_short_for_the_filters_is_refused() {
    // 2.5 s: the 2 s discarded plus 0.5 s, less than ten filter time constants (1 s).
    let l = lines(&good_csv());
    let text = join(&l[..2 + 501]);
    let r = parse(&text).unwrap();
    let e = identify(&r, &Options::default()).unwrap_err();
    eprintln!("{e}");
    assert!(
        e.contains("rig.csv, line 503 (the last row): the run lasts 2.5 s, too short"),
        "{e}"
    );
    assert!(e.contains("at least 3 s"), "{e}");
    // 3 s is enough.
    identify(&parse(&join(&l[..2 + 601])).unwrap(), &Options::default()).unwrap();
}

#[test]
fn a_current_outside_the_driver_range_is_refused() {
    let mut l = lines(&good_csv());
    let (t, rest) = l[500].split_once(',').unwrap();
    let (t, a) = (t.to_owned(), rest.split_once(',').unwrap().1.to_owned());
    l[500] = format!("{t},0.45,{a}");
    refused(
        &join(&l),
        501,
        "current = 0.45 A is outside the plant's range [0, 0.4] A",
    );
    let mut l = lines(&good_csv());
    l[20] = format!("{},-0.01,0", l[20].split(',').next().unwrap());
    refused(&join(&l), 21, "current = -0.01 A is outside");
    // The limit follows the plant's i_max.
    let mut l = lines(&good_csv());
    l[500] = format!("{t},0.45,{a}");
    let wide = Checks {
        i_max: 0.5,
        ..Checks::default()
    };
    Recording::parse(&join(&l), "rig.csv", &wide).unwrap();
}

#[test]
fn radians_declared_as_degrees_are_refused() {
    let r = parse(&good_csv()).unwrap();
    let mut s = String::from("time,current,angle\n");
    for k in 0..r.len() {
        s += &format!(
            "{},{},{}\n",
            r.time[k],
            r.current[k],
            r.angle[k].to_radians()
        );
    }
    let e = parse(&s).unwrap_err();
    eprintln!("{e}");
    // The current first reaches 0.2 A at t = 2 s (sample 400, line 402) and stays there
    // for 4 s: 2 s later (sample 800, line 802) the recording counts as driven hard.
    assert!(
        e.contains("rig.csv, line 802: the angle looks like radians"),
        "{e}"
    );
    assert!(e.contains("name the column angle_rad"), "{e}");
    // A recording that never drives the plant hard may have small angles.
    let mut s = String::from("time,current,angle\n");
    for k in 0..2000 {
        s += &format!("{},0.1,0.01\n", k as f64 * TS);
    }
    parse(&s).unwrap();
}

#[test]
fn a_header_without_the_columns_is_refused() {
    let mut l = lines(&good_csv());
    l[1] = "time,current,position".into();
    refused(&join(&l), 2, "lacks the column(s) angle");
    let mut l = lines(&good_csv());
    l.remove(1);
    refused(&join(&l), 2, "this is data, not a header");
    let mut l = lines(&good_csv());
    l[1] = "time,current,angle,theta".into();
    refused(&join(&l), 2, "the same quantity twice");
}
