/*
 * The two-mass plant (eqs. 1-4 of the paper) as called from Python through ctypes.
 *
 * struct tm_plant_params mirrors twomass_plant.kernels.PlantStruct, which is built from
 * the fields of the PlantParams dataclass (same names, same order; float -> double,
 * int -> int64_t). tests/twomass_plant/test_kernel_layout.py parses this header and
 * compares it with the Structure and with tm_plant_params_size().
 *
 * The plant knows nothing of the control law: the closed-loop driver tm_closed_loop
 * takes the controller as a function pointer (tm_control_fn) and an opaque parameter
 * block, so twomass_plant stays below twomass_control in the layering.
 */
#ifndef TWOMASS_PLANT_KERNELS_H
#define TWOMASS_PLANT_KERNELS_H

#include <stddef.h>
#include <stdint.h>

struct tm_plant_params {
    double T1;        /* s, motor mechanical time constant (eq. 1) */
    double T2;        /* s, load mechanical time constant (eq. 2) */
    double Tc;        /* s, shaft stiffness time constant (eq. 3) */
    double eps;       /* p.u., backlash width (eq. 4) */
    double mf1_c;     /* p.u., Coulomb friction of the motor */
    double mf1_v;     /* p.u., viscous friction of the motor */
    double mf2_c;     /* p.u., Coulomb friction of the load machine */
    double mf2_v;     /* p.u., viscous friction of the load machine */
    double w_stick;   /* p.u., tanh width of friction and passive load */
    double Tm;        /* s, torque loop time constant (0: ideal) */
    double me_max;    /* p.u., converter torque limit (inf: none) */
    double Ts;        /* s, sampling period */
    int64_t substeps; /* RK4 substeps per sampling period, >= 1 */
    int64_t ppr;      /* encoder pulses per revolution (0: ideal speed sensor) */
    double w_N;       /* rad/s, nominal speed of the per-unit system */
};

/* State vector x[TM_NX]; the same order as twomass_plant.dynamics.X_*. */
enum tm_state {
    TM_W1,   /* p.u., motor speed */
    TM_W2,   /* p.u., load speed */
    TM_MSD,  /* p.u., shaft torque before the backlash (eq. 3) */
    TM_ME,   /* p.u., motor torque after the torque loop */
    TM_TH1,  /* rad, motor shaft angle seen by its encoder */
    TM_TH2,  /* rad, load shaft angle seen by its encoder */
    TM_NX
};

/*
 * One sample of a speed controller: me_ref from w_ref, the measured w1 and the fed-back
 * w2, ms. ctrl is the controller's read-only parameter block, ctrl_state what it keeps
 * between samples; both are opaque here.
 */
typedef double (*tm_control_fn)(const void *ctrl, double *ctrl_state, double w_ref,
                                double w1, double w2, double ms);

size_t tm_plant_params_size(void);
double tm_shaft_torque(double mSD, double eps);
double tm_load_torque(double w2, double mLa, double mLp, double w_stick);
double tm_encoder_count(double theta, double ppr);
void tm_f(double t, const double *x, const double *u, const struct tm_plant_params *p,
          double *dx);
void tm_advance(double *x, double me_ref, double mLa, double mLp,
                const struct tm_plant_params *p);
void tm_outputs(const double *x, double *counts, double mLa, double mLp, double me_noise,
                const struct tm_plant_params *p, double *meas, double *state);
long tm_closed_loop(double *x, double *counts, const struct tm_plant_params *p,
                    const double *noise, tm_control_fn control, const void *ctrl,
                    double *ctrl_state, const double *w_ref, const double *mLa,
                    const double *mLp, long n, int true_fb, double *meas, double *state,
                    double *cmd);

#endif
