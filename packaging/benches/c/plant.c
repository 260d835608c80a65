/* C99 transcription of the SmaFingerPlant FMU's fmi2DoStep: sma-physics/src/wire.rs (heat
 * balance, Tanaka law with slack, branch selection, Rdot, the continuity-rule memories),
 * fmu-plant/src/physics.rs (joint, RK4 substep, clamp of R, subnormal flush, memory
 * update) and the do_step of fmu-plant/src/lib.rs, with the default parameters and the
 * platform's <math.h> (glibc's sin, cos) where the FMU uses the libm crate.
 *
 * Operations and their order follow the Rust source so that the two differ only by the
 * last-bit rounding of sin and cos: the cbench crate's tests/agree.rs checks the
 * agreement, packaging/benches/fmu.rs compares the speed. Not shipped. */

#include <float.h>
#include <math.h>
#include <stdlib.h>

#define CB_PI 3.14159265358979323846
#define ZERO_CELSIUS 273.15
#define TS 0.005

enum { MODE_FROZEN = 0, MODE_HEATING = 1, MODE_COOLING = -1 };

typedef struct {
    double d, l0, rc, rho, i_max, cp, h, ta, ms, mf, a_s, af, ca, cm, e, omega, theta_t, t_limit;
} wire_params;

typedef struct {
    double area, mass, surface, a_a, a_m, m_cp, h_ac, xi_t_a, e_ca, xi_t_m, e_cm;
} wire_derived;

typedef struct {
    wire_params wire;
    double r, r_l, f_l0, k_s, j0, c, l_m, g, tau_delta, theta0;
    int n_sub;
} params;

typedef struct {
    double e_r_l0, sigma_ref, c_theta, delta_pre;
} derived;

typedef struct {
    double sigma_trial, sigma;
    int taut, mode;
} eval;

typedef struct {
    double r_ma, r_am;
} memories;

typedef struct {
    double i, m_l, delta_cmd, tau_ext;
} held;

typedef struct plant_c_state {
    /* physics.rs Plant */
    params p;
    wire_derived wd;
    derived d;
    double x[5]; /* T (K), theta (rad), omega (rad/s), R, delta (rad) */
    memories mem;
    /* lib.rs SmaFingerPlant: inputs, event flags, warning watch */
    double current, load_mass, slack, tau_ext;
    int last_mode, last_taut, watch_clip;
    unsigned warnings;
} plant_c_state;

/* Prototypes of the functions cbench calls (no header: Rust declares them itself). */
plant_c_state *plant_c_new(void);
void plant_c_free(plant_c_state *s);
int plant_c_init(plant_c_state *s);
void plant_c_set_inputs(plant_c_state *s, double current, double load_mass, double slack,
                        double tau_ext);
int plant_c_do_step(plant_c_state *s, double h);
void plant_c_x(const plant_c_state *s, double out[5]);
void plant_c_memories(const plant_c_state *s, double out[2]);

typedef double vec5[5];

/* f64::max / f64::min with a non-NaN bound: a NaN x yields the bound, as in Rust. */
static double max_r(double x, double lo) { return x > lo ? x : lo; }
static double min_r(double x, double hi) { return x < hi ? x : hi; }

static void default_params(params *p) {
    wire_params *w = &p->wire;
    w->d = 1.0e-4;
    w->l0 = 0.340;
    w->rc = 126.0;
    w->rho = 6450.0;
    w->i_max = 0.4;
    w->cp = 837.0;
    w->h = 150.0;
    w->ta = 24.0 + ZERO_CELSIUS;
    w->ms = 62.26 + ZERO_CELSIUS;
    w->mf = 35.86 + ZERO_CELSIUS;
    w->a_s = 72.58 + ZERO_CELSIUS;
    w->af = 90.0 + ZERO_CELSIUS;
    w->ca = 10.3e6;
    w->cm = 10.3e6;
    w->e = 51.5e9;
    w->omega = -2.06e9;
    w->theta_t = 0.055e6;
    w->t_limit = 150.0 + ZERO_CELSIUS;
    p->r = 0.015;
    p->r_l = 0.010;
    p->f_l0 = 0.90;
    p->k_s = 200.0;
    p->j0 = 4.0e-5;
    p->c = 128.0;
    p->l_m = 0.015;
    p->g = 9.81;
    p->tau_delta = 0.020;
    p->theta0 = 0.0;
    p->n_sub = 5;
}

