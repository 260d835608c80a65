//! `smafmu soak`: a long closed loop (default 1 simulated hour, 720 000 steps) with
//! random set points, loads and slack pulses from a seeded generator. Checks at every
//! step: no NaN, and both FMUs' time exactly k·Ts. Reports the resident memory at the
//! start and end, and a SHA-256 digest of every output bit, for determinism checks
//! across processes.

use std::path::Path;

use sha2::{Digest, Sha256};

use cosim::importer::{Fmu, Slave};
use sma_physics::TS;

pub struct SoakReport {
    pub steps: u64,
    pub nan: u64,
    pub time_mismatches: u64,
    pub rss_start_kib: u64,
    pub rss_end_kib: u64,
    pub digest: String,
    pub wall_s: f64,
    pub events: u64,
}

fn rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| {
            s.split_whitespace()
                .nth(1)
                .and_then(|p| p.parse::<u64>().ok())
        })
        .map_or(0, |pages| pages * 4)
}

/// xorshift64*: a fixed, portable generator so the same seed gives the same run anywhere.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

pub fn run(dist: &Path, work: &Path, seconds: f64, seed: u64) -> Result<SoakReport, String> {
    let plant_fmu = Fmu::load(&dist.join("SmaFingerPlant.fmu"), work)?;
    let ctrl_fmu = Fmu::load(&dist.join("AnftsmcController.fmu"), work)?;
    let t0 = std::time::Instant::now();
    let mut plant = Slave::new(&plant_fmu, "soak-plant")?;
    let mut ctrl = Slave::new(&ctrl_fmu, "soak-controller")?;
    for s in [&mut plant, &mut ctrl] {
        s.setup(0.0)?;
        s.enter_init()?;
        s.exit_init()?;
    }
    let p_out = ["theta", "omega", "T_wire", "R_m", "sigma"]
        .map(|n| plant_fmu.real(n))
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    let p_in = ["current", "load_mass", "slack"]
        .map(|n| plant_fmu.real(n))
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    let c_out = ["current", "s", "theta1_hat"]
        .map(|n| ctrl_fmu.real(n))
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    let c_in = ["theta_meas", "theta_ref"]
        .map(|n| ctrl_fmu.real(n))
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    let mut rng = Rng(seed.max(1));
    let n = (seconds / TS).round() as u64;
    let (mut r, mut load, mut slack_until, mut slack) = (20.0f64, 0.0, 0u64, 0.0);
    let mut hash = Sha256::new();
    let (mut nan, mut mismatches, mut events) = (0u64, 0u64, 0u64);
    let (mut po, mut co) = ([0.0; 5], [0.0; 3]);
    let mut rss_start = 0;
    for k in 0..n {
        if k == 2000 {
            rss_start = rss_kib(); // after warm-up: libraries loaded, buffers sized
        }
        // every 10 s on average: a new set point in [5, 35] deg, a load change or a slack pulse
        if rng.next() < TS / 10.0 {
            r = 5.0 + 30.0 * rng.next();
            events += 1;
        }
        if rng.next() < TS / 20.0 {
            load = [0.0, 0.05, 0.15][(rng.next() * 3.0) as usize % 3];
            events += 1;
        }
        if rng.next() < TS / 60.0 {
            slack_until = k + 200;
            slack = 15.0 * rng.next();
            events += 1;
        }
        let s_now = if k < slack_until { slack } else { 0.0 };
        let t = k as f64 * TS;
        plant.get_reals(&p_out, &mut po)?;
        ctrl.get_reals(&c_out, &mut co)?;
        for v in po.iter().chain(co.iter()) {
            if !v.is_finite() {
                nan += 1;
            }
            hash.update(v.to_bits().to_le_bytes());
        }
        plant.set_reals(&p_in, &[co[0], load, s_now.to_radians()])?;
        plant.do_step(t, TS)?;
        ctrl.set_reals(&c_in, &[po[0], r.to_radians()])?;
        ctrl.do_step(t, TS)?;
        let want = (k + 1) as f64 * TS;
        if plant.last_successful_time()?.to_bits() != want.to_bits()
            || ctrl.last_successful_time()?.to_bits() != want.to_bits()
        {
            mismatches += 1;
        }
    }
    let rss_end = rss_kib();
    let digest: String = hash.finalize().iter().map(|b| format!("{b:02x}")).collect();
    Ok(SoakReport {
        steps: n,
        nan,
        time_mismatches: mismatches,
        rss_start_kib: rss_start,
        rss_end_kib: rss_end,
        digest,
        wall_s: t0.elapsed().as_secs_f64(),
        events,
    })
}

pub fn to_json(r: &SoakReport) -> String {
    format!(
        "{{\"steps\": {}, \"nan\": {}, \"time_mismatches\": {}, \"rss_start_kib\": {}, \"rss_end_kib\": {}, \"events\": {}, \"wall_s\": {:.2}, \"digest\": \"{}\"}}",
        r.steps, r.nan, r.time_mismatches, r.rss_start_kib, r.rss_end_kib, r.events, r.wall_s, r.digest
    )
}
