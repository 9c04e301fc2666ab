/* flexjoint_controller.h -- a flexjoint controller as a plain C library (written by `flexjoint deploy`).
 *
 * Units: theta = motor angles [rad, link side], tau = joint torques [Nm], u = motor torque
 * command [Nm], all of length n = fj_n_joints(c); ref = NULL (the built-in trajectory of the
 * deployed configuration) or 5*n doubles: q_d and its 4 time derivatives, derivative-major
 * (ref[k*n + i] = k-th derivative of q_d of joint i).
 *
 * fj_step must be called once per period fj_period(c), with t = t0 + k*T, k = 0, 1, 2, ...
 * (t0 from fj_reset). It allocates nothing, takes no lock and makes no system call.
 * On a negative return code u is set to the safe value 0 (zero motor torque) and the
 * controller state is left as it was; fj_last_error() says why.
 */
#ifndef FLEXJOINT_CONTROLLER_H
#define FLEXJOINT_CONTROLLER_H

#ifdef __cplusplus
extern "C" {
#endif

typedef struct fj_controller fj_controller;

fj_controller *fj_create(const char *params_path);  /* NULL on failure; fj_last_error() says why */
const char *fj_last_error(void);
int    fj_n_joints(const fj_controller *c);
double fj_period(const fj_controller *c);           /* s */
int    fj_reset(fj_controller *c, double t0, const double *theta, const double *tau);
int    fj_step(fj_controller *c, double t, const double *theta, const double *tau,
               const double *ref, double *u);
void   fj_destroy(fj_controller *c);

/* additions */
#define FJ_OK          0
#define FJ_EARG       -1  /* NULL controller or array */
#define FJ_ENONFINITE -2  /* NaN or inf in theta, tau or ref */
#define FJ_ETIME      -3  /* t not after the previous sample, or off the period grid */
#define FJ_ESKIP      -4  /* t skips one or more periods */
#define FJ_ERESET     -5  /* fj_step before fj_reset */
#define FJ_EKERNEL    -6  /* the controller kernel failed or gave a non-finite command */
#define FJ_ENOREF     -7  /* ref = NULL but the params file has no trajectory */

const char *fj_version(void);                        /* params format version this library reads */
const char *fj_controller_name(const fj_controller *c);
const char *fj_robot_name(const fj_controller *c);
long   fj_trajectory_samples(const fj_controller *c); /* samples of the built-in trajectory (0: none) */
void   fj_safe_command(const fj_controller *c, double *u); /* the safe value: u = 0 */
/* a period without a measurement (a lost packet): the controller's state is held (no integration,
 * no adaptation), its clock advances to t (the next fj_step is at t + T) and the filtered
 * differences extrapolate the last measurement by one period; the caller holds its last u */
int    fj_hold(fj_controller *c, double t);
/* the next step on a scratch copy of the state, its result discarded: c is not changed, but the
 * step's code and data are in the caches when fj_step follows (call it shortly before fj_step
 * when the caller slept in between); ref as for fj_step (NULL: the built-in trajectory, else the
 * last ref given to fj_step). Allocates nothing, no system call. */
int    fj_warm(fj_controller *c, const double *ref);

#ifdef __cplusplus
}
#endif
#endif
