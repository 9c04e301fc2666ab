/* flexjoint-rt -- real-time runner of a deployed flexjoint controller (docs/deploy.md).
 *
 *   flexjoint-rt --robot HOST:PORT [--params FILE] [--duration S] [--stats FILE.json]
 *                [--max-losses K] [--connect-timeout S] [--cycle-log FILE]
 *                [--spin-us US] [--no-warm] [--cpu N] [--no-pm-qos]
 *                [--standby-cpu N] [--standby-us US] [--no-standby]
 *
 * Sends HELLO to the robot until its first STATE arrives (fj_reset with it), then runs at the
 * controller's period on an absolute CLOCK_MONOTONIC clock_nanosleep, starting when the robot's
 * first STATE arrived. Each cycle takes the newest well-formed STATE and steps the controller at
 * that STATE's own sample time, t0 + (seq - seq0) T, after holding (fj_hold) the robot samples it
 * did not answer, so that the measurement, the reference and the controller's clock always belong
 * to one sample; it sends the COMMAND (seq: the STATE answered; t: its sample time). A cycle
 * without a new STATE a quarter period after its deadline is lost: the last command is sent again.
 * After K periods without a new STATE (or K robot samples not answered) it trips: zero torque, a
 * STOP packet, exit code 3. Default K: the periods in 20 ms, at least 20 (Franka's rule of 20
 * lost packets at 1 kHz): 60 at 3 kHz. A cycle taken a period or more late (no thread of the
 * runner was scheduled: a stall) skips the periods that passed (counted as missed). The run ends when the
 * controller has answered the robot's sample --duration/T - 1.
 * Each cycle sleeps until --spin-us (default 150, at most T/2) before its deadline, runs fj_warm
 * (the next step on a scratch copy of the controller's state: after a sleep the step's code and
 * data are out of the caches, and fj_step takes up to twice as long; --no-warm: not) and spins
 * until the deadline. --cpu N: run on CPU N only (sched_setaffinity).
 * A standby thread (default when the process may run on two CPUs or more; --no-standby: not) runs
 * on another CPU (--standby-cpu N; default the next allowed CPU after the primary's, which then
 * runs on --cpu or the first allowed CPU), wakes --standby-us (default 100) after each deadline
 * and, when the primary has not taken that cycle (its CPU was not running it: on a VM the host
 * deschedules a vCPU for milliseconds at times), runs the cycle itself. One lock keeps the two
 * threads out of each other's cycles, so the controller's state sees one sequence of calls
 * whichever thread makes them; the standby never waits for the lock (a cycle the primary is in
 * is the primary's). After a cycle of its own the standby warms up before the next deadline and
 * takes that cycle 20 us after it unless the primary has (the primary's CPU mostly stalls for
 * several periods).
 * For the run it holds the CPUs' wake-up latency at 0 through /dev/cpu_dma_latency (PM QoS, as
 * cyclictest does), when permitted: idle CPUs then poll instead of halting, which on a VM keeps
 * the host from descheduling an idle vCPU between periods; --no-pm-qos: not.
 * --stats: wake_latency_us is the wake-up's lateness against the time asked for (deadline -
 * spin), command_us the time from the deadline to the COMMAND sent, step_us the fj_step call.
 * Exit 0 after a full --duration; 2 bad arguments / params; 4 controller error, or the robot
 * fell more than half the run behind the runner's clock.
 * --cycle-log FILE: one record of 4 little-endian doubles per cycle (written after the run): the
 * robot sample the cycle stepped on (-1: lost, -2: skipped after a stall), wake-up latency [us],
 * fj_step time [us] (0 when none), the time from the deadline to the COMMAND sent [us].
 */
#define _GNU_SOURCE
#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <netdb.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "flexjoint_controller.h"
#include "fj_protocol.h"

#define MAXN 64
#define SPIN_US_DEFAULT 150.0  /* --spin-us */
#define STANDBY_US_DEFAULT 100.0  /* --standby-us */
static volatile sig_atomic_t stop_requested = 0;
static void on_signal(int s) { (void)s; stop_requested = 1; }

