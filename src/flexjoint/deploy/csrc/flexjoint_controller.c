/* flexjoint_controller.c -- the hand-written part of libflexjoint_controller.so.
 *
 * The controller itself (measurement processing and the controller step) is the object
 * file compiled by `flexjoint deploy` from flexjoint's numba kernels; its one entry point is
 * fj__kernel_step. This file reads the params file, checks the inputs and keeps the state.
 * Built with -DFJ_ROBOT=..., -DFJ_ROBOT_SHA=..., -DFJ_CONTROLLER=..., -DFJ_KERNEL_KEY=...
 */
#include "flexjoint_controller.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FJ_FORMAT_NAME "flexjoint-controller-params"
#define FJ_FORMAT_VERSION 1

extern int64_t fj__kernel_step(double t, const double *theta, const double *tau, const double *ref,
                               double *u, double *meas, double *filt, const double *fpar, double *buf,
                               int64_t nbuf, int64_t *ints, int64_t nints, int64_t uoff, int64_t n);

struct fj_controller {
    int n;
    double T;
    double fpar[3];      /* alpha_dtheta, alpha_dtau, T */
    int64_t nbuf, nints, uoff;
    double *buf, *buf0;  /* packed controller buffer, and its state after reset */
    int64_t *ints;
    double *meas, *filt; /* (4, n) measurement given to the kernel, (4, n) filter state */
    double *u_tmp;
    double *w_buf, *w_meas, *w_filt, *w_u, *ref_last; /* fj_warm's scratch state; the last ref given */
    int64_t *w_ints;
    int have_ref;
    double *traj;        /* (samples, 5, n) built-in trajectory, or NULL */
    long traj_samples;
    double traj_t0;
    double t0, t_prev;
    long k_prev;
    int started;
    char robot[64], controller[32];
};

static __thread char err_buf[512];
static __thread const char *err_msg = "";

static void set_err(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
#include <stdarg.h>
static void set_err(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err_buf, sizeof err_buf, fmt, ap);
    va_end(ap);
    err_msg = err_buf;
}

const char *fj_last_error(void) { return err_msg; }
const char *fj_version(void) { return FJ_FORMAT_NAME " 1"; }

/* ---------------------------------------------------------------- params file tokenizer */
typedef struct { char *p; const char *path; int line; } tok_t;

static char *next_tok(tok_t *t) {
    for (;;) {
        while (*t->p == ' ' || *t->p == '\t' || *t->p == '\r' || *t->p == '\n') {
            if (*t->p == '\n') t->line++;
            t->p++;
        }
        if (*t->p == '#') { while (*t->p && *t->p != '\n') t->p++; continue; }
        break;
    }
    if (!*t->p) return NULL;
    char *s = t->p;
    while (*t->p && *t->p != ' ' && *t->p != '\t' && *t->p != '\r' && *t->p != '\n') t->p++;
    if (*t->p) {
        if (*t->p == '\n') { *t->p = 0; t->p++; t->line++; } else { *t->p = 0; t->p++; }
    }
    return s;
}

static int tok_long(tok_t *t, const char *what, long *out) {
    char *s = next_tok(t), *e;
    if (!s) { set_err("%s:%d: %s: expected an integer, got the end of the file", t->path, t->line, what); return -1; }
    errno = 0;
    long v = strtol(s, &e, 10);
    if (*e || errno) { set_err("%s:%d: %s: expected an integer, got '%.40s'", t->path, t->line, what, s); return -1; }
    *out = v;
    return 0;
}

static int tok_number(tok_t *t, const char *what, double *out, int finite) {
    char *s = next_tok(t), *e;
    if (!s) { set_err("%s:%d: %s: expected a number, got the end of the file", t->path, t->line, what); return -1; }
    double v = strtod(s, &e);
    if (*e || (finite && !isfinite(v))) { set_err("%s:%d: %s: expected a finite number, got '%.40s'", t->path, t->line, what, s); return -1; }
    *out = v;
    return 0;
}

