/*
 * Hot loops of the two-mass plant: eqs. 1-4 of the paper integrated with RK4 substeps,
 * its sensors, and the closed-loop driver of the offline simulator.
 *
 * Layouts are in plant_kernels.h (struct tm_plant_params, enum tm_state). The plant
 * node and the offline simulator run this one code, so they agree sample for sample.
 * The speed controller (eqs. 5-9) is twomass_control's kernel; tm_closed_loop calls it
 * through a function pointer, so this file depends on no controller.
 *
 * Built without -ffast-math and with -ffp-contract=off, and calling no libm function whose
 * result depends on the CPU: the same bits on every x86-64 CPU.
 */
#include <math.h>

#include "plant_kernels.h"

#define TWO_PI 6.283185307179586476925286766559

/* Python compares this with ctypes.sizeof(PlantStruct): a layout mismatch fails loudly. */
size_t tm_plant_params_size(void) { return sizeof(struct tm_plant_params); }

/* eq. 4: dead zone of the backlash, ms = mSD -+ eps/2 outside the gap, 0 inside. */
double tm_shaft_torque(double mSD, double eps)
{
    double half = 0.5 * eps;
    if (mSD > half) return mSD - half;
    if (mSD < -half) return mSD + half;
    return 0.0;
}

/*
 * tanh from + - * / alone, so that the plant gives the same bits on every x86-64 CPU:
 * glibc's tanh goes through expm1, which glibc binds at load time to an FMA or a plain
 * variant, and the two differ in the last bit for about one argument in a thousand.
 * With a = |x| = c + r, c = floor(a), 0 <= r < 1: tanh r from its continued fraction cut
 * after 19 (the [9/10] Pade approximant, r P(r^2) / Q(r^2)), then
 * tanh(r + c) = (tanh r + tanh c) / (1 + tanh r tanh c), where no term cancels.
 * Within 4 ulp of tanh; 1 for a >= 20, as rounding gives it.
 */
static const double TANH_INT[20] = {
    0.0, 0.7615941559557649, 0.9640275800758169, 0.9950547536867305,
    0.999329299739067, 0.9999092042625951, 0.9999877116507956, 0.9999983369439447,
    0.9999997749296758, 0.999999969540041, 0.9999999958776927, 0.9999999994421064,
    0.9999999999244973, 0.9999999999897818, 0.9999999999986171, 0.9999999999998128,
    0.9999999999999747, 0.9999999999999966, 0.9999999999999996, 0.9999999999999999};

static double portable_tanh(double x)
{
    double a = x < 0.0 ? -x : x;
    if (!(a < 20.0)) return x < 0.0 ? -1.0 : (x > 0.0 ? 1.0 : x); /* NaN stays NaN */
    int c = (int)a;
    double r = a - (double)c; /* exact */
    double y = r * r, y2 = y * y;
    /* Estrin's scheme: shorter dependency chains than Horner's */
    double P = (654729075.0 + 91891800.0 * y) + (2837835.0 + 25740.0 * y) * y2
               + 55.0 * (y2 * y2);
    double Q = (654729075.0 + 310134825.0 * y) + (18918900.0 + 315315.0 * y) * y2
               + (1485.0 + y) * (y2 * y2);
    double t = r * P / Q;
    if (c > 0) t = (t + TANH_INT[c]) / (1.0 + t * TANH_INT[c]);
    return x < 0.0 ? -t : t;
}

/* tanh instead of sgn keeps friction well posed at w = 0: no chattering at reversals. */
static double smooth_sign(double w, double w_stick) { return portable_tanh(w / w_stick); }

/* Load machine: active torque plus a passive torque that opposes the load speed. */
double tm_load_torque(double w2, double mLa, double mLp, double w_stick)
{
    return mLa + mLp * smooth_sign(w2, w_stick);
}

static double clamp(double v, double lim) { return v > lim ? lim : (v < -lim ? -lim : v); }

/* dx/dt of the plant; me_cmd is the limited torque reference. */
static void rhs(const double *x, double me_cmd, double mLa, double mLp,
                const struct tm_plant_params *p, double *dx)
{
    double ws = p->w_stick;
    /* eq. 4 */
    double ms = tm_shaft_torque(x[TM_MSD], p->eps);
    double sgn2 = smooth_sign(x[TM_W2], ws); /* friction and passive load share it */
    double mf1 = p->mf1_c * smooth_sign(x[TM_W1], ws) + p->mf1_v * x[TM_W1];
    double mf2 = p->mf2_c * sgn2 + p->mf2_v * x[TM_W2];
    double mL = mLa + mLp * sgn2; /* tm_load_torque */
    /* eq. 1: T1 dw1/dt = me - ms - mf1 */
    dx[TM_W1] = (x[TM_ME] - ms - mf1) / p->T1;
    /* eq. 2: T2 dw2/dt = ms - mL - mf2 */
    dx[TM_W2] = (ms - mL - mf2) / p->T2;
    /* eq. 3: Tc dmSD/dt = w1 - w2 */
    dx[TM_MSD] = (x[TM_W1] - x[TM_W2]) / p->Tc;
    /* first-order torque loop; Tm = 0 is handled in tm_advance */
    dx[TM_ME] = p->Tm > 0.0 ? (me_cmd - x[TM_ME]) / p->Tm : 0.0;
    dx[TM_TH1] = x[TM_W1] * p->w_N;
    dx[TM_TH2] = x[TM_W2] * p->w_N;
}