static int64_t now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}
static void sleep_until(int64_t t) {
    struct timespec ts = {t / 1000000000LL, t % 1000000000LL};
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR && !stop_requested) {}
}
static int cmp_double(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}
static void percentiles(double *v, long m, FILE *f, const char *name, int last) {
    double p50 = 0, p99 = 0, p999 = 0, mx = 0;
    if (m > 0) {
        qsort(v, (size_t)m, sizeof *v, cmp_double);
        p50 = v[(long)(0.50 * (m - 1))];
        p99 = v[(long)(0.99 * (m - 1))];
        p999 = v[(long)(0.999 * (m - 1))];
        mx = v[m - 1];
    }
    fprintf(f, "  \"%s\": {\"p50\": %.3f, \"p99\": %.3f, \"p999\": %.3f, \"max\": %.3f}%s\n", name, p50, p99, p999, mx,
            last ? "" : ",");
}
static void usage(void) {
    fprintf(stderr, "usage: flexjoint-rt --robot HOST:PORT [--params FILE] [--duration S] [--stats FILE.json] "
                    "[--max-losses K] [--connect-timeout S] [--cycle-log FILE] [--spin-us US] [--no-warm] [--cpu N] [--no-pm-qos] "
                    "[--standby-cpu N] [--standby-us US] [--no-standby]\n");
}

/* ---------------------------------------------------------------- the loop (primary + standby) */
/* The loop's state: touched only by the thread holding the lock (take_lock), read after both
 * threads ended. next: the cycle due next (published for the other thread). */
static struct {
    fj_controller *c;
    int n, sock;
    double T, t0;
    int64_t Tns, start;
    long kmax, max_losses, done_at;
    double *step_us, *wake_us, *cmd_us, *clog;
    long k, nstep, k_fresh, held, skipped, stalls, consecutive, lost, missed, malformed, duplicate, reordered;
    long standby_cycles;
    double stall_max_us, stall_total_us;
    uint32_t s0, s_ctrl, last_seq;
    long s_done;
    int tripped, ctrl_error, overrun;
    double theta[MAXN], tau[MAXN], u[MAXN], u_held[MAXN];
    unsigned char out[FJP_HDR + 16 * MAXN], in[2048];
    atomic_long next;
    atomic_int finished, lock;
} L;

static int take_lock(void) { int z = 0; return atomic_compare_exchange_strong(&L.lock, &z, 1); }
static void drop_lock(void) { atomic_store(&L.lock, 0); }

/* the run ends at cycle k (the flag that caused it is set by the caller) */
static void end_run(long k) { L.k = k; atomic_store(&L.finished, 1); }

/* fj_warm for cycle k when the lock is free and k is still due (not while the other thread steps) */
static void warm_cycle(long k) {
    if (!take_lock()) return;
    if (atomic_load(&L.next) == k) fj_warm(L.c, NULL);
    drop_lock();
}

/* Runs cycle k (== L.next) now: skips the periods that passed when it is taken a period or more
 * late, takes the newest STATE, steps or holds, sends the COMMAND; L.next = the next cycle due.
 * woke: when the thread that takes it woke, asked_ns: when it asked to wake, against the cycle's
 * deadline (-spin for the primary, +delay for the standby). Sets L.finished at the run's end. */
typedef struct { size_t len; long k; int64_t deadline; unsigned char pkt[FJP_HDR + 16 * MAXN]; } command_t;