/* ---- wire.rs ---- */

static void wire_derive(const wire_params *p, wire_derived *d) {
    d->area = CB_PI * p->d * p->d / 4.0;
    d->mass = p->rho * d->area;
    d->surface = CB_PI * p->d;
    d->a_a = CB_PI / (p->af - p->a_s);
    d->a_m = CB_PI / (p->ms - p->mf);
    d->m_cp = d->mass * p->cp;
    d->h_ac = p->h * d->surface;
    d->xi_t_a = 1.0 - p->theta_t / p->ca;
    d->e_ca = p->e / p->ca;
    d->xi_t_m = 1.0 - p->theta_t / p->cm;
    d->e_cm = p->e / p->cm;
}

static double t_dot(const plant_c_state *s, double temp, double i) {
    const wire_params *p = &s->p.wire;
    return (i * i * p->rc - s->wd.h_ac * (temp - p->ta)) / s->wd.m_cp;
}

static double wire_sigma_trial(const plant_c_state *s, double sigma_ref, double elastic, double r,
                               double temp) {
    const wire_params *p = &s->p.wire;
    return sigma_ref - elastic + p->omega * (r - 1.0) + p->theta_t * (temp - p->ta);
}

static eval wire_drive(const plant_c_state *s, double sigma_trial, double td, double eps_dot,
                       double *xi_a, double *xi_m) {
    eval ev;
    ev.sigma_trial = sigma_trial;
    ev.taut = sigma_trial > 0.0;
    ev.sigma = max_r(sigma_trial, 0.0);
    if (ev.taut) {
        *xi_a = s->wd.xi_t_a * td - s->wd.e_ca * eps_dot;
        *xi_m = s->wd.xi_t_m * td - s->wd.e_cm * eps_dot;
    } else {
        /* slack: no stress term, the temperature alone drives the transformation */
        *xi_a = td;
        *xi_m = td;
    }
    ev.mode = *xi_a > 0.0 ? MODE_HEATING : (*xi_m < 0.0 ? MODE_COOLING : MODE_FROZEN);
    return ev;
}

static double r_dot(const plant_c_state *s, double temp, const eval *ev, double xi_a,
                    double xi_m) {
    const wire_params *p = &s->p.wire;
    const wire_derived *dv = &s->wd;
    double abs_omega = fabs(p->omega);
    if (ev->mode == MODE_HEATING) {
        double xa = dv->a_a * (temp - p->a_s - ev->sigma / p->ca);
        if (xa > 0.0 && xa < CB_PI) {
            double ga = (s->mem.r_ma / 2.0) * dv->a_a * sin(xa);
            return ev->taut ? -ga * xi_a / (1.0 + ga * abs_omega / p->ca) : -ga * xi_a;
        }
        return 0.0;
    }
    if (ev->mode == MODE_COOLING) {
        double xm = dv->a_m * (temp - p->mf - ev->sigma / p->cm);
        if (xm > 0.0 && xm < CB_PI) {
            double gm = ((1.0 - s->mem.r_am) / 2.0) * dv->a_m * sin(xm);
            return ev->taut ? -gm * xi_m / (1.0 + gm * abs_omega / p->cm) : -gm * xi_m;
        }
        return 0.0;
    }
    return 0.0;
}

static double heating_memory(const plant_c_state *s, double temp, double sigma, double r) {
    double xa = s->wd.a_a * (temp - s->p.wire.a_s - sigma / s->p.wire.ca);
    if (xa > 0.0 && xa < CB_PI) {
        double den = 1.0 + cos(xa);
        return den < 1e-12 ? r : 2.0 * r / den;
    }
    return r;
}

static double cooling_memory(const plant_c_state *s, double temp, double sigma, double r) {
    double xm = s->wd.a_m * (temp - s->p.wire.mf - sigma / s->p.wire.cm);
    if (xm > 0.0 && xm < CB_PI)
        return (2.0 * r - 1.0 - cos(xm)) / (1.0 - cos(xm));
    return r;
}

static void update_memories(plant_c_state *s, const eval *ev, double temp, double r) {
    if (ev->mode != MODE_HEATING)
        s->mem.r_ma = heating_memory(s, temp, ev->sigma, r);
    if (ev->mode != MODE_COOLING)
        s->mem.r_am = cooling_memory(s, temp, ev->sigma, r);
}

