/*
 * Hot loops of the twomass rig: the two-mass plant (eqs. 1-4 of the paper) integrated
 * with RK4 substeps, its sensors, the PI speed controller with the k1, k2 feedbacks
 * (eqs. 5-9), and the fused closed loop of the offline simulator.
 *
 * The Python modules twomass_plant.dynamics and twomass_control.controller document the
 * layouts and call these functions; the plant node, the controller node and the offline
 * simulator all run this one code, so they agree sample for sample.
 *
 * Plant parameter vector p (PlantParams.packed()):
 *   0 T1, 1 T2, 2 Tc [s], 3 eps, 4 mf1_c, 5 mf1_v, 6 mf2_c, 7 mf2_v, 8 w_stick [p.u.],
 *   9 Tm [s], 10 me_max [p.u.], 11 Ts [s], 12 substeps, 13 ppr, 14 w_N [rad/s]
 * State x: 0 w1, 1 w2, 2 mSD, 3 me [p.u.], 4 th1, 5 th2 [rad]
 * Controller vector g: 0 KP, 1 KI, 2 k1, 3 k2, 4 Ts [s], 5 me_max [p.u.], 6 Tt [s]
 *
 * Built without -ffast-math: results are IEEE-exact and repeatable to the last bit.
 */
#include <math.h>

#define TWO_PI 6.283185307179586476925286766559

/* Dead zone of eq. 4. */
double tm_shaft_torque(double mSD, double eps)
{
    double half = 0.5 * eps;
    if (mSD > half) return mSD - half;
    if (mSD < -half) return mSD + half;
    return 0.0;
}

/* tanh instead of sgn keeps friction well posed at w = 0: no chattering at reversals. */
static double smooth_sign(double w, double w_stick) { return tanh(w / w_stick); }

/* Load machine: active torque plus a passive torque that opposes the load speed. */
double tm_load_torque(double w2, double mLa, double mLp, double w_stick)
{
    return mLa + mLp * smooth_sign(w2, w_stick);
}

static double clamp(double v, double lim) { return v > lim ? lim : (v < -lim ? -lim : v); }

/* dx/dt of the plant; me_cmd is the limited torque reference. */
static void rhs(const double *x, double me_cmd, double mLa, double mLp, const double *p,
                double *dx)
{
    double ws = p[8];
    double ms = tm_shaft_torque(x[2], p[3]);
    double mf1 = p[4] * smooth_sign(x[0], ws) + p[5] * x[0];
    double mf2 = p[6] * smooth_sign(x[1], ws) + p[7] * x[1];
    double mL = tm_load_torque(x[1], mLa, mLp, ws);
    dx[0] = (x[3] - ms - mf1) / p[0];      /* eq. 1 */
    dx[1] = (ms - mL - mf2) / p[1];        /* eq. 2 */
    dx[2] = (x[0] - x[1]) / p[2];          /* eq. 3 */
    dx[3] = p[9] > 0.0 ? (me_cmd - x[3]) / p[9] : 0.0;  /* first-order torque loop */
    dx[4] = x[0] * p[14];
    dx[5] = x[1] * p[14];
}

/* f(t, x, u, p) with u = [me_ref, mL_active, mL_passive]; t is unused (autonomous). */
void tm_f(double t, const double *x, const double *u, const double *p, double *dx)
{
    (void)t;
    rhs(x, clamp(u[0], p[10]), u[1], u[2], p, dx);
}

