/* C99 transcription of the AnftsmcController FMU's fmi2DoStep: fmu-controller/src/law.rs
 * (Controller::init, step_applied, law, spow, sat, observer_gain, Invariants,
 * flush_subnormals) and the do_step of fmu-controller/src/lib.rs, with the platform's
 * <math.h> (glibc's pow, exp, log, tanh) where the FMU uses the libm crate.
 *
 * Operations and their order follow the Rust source so that the two differ only by the
 * last-bit rounding of the transcendental functions: the cbench crate's tests/agree.rs
 * checks the agreement, packaging/benches/fmu.rs compares the speed. Not shipped. */

#include <float.h>
#include <math.h>
#include <stdlib.h>

/* Rust's consts::PI, and to_degrees/to_radians as Rust computes them (180/PI and PI/180
 * are rounded once, at compile time, in both languages). */
#define CB_PI 3.14159265358979323846
#define DEG_PER_RAD (180.0 / CB_PI)

#define TS 0.005
#define STEP_RTOL 1e-9

#define KIND_ANFTSMC 0
#define KIND_ESMC 1
#define SAT_PRODUCT 0
#define SAT_EXPONENT 1
#define ETHETA_MEASUREMENT 0
#define ETHETA_OBSERVER 1

typedef struct {
    int kind;
    int use_prefilter;
    int sat_reading;
    int etheta_source;
    int use_current_input;
    double ts;
    double alpha[4];
    double omega, eps_a, g_hat;
    double beta1, beta2, beta3;
    double k1, k2, k3;
    double l1, l2, l3;
    double c1, psi, s_delta, ea_min, omega_r, k_esmc, u_min, u_max;
} gains;

/* Invariants::of: the gain products cached once per parameter change. */
typedef struct {
    double obs[4];
    double inv_g;
    double w3, w2x3, wx3;
    double k1b1, b1m1, k2b2, b2m1, b3m1, k3b3, k3b3_floor;
} invariants;

typedef struct {
    double s, e_theta, e_omega, e_a, u_eq, u_sw, u_d, u_raw, gain;
    double reference[4];
} diag;

typedef struct anftsmc_c_state {
    /* law.rs Controller */
    gains g;
    invariants k;
    double xhat[4];
    double z[3];
    double u;
    double y_last;
    diag d;
    /* lib.rs AnftsmcController: the inputs in SI, and the saturation flag */
    double theta_meas, theta_ref, dtheta_ref, ddtheta_ref, dddtheta_ref, current_applied;
    int last_sat;
} anftsmc_c_state;

/* Prototypes of the functions cbench calls (no header: Rust declares them itself). */
anftsmc_c_state *anftsmc_c_new(void);
void anftsmc_c_free(anftsmc_c_state *s);
void anftsmc_c_law_init(anftsmc_c_state *s, int kind, int use_prefilter, double y0,
                        const double bypass[4]);
void anftsmc_c_law_step(anftsmc_c_state *s, double y, double r, const double bypass[4]);
int anftsmc_c_init(anftsmc_c_state *s, int kind, int use_prefilter, double theta_meas,
                   const double theta_ref[4]);
int anftsmc_c_step(anftsmc_c_state *s, double theta_meas, double theta_ref);
double anftsmc_c_u(const anftsmc_c_state *s);
double anftsmc_c_u_raw(const anftsmc_c_state *s);
double anftsmc_c_s(const anftsmc_c_state *s);
void anftsmc_c_xhat(const anftsmc_c_state *s, double out[4]);

/* f64::max / f64::min with a non-NaN bound: a NaN x yields the bound, as in Rust. */
static double max_r(double x, double lo) { return x > lo ? x : lo; }
static double min_r(double x, double hi) { return x < hi ? x : hi; }