/* Values below DBL_MIN are set to zero: subnormal arithmetic is ~50x slower on x86. */
static void flush_subnormals(double *x, int n) {
    for (int i = 0; i < n; i++)
        if (fabs(x[i]) < DBL_MIN)
            x[i] = 0.0;
}

static unsigned long substeps(double h, int n_sub) {
    double per = h / TS;
    double whole = round(per);
    double m = fabs(per - whole) <= 1e-9 * max_r(per, 1.0) ? whole : ceil(per);
    return (unsigned long)max_r(m, 1.0) * (unsigned long)n_sub;
}

/* ---- physics.rs ---- */

static double load_torque(const params *p, double theta, double m_l) {
    /* sin and cos of one argument: gcc merges them into one sincos call, as the Rust
     * model calls libm's sincos */
    double sn = sin(theta), cs = cos(theta);
    return ((p->f_l0 + p->k_s * p->r_l * sn) * p->r_l + m_l * p->g * p->l_m) * cs;
}

static void derive(plant_c_state *s) {
    const params *p = &s->p;
    wire_derive(&p->wire, &s->wd);
    double e_r_l0 = p->wire.e * p->r / p->wire.l0;
    double sigma_ref = p->f_l0 * p->r_l / (s->wd.area * p->r);
    s->d.e_r_l0 = e_r_l0;
    s->d.sigma_ref = sigma_ref;
    s->d.c_theta = p->c * p->r * p->r;
    /* the offset that makes theta0 the static rest angle at R = 1, T = Ta, no load */
    double tau_l0 = load_torque(p, p->theta0, 0.0);
    s->d.delta_pre = (sigma_ref - tau_l0 / (s->wd.area * p->r)) / e_r_l0 - p->theta0;
}

static double sigma_trial(const plant_c_state *s, const double *x) {
    return wire_sigma_trial(s, s->d.sigma_ref, s->d.e_r_l0 * (x[1] + x[4]), x[3], x[0]);
}

static eval drive(const plant_c_state *s, const double *x, double td, double delta_dot,
                  double *xi_a, double *xi_m) {
    double eps_dot = -s->p.r * (x[2] + delta_dot) / s->p.wire.l0;
    return wire_drive(s, sigma_trial(s, x), td, eps_dot, xi_a, xi_m);
}

static eval eval_at(const plant_c_state *s, const double *x, const held *u) {
    double xi_a, xi_m;
    return drive(s, x, t_dot(s, x[0], u->i), (u->delta_cmd - x[4]) / s->p.tau_delta, &xi_a,
                 &xi_m);
}

/* f(x) with the memories frozen */
static void rhs(const plant_c_state *s, const double *x, const held *u, double *f) {
    const params *p = &s->p;
    double xi_a, xi_m;
    double td = t_dot(s, x[0], u->i);
    double delta_dot = (u->delta_cmd - x[4]) / p->tau_delta;
    eval ev = drive(s, x, td, delta_dot, &xi_a, &xi_m);
    double rd = r_dot(s, x[0], &ev, xi_a, xi_m);
    double tau_w = ev.sigma * s->wd.area * p->r;
    double tau_l = load_torque(p, x[1], u->m_l);
    double j = p->j0 + u->m_l * p->l_m * p->l_m;
    double theta_dd = (tau_w - tau_l - s->d.c_theta * x[2] + u->tau_ext) / j;
    f[0] = td;
    f[1] = x[2];
    f[2] = theta_dd;
    f[3] = rd;
    f[4] = delta_dot;
}

static void add(const double *x, double h, const double *k, double *out) {
    for (int i = 0; i < 5; i++)
        out[i] = x[i] + h * k[i];
}