/* Integrate x over one sampling period with RK4 substeps, me_ref held (ZOH). */
void tm_advance(double *x, double me_ref, double mLa, double mLp, const double *p)
{
    double me_cmd = clamp(me_ref, p[10]);  /* converter current limit */
    if (p[9] <= 0.0) x[3] = me_cmd;        /* ideal torque loop */
    int n = (int)p[12];
    double h = p[11] / n;
    double k1[6], k2[6], k3[6], k4[6], y[6];
    for (int s = 0; s < n; ++s) {
        rhs(x, me_cmd, mLa, mLp, p, k1);
        for (int i = 0; i < 6; ++i) y[i] = x[i] + 0.5 * h * k1[i];
        rhs(y, me_cmd, mLa, mLp, p, k2);
        for (int i = 0; i < 6; ++i) y[i] = x[i] + 0.5 * h * k2[i];
        rhs(y, me_cmd, mLa, mLp, p, k3);
        for (int i = 0; i < 6; ++i) y[i] = x[i] + h * k3[i];
        rhs(y, me_cmd, mLa, mLp, p, k4);
        double c = h / 6.0;
        for (int i = 0; i < 6; ++i) x[i] += c * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

/* Integer count of an incremental encoder at shaft angle theta [rad]. */
double tm_encoder_count(double theta, double ppr) { return floor(theta * ppr / TWO_PI); }

/*
 * Sensors and true state at t_k. counts: previous encoder counts, updated.
 * meas = [w1, w2, me] as measured; state = [w1, w2, ms, mSD, me, mL] as they are.
 */
void tm_outputs(const double *x, double *counts, double mLa, double mLp, double me_noise,
                const double *p, double *meas, double *state)
{
    double ppr = p[13];
    if (ppr > 0.0) {
        /* Speed from the count difference over one sample: quantised to one count / Ts. */
        double scale = TWO_PI / ppr / p[11] / p[14];
        double n1 = tm_encoder_count(x[4], ppr), n2 = tm_encoder_count(x[5], ppr);
        meas[0] = (n1 - counts[0]) * scale;
        meas[1] = (n2 - counts[1]) * scale;
        counts[0] = n1;
        counts[1] = n2;
    } else {
        meas[0] = x[0];
        meas[1] = x[1];
    }
    meas[2] = x[3] + me_noise;
    state[0] = x[0];
    state[1] = x[1];
    state[2] = tm_shaft_torque(x[2], p[3]);
    state[3] = x[2];
    state[4] = x[3];
    state[5] = tm_load_torque(x[1], mLa, mLp, p[8]);
}

/* One sample of the speed controller; integ[0] is the PI integrator. */
double tm_control_step(const double *g, double *integ, double w_ref, double w1, double w2,
                       double ms)
{
    double e = w_ref - w1 - g[3] * (w1 - w2);   /* PI input with the k2 feedback */
    double u = g[0] * e + integ[0] - g[2] * ms;  /* eq. 9, minus the k1 feedback */
    double u_sat = clamp(u, g[5]);
    /* Back-calculation anti-windup: at the limit the integrator tracks the output. */
    integ[0] += g[4] * (g[1] * e + (u_sat - u) / g[6]);
    return u_sat;
}

/*
 * The closed loop over n samples with the plant's true w2, ms fed back (true_fb) or none.
 * Returns the number of samples done: fewer than n when me_ref became non-finite.
 */
long tm_closed_loop(double *x, double *counts, const double *p, const double *noise,
                    const double *g, double *integ, const double *w_ref, const double *mLa,
                    const double *mLp, long n, int true_fb, double *meas, double *state,
                    double *cmd)
{
    for (long k = 0; k < n; ++k) {
        double *mk = meas + 3 * k, *sk = state + 6 * k, *ck = cmd + 3 * k;
        tm_outputs(x, counts, mLa[k], mLp[k], noise[k], p, mk, sk);
        double w2 = true_fb ? sk[1] : 0.0, ms = true_fb ? sk[2] : 0.0;
        double me_ref = tm_control_step(g, integ, w_ref[k], mk[0], w2, ms);
        ck[0] = me_ref;
        ck[1] = w2;
        ck[2] = ms;
        if (!isfinite(me_ref)) return k;
        tm_advance(x, me_ref, mLa[k], mLp[k], p);
    }
    return n;
}