static int tok_double(tok_t *t, const char *what, double *out) { return tok_number(t, what, out, 1); }

static int tok_word(tok_t *t, const char *what, char *out, size_t size) {
    char *s = next_tok(t);
    if (!s) { set_err("%s:%d: %s: expected a word, got the end of the file", t->path, t->line, what); return -1; }
    if (strlen(s) >= size) { set_err("%s:%d: %s: '%.40s' is too long", t->path, t->line, what, s); return -1; }
    strcpy(out, s);
    return 0;
}

static char *read_file(const char *path, long *size) {
    FILE *f = fopen(path, "rb");
    if (!f) { set_err("%s: cannot open: %s", path, strerror(errno)); return NULL; }
    fseek(f, 0, SEEK_END);
    long sz = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *b = malloc((size_t)sz + 1);
    if (!b) { fclose(f); set_err("%s: out of memory", path); return NULL; }
    if (sz > 0 && fread(b, 1, (size_t)sz, f) != (size_t)sz) {
        fclose(f); free(b); set_err("%s: read error", path); return NULL;
    }
    fclose(f);
    b[sz] = 0;
    if (size) *size = sz;
    return b;
}

/* checksum of the trajectory table: sum of its 64-bit words w_i times (2i + 1), modulo 2^64 */
static uint64_t wsum64(const unsigned char *p, size_t n) {
    uint64_t h = 0, w;
    for (size_t i = 0; i < n / 8; i++) { memcpy(&w, p + 8 * i, 8); h += w * (2 * (uint64_t)i + 1); }
    return h;
}

void fj_destroy(fj_controller *c) {
    if (!c) return;
    free(c->buf); free(c->buf0); free(c->ints); free(c->meas); free(c->filt); free(c->u_tmp); free(c->traj);
    free(c->w_buf); free(c->w_meas); free(c->w_filt); free(c->w_u); free(c->ref_last); free(c->w_ints);
    free(c);
}

static fj_controller *fail(fj_controller *c, char *text) {
    free(text);
    fj_destroy(c);
    return NULL;
}