/* One classical RK4 substep, then clamp R, flush subnormals, update the memories. */
static eval substep(plant_c_state *s, const held *u, double h) {
    vec5 x, k1, k2, k3, k4, x2, x3, x4, xn;
    for (int i = 0; i < 5; i++)
        x[i] = s->x[i];
    double hh = h / 2.0;
    rhs(s, x, u, k1);
    add(x, hh, k1, x2);
    rhs(s, x2, u, k2);
    add(x, hh, k2, x3);
    rhs(s, x3, u, k3);
    add(x, h, k3, x4);
    rhs(s, x4, u, k4);
    double h6 = h / 6.0;
    for (int i = 0; i < 5; i++)
        xn[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    /* f64::clamp: NaN passes through */
    if (xn[3] < 0.0)
        xn[3] = 0.0;
    if (xn[3] > 1.0)
        xn[3] = 1.0;
    flush_subnormals(xn, 5);
    for (int i = 0; i < 5; i++)
        s->x[i] = xn[i];
    eval ev = eval_at(s, xn, u);
    update_memories(s, &ev, xn[0], xn[3]);
    return ev;
}

static held make_held(const plant_c_state *s) {
    held u;
    u.i = min_r(max_r(s->current, 0.0), s->p.wire.i_max);
    u.m_l = s->load_mass;
    u.delta_cmd = s->d.delta_pre + s->slack;
    u.tau_ext = s->tau_ext;
    return u;
}

static void reset_state(plant_c_state *s) {
    derive(s);
    s->x[0] = s->p.wire.ta;
    s->x[1] = s->p.theta0;
    s->x[2] = 0.0;
    s->x[3] = 1.0;
    s->x[4] = s->d.delta_pre;
    held u = {0.0, 0.0, s->d.delta_pre, 0.0};
    eval ev = eval_at(s, s->x, &u);
    s->mem.r_ma = heating_memory(s, s->x[0], ev.sigma, s->x[3]);
    s->mem.r_am = cooling_memory(s, s->x[0], ev.sigma, s->x[3]);
}

/* ---- lib.rs SmaFingerPlant ---- */

/* Watch::current: counts a warning when a clipping excursion begins. */
static void watch_current(plant_c_state *s) {
    double cmd = s->current;
    int c = cmd < 0.0 ? -1 : (cmd > s->p.wire.i_max ? 1 : 0);
    if (c != 0 && c != s->watch_clip)
        s->warnings++;
    s->watch_clip = c;
}

plant_c_state *plant_c_new(void) {
    plant_c_state *s = calloc(1, sizeof *s);
    if (s) {
        default_params(&s->p);
        s->mem.r_ma = 1.0;
        s->mem.r_am = 1.0;
        reset_state(s);
        s->last_taut = 1;
    }
    return s;
}

void plant_c_free(plant_c_state *s) { free(s); }

/* SmaFingerPlant::initialize with the default parameters and the inputs as set.
 * 0 ok, -1 a non-finite initial state. */
int plant_c_init(plant_c_state *s) {
    default_params(&s->p);
    reset_state(s);
    held u = make_held(s);
    s->last_mode = eval_at(s, s->x, &u).mode;
    s->last_taut = sigma_trial(s, s->x) > 0.0;
    s->watch_clip = 0;
    s->warnings = 0;
    for (int i = 0; i < 5; i++)
        if (!isfinite(s->x[i]))
            return -1;
    return 0;
}

void plant_c_set_inputs(plant_c_state *s, double current, double load_mass, double slack,
                        double tau_ext) {
    s->current = current;
    s->load_mass = load_mass;
    s->slack = slack;
    s->tau_ext = tau_ext;
}

/* SmaFingerPlant::do_step with the event log disabled (as in the benchmark); warnings
 * (clipping, over-temperature) are counted, as the FMU records them even then.
 * 0 ok, 1 warning, -1 error (non-finite state). */
int plant_c_do_step(plant_c_state *s, double h) {
    unsigned before_warnings = s->warnings;
    watch_current(s);
    unsigned long n = substeps(h, s->p.n_sub);
    double hs = h / (double)n;
    held u = make_held(s);
    double t_limit = s->p.wire.t_limit;
    for (unsigned long j = 0; j < n; j++) {
        double before = s->x[0];
        eval e = substep(s, &u, hs);
        if (s->x[0] > t_limit && before <= t_limit)
            s->warnings++;
        s->last_mode = e.mode;
        s->last_taut = e.taut;
    }
    for (int i = 0; i < 5; i++)
        if (!isfinite(s->x[i]))
            return -1;
    return s->warnings != before_warnings ? 1 : 0;
}

void plant_c_x(const plant_c_state *s, double out[5]) {
    for (int i = 0; i < 5; i++)
        out[i] = s->x[i];
}

void plant_c_memories(const plant_c_state *s, double out[2]) {
    out[0] = s->mem.r_ma;
    out[1] = s->mem.r_am;
}
