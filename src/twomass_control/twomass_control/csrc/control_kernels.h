/*
 * The discrete PI speed controller with the k1 (shaft torque) and k2 (speed difference)
 * feedbacks (eqs. 5-9 of the paper), called from Python through ctypes.
 *
 * struct tc_controller mirrors twomass_control.controller.ControllerStruct: the gains of
 * eqs. 5-8 (the fields of the Gains tuple), then Ts, me_max and the effective Tt of
 * ControllerParams. tests/twomass_control/test_kernel_layout.py parses this header and
 * compares it with the Structure and with tc_controller_size().
 */
#ifndef TWOMASS_CONTROL_KERNELS_H
#define TWOMASS_CONTROL_KERNELS_H

#include <stddef.h>

struct tc_controller {
    double KP;      /* proportional gain (eq. 6) */
    double KI;      /* integral gain [1/s] (eq. 5) */
    double k1;      /* shaft torque feedback (eq. 8) */
    double k2;      /* speed difference feedback (eq. 7) */
    double Ts;      /* s, sampling period */
    double me_max;  /* p.u., limit of the torque reference (inf: none) */
    double Tt;      /* s, anti-windup tracking time constant, > 0 */
};

size_t tc_controller_size(void);
double tc_control_step(const struct tc_controller *c, double *xI, double w_ref, double w1,
                       double w2, double ms);
double tc_control_step_opaque(const void *c, double *xI, double w_ref, double w1, double w2,
                              double ms);

#endif