static void default_gains(gains *g) {
    g->kind = KIND_ANFTSMC;
    g->use_prefilter = 1;
    g->sat_reading = SAT_PRODUCT;
    g->etheta_source = ETHETA_MEASUREMENT;
    g->use_current_input = 0;
    g->ts = TS;
    g->alpha[0] = 4.0;
    g->alpha[1] = 6.0;
    g->alpha[2] = 4.0;
    g->alpha[3] = 1.0;
    g->omega = 0.4;
    g->eps_a = 0.1;
    g->g_hat = 4000.0;
    g->beta1 = 2.8;
    g->beta2 = 2.15;
    g->beta3 = 1.4;
    g->k1 = 1.0;
    g->k2 = 1.0;
    g->k3 = 0.5;
    g->l1 = 1.0;
    g->l2 = 1.0;
    g->l3 = 0.001;
    g->c1 = 0.3;
    g->psi = 2.0;
    g->s_delta = 0.1;
    g->ea_min = 1.0;
    g->omega_r = 1.0;
    g->k_esmc = 0.3;
    g->u_min = 0.0;
    g->u_max = 0.4;
}

static void derive(anftsmc_c_state *s) {
    const gains *g = &s->g;
    invariants *k = &s->k;
    double ea = g->eps_a, w = g->omega_r;
    k->obs[0] = g->alpha[0] / ea;
    k->obs[1] = g->alpha[1] / (ea * ea);
    k->obs[2] = g->alpha[2] / (ea * ea * ea);
    k->obs[3] = g->alpha[3] / (ea * ea * ea * ea);
    k->inv_g = 1.0 / g->g_hat;
    k->w3 = w * w * w;
    k->w2x3 = 3.0 * w * w;
    k->wx3 = 3.0 * w;
    k->k1b1 = g->k1 * g->beta1;
    k->b1m1 = g->beta1 - 1.0;
    k->k2b2 = g->k2 * g->beta2;
    k->b2m1 = g->beta2 - 1.0;
    k->b3m1 = g->beta3 - 1.0;
    k->k3b3 = g->k3 * g->beta3;
    k->k3b3_floor = g->k3 * g->beta3 * pow(g->ea_min, g->beta3 - 1.0);
}

static double sgn(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }

static double spow(double x, double a) { return x == 0.0 ? 0.0 : pow(fabs(x), a) * sgn(x); }

static double sat(double s, double psi, double s_delta, int reading) {
    double a = fabs(s);
    double mag = reading == SAT_EXPONENT ? exp(min_r(a * log(a + psi), 30.0)) : (a + psi) * a;
    if (a > s_delta)
        return mag * sgn(s);
    return mag * tanh(s / s_delta) / tanh(1.0);
}

/* Values below DBL_MIN are set to zero: subnormal arithmetic is ~50x slower on x86. */
static void flush_subnormals(double *x, int n) {
    for (int i = 0; i < n; i++)
        if (fabs(x[i]) < DBL_MIN)
            x[i] = 0.0;
}

static double observer_gain(const anftsmc_c_state *s, double e1) {
    if (s->g.kind == KIND_ANFTSMC) {
        double q = e1 / s->g.eps_a;
        return exp(s->g.omega / (1.0 + q * q));
    }
    return 1.0;
}

static double jerk(const anftsmc_c_state *s, const double z[3], double r) {
    const invariants *k = &s->k;
    return k->w3 * (r - z[0]) - k->w2x3 * z[1] - k->wx3 * z[2];
}