fj_controller *fj_create(const char *params_path) {
    if (!params_path) { set_err("fj_create: params_path is NULL"); return NULL; }
    char *text = read_file(params_path, NULL);
    if (!text) return NULL;
    fj_controller *c = calloc(1, sizeof *c);
    if (!c) { set_err("out of memory"); free(text); return NULL; }
    tok_t t = {text, params_path, 1};
    char w[128], sha[80], key[80];
    long v;
    /* header: format NAME VERSION */
    if (tok_word(&t, "format", w, sizeof w) || strcmp(w, "format") != 0) {
        set_err("%s: not a flexjoint params file (expected 'format " FJ_FORMAT_NAME " %d' first)", params_path,
                FJ_FORMAT_VERSION);
        return fail(c, text);
    }
    if (tok_word(&t, "format", w, sizeof w)) return fail(c, text);
    if (strcmp(w, FJ_FORMAT_NAME) != 0) {
        set_err("%s:%d: format: expected '" FJ_FORMAT_NAME "', got '%s'", params_path, t.line, w);
        return fail(c, text);
    }
    if (tok_long(&t, "format version", &v)) return fail(c, text);
    if (v != FJ_FORMAT_VERSION) {
        set_err("%s: params format version %ld, this library reads version %d; redeploy (flexjoint deploy) "
                "or use the library of that version", params_path, v, FJ_FORMAT_VERSION);
        return fail(c, text);
    }
    int have_n = 0, have_T = 0, have_buf = 0, have_ints = 0, have_id = 0;
    char *s;
    while ((s = next_tok(&t)) != NULL) {
        if (!strcmp(s, "end")) break;
        if (!strcmp(s, "robot")) {
            if (tok_word(&t, "robot", c->robot, sizeof c->robot) || tok_word(&t, "robot sha256", sha, sizeof sha))
                return fail(c, text);
            if (strcmp(c->robot, FJ_ROBOT) != 0 || strcmp(sha, FJ_ROBOT_SHA) != 0) {
                set_err("%s: params for robot '%s' (model sha256 %.12s...), this library is built for robot '%s' "
                        "(%.12s...); use the library deployed for that robot", params_path, c->robot, sha,
                        FJ_ROBOT, FJ_ROBOT_SHA);
                return fail(c, text);
            }
            have_id |= 1;
        } else if (!strcmp(s, "controller")) {
            if (tok_word(&t, "controller", c->controller, sizeof c->controller) ||
                tok_word(&t, "kernel key", key, sizeof key))
                return fail(c, text);
            if (strcmp(c->controller, FJ_CONTROLLER) != 0 || strcmp(key, FJ_KERNEL_KEY) != 0) {
                set_err("%s: params for controller '%s' of kernel version %.12s..., this library runs '%s' of "
                        "kernel version %.12s...; redeploy", params_path, c->controller, key, FJ_CONTROLLER,
                        FJ_KERNEL_KEY);
                return fail(c, text);
            }
            have_id |= 2;
        } else if (!strcmp(s, "n")) {
            if (tok_long(&t, "n", &v)) return fail(c, text);
            if (v < 1 || v > 64) { set_err("%s:%d: n must be 1..64, got %ld", params_path, t.line, v); return fail(c, text); }
            c->n = (int)v; have_n = 1;
        } else if (!strcmp(s, "period")) {
            if (tok_double(&t, "period", &c->T)) return fail(c, text);
            if (!(c->T > 0)) { set_err("%s:%d: period must be > 0", params_path, t.line); return fail(c, text); }
            have_T = 1;
        } else if (!strcmp(s, "filter")) {
            if (tok_double(&t, "filter alpha_dtheta", &c->fpar[0]) || tok_double(&t, "filter alpha_dtau", &c->fpar[1]))
                return fail(c, text);
        } else if (!strcmp(s, "u_offset")) {
            if (tok_long(&t, "u_offset", &v)) return fail(c, text);
            c->uoff = v;
        } else if (!strcmp(s, "ints")) {
            if (tok_long(&t, "ints count", &v)) return fail(c, text);
            if (v < 2 || v > 100000) { set_err("%s:%d: ints count %ld out of range", params_path, t.line, v); return fail(c, text); }
            c->nints = v;
            c->ints = calloc((size_t)v, sizeof *c->ints);
            if (!c->ints) { set_err("out of memory"); return fail(c, text); }
            for (long i = 0; i < v; i++) {
                long x;
                if (tok_long(&t, "ints value", &x)) return fail(c, text);
                c->ints[i] = x;
            }
            have_ints = 1;
        } else if (!strcmp(s, "buf")) {
            if (tok_long(&t, "buf count", &v)) return fail(c, text);
            if (v < 1 || v > 100000000) { set_err("%s:%d: buf count %ld out of range", params_path, t.line, v); return fail(c, text); }
            c->nbuf = v;
            c->buf = calloc((size_t)v, sizeof(double));
            c->buf0 = calloc((size_t)v, sizeof(double));
            if (!c->buf || !c->buf0) { set_err("out of memory"); return fail(c, text); }
            have_buf = 1;
        } else if (!strcmp(s, "seg")) {
            long off, size;
            if (!have_buf) { set_err("%s:%d: 'seg' before 'buf'", params_path, t.line); return fail(c, text); }
            if (tok_word(&t, "seg name", w, sizeof w) || tok_long(&t, "seg offset", &off) || tok_long(&t, "seg size", &size))
                return fail(c, text);
            if (off < 0 || size < 0 || off + size > c->nbuf) {
                set_err("%s:%d: segment %s [%ld, %ld) outside the buffer of %ld", params_path, t.line, w, off, off + size,
                        (long)c->nbuf);
                return fail(c, text);
            }
            for (long i = 0; i < size; i++) {
                char what[160];
                snprintf(what, sizeof what, "segment %s value %ld", w, i);
                if (tok_number(&t, what, &c->buf0[off + i], 0)) return fail(c, text);  /* inf: e.g. an unset bound */
            }
        } else if (!strcmp(s, "trajectory")) {
            if (tok_word(&t, "trajectory", w, sizeof w)) return fail(c, text);
            if (!strcmp(w, "none")) continue;
            if (strcmp(w, "table") != 0) { set_err("%s:%d: trajectory: expected 'none' or 'table', got '%s'", params_path, t.line, w); return fail(c, text); }
            char file[256], hash[40];
            long samples;
            if (tok_word(&t, "trajectory file", file, sizeof file) || tok_long(&t, "trajectory samples", &samples) ||
                tok_double(&t, "trajectory t0", &c->traj_t0) || tok_word(&t, "trajectory checksum", hash, sizeof hash))
                return fail(c, text);
            if (!have_n) { set_err("%s:%d: 'trajectory' before 'n'", params_path, t.line); return fail(c, text); }
            char path[1024];
            const char *slash = strrchr(params_path, '/');
            if (file[0] == '/' || !slash) snprintf(path, sizeof path, "%s", file);
            else snprintf(path, sizeof path, "%.*s/%s", (int)(slash - params_path), params_path, file);
            long sz;
            char *tb = read_file(path, &sz);
            if (!tb) return fail(c, text);
            if (samples < 1 || sz != samples * 5 * c->n * (long)sizeof(double)) {
                set_err("%s: %ld bytes, expected %ld samples x 5 x %d doubles", path, sz, samples, c->n);
                free(tb); return fail(c, text);
            }
            char hx[20];
            snprintf(hx, sizeof hx, "%016llx", (unsigned long long)wsum64((unsigned char *)tb, (size_t)sz));
            if (strcmp(hx, hash) != 0) {
                set_err("%s: checksum %s, the params file expects %s (file changed?)", path, hx, hash);
                free(tb); return fail(c, text);
            }
            c->traj = (double *)tb;
            c->traj_samples = samples;
        } else {
            set_err("%s:%d: unknown key '%.40s'", params_path, t.line, s);
            return fail(c, text);
        }
    }
    free(text);
    if (have_id != 3 || !have_n || !have_T || !have_buf || !have_ints) {
        set_err("%s: incomplete params file (needs robot, controller, n, period, ints, buf)", params_path);
        fj_destroy(c);
        return NULL;
    }
    if (c->ints[0] != c->n || c->uoff < 0 || c->uoff + c->n > c->nbuf) {
        set_err("%s: inconsistent layout (ints[0] = %ld, n = %d, u_offset = %ld)", params_path, (long)c->ints[0], c->n,
                (long)c->uoff);
        fj_destroy(c);
        return NULL;
    }
    c->fpar[2] = c->T;
    c->meas = calloc(4 * (size_t)c->n, sizeof(double));
    c->filt = calloc(4 * (size_t)c->n, sizeof(double));
    c->u_tmp = calloc((size_t)c->n, sizeof(double));
    c->w_buf = calloc((size_t)c->nbuf, sizeof(double));
    c->w_ints = calloc((size_t)c->nints, sizeof(int64_t));
    c->w_meas = calloc(4 * (size_t)c->n, sizeof(double));
    c->w_filt = calloc(4 * (size_t)c->n, sizeof(double));
    c->w_u = calloc((size_t)c->n, sizeof(double));
    c->ref_last = calloc(5 * (size_t)c->n, sizeof(double));
    if (!c->meas || !c->filt || !c->u_tmp || !c->w_buf || !c->w_ints || !c->w_meas || !c->w_filt || !c->w_u ||
        !c->ref_last) { set_err("out of memory"); fj_destroy(c); return NULL; }
    memcpy(c->buf, c->buf0, (size_t)c->nbuf * sizeof(double));
    c->started = 0;
    return c;
}

