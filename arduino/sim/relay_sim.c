/*
 * relay_sim: runs the morolab relay firmware on a simulated ATmega2560 (libsimavr) with its host
 * UART (UART0) and its servo bus (UART2) bridged to pseudo-terminals, so that pyserial can open
 * them like the real ports.
 *
 * Usage: relay-sim [--free-run] build/firmware/morolab_relay.elf
 *
 * Protocol with the caller (tests/):
 *   1. stdout gets exactly two lines, then is flushed:
 *        UART0 /dev/pts/N     the host port
 *        UART2 /dev/pts/M     the servo bus
 *      Everything else (simavr's own chatter) goes to stderr.
 *   2. The CPU starts only after a line arrives on stdin: open both ports first (a pty drops
 *      what was written before its reader opened it, and pyserial's open flushes it anyway).
 *   3. The simulation runs throttled to the wall clock (millis() matches the host's clock),
 *      unless --free-run is given.
 *   4. It exits with status 0 on SIGTERM or SIGINT, or when stdin closes; 1 if the firmware
 *      crashes or the ELF cannot be loaded; 2 on a usage error.
 *
 * Parallel runs do not clash: use the printed pty names, not uart_pty's /tmp/simavr-uart* links
 * (this program removes the links it made when it exits).
 *
 * simavr and its uart_pty part are GPL-3.0; this harness is a test tool and is not shipped.
 */

#include <errno.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "sim_avr.h"
#include "sim_elf.h"
#include "uart_pty.h"

#define MCU "atmega2560"
#define F_CPU_HZ 16000000UL
#define RUN_BATCH 2000                 /* instructions between clock checks */
#define AHEAD_NS 500000LL              /* sleep when the simulation is this far ahead */
#define BEHIND_RESYNC_NS 100000000LL   /* give up catching up beyond 100 ms of lag */
#define STDIN_CHECK_NS 10000000LL      /* look for stdin EOF every 10 ms */

static volatile sig_atomic_t stop_signal;

static void on_signal(int sig) { stop_signal = sig; }