static void law(anftsmc_c_state *s, const double ref[4]) {
    const gains *g = &s->g;
    const invariants *k = &s->k;
    double td = ref[0], td1 = ref[1], td2 = ref[2], td3 = ref[3];
    double theta = g->etheta_source == ETHETA_MEASUREMENT ? s->y_last : s->xhat[0];
    double e_theta = theta - td;
    double e_omega = s->xhat[1] - td1;
    double e_a = s->xhat[2] - td2;
    /* as the Rust law: spow(x, b) = x |x|^(b-1), the powers shared with a and with the
     * singular term (four pows) */
    double p1 = pow(fabs(e_theta), k->b1m1);
    double p2 = pow(fabs(e_omega), k->b2m1);
    double p3 = pow(fabs(e_a), k->b3m1);
    double sv = e_theta + g->k1 * (e_theta * p1) + g->k2 * (e_omega * p2) + g->k3 * (e_a * p3);
    double a = (1.0 + k->k1b1 * p1) * e_omega + k->k2b2 * p2 * e_a;
    double inv = k->inv_g;
    double d = fabs(e_a) >= g->ea_min ? k->k3b3 * p3 : k->k3b3_floor;
    double u_eq = inv * (-a / d + td3);
    double u_sw;
    if (g->kind == KIND_ANFTSMC)
        u_sw = -inv * (g->l1 * spow(sv, g->c1) + g->l2 * sv +
                       g->l3 * sat(sv, g->psi, g->s_delta, g->sat_reading));
    else
        u_sw = -inv * (g->k_esmc * sgn(sv) + g->l2 * sv);
    double u_d = -inv * s->xhat[3];
    double u_raw = u_eq + u_sw + u_d;
    s->u = min_r(max_r(u_raw, g->u_min), g->u_max);
    s->d.s = sv;
    s->d.e_theta = e_theta;
    s->d.e_omega = e_omega;
    s->d.e_a = e_a;
    s->d.u_eq = u_eq;
    s->d.u_sw = u_sw;
    s->d.u_d = u_d;
    s->d.u_raw = u_raw;
    for (int i = 0; i < 4; i++)
        s->d.reference[i] = ref[i];
}

static void init(anftsmc_c_state *s, double y0, const double bypass[4]) {
    double ref[4];
    derive(s);
    s->xhat[0] = y0;
    s->xhat[1] = s->xhat[2] = s->xhat[3] = 0.0;
    s->y_last = y0;
    s->d.gain = observer_gain(s, 0.0);
    if (s->g.use_prefilter) {
        s->z[0] = y0;
        s->z[1] = s->z[2] = 0.0;
        ref[0] = y0;
        ref[1] = ref[2] = 0.0;
        ref[3] = jerk(s, s->z, y0);
    } else {
        s->z[0] = s->z[1] = s->z[2] = 0.0;
        for (int i = 0; i < 4; i++)
            ref[i] = bypass[i];
    }
    law(s, ref);
}

static void step_applied(anftsmc_c_state *s, double y, double r, const double bypass[4],
                         double u_applied) {
    const gains *g = &s->g;
    const double *k = s->k.obs;
    double x[4], ref[4];
    for (int i = 0; i < 4; i++)
        x[i] = s->xhat[i];
    /* 1. observer, forward Euler from the old estimate */
    double e1 = x[0] - y;
    double gain = observer_gain(s, e1);
    double ge = gain * e1;
    s->xhat[0] = x[0] + g->ts * (x[1] - k[0] * ge);
    s->xhat[1] = x[1] + g->ts * (x[2] - k[1] * ge);
    s->xhat[2] = x[2] + g->ts * (x[3] + g->g_hat * u_applied - k[2] * ge);
    s->xhat[3] = x[3] + g->ts * (-k[3] * ge);
    flush_subnormals(s->xhat, 4);
    s->d.gain = gain;
    s->y_last = y;
    /* 2. reference */
    if (g->use_prefilter) {
        double z[3] = {s->z[0], s->z[1], s->z[2]};
        s->z[0] = z[0] + g->ts * z[1];
        s->z[1] = z[1] + g->ts * z[2];
        s->z[2] = z[2] + g->ts * jerk(s, z, r);
        flush_subnormals(s->z, 3);
        ref[0] = s->z[0];
        ref[1] = s->z[1];
        ref[2] = s->z[2];
        ref[3] = jerk(s, s->z, r);
    } else {
        for (int i = 0; i < 4; i++)
            ref[i] = bypass[i];
    }
    /* 3. law, 4. output */
    law(s, ref);
}

/* AnftsmcController::saturation */
static int saturation(const anftsmc_c_state *s) {
    if (s->d.u_raw > s->g.u_max)
        return 1;
    if (s->d.u_raw < s->g.u_min)
        return -1;
    return 0;
}

/* AnftsmcController::samples: 0 when h is not a whole multiple of Ts. */
static unsigned long samples(const anftsmc_c_state *s, double h) {
    double m = h / s->g.ts;
    double whole = round(m);
    if (whole >= 1.0 && fabs(m - whole) <= STEP_RTOL * whole)
        return (unsigned long)whole;
    return 0;
}

