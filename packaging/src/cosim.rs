//! Co-simulation of the packaged FMUs through the importer.
//!
//! Closed loop, Jacobi order of MODEL_SPEC §4.9: at t_k read y_k from the plant and u_k
//! from the controller, step the plant over [t_k, t_k + Ts) with u_k and the load and
//! slack inputs at t_k, then step the controller with (y_k, r_k).

use std::rc::Rc;

use crate::scenario::{Scenario, TS};
use ::cosim::importer::{Fmu, Slave};

/// Columns recorded at every sample k = 0 … N.
pub struct Trace {
    pub names: Vec<&'static str>,
    pub cols: Vec<Vec<f64>>,
}

impl Trace {
    fn new(names: &[&'static str]) -> Self {
        Trace {
            names: names.to_vec(),
            cols: vec![Vec::new(); names.len()],
        }
    }
    fn push(&mut self, row: &[f64]) {
        for (c, v) in self.cols.iter_mut().zip(row) {
            c.push(*v);
        }
    }
    pub fn col(&self, name: &str) -> &[f64] {
        let i = self
            .names
            .iter()
            .position(|n| *n == name)
            .unwrap_or_else(|| panic!("no column {name}"));
        &self.cols[i]
    }
    pub fn len(&self) -> usize {
        self.cols.first().map_or(0, Vec::len)
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// CSV with round-trip precision (`{:?}`), so another master can compare bits.
    pub fn to_csv(&self) -> String {
        let mut s = self.names.join(",");
        s.push('\n');
        for k in 0..self.len() {
            let row: Vec<String> = self.cols.iter().map(|c| format!("{:?}", c[k])).collect();
            s.push_str(&row.join(","));
            s.push('\n');
        }
        s
    }
}

fn rad(deg: f64) -> f64 {
    deg.to_radians()
}
fn deg(rad: f64) -> f64 {
    rad.to_degrees()
}

pub const LOOP_COLUMNS: &[&str] = &[
    "time",
    "theta_deg",
    "ref_deg",
    "theta_d_deg",
    "current_A",
    "s",
    "omega_deg_s",
    "T_degC",
    "R",
    "sigma_MPa",
    "taut",
    "load_kg",
    "slack_deg",
];

pub fn kind_code(name: &str) -> f64 {
    if name == "ESMC" {
        1.0
    } else {
        0.0
    }
}

/// One closed-loop run of `scenario` with controller `kind`.
pub fn closed_loop(
    plant_fmu: &Rc<Fmu>,
    ctrl_fmu: &Rc<Fmu>,
    sc: &Scenario,
    kind: &str,
    mut progress: impl FnMut(),
) -> Result<Trace, String> {
    let mut plant = Slave::new(plant_fmu, "plant")?;
    let mut ctrl = Slave::new(ctrl_fmu, "controller")?;
    plant.setup(0.0)?;
    plant.enter_init()?;
    plant.set("theta0", rad(sc.theta0_deg))?;
    for (n, v) in &sc.plant {
        plant.set(n, *v)?;
    }
    plant.exit_init()?;
    let y0 = plant.get("theta")?;
    let bypass = sc.reference_mode == "bypass";
    ctrl.setup(0.0)?;
    ctrl.enter_init()?;
    ctrl.set("kind", kind_code(kind))?;
    ctrl.set("use_prefilter", if bypass { 0.0 } else { 1.0 })?;
    for (n, v) in &sc.controller {
        ctrl.set(n, *v)?;
    }
    let r0 = sc.reference(0);
    ctrl.set("theta_meas", y0)?;
    for (n, v) in ["theta_ref", "dtheta_ref", "ddtheta_ref", "dddtheta_ref"]
        .iter()
        .zip(r0)
    {
        ctrl.set(n, rad(v))?;
    }
    ctrl.exit_init()?;

    let p_out = ["theta", "omega", "T_wire", "R_m", "sigma"]
        .map(|n| plant_fmu.real(n))
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    let taut = plant_fmu.boolean("taut")?;
    let p_in = ["current", "load_mass", "slack"]
        .map(|n| plant_fmu.real(n))
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    let c_out = ["current", "s", "theta_d"]
        .map(|n| ctrl_fmu.real(n))
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    let c_in = [
        "theta_meas",
        "theta_ref",
        "dtheta_ref",
        "ddtheta_ref",
        "dddtheta_ref",
    ]
    .map(|n| ctrl_fmu.real(n))
    .into_iter()
    .collect::<Result<Vec<_>, _>>()?;
    let n_in = if bypass { 5 } else { 2 };

    let n = sc.steps();
    let mut trace = Trace::new(LOOP_COLUMNS);
    let (mut po, mut co) = ([0.0; 5], [0.0; 3]);
    for k in 0..=n {
        let t = k as f64 * TS;
        plant.get_reals(&p_out, &mut po)?;
        ctrl.get_reals(&c_out, &mut co)?;
        let r = sc.reference(k);
        let (load, slack) = (sc.load_kg(k), sc.slack_deg(k));
        let is_taut = if plant.get_bool(taut)? { 1.0 } else { 0.0 };
        trace.push(&[
            t,
            deg(po[0]),
            r[0],
            deg(co[2]),
            co[0],
            co[1],
            deg(po[1]),
            po[2] - sma_physics::ZERO_CELSIUS,
            po[3],
            po[4] / 1e6,
            is_taut,
            load,
            slack,
        ]);
        if k == n {
            break;
        }
        plant.set_reals(&p_in, &[co[0], load, rad(slack)])?;
        plant.do_step(t, TS)?;
        let inputs = [po[0], rad(r[0]), rad(r[1]), rad(r[2]), rad(r[3])];
        ctrl.set_reals(&c_in[..n_in], &inputs[..n_in])?;
        ctrl.do_step(t, TS)?;
        if k % 1000 == 0 {
            progress();
        }
    }
    plant.terminate()?;
    ctrl.terminate()?;
    Ok(trace)
}

pub const OBSERVER_COLUMNS: &[&str] = &[
    "time",
    "current_A",
    "theta_deg",
    "nominal_deg",
    "vgeso_deg",
    "leso_deg",
    "T_degC",
    "R",
];

/// Exp. a for one period P: the plant open loop under u = 0.2 − 0.2 cos(2πt/P), the
/// nominal model by RK4, and the VGESO and LESO (the controller FMU with the observer
/// fed the applied current) on the recorded (θ_k, u_k).
pub fn observer_run(
    plant_fmu: &Rc<Fmu>,
    ctrl_fmu: &Rc<Fmu>,
    period: f64,
    n_periods: f64,
    nominal: [f64; 5],
) -> Result<Trace, String> {
    let n = (n_periods * period / TS).round() as usize;
    let u = |k: usize| 0.2 - 0.2 * (2.0 * std::f64::consts::PI * (k as f64 * TS) / period).cos();
    let mut plant = Slave::new(plant_fmu, "plant")?;
    plant.setup(0.0)?;
    plant.enter_init()?;
    plant.exit_init()?;
    let mut th = Vec::with_capacity(n + 1);
    let mut temp = Vec::with_capacity(n + 1);
    let mut rm = Vec::with_capacity(n + 1);
    for k in 0..=n {
        th.push(deg(plant.get("theta")?));
        temp.push(plant.get("T_wire")? - sma_physics::ZERO_CELSIUS);
        rm.push(plant.get("R_m")?);
        if k < n {
            plant.set("current", u(k))?;
            plant.do_step(k as f64 * TS, TS)?;
        }
    }
    // Nominal model: x = [θ, θ̇, θ̈], RK4 with step Ts and u held.
    let [a0, a1, a2, a3, gn] = nominal;
    let f = |x: [f64; 3], uk: f64| [x[1], x[2], a0 + a1 * x[0] + a2 * x[1] + a3 * x[2] + gn * uk];
    let mut x = [th[0], 0.0, 0.0];
    let mut nom = Vec::with_capacity(n + 1);
    for k in 0..=n {
        nom.push(x[0]);
        let uk = u(k);
        let k1 = f(x, uk);
        let k2 = f(std::array::from_fn(|i| x[i] + TS / 2.0 * k1[i]), uk);
        let k3 = f(std::array::from_fn(|i| x[i] + TS / 2.0 * k2[i]), uk);
        let k4 = f(std::array::from_fn(|i| x[i] + TS * k3[i]), uk);
        x = std::array::from_fn(|i| x[i] + TS / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    }
    let mut observers = Vec::new();
    for kind in ["ANFTSMC", "ESMC"] {
        let mut c = Slave::new(ctrl_fmu, kind)?;
        c.setup(0.0)?;
        c.enter_init()?;
        c.set("kind", kind_code(kind))?;
        c.set("use_current_input", 1.0)?;
        c.set("theta_meas", rad(th[0]))?;
        c.exit_init()?;
        let mut est = Vec::with_capacity(n + 1);
        for (k, &th_k) in th.iter().enumerate() {
            est.push(deg(c.get("theta1_hat")?)); // the estimate at sample k, before the step with (θ_k, u_k)
            c.set("theta_meas", rad(th_k))?;
            c.set("current_applied", u(k))?;
            c.do_step(k as f64 * TS, TS)?;
        }
        observers.push(est);
    }
    let mut trace = Trace::new(OBSERVER_COLUMNS);
    for k in 0..=n {
        trace.push(&[
            k as f64 * TS,
            u(k),
            th[k],
            nom[k],
            observers[0][k],
            observers[1][k],
            temp[k],
            rm[k],
        ]);
    }
    Ok(trace)
}