static void run_cycle(long k, int64_t woke, int64_t asked_ns, int standby, command_t *cmd) {
    int n = L.n;
    int64_t Tns = L.Tns, deadline = L.start + k * Tns, now = now_ns();
    cmd->len = 0;
    if (k >= L.kmax) { L.overrun = 1; end_run(k); return; }
#define WAKE_US(kk) (k > 0 && woke > L.start + (kk) * Tns + asked_ns ? (woke - (L.start + (kk) * Tns + asked_ns)) / 1e3 : 0.0)
    L.wake_us[k] = WAKE_US(k);
    if (k > 0 && now - deadline >= Tns) {  /* a stall: skip the periods that passed */
        double late_us = (now - deadline) / 1e3;
        L.stalls++;
        L.stall_total_us += late_us;
        if (late_us > L.stall_max_us) L.stall_max_us = late_us;
        while (now - deadline >= Tns && k + 1 < L.kmax) {
            L.cmd_us[k] = -1.0;
            if (L.clog) { L.clog[4 * k] = -2.0; L.clog[4 * k + 1] = L.wake_us[k]; }
            k++; L.skipped++; L.missed++;
            deadline = L.start + k * Tns;
            L.wake_us[k] = WAKE_US(k);
        }
    }
    if (standby) L.standby_cycles++;
    /* the newest STATE (newer than the last one stepped): drain the socket, then wait up to a
     * quarter period */
    int fresh = k == 0;
    int64_t wait_until = deadline + Tns / 4;
    fjp_header h;
    for (;;) {
        ssize_t r = recv(L.sock, L.in, sizeof L.in, MSG_DONTWAIT);
        if (r < 0) {
            if (fresh) break;
            int64_t left = wait_until - now_ns();
            if (left <= 0) break;
            struct pollfd pf = {L.sock, POLLIN, 0};
            struct timespec ts = {0, left};
            if (ppoll(&pf, 1, &ts, NULL) <= 0) break;
            continue;
        }
        if (fjp_parse(L.in, (size_t)r, n, &h) != 0) { L.malformed++; continue; }
        if (h.type != FJP_STATE) continue;
        if (h.seq == L.last_seq) { L.duplicate++; continue; }
        if ((int32_t)(h.seq - L.last_seq) < 0) { L.reordered++; continue; }
        memcpy(L.theta, L.in + FJP_HDR, 8 * (size_t)n);
        memcpy(L.tau, L.in + FJP_HDR + 8 * n, 8 * (size_t)n);
        L.last_seq = h.seq;
        fresh = 1;
    }
    int rc = 0;
    long s = (long)(uint32_t)(L.last_seq - L.s0);  /* the robot sample of the newest STATE */
    if (fresh) {
        long gap = s - L.s_done - 1;  /* robot samples not answered */
        if (gap >= L.max_losses) { L.consecutive = gap; L.tripped = 1; end_run(k); return; }
        for (long i = s - gap; i < s && rc == 0; i++) rc = fj_hold(L.c, L.t0 + i * L.T);
        L.held += gap;
        if (rc == 0) {
            int64_t t_step0 = now_ns();
            rc = fj_step(L.c, L.t0 + s * L.T, L.theta, L.tau, NULL, L.u);
            L.step_us[L.nstep++] = (now_ns() - t_step0) / 1e3;
        }
        if (rc != 0) {
            fprintf(stderr, "flexjoint-rt: fj_step at robot sample %ld: %s; zero torque\n", s, fj_last_error());
            L.ctrl_error = 1; end_run(k);
            return;
        }
        L.s_ctrl = L.last_seq;
        L.s_done = s;
        L.consecutive = 0;
        L.k_fresh = k;
        memcpy(L.u_held, L.u, sizeof(double) * (size_t)n);
    } else {  /* no new STATE this period: the last command again (the controller's state is not touched) */
        L.lost++;
        L.consecutive = k - L.k_fresh;
        if (L.consecutive >= L.max_losses) { L.tripped = 1; end_run(k); return; }
    }
    /* COMMAND: seq = the STATE answered, t = the time the controller stepped it at; sent by the
     * caller after it let go of the lock (send_command) */
    cmd->len = fjp_pack(cmd->pkt, FJP_COMMAND, L.s_ctrl, n, 0, L.t0 + L.s_done * L.T, L.u_held, NULL);
    cmd->k = k;
    cmd->deadline = deadline;
    if (L.clog) {
        L.clog[4 * k] = fresh ? (double)s : -1.0;
        L.clog[4 * k + 1] = L.wake_us[k];
        L.clog[4 * k + 2] = fresh ? L.step_us[L.nstep - 1] : 0.0;
    }
    k++;
    L.k = k;
    if (fresh && s >= L.done_at) atomic_store(&L.finished, 1);
    atomic_store(&L.next, k);
#undef WAKE_US
}

/* Sends the command run_cycle made (outside the lock: a thread stalled in the system call does
 * not hold the other one up) and records when it went out: cmd_us (a command later than the
 * next deadline is a missed period, counted at the end) */
static void send_command(const command_t *cmd) {
    if (cmd->len == 0) return;
    send(L.sock, cmd->pkt, cmd->len, 0);
    int64_t sent_ns = now_ns();
    L.cmd_us[cmd->k] = sent_ns > cmd->deadline ? (sent_ns - cmd->deadline) / 1e3 : 0.0;
    if (L.clog) L.clog[4 * cmd->k + 3] = (sent_ns - cmd->deadline) / 1e3;
}

typedef struct { int cpu, fifo, warm; int64_t delay_ns; } standby_arg;

#define STANDBY_LEAD_NS 60000   /* active standby: wakes this long before the deadline to warm up */
#define STANDBY_GRACE_NS 20000  /* ... and leaves the primary this long after it */

/* The standby: on its own CPU, wakes delay_ns after each cycle's deadline and runs the cycle when
 * the primary has not taken it. After it ran a cycle (the primary's CPU is stalled, mostly for
 * several periods) it is *active*: it wakes STANDBY_LEAD_NS before the next deadline, warms the
 * step (fj_warm, as the primary does), and takes the cycle STANDBY_GRACE_NS after the deadline
 * unless the primary has; the first cycle the primary takes makes it passive again. */