/* AnftsmcController::do_step with the event log disabled (as in the benchmark):
 * 0 ok, -1 error. */
static int do_step(anftsmc_c_state *s, double h) {
    unsigned long n = samples(s, h);
    if (n == 0)
        return -1;
    double y = s->theta_meas * DEG_PER_RAD;
    double r = s->theta_ref * DEG_PER_RAD;
    double bypass[4] = {s->theta_ref * DEG_PER_RAD, s->dtheta_ref * DEG_PER_RAD,
                        s->ddtheta_ref * DEG_PER_RAD, s->dddtheta_ref * DEG_PER_RAD};
    int finite = 1;
    for (unsigned long j = 0; j < n; j++) {
        double u_obs = s->g.use_current_input ? s->current_applied : s->u;
        step_applied(s, y, r, bypass, u_obs);
        /* the clip turns a NaN u_raw into u_min: a non-finite law is an error */
        finite &= isfinite(s->d.u_raw) != 0;
        s->last_sat = saturation(s);
    }
    if (!finite || !isfinite(s->u))
        return -1;
    for (int i = 0; i < 4; i++)
        if (!isfinite(s->xhat[i]))
            return -1;
    return 0;
}

static void configure(anftsmc_c_state *s, int kind, int use_prefilter) {
    default_gains(&s->g);
    s->g.kind = kind;
    s->g.use_prefilter = use_prefilter != 0;
}

anftsmc_c_state *anftsmc_c_new(void) {
    anftsmc_c_state *s = calloc(1, sizeof *s);
    if (s) {
        default_gains(&s->g);
        derive(s);
    }
    return s;
}

void anftsmc_c_free(anftsmc_c_state *s) { free(s); }

/* Law level, degrees (Controller::new + Controller::init). */
void anftsmc_c_law_init(anftsmc_c_state *s, int kind, int use_prefilter, double y0,
                        const double bypass[4]) {
    configure(s, kind, use_prefilter);
    init(s, y0, bypass);
}

/* Law level, degrees (Controller::step: the observer is fed the own output). */
void anftsmc_c_law_step(anftsmc_c_state *s, double y, double r, const double bypass[4]) {
    step_applied(s, y, r, bypass, s->u);
}

/* FMU level, SI: default parameters with kind and use_prefilter, the inputs theta_meas
 * and theta_ref[0..3] (the reference and its derivatives), then initialize.
 * 0 ok, -1 a non-finite initial output. */
int anftsmc_c_init(anftsmc_c_state *s, int kind, int use_prefilter, double theta_meas,
                   const double theta_ref[4]) {
    configure(s, kind, use_prefilter);
    s->theta_meas = theta_meas;
    s->theta_ref = theta_ref[0];
    s->dtheta_ref = theta_ref[1];
    s->ddtheta_ref = theta_ref[2];
    s->dddtheta_ref = theta_ref[3];
    s->current_applied = 0.0;
    double bypass[4] = {s->theta_ref * DEG_PER_RAD, s->dtheta_ref * DEG_PER_RAD,
                        s->ddtheta_ref * DEG_PER_RAD, s->dddtheta_ref * DEG_PER_RAD};
    init(s, s->theta_meas * DEG_PER_RAD, bypass);
    s->last_sat = saturation(s);
    return isfinite(s->u) && isfinite(s->d.u_raw) ? 0 : -1;
}

/* FMU level, SI: set theta_meas and theta_ref, then one fmi2DoStep of h = 5 ms. */
int anftsmc_c_step(anftsmc_c_state *s, double theta_meas, double theta_ref) {
    s->theta_meas = theta_meas;
    s->theta_ref = theta_ref;
    return do_step(s, TS);
}

double anftsmc_c_u(const anftsmc_c_state *s) { return s->u; }
double anftsmc_c_u_raw(const anftsmc_c_state *s) { return s->d.u_raw; }
double anftsmc_c_s(const anftsmc_c_state *s) { return s->d.s; }

void anftsmc_c_xhat(const anftsmc_c_state *s, double out[4]) {
    for (int i = 0; i < 4; i++)
        out[i] = s->xhat[i];
}