int fj_n_joints(const fj_controller *c) { return c ? c->n : 0; }
double fj_period(const fj_controller *c) { return c ? c->T : 0.0; }
const char *fj_controller_name(const fj_controller *c) { return c ? c->controller : ""; }
const char *fj_robot_name(const fj_controller *c) { return c ? c->robot : ""; }
long fj_trajectory_samples(const fj_controller *c) { return c ? c->traj_samples : 0; }

void fj_safe_command(const fj_controller *c, double *u) {
    if (!c || !u) return;
    for (int i = 0; i < c->n; i++) u[i] = 0.0;
}

int fj_reset(fj_controller *c, double t0, const double *theta, const double *tau) {
    if (!c || !theta || !tau) { err_msg = "fj_reset: NULL argument"; return FJ_EARG; }
    int n = c->n;
    if (!isfinite(t0)) { err_msg = "fj_reset: t0 is not finite"; return FJ_ENONFINITE; }
    for (int i = 0; i < n; i++)
        if (!isfinite(theta[i]) || !isfinite(tau[i])) { err_msg = "fj_reset: theta or tau is not finite"; return FJ_ENONFINITE; }
    memcpy(c->buf, c->buf0, (size_t)c->nbuf * sizeof(double));
    /* the filtered differences start at zero velocity and torque rate: the robot is at rest */
    for (int i = 0; i < n; i++) {
        c->filt[i] = theta[i];
        c->filt[n + i] = tau[i];
        c->filt[2 * n + i] = 0.0;
        c->filt[3 * n + i] = 0.0;
    }
    c->t0 = t0;
    c->t_prev = t0;
    c->k_prev = -1;
    c->have_ref = 0;
    c->started = 1;
    return FJ_OK;
}