/* f(t, x, u, p) with u = [me_ref, mL_active, mL_passive]; t is unused (autonomous). */
void tm_f(double t, const double *x, const double *u, const struct tm_plant_params *p,
          double *dx)
{
    (void)t;
    rhs(x, clamp(u[0], p->me_max), u[1], u[2], p, dx);
}

/* Integrate x over one sampling period with RK4 substeps, me_ref held (ZOH). */
void tm_advance(double *x, double me_ref, double mLa, double mLp,
                const struct tm_plant_params *p)
{
    double me_cmd = clamp(me_ref, p->me_max);  /* converter current limit */
    if (p->Tm <= 0.0) x[TM_ME] = me_cmd;       /* ideal torque loop */
    int64_t n = p->substeps;
    double h = p->Ts / (double)n;
    double k1[TM_NX], k2[TM_NX], k3[TM_NX], k4[TM_NX], y[TM_NX];
    for (int64_t s = 0; s < n; ++s) {
        rhs(x, me_cmd, mLa, mLp, p, k1);
        for (int i = 0; i < TM_NX; ++i) y[i] = x[i] + 0.5 * h * k1[i];
        rhs(y, me_cmd, mLa, mLp, p, k2);
        for (int i = 0; i < TM_NX; ++i) y[i] = x[i] + 0.5 * h * k2[i];
        rhs(y, me_cmd, mLa, mLp, p, k3);
        for (int i = 0; i < TM_NX; ++i) y[i] = x[i] + h * k3[i];
        rhs(y, me_cmd, mLa, mLp, p, k4);
        double c = h / 6.0;
        for (int i = 0; i < TM_NX; ++i)
            x[i] += c * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

/* Integer count of an incremental encoder at shaft angle theta [rad]. */
double tm_encoder_count(double theta, double ppr) { return floor(theta * ppr / TWO_PI); }

/*
 * Sensors and true state at t_k. counts: previous encoder counts, updated.
 * meas = [w1, w2, me] as measured; state = [w1, w2, ms, mSD, me, mL] as they are.
 */
void tm_outputs(const double *x, double *counts, double mLa, double mLp, double me_noise,
                const struct tm_plant_params *p, double *meas, double *state)
{
    double ppr = (double)p->ppr;
    if (ppr > 0.0) {
        /* Speed from the count difference over one sample: quantised to one count / Ts. */
        double scale = TWO_PI / ppr / p->Ts / p->w_N;
        double n1 = tm_encoder_count(x[TM_TH1], ppr), n2 = tm_encoder_count(x[TM_TH2], ppr);
        meas[0] = (n1 - counts[0]) * scale;
        meas[1] = (n2 - counts[1]) * scale;
        counts[0] = n1;
        counts[1] = n2;
    } else {
        meas[0] = x[TM_W1];
        meas[1] = x[TM_W2];
    }
    meas[2] = x[TM_ME] + me_noise;
    state[0] = x[TM_W1];
    state[1] = x[TM_W2];
    /* eq. 4 */
    state[2] = tm_shaft_torque(x[TM_MSD], p->eps);
    state[3] = x[TM_MSD];
    state[4] = x[TM_ME];
    state[5] = tm_load_torque(x[TM_W2], mLa, mLp, p->w_stick);
}

/*
 * The closed loop over n samples with the plant's true w2, ms fed back (true_fb) or none;
 * control(ctrl, ctrl_state, ...) gives me_ref each sample. Returns the number of samples
 * done: fewer than n when me_ref became non-finite.
 */
long tm_closed_loop(double *x, double *counts, const struct tm_plant_params *p,
                    const double *noise, tm_control_fn control, const void *ctrl,
                    double *ctrl_state, const double *w_ref, const double *mLa,
                    const double *mLp, long n, int true_fb, double *meas, double *state,
                    double *cmd)
{
    for (long k = 0; k < n; ++k) {
        double *mk = meas + 3 * k, *sk = state + 6 * k, *ck = cmd + 3 * k;
        tm_outputs(x, counts, mLa[k], mLp[k], noise[k], p, mk, sk);
        double w2 = true_fb ? sk[1] : 0.0, ms = true_fb ? sk[2] : 0.0;
        double me_ref = control(ctrl, ctrl_state, w_ref[k], mk[0], w2, ms);
        ck[0] = me_ref;
        ck[1] = w2;
        ck[2] = ms;
        if (!isfinite(me_ref)) return k;
        tm_advance(x, me_ref, mLa[k], mLp[k], p);
    }
    return n;
}