static void *standby_main(void *arg) {
    const standby_arg *a = arg;
    sigset_t all;
    sigfillset(&all);
    pthread_sigmask(SIG_BLOCK, &all, NULL);  /* (signals go to the primary) */
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(a->cpu, &set);
    pthread_setaffinity_np(pthread_self(), sizeof set, &set);
    if (a->fifo) {
        struct sched_param sp = {.sched_priority = 80};
        pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    }
    { volatile char stack[64 * 1024]; memset((char *)stack, 0, sizeof stack); }
    int active = 0;
    while (!atomic_load(&L.finished) && !stop_requested) {
        long k = atomic_load(&L.next);
        int64_t deadline = L.start + k * L.Tns;
        int64_t asked = active ? -STANDBY_LEAD_NS : a->delay_ns;
        if (k > 0) sleep_until(deadline + asked);
        if (atomic_load(&L.next) != k) { active = 0; continue; }  /* the primary took it */
        if (active) {
            if (a->warm && now_ns() < deadline) warm_cycle(k);
            while (now_ns() < deadline + STANDBY_GRACE_NS && atomic_load(&L.next) == k && !stop_requested) {}
            if (atomic_load(&L.next) != k) { active = 0; continue; }
        }
        /* cycle 0 is the primary's; a cycle the primary is in is left to it (no spinning here:
         * robot-sim or other work may need this CPU): look again at the next one */
        if (k == 0 || !take_lock()) { active = 0; sleep_until(L.start + (k + 1) * L.Tns + a->delay_ns); continue; }
        command_t cmd = {0};
        if (atomic_load(&L.next) == k && !atomic_load(&L.finished)) {
            run_cycle(k, now_ns(), asked, 1, &cmd);
            active = 1;
        }
        drop_lock();
        send_command(&cmd);
    }
    return NULL;
}