/* the built-in trajectory's sample at time t (the table ends: its last sample is held) */
static const double *traj_row(const fj_controller *c, double t) {
    long j = lround((t - c->traj_t0) / c->T);
    if (j < 0) j = 0;
    if (j >= c->traj_samples) j = c->traj_samples - 1;
    return c->traj + (size_t)j * 5 * c->n;
}

/* the last measurement one period on (filt's values plus T times its differences), into theta and
 * tau (which may be filt's own rows) */
static void extrapolated(const fj_controller *c, double *theta, double *tau) {
    int n = c->n;
    for (int i = 0; i < n; i++) {
        theta[i] = c->filt[i] + c->T * c->filt[2 * n + i];
        tau[i] = c->filt[n + i] + c->T * c->filt[3 * n + i];
    }
}

/* t on the grid and the next sample: 0, else an error code (err_msg set, naming `fn`) */
static int check_time(fj_controller *c, double t, const char *fn) {
    if (!isfinite(t)) { set_err("%s: t is not finite", fn); return FJ_ENONFINITE; }
    double kf = (t - c->t0) / c->T;
    long k = lround(kf);
    if (fabs(kf - (double)k) > 0.25 || k <= c->k_prev) {
        set_err(k <= c->k_prev ? "%s: time is not after the previous sample" : "%s: t is off the period grid t0 + k*T", fn);
        return FJ_ETIME;
    }
    if (k != c->k_prev + 1) { set_err("%s: a period was skipped", fn); return FJ_ESKIP; }
    return 0;
}

int fj_hold(fj_controller *c, double t) {
    if (!c) { err_msg = "fj_hold: NULL argument"; return FJ_EARG; }
    if (!c->started) { err_msg = "fj_hold: call fj_reset first"; return FJ_ERESET; }
    int rc = check_time(c, t, "fj_hold");
    if (rc != 0) return rc;
    extrapolated(c, c->filt, c->filt + c->n);  /* the previous sample, one period on: the next difference stays a velocity */
    c->k_prev++;
    c->t_prev = t;
    return FJ_OK;
}