static int64_t now_ns(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

/* Waits for one line on stdin. Returns 1 on a line, 0 on EOF, error or signal. */
static int wait_for_go(void) {
  char c;
  for (;;) {
    ssize_t n = read(STDIN_FILENO, &c, 1);
    if (n == 1) {
      if (c == '\n') return 1;
      continue;
    }
    if (n < 0 && errno == EINTR && !stop_signal) continue;
    return 0;
  }
}

/* True when stdin reached EOF (or broke). Other input lines are ignored. */
static int stdin_closed(void) {
  struct pollfd p = {.fd = STDIN_FILENO, .events = POLLIN};
  while (poll(&p, 1, 0) > 0) {
    if (p.revents & (POLLHUP | POLLERR | POLLNVAL)) {
      if (!(p.revents & POLLIN)) return 1;
    }
    if (!(p.revents & POLLIN)) return 0;
    char buffer[256];
    ssize_t n = read(STDIN_FILENO, buffer, sizeof buffer);
    if (n == 0) return 1;
    if (n < 0) return errno != EINTR && errno != EAGAIN;
  }
  return 0;
}

static void remove_link(char uart, const char *pty) {
  char link[64], target[128];
  snprintf(link, sizeof link, "/tmp/simavr-uart%c", uart);
  ssize_t n = readlink(link, target, sizeof target - 1);
  if (n > 0) {
    target[n] = '\0';
    if (strcmp(target, pty) == 0) unlink(link);
  }
}

int main(int argc, char **argv) {
  int free_run = 0;
  const char *elf = NULL;
  for (int i = 1; i < argc; i++) {
    if (strcmp(argv[i], "--free-run") == 0) {
      free_run = 1;
    } else if (argv[i][0] == '-' || elf) {
      fprintf(stderr, "usage: %s [--free-run] firmware.elf\n", argv[0]);
      return 2;
    } else {
      elf = argv[i];
    }
  }
  if (!elf) {
    fprintf(stderr, "usage: %s [--free-run] firmware.elf\n", argv[0]);
    return 2;
  }

  /* stdout carries our two lines only: simavr and uart_pty print to fd 1, send that to stderr. */
  int out_fd = dup(STDOUT_FILENO);
  FILE *out = out_fd >= 0 ? fdopen(out_fd, "w") : NULL;
  if (!out || dup2(STDERR_FILENO, STDOUT_FILENO) < 0) {
    perror("relay-sim: stdout");
    return 1;
  }
  setvbuf(stdout, NULL, _IONBF, 0);

  /* Signals go to this thread only: uart_pty's threads must not catch them. */
  sigset_t mask;
  sigemptyset(&mask);
  sigaddset(&mask, SIGTERM);
  sigaddset(&mask, SIGINT);
  pthread_sigmask(SIG_BLOCK, &mask, NULL);
  struct sigaction sa;
  memset(&sa, 0, sizeof sa);
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGTERM, &sa, NULL);
  sigaction(SIGINT, &sa, NULL);
  signal(SIGPIPE, SIG_IGN);

  elf_firmware_t firmware;
  memset(&firmware, 0, sizeof firmware);
  if (elf_read_firmware(elf, &firmware) != 0) {
    fprintf(stderr, "relay-sim: cannot load %s\n", elf);
    return 1;
  }
  /* Arduino ELFs carry no .mmcu section: force the Mega's chip and clock. */
  snprintf(firmware.mmcu, sizeof firmware.mmcu, "%s", MCU);
  firmware.frequency = F_CPU_HZ;

  avr_t *avr = avr_make_mcu_by_name(firmware.mmcu);
  if (!avr) {
    fprintf(stderr, "relay-sim: simavr does not know %s\n", MCU);
    return 1;
  }
  avr_init(avr);
  avr_load_firmware(avr, &firmware);
  avr->frequency = F_CPU_HZ;

  static uart_pty_t host, bus;
  uart_pty_init(avr, &host);
  uart_pty_init(avr, &bus);
  if (!host.pty.s || !bus.pty.s) {
    fprintf(stderr, "relay-sim: cannot create the ptys\n");
    return 1;
  }
  uart_pty_connect(&host, '0');
  uart_pty_connect(&bus, '2');
  pthread_sigmask(SIG_UNBLOCK, &mask, NULL);

  fprintf(out, "UART0 %s\nUART2 %s\n", host.pty.slavename, bus.pty.slavename);
  fflush(out);

  int status = 0;
  if (!stop_signal && wait_for_go()) {
    int64_t wall_start = now_ns();
    avr_cycle_count_t cycle_start = avr->cycle;
    int64_t next_stdin_check = wall_start + STDIN_CHECK_NS;
    int state = cpu_Running;
    while (!stop_signal) {
      for (int i = 0; i < RUN_BATCH && (state == cpu_Running || state == cpu_Sleeping); i++) {
        state = avr_run(avr);
      }
      if (state == cpu_Done || state == cpu_Crashed) {
        fprintf(stderr, "relay-sim: the firmware %s\n", state == cpu_Done ? "stopped" : "crashed");
        status = 1;
        break;
      }
      int64_t wall = now_ns();
      if (!free_run) {
        int64_t sim_ns = (int64_t)((avr->cycle - cycle_start) * (1000000000ULL / 1000) /
                                   (F_CPU_HZ / 1000));
        int64_t ahead = sim_ns - (wall - wall_start);
        if (ahead > AHEAD_NS) {
          struct timespec ts = {(time_t)(ahead / 1000000000LL), (long)(ahead % 1000000000LL)};
          nanosleep(&ts, NULL);
          wall = now_ns();
        } else if (ahead < -BEHIND_RESYNC_NS) {
          wall_start = wall - sim_ns;   /* the host machine stalled: do not race to catch up */
        }
      }
      if (wall >= next_stdin_check) {
        next_stdin_check = wall + STDIN_CHECK_NS;
        if (stdin_closed()) break;
      }
    }
  }

  remove_link('0', host.pty.slavename);
  remove_link('2', bus.pty.slavename);
  fclose(out);
  /* The uart_pty threads and ptys end with the process. */
  return status;
}