int main(int argc, char **argv) {
    const char *robot = NULL, *params = NULL, *stats = NULL, *cycle_log = NULL;
    double duration = 0.0, connect_timeout = 60.0;
    long max_losses = 0;  /* 0: the default, max(20, 20 ms / T) */
    double spin_opt = SPIN_US_DEFAULT;
    int warm = 1, cpu = -1, pm_qos = 1, standby = 1, standby_cpu = -1;
    double standby_us = STANDBY_US_DEFAULT;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--robot") && v) { robot = v; i++; }
        else if (!strcmp(a, "--params") && v) { params = v; i++; }
        else if (!strcmp(a, "--stats") && v) { stats = v; i++; }
        else if (!strcmp(a, "--cycle-log") && v) { cycle_log = v; i++; }
        else if (!strcmp(a, "--duration") && v) { duration = atof(v); i++; }
        else if (!strcmp(a, "--max-losses") && v) { max_losses = atol(v); i++; }
        else if (!strcmp(a, "--connect-timeout") && v) { connect_timeout = atof(v); i++; }
        else if (!strcmp(a, "--spin-us") && v) { spin_opt = atof(v); i++; }
        else if (!strcmp(a, "--cpu") && v) {
            char *e;
            long x = strtol(v, &e, 10);
            if (*e || x < 0 || x >= CPU_SETSIZE) { fprintf(stderr, "flexjoint-rt: --cpu %s: expected a CPU number 0..%d\n", v, CPU_SETSIZE - 1); return 2; }
            cpu = (int)x; i++;
        }
        else if (!strcmp(a, "--standby-cpu") && v) {
            char *e;
            long x = strtol(v, &e, 10);
            if (*e || x < 0 || x >= CPU_SETSIZE) { fprintf(stderr, "flexjoint-rt: --standby-cpu %s: expected a CPU number 0..%d\n", v, CPU_SETSIZE - 1); return 2; }
            standby_cpu = (int)x; i++;
        }
        else if (!strcmp(a, "--standby-us") && v) { standby_us = atof(v); i++; }
        else if (!strcmp(a, "--no-standby")) { standby = 0; }
        else if (!strcmp(a, "--no-warm")) { warm = 0; }
        else if (!strcmp(a, "--no-pm-qos")) { pm_qos = 0; }
        else if (!strcmp(a, "--help") || !strcmp(a, "-h")) { usage(); return 0; }
        else { fprintf(stderr, "flexjoint-rt: unknown or incomplete argument '%s'\n", a); usage(); return 2; }
    }
    if (!robot) { fprintf(stderr, "flexjoint-rt: --robot HOST:PORT is required\n"); usage(); return 2; }
    if (!(duration > 0)) { fprintf(stderr, "flexjoint-rt: --duration S (> 0) is required\n"); return 2; }
    if (!(spin_opt >= 0)) { fprintf(stderr, "flexjoint-rt: --spin-us must be >= 0\n"); return 2; }
    if (!(standby_us >= 0)) { fprintf(stderr, "flexjoint-rt: --standby-us must be >= 0\n"); return 2; }
    if (max_losses < 0) { fprintf(stderr, "flexjoint-rt: --max-losses must be >= 1\n"); return 2; }
    char ppath[4096];
    if (!params) {
        char exe[4096];
        ssize_t l = readlink("/proc/self/exe", exe, sizeof exe - 1);
        if (l <= 0) { fprintf(stderr, "flexjoint-rt: cannot find my directory; give --params\n"); return 2; }
        exe[l] = 0;
        char *s = strrchr(exe, '/');
        if (s) *s = 0;
        snprintf(ppath, sizeof ppath, "%s/controller.params", exe);
        params = ppath;
    }
    fj_controller *c = fj_create(params);
    if (!c) { fprintf(stderr, "flexjoint-rt: %s\n", fj_last_error()); return 2; }
    int n = fj_n_joints(c);
    double T = fj_period(c);
    int64_t Tns = (int64_t)llround(T * 1e9);
    int64_t spin_ns = (int64_t)llround(spin_opt * 1e3);
    if (spin_ns > Tns / 2) spin_ns = Tns / 2;  /* (at most half the period spinning) */
    long ncycles = (long)llround(duration / T);
    if (max_losses == 0) {  /* Franka's rule: 20 lost packets at 1 kHz = 20 ms; here at least 20 periods */
        max_losses = (long)llround(0.020 / T);
        if (max_losses < 20) max_losses = 20;
    }

    /* robot address */
    char host[256];
    const char *colon = strrchr(robot, ':');
    if (!colon || colon == robot || (size_t)(colon - robot) >= sizeof host) {
        fprintf(stderr, "flexjoint-rt: --robot: expected HOST:PORT, got '%s'\n", robot); return 2;
    }
    memcpy(host, robot, (size_t)(colon - robot));
    host[colon - robot] = 0;
    struct addrinfo hints = {0}, *ai;
    hints.ai_family = AF_INET;
    hints.ai_socktype = SOCK_DGRAM;
    if (getaddrinfo(host, colon + 1, &hints, &ai) != 0) {
        fprintf(stderr, "flexjoint-rt: --robot: cannot resolve '%s'\n", robot); return 2;
    }
    int sock = socket(AF_INET, SOCK_DGRAM, 0);
    if (sock < 0 || connect(sock, ai->ai_addr, ai->ai_addrlen) != 0) {
        fprintf(stderr, "flexjoint-rt: socket: %s\n", strerror(errno)); return 2;
    }
    freeaddrinfo(ai);

    /* real-time setup: memory locked and prefaulted, SCHED_FIFO when permitted */
    /* the runner's periods: the run's samples and room for the robot to fall behind by half of them */
    long kmax = ncycles + ncycles / 2 + 1000;
    double *step_us = calloc((size_t)kmax + 1, sizeof(double));
    double *wake_us = calloc((size_t)kmax + 1, sizeof(double));
    double *cmd_us = calloc((size_t)kmax + 1, sizeof(double));
    double *clog = cycle_log ? calloc(4 * ((size_t)kmax + 1), sizeof(double)) : NULL;
    if (!step_us || !wake_us || !cmd_us || (cycle_log && !clog)) { fprintf(stderr, "flexjoint-rt: out of memory\n"); return 2; }
    memset(step_us, 0, ((size_t)kmax + 1) * sizeof(double));  /* (prefaulted) */
    memset(wake_us, 0, ((size_t)kmax + 1) * sizeof(double));
    memset(cmd_us, 0, ((size_t)kmax + 1) * sizeof(double));
    if (clog) memset(clog, 0, 4 * ((size_t)kmax + 1) * sizeof(double));
    int locked = mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
    if (!locked) fprintf(stderr, "flexjoint-rt: mlockall not permitted (%s): memory not locked\n", strerror(errno));
    { volatile char stack[256 * 1024]; memset((char *)stack, 0, sizeof stack); }
    /* CPUs: with the standby (default when the process may run on two CPUs or more) the primary
     * runs on --cpu (default: the first CPU allowed) and the standby on --standby-cpu (default: the
     * next allowed CPU after the primary's) */
    cpu_set_t allowed;
    CPU_ZERO(&allowed);
    sched_getaffinity(0, sizeof allowed, &allowed);
    if (cpu >= 0 && !CPU_ISSET(cpu, &allowed)) { fprintf(stderr, "flexjoint-rt: --cpu %d: not a CPU this process may run on\n", cpu); return 2; }
    if (standby_cpu >= 0 && !CPU_ISSET(standby_cpu, &allowed)) {
        fprintf(stderr, "flexjoint-rt: --standby-cpu %d: not a CPU this process may run on\n", standby_cpu); return 2;
    }
    if (standby && CPU_COUNT(&allowed) < 2) {
        standby = 0;
        if (standby_cpu >= 0) { fprintf(stderr, "flexjoint-rt: --standby-cpu: only one CPU allowed\n"); return 2; }
        fprintf(stderr, "flexjoint-rt: one CPU: running without the standby thread\n");
    }
    if (standby) {
        if (cpu < 0) for (int i = 0; i < CPU_SETSIZE; i++) if (CPU_ISSET(i, &allowed) && i != standby_cpu) { cpu = i; break; }
        if (standby_cpu < 0)
            for (int j = 1; j < CPU_SETSIZE; j++) {
                int i = (cpu + j) % CPU_SETSIZE;
                if (CPU_ISSET(i, &allowed)) { standby_cpu = i; break; }
            }
        if (standby_cpu == cpu) { fprintf(stderr, "flexjoint-rt: --standby-cpu %d is the primary's --cpu\n", cpu); return 2; }
    } else {
        standby_cpu = -1;
    }
    if (cpu >= 0) {
        cpu_set_t set;
        CPU_ZERO(&set);
        CPU_SET(cpu, &set);
        if (sched_setaffinity(0, sizeof set, &set) != 0) {
            fprintf(stderr, "flexjoint-rt: --cpu %d: %s\n", cpu, strerror(errno)); return 2;
        }
    }
    struct sched_param sp = {.sched_priority = 80};
    int fifo = sched_setscheduler(0, SCHED_FIFO, &sp) == 0;
    if (!fifo) fprintf(stderr, "flexjoint-rt: SCHED_FIFO not permitted (%s): running with normal scheduling\n",
                       strerror(errno));
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    /* PM QoS: a CPU wake-up latency of 0 us while this file stays open (closed at exit) */
    int qos_fd = -1;
    if (pm_qos) {
        qos_fd = open("/dev/cpu_dma_latency", O_WRONLY);
        int32_t zero = 0;
        if (qos_fd >= 0 && write(qos_fd, &zero, sizeof zero) != (ssize_t)sizeof zero) { close(qos_fd); qos_fd = -1; }
        if (qos_fd < 0) fprintf(stderr, "flexjoint-rt: /dev/cpu_dma_latency not permitted (%s): CPUs may halt between periods\n",
                                strerror(errno));
    }

    unsigned char out[FJP_HDR + 16 * MAXN], in[2048];
    double theta[MAXN], tau[MAXN], zero[MAXN];
    memset(zero, 0, sizeof zero);
    fjp_header h;
    long malformed = 0, duplicate = 0, reordered = 0, errors = 0;
    uint32_t hello_seq = 0;

    /* connect: HELLO every 100 ms until the first STATE */
    int64_t t_end = now_ns() + (int64_t)(connect_timeout * 1e9), first_ns = 0;
    uint32_t last_seq = 0;
    int got = 0;
    while (!got && !stop_requested) {
        if (now_ns() > t_end) {
            fprintf(stderr, "flexjoint-rt: no STATE from %s within %.0f s\n", robot, connect_timeout);
            return 3;
        }
        size_t len = fjp_pack(out, FJP_HELLO, hello_seq++, n, 0, T, NULL, NULL);
        send(sock, out, len, 0);
        struct pollfd pf = {sock, POLLIN, 0};
        if (poll(&pf, 1, 100) > 0) {
            ssize_t r = recv(sock, in, sizeof in, 0);
            if (r < 0) continue;  /* e.g. ECONNREFUSED: the robot is not up yet */
            if (fjp_parse(in, (size_t)r, n, &h) != 0) { malformed++; continue; }
            if (h.type != FJP_STATE) continue;
            first_ns = now_ns();
            memcpy(theta, in + FJP_HDR, 8 * (size_t)n);
            memcpy(tau, in + FJP_HDR + 8 * n, 8 * (size_t)n);
            last_seq = h.seq;
            got = 1;
        }
    }
    if (!got) return 130;
    double t0 = 0.0;
    if (fj_reset(c, t0, theta, tau) != 0) { fprintf(stderr, "flexjoint-rt: fj_reset: %s\n", fj_last_error()); return 4; }
    char sbuf[64] = "off";
    if (standby_cpu >= 0) snprintf(sbuf, sizeof sbuf, "CPU %d, %.0f us after the deadline", standby_cpu, standby_us);
    printf("flexjoint-rt: %s on %s, %d joints, %.6g Hz, %.3f s; SCHED_FIFO %s, memory %s, PM QoS %s, CPU %d, standby %s\n",
           fj_controller_name(c), fj_robot_name(c), n, 1.0 / T, duration, fifo ? "on" : "off",
           locked ? "locked" : "not locked", qos_fd >= 0 ? "0 us" : "off", cpu, sbuf);
    fflush(stdout);

    /* The controller's time is the robot's: the STATE of robot sample s (seq s, counted from the
     * first STATE s0) is stepped at t = t0 + (s - s0) T, whichever cycle of the runner it arrives
     * in, so that the measurement, the reference and the controller's clock always belong to the same
     * sample. Robot samples the controller did not answer (their STATE lost or late, a newer one
     * arrived first) are held (fj_hold) before the step. The run ends when the controller has
     * answered sample ncycles - 1 (the --duration in the robot's samples). The runner's own clock
     * paces the loop: cycle k is due at start + k T; a cycle taken up a period or more late (no
     * thread of the runner was scheduled) skips the periods that passed (counted as missed).
     * The primary thread takes each cycle at its deadline; the standby (another CPU) wakes
     * --standby-us after it and takes the cycle when the primary has not (its CPU stalled). */
    L.c = c; L.n = n; L.T = T; L.t0 = t0; L.Tns = Tns; L.start = first_ns; L.kmax = kmax;
    L.max_losses = max_losses; L.done_at = ncycles - 1; L.sock = sock;
    L.step_us = step_us; L.wake_us = wake_us; L.cmd_us = cmd_us; L.clog = clog;
    L.s0 = L.s_ctrl = L.last_seq = last_seq; L.s_done = -1;
    L.malformed = malformed;
    memcpy(L.theta, theta, sizeof theta);
    memcpy(L.tau, tau, sizeof tau);
    atomic_store(&L.next, 0);
    pthread_t standby_thread;
    int standby_on = 0;
    if (standby_cpu >= 0) {
        standby_arg sa = {standby_cpu, fifo, warm, (int64_t)llround(standby_us * 1e3)};
        static standby_arg sa_keep;
        sa_keep = sa;
        pthread_attr_t attr;
        pthread_attr_init(&attr);
        pthread_attr_setstacksize(&attr, 256 * 1024);
        standby_on = pthread_create(&standby_thread, &attr, standby_main, &sa_keep) == 0;
        pthread_attr_destroy(&attr);
        if (!standby_on) fprintf(stderr, "flexjoint-rt: the standby thread did not start: running without it\n");
    }
    for (;;) {
        if (stop_requested || atomic_load(&L.finished)) break;
        long k = atomic_load(&L.next);
        int64_t deadline = first_ns + k * Tns, wake_at = deadline - spin_ns, woke = now_ns();
        if (k > 0) {
            sleep_until(wake_at);
            woke = now_ns();
            if (atomic_load(&L.next) != k) continue;  /* the standby took it */
            if (warm && woke < deadline) warm_cycle(k);
            while (now_ns() < deadline && !stop_requested) {}  /* (spin_ns > 0: the last part spinning) */
            /* the STATE: waited for here, up to a quarter period, not with the lock held */
            int64_t left = deadline + Tns / 4 - now_ns();
            struct pollfd pf = {sock, POLLIN, 0};
            struct timespec ts = {0, left > 0 ? left : 0};
            if (left > 0) ppoll(&pf, 1, &ts, NULL);
        }
        command_t cmd = {0};
        while (!take_lock()) {}  /* (held only while the standby runs a cycle) */
        if (atomic_load(&L.next) != k) { drop_lock(); continue; }
        run_cycle(k, woke, -spin_ns, 0, &cmd);
        drop_lock();
        send_command(&cmd);
    }
    atomic_store(&L.finished, 1);
    if (standby_on) pthread_join(standby_thread, NULL);
    long k = L.k;
    long lost = L.lost, missed = L.missed, held = L.held, stalls = L.stalls, skipped = L.skipped, nstep = L.nstep;
    long consecutive = L.consecutive, s_done = L.s_done;
    int tripped = L.tripped, ctrl_error = L.ctrl_error, overrun = L.overrun;
    uint32_t s_ctrl = L.s_ctrl;
    double stall_max_us = L.stall_max_us, stall_total_us = L.stall_total_us;
    malformed = L.malformed; duplicate = L.duplicate; reordered = L.reordered;
    long cycles = k;
    for (long i = 0; i < cycles; i++) if (cmd_us[i] > T * 1e6) missed++;  /* (sent after the next deadline) */
    double t_end_s = t0 + k * T;
    int code = tripped ? FJP_STOP_TRIP : (ctrl_error || overrun) ? FJP_STOP_ERROR : FJP_STOP_DONE;
    if (tripped || ctrl_error || overrun) {
        size_t len = fjp_pack(out, FJP_COMMAND, s_ctrl, n, 0, t_end_s, zero, NULL);
        send(sock, out, len, 0);
    }
    size_t len = fjp_pack(out, FJP_STOP, hello_seq++, n, code, t_end_s, NULL, NULL);
    send(sock, out, len, 0);
    if (tripped)
        fprintf(stderr, "flexjoint-rt: TRIP at cycle %ld (t = %.4f s): %ld consecutive STATE packets lost "
                        "(limit %ld); zero torque sent\n", cycles, t_end_s, consecutive, max_losses);
    if (overrun)
        fprintf(stderr, "flexjoint-rt: the robot fell behind: %ld periods passed and the controller is at robot "
                        "sample %ld of %ld; zero torque sent\n", cycles, s_done, ncycles);
    if (stats) {
        FILE *f = fopen(stats, "w");
        if (!f) { fprintf(stderr, "flexjoint-rt: --stats %s: %s\n", stats, strerror(errno)); }
        else {
            fprintf(f, "{\n  \"controller\": \"%s\", \"robot\": \"%s\", \"n\": %d, \"period_s\": %.9g,\n",
                    fj_controller_name(c), fj_robot_name(c), n, T);
            fprintf(f, "  \"sched_fifo\": %s, \"memory_locked\": %s, \"max_losses\": %ld,\n", fifo ? "true" : "false",
                    locked ? "true" : "false", max_losses);
            fprintf(f, "  \"spin_us\": %.3f, \"warm\": %s, \"cpu\": %d, \"pm_qos\": %s,\n", spin_ns / 1e3,
                    warm ? "true" : "false", cpu, qos_fd >= 0 ? "true" : "false");
            fprintf(f, "  \"standby\": {\"on\": %s, \"cpu\": %d, \"delay_us\": %.3f, \"cycles\": %ld},\n",
                    standby_on ? "true" : "false", standby_on ? standby_cpu : -1, standby_us, L.standby_cycles);
            struct rusage ru;
            getrusage(RUSAGE_SELF, &ru);
            fprintf(f, "  \"cpu_s\": %.3f, \"context_switches\": {\"voluntary\": %ld, \"involuntary\": %ld},\n",
                    ru.ru_utime.tv_sec + ru.ru_stime.tv_sec + 1e-6 * (ru.ru_utime.tv_usec + ru.ru_stime.tv_usec),
                    ru.ru_nvcsw, ru.ru_nivcsw);
            fprintf(f, "  \"status\": \"%s\",\n", tripped ? "tripped" : ctrl_error ? "controller_error" :
                                                  overrun ? "overrun" : stop_requested ? "interrupted" : "ok");
            fprintf(f, "  \"cycles\": %ld, \"missed\": %ld, \"lost\": %ld, \"held_samples\": %ld, "
                       "\"robot_samples\": %ld, \"malformed\": %ld, \"duplicate\": %ld, \"reordered\": %ld, "
                       "\"errors\": %ld,\n",
                    cycles, missed, lost, held, s_done + 1, malformed, duplicate, reordered,
                    errors);
            fprintf(f, "  \"stalls\": {\"count\": %ld, \"skipped_periods\": %ld, \"max_ms\": %.3f, "
                       "\"total_ms\": %.3f},\n", stalls, skipped, stall_max_us / 1e3, stall_total_us / 1e3);
            percentiles(step_us, nstep, f, "step_us", 0);
            percentiles(wake_us, cycles, f, "wake_latency_us", 0);
            long nc = 0;  /* (the cycles that sent a COMMAND) */
            for (long i = 0; i < cycles; i++) if (cmd_us[i] >= 0) cmd_us[nc++] = cmd_us[i];
            percentiles(cmd_us, nc, f, "command_us", 1);
            fprintf(f, "}\n");
            fclose(f);
        }
    }
    if (clog) {
        FILE *f = fopen(cycle_log, "wb");
        if (!f || fwrite(clog, sizeof(double), 4 * (size_t)cycles, f) != 4 * (size_t)cycles)
            fprintf(stderr, "flexjoint-rt: --cycle-log %s: %s\n", cycle_log, strerror(errno));
        if (f) fclose(f);
    }
    fj_destroy(c);
    if (tripped) return 3;
    if (ctrl_error || overrun) return 4;
    if (stop_requested) return 130;
    printf("flexjoint-rt: done, %ld robot samples in %ld cycles, %ld missed, %ld lost, %ld held\n",
           s_done + 1, cycles, missed, lost, held);
    return 0;
}
