/* The machine's own real-time floor: a periodic loop with no ROS and no Python.
 *
 * Like cyclictest: sleep to absolute deadlines (clock_nanosleep, TIMER_ABSTIME) every
 * period, and record how late each wake-up is. Optionally SCHED_FIFO and pinned to one
 * CPU. Prints one line: periods, missed (woken a whole period or more late), and the
 * wake-up latency p50/p99/max in us.
 *
 *   floor PERIOD_US SECONDS PRIORITY CPU     (PRIORITY 0: normal; CPU -1: not pinned)
 */
#define _GNU_SOURCE
#include <errno.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

static int cmp(const void *a, const void *b) {
    long x = *(const long *)a, y = *(const long *)b;
    return (x > y) - (x < y);
}

static long ns_of(const struct timespec *t) { return t->tv_sec * 1000000000L + t->tv_nsec; }

int main(int argc, char **argv) {
    if (argc != 5) {
        fprintf(stderr, "usage: floor PERIOD_US SECONDS PRIORITY CPU\n");
        return 2;
    }
    long period = atol(argv[1]) * 1000L;
    long n = (long)(atof(argv[2]) * 1e9 / (double)period);
    int prio = atoi(argv[3]), cpu = atoi(argv[4]);
    if (period <= 0 || n <= 0) {
        fprintf(stderr, "floor: expected a period > 0 us and a duration > 0 s\n");
        return 2;
    }
    if (cpu >= 0) {
        cpu_set_t set;
        CPU_ZERO(&set);
        CPU_SET(cpu, &set);
        if (sched_setaffinity(0, sizeof set, &set) != 0) {
            fprintf(stderr, "floor: cannot pin to CPU %d: %s\n", cpu, strerror(errno));
            return 1;
        }
    }
    if (prio > 0) {
        struct sched_param sp = {.sched_priority = prio};
        if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0) {
            fprintf(stderr, "floor: SCHED_FIFO %d refused: %s\n", prio, strerror(errno));
            return 1;
        }
    }
    mlockall(MCL_CURRENT | MCL_FUTURE); /* page faults are no part of the floor */
    long *late = calloc((size_t)n, sizeof *late);
    if (late == NULL) return 1;
    struct timespec next, now;
    clock_gettime(CLOCK_MONOTONIC, &next);
    long missed = 0;
    for (long k = 0; k < n; ++k) {
        long t = ns_of(&next) + period;
        next.tv_sec = t / 1000000000L;
        next.tv_nsec = t % 1000000000L;
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL) == EINTR) {}
        clock_gettime(CLOCK_MONOTONIC, &now);
        late[k] = ns_of(&now) - ns_of(&next);
        if (late[k] >= period) {
            /* As a real-time loop does: the periods slept through are missed, the next
             * deadline is the first one still ahead. */
            long skip = late[k] / period;
            missed += skip;
            t = ns_of(&next) + skip * period;
            next.tv_sec = t / 1000000000L;
            next.tv_nsec = t % 1000000000L;
        }
    }
    qsort(late, (size_t)n, sizeof *late, cmp);
    printf("periods %ld missed %ld p50_us %.1f p99_us %.1f max_us %.1f\n", n, missed,
           late[n / 2] / 1e3, late[(n * 99) / 100] / 1e3, late[n - 1] / 1e3);
    free(late);
    return 0;
}
