//! Every unit the project's FMUs use, defined once. A modelDescription lists the units
//! its variables reference, in this order; a variable whose unit is not here is a
//! programming error that the table checks of the test kit catch.

use crate::table::{BaseUnit, DisplayUnitDef, UnitDef};

/// 0 °C in kelvin. Temperatures are kelvin at the FMI boundary (shown in degC).
pub const ZERO_CELSIUS: f64 = 273.15;
pub const DEG_PER_RAD: f64 = 180.0 / std::f64::consts::PI;
pub const RAD_PER_DEG: f64 = std::f64::consts::PI / 180.0;

pub const DISPLAY_DEG: DisplayUnitDef = DisplayUnitDef::scaled("deg", DEG_PER_RAD);
pub const DISPLAY_DEG_S: DisplayUnitDef = DisplayUnitDef::scaled("deg/s", DEG_PER_RAD);
pub const DISPLAY_DEG_S2: DisplayUnitDef = DisplayUnitDef::scaled("deg/s2", DEG_PER_RAD);
pub const DISPLAY_DEG_S3: DisplayUnitDef = DisplayUnitDef::scaled("deg/s3", DEG_PER_RAD);
pub const DISPLAY_MS: DisplayUnitDef = DisplayUnitDef::scaled("ms", 1e3);
pub const DISPLAY_DEGC: DisplayUnitDef = DisplayUnitDef {
    name: "degC",
    factor: 1.0,
    offset: -ZERO_CELSIUS,
};
pub const DISPLAY_MPA: DisplayUnitDef = DisplayUnitDef::scaled("MPa", 1e-6);
pub const DISPLAY_GPA: DisplayUnitDef = DisplayUnitDef::scaled("GPa", 1e-9);
pub const DISPLAY_MPA_K: DisplayUnitDef = DisplayUnitDef::scaled("MPa/K", 1e-6);
pub const DISPLAY_MM: DisplayUnitDef = DisplayUnitDef::scaled("mm", 1e3);
pub const DISPLAY_MM_S: DisplayUnitDef = DisplayUnitDef::scaled("mm/s", 1e3);
pub const DISPLAY_G: DisplayUnitDef = DisplayUnitDef::scaled("g", 1e3);
pub const DISPLAY_MNM: DisplayUnitDef = DisplayUnitDef::scaled("mN.m", 1e3);

const fn si(kg: i32, m: i32, s: i32, a: i32, k: i32, rad: i32) -> BaseUnit {
    BaseUnit::new(kg, m, s, a, k, rad)
}

/// The catalog, SI base-unit exponents as kg, m, s, A, K, rad.
pub static CATALOG: &[UnitDef] = &[
    UnitDef::new("rad", si(0, 0, 0, 0, 0, 1), &[DISPLAY_DEG]),
    UnitDef::new("rad/s", si(0, 0, -1, 0, 0, 1), &[DISPLAY_DEG_S]),
    UnitDef::new("rad/s2", si(0, 0, -2, 0, 0, 1), &[DISPLAY_DEG_S2]),
    UnitDef::new("rad/s3", si(0, 0, -3, 0, 0, 1), &[DISPLAY_DEG_S3]),
    UnitDef::new("K", si(0, 0, 0, 0, 1, 0), &[DISPLAY_DEGC]),
    UnitDef::new("K/s", si(0, 0, -1, 0, 1, 0), &[]),
    UnitDef::new("Pa", si(1, -1, -2, 0, 0, 0), &[DISPLAY_MPA, DISPLAY_GPA]),
    UnitDef::new("Pa/K", si(1, -1, -2, 0, -1, 0), &[DISPLAY_MPA_K]),
    UnitDef::new("A", si(0, 0, 0, 1, 0, 0), &[]),
    UnitDef::new("kg", si(1, 0, 0, 0, 0, 0), &[DISPLAY_G]),
    UnitDef::new("m", si(0, 1, 0, 0, 0, 0), &[DISPLAY_MM]),
    UnitDef::new("m/s", si(0, 1, -1, 0, 0, 0), &[DISPLAY_MM_S]),
    UnitDef::new("s", si(0, 0, 1, 0, 0, 0), &[DISPLAY_MS]),
    UnitDef::new("1/s", si(0, 0, -1, 0, 0, 0), &[]),
    UnitDef::new("Ohm/m", si(1, 1, -3, -2, 0, 0), &[]),
    UnitDef::new("kg/m", si(1, -1, 0, 0, 0, 0), &[]),
    UnitDef::new("kg/m3", si(1, -3, 0, 0, 0, 0), &[]),
    UnitDef::new("J/(kg.K)", si(0, 2, -2, 0, -1, 0), &[]),
    UnitDef::new("W/(m2.K)", si(1, 0, -3, 0, -1, 0), &[]),
    UnitDef::new("N", si(1, 1, -2, 0, 0, 0), &[]),
    UnitDef::new("N/m", si(1, 0, -2, 0, 0, 0), &[]),
    UnitDef::new("N.s/m", si(1, 0, -1, 0, 0, 0), &[]),
    UnitDef::new("N.m", si(1, 2, -2, 0, 0, 0), &[DISPLAY_MNM]),
    UnitDef::new("N.m/rad", si(1, 2, -2, 0, 0, -1), &[]),
    UnitDef::new("N.m.s/rad", si(1, 2, -1, 0, 0, -1), &[]),
    UnitDef::new("kg.m2", si(1, 2, 0, 0, 0, 0), &[]),
    UnitDef::new("m/s2", si(0, 1, -2, 0, 0, 0), &[]),
    UnitDef::new("W", si(1, 2, -3, 0, 0, 0), &[]),
    // The controller's own constants are defined in degrees (its law is evaluated in degrees).
    UnitDef::new("deg", si(0, 0, 0, 0, 0, 1).scaled(RAD_PER_DEG), &[]),
    UnitDef::new("deg/s2", si(0, 0, -2, 0, 0, 1).scaled(RAD_PER_DEG), &[]),
    UnitDef::new(
        "deg/(s3.A)",
        si(0, 0, -3, -1, 0, 1).scaled(RAD_PER_DEG),
        &[],
    ),
];

pub fn lookup(name: &str) -> Option<&'static UnitDef> {
    CATALOG.iter().find(|u| u.name == name)
}

/// The catalog entries referenced by `names`, in catalog order, each once.
pub fn used<'a>(names: impl IntoIterator<Item = &'a str>) -> Result<Vec<&'static UnitDef>, String> {
    let mut want: Vec<&str> = Vec::new();
    for n in names {
        if lookup(n).is_none() {
            return Err(format!(
                "unit \"{n}\" is not in the unit catalog (modelDescription/src/units.rs)"
            ));
        }
        if !want.contains(&n) {
            want.push(n);
        }
    }
    Ok(CATALOG.iter().filter(|u| want.contains(&u.name)).collect())
}

/// The lowest temperature any parameter of these models may take (−100 °C): a room, a
/// transformation temperature or a limit below it is a Celsius value typed as kelvin
/// (`Ta = 22`), which the FMUs refuse with a hint instead of running a 22 K room.
pub const T_MIN_K: f64 = 173.15;

/// The largest magnitude of an angle parameter (a full turn, 2π rad): beyond it the value
/// is in degrees, typed where radians are asked (`theta0 = 40`).
pub const ANGLE_MAX_RAD: f64 = std::f64::consts::TAU;