int fj_step(fj_controller *c, double t, const double *theta, const double *tau, const double *ref, double *u) {
    if (!c || !theta || !tau || !u) { err_msg = "fj_step: NULL argument"; if (c && u) fj_safe_command(c, u); return FJ_EARG; }
    int n = c->n;
    if (!c->started) { err_msg = "fj_step: call fj_reset first"; fj_safe_command(c, u); return FJ_ERESET; }
    for (int i = 0; i < n; i++)
        if (!isfinite(theta[i]) || !isfinite(tau[i])) {
            err_msg = "fj_step: theta or tau is not finite"; fj_safe_command(c, u); return FJ_ENONFINITE;
        }
    int rc = check_time(c, t, "fj_step");
    if (rc != 0) { fj_safe_command(c, u); return rc; }
    long k = c->k_prev + 1;
    const double *r = ref;
    if (r) {
        for (int i = 0; i < 5 * n; i++)
            if (!isfinite(r[i])) { err_msg = "fj_step: ref is not finite"; fj_safe_command(c, u); return FJ_ENONFINITE; }
        for (int i = 0; i < 5 * n; i++) c->ref_last[i] = r[i];
        c->have_ref = 1;
    } else {
        if (!c->traj) { err_msg = "fj_step: ref is NULL and the params file has no trajectory"; fj_safe_command(c, u); return FJ_ENOREF; }
        r = traj_row(c, t);
    }
    int64_t krc = fj__kernel_step(t, theta, tau, r, c->u_tmp, c->meas, c->filt, c->fpar, c->buf, c->nbuf, c->ints,
                                  c->nints, c->uoff, n);
    int bad = krc != 0;
    for (int i = 0; i < n && !bad; i++) bad = !isfinite(c->u_tmp[i]);
    c->k_prev = k;
    c->t_prev = t;
    if (bad) { err_msg = "fj_step: the controller kernel failed or gave a non-finite command"; fj_safe_command(c, u); return FJ_EKERNEL; }
    for (int i = 0; i < n; i++) u[i] = c->u_tmp[i];
    return FJ_OK;
}

/* The next step on a scratch copy of the state: its code, constants and state are in the caches
 * and the branch predictors trained when fj_step follows (e.g. after the caller slept). The
 * scratch step runs at the next sample's time on the last measurement extrapolated by one
 * period (as fj_hold does) and ref (NULL: the built-in trajectory, else the last ref given to
 * fj_step); its result is discarded. c is not changed. Allocates nothing, no system call. */
int fj_warm(fj_controller *c, const double *ref) {
    if (!c) { err_msg = "fj_warm: NULL argument"; return FJ_EARG; }
    if (!c->started) { err_msg = "fj_warm: call fj_reset first"; return FJ_ERESET; }
    int n = c->n;
    long k = c->k_prev + 1;
    double t = c->t0 + (double)k * c->T;
    const double *r = ref;
    if (!r) {
        if (c->traj) {
            r = traj_row(c, t);
        } else if (c->have_ref) {
            r = c->ref_last;
        } else {
            err_msg = "fj_warm: ref is NULL, the params file has no trajectory and fj_step had no ref yet";
            return FJ_ENOREF;
        }
    }
    memcpy(c->w_buf, c->buf, (size_t)c->nbuf * sizeof(double));
    memcpy(c->w_ints, c->ints, (size_t)c->nints * sizeof(int64_t));
    memcpy(c->w_filt, c->filt, 4 * (size_t)n * sizeof(double));
    double th[64], ta[64];  /* (n <= 64: fj_create) */
    extrapolated(c, th, ta);
    (void)fj__kernel_step(t, th, ta, r, c->w_u, c->w_meas, c->w_filt, c->fpar, c->w_buf, c->nbuf, c->w_ints,
                          c->nints, c->uoff, n);
    return FJ_OK;
}

/* ---------------------------------------------------------------- helper of the compiled kernel
 * The kernel's array reshapes call this (numba's numba_attempt_nocopy_reshape, itself numpy's
 * _attempt_nocopy_reshape, BSD-licensed; renamed in the object file by `flexjoint deploy`).
 * Returns 1 and fills newstrides when the reshape needs no copy (always, for the kernel's
 * contiguous buffers). Hidden: not part of the library's interface. */
