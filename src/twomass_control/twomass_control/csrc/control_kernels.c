/*
 * The speed controller of eqs. 5-9 (gains from eqs. 5-8 are computed in Python, in
 * twomass_control.controller.gains; this is the per-sample law of eq. 9 with the k1, k2
 * feedbacks and back-calculation anti-windup).
 *
 * The controller node, the offline simulator's per-sample loop and its fused loop all run
 * tc_control_step: the fused loop of twomass_plant gets tc_control_step_opaque as a
 * function pointer, so neither package's C code includes the other's.
 *
 * Built without -ffast-math and with -ffp-contract=off: results are IEEE-exact and
 * repeatable to the last bit.
 */
#include "control_kernels.h"

/* Python compares this with ctypes.sizeof(ControllerStruct). */
size_t tc_controller_size(void) { return sizeof(struct tc_controller); }

static double clamp(double v, double lim) { return v > lim ? lim : (v < -lim ? -lim : v); }

/* One sample of the speed controller; *xI is the PI integrator. */
double tc_control_step(const struct tc_controller *c, double *xI, double w_ref, double w1,
                       double w2, double ms)
{
    /* PI input with the k2 feedback: e = w_ref - w1 - k2 (w1 - w2) */
    double e = w_ref - w1 - c->k2 * (w1 - w2);
    /* eq. 9 minus the k1 feedback: u = KP e + x_I - k1 ms */
    double u = c->KP * e + *xI - c->k1 * ms;
    double u_sat = clamp(u, c->me_max);
    /* Back-calculation anti-windup: at the limit the integrator tracks the output. */
    *xI += c->Ts * (c->KI * e + (u_sat - u) / c->Tt);
    return u_sat;
}

/* The same step with the signature of the plant's tm_control_fn (opaque parameter block). */
double tc_control_step_opaque(const void *c, double *xI, double w_ref, double w1, double w2,
                              double ms)
{
    return tc_control_step((const struct tc_controller *)c, xI, w_ref, w1, w2, ms);
}
