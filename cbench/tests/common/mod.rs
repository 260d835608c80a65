//! The agreement measure shared by the two test binaries.

/// What the trajectories must agree to.
pub const RTOL: f64 = 1e-9;

/// The worst deviation of a series, relative to |want| (absolute where |want| < floor).
#[derive(Default)]
pub struct Worst {
    pub rel: f64,
    pub identical: usize,
    pub n: usize,
}

impl Worst {
    /// Fails unless |got − want| ≤ RTOL·max(|want|, floor).
    pub fn check(&mut self, got: f64, want: f64, floor: f64, what: &dyn Fn() -> String) {
        let err = (got - want).abs();
        let rel = err / want.abs().max(floor);
        assert!(
            rel <= RTOL,
            "{}: C {got:.16e}, Rust {want:.16e} ({rel:.2e} relative)",
            what()
        );
        self.rel = self.rel.max(rel);
        self.identical += (got.to_bits() == want.to_bits()) as usize;
        self.n += 1;
    }
}

impl std::fmt::Display for Worst {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(
            f,
            "worst {:.2e} relative, {}/{} bit-identical",
            self.rel, self.identical, self.n
        )
    }
}