#define FJ_MAXDIMS 32
__attribute__((visibility("hidden"))) int fj__attempt_nocopy_reshape(
    int64_t nd, const int64_t *dims, const int64_t *strides, int64_t newnd, const int64_t *newdims,
    int64_t *newstrides, int64_t itemsize, int is_f_order) {
    int oldnd = 0;
    int64_t olddims[FJ_MAXDIMS], oldstrides[FJ_MAXDIMS];
    int64_t np, op, last_stride;
    int oi, oj, ok, ni, nj, nk;
    if (nd > FJ_MAXDIMS) return 0;
    if (!is_f_order && nd == 1 && (strides[0] == itemsize || dims[0] == 1) && dims[0] != 0) {
        /* fastest path (most of the kernels' calls: a contiguous 1-d buffer viewed as n-d) */
        int64_t count = 1;
        for (ni = 0; ni < newnd; ni++) count *= newdims[ni];
        if (count != dims[0]) return 0;  /* (another element count: not a reshape) */
        int64_t acc = itemsize;
        for (ni = (int)newnd - 1; ni >= 0; ni--) { newstrides[ni] = acc; acc *= newdims[ni]; }
        return 1;
    }
    if (!is_f_order) {  /* fast path (the kernels' case): a C-contiguous array takes C-contiguous strides */
        int64_t acc = itemsize, nold = 1, nnew = 1;
        int contiguous = 1;
        for (oi = (int)nd - 1; oi >= 0; oi--) {
            if (dims[oi] != 1 && strides[oi] != acc) contiguous = 0;
            acc *= dims[oi];
            nold *= dims[oi];
        }
        for (ni = 0; ni < newnd; ni++) nnew *= newdims[ni];
        if (contiguous && nold == nnew && nold != 0) {
            acc = itemsize;
            for (ni = (int)newnd - 1; ni >= 0; ni--) { newstrides[ni] = acc; acc *= newdims[ni]; }
            return 1;
        }
    }
    for (oi = 0; oi < nd; oi++)
        if (dims[oi] != 1) { olddims[oldnd] = dims[oi]; oldstrides[oldnd] = strides[oi]; oldnd++; }
    np = 1;
    for (ni = 0; ni < newnd; ni++) np *= newdims[ni];
    op = 1;
    for (oi = 0; oi < oldnd; oi++) op *= olddims[oi];
    if (np != op) return 0;
    if (np == 0) { for (ni = 0; ni < newnd; ni++) newstrides[ni] = itemsize; return 1; }
    oi = 0; oj = 1; ni = 0; nj = 1;
    while (ni < newnd && oi < oldnd) {
        np = newdims[ni];
        op = olddims[oi];
        while (np != op) {
            if (np < op) np *= newdims[nj++];
            else op *= olddims[oj++];
        }
        for (ok = oi; ok < oj - 1; ok++) {
            if (is_f_order) { if (oldstrides[ok + 1] != olddims[ok] * oldstrides[ok]) return 0; }
            else if (oldstrides[ok] != olddims[ok + 1] * oldstrides[ok + 1]) return 0;
        }
        if (is_f_order) {
            newstrides[ni] = oldstrides[oi];
            for (nk = ni + 1; nk < nj; nk++) newstrides[nk] = newstrides[nk - 1] * newdims[nk - 1];
        } else {
            newstrides[nj - 1] = oldstrides[oj - 1];
            for (nk = nj - 1; nk > ni; nk--) newstrides[nk - 1] = newstrides[nk] * newdims[nk];
        }
        ni = nj++;
        oi = oj++;
    }
    last_stride = ni >= 1 ? newstrides[ni - 1] : itemsize;
    if (is_f_order) last_stride *= newdims[ni - 1];
    for (nk = ni; nk < newnd; nk++) newstrides[nk] = last_stride;
    return 1;
}
