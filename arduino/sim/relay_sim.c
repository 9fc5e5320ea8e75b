/*
 * relay_sim: runs the morolab relay firmware on a simulated ATmega2560 (libsimavr): its host
 * UART (UART0) is bridged to a pseudo-terminal that pyserial opens like the Mega's USB port, and
 * its servo bus (UART2) is answered, in simulated time, by emulated Makeblock Smart Servos
 * (sim_bus.c, sim_servo.c). This file is the simavr glue: the chip, the host port, the clock,
 * the commands on stdin and the stack watermark.
 *
 * Usage: relay-sim [--free-run] [--servos N] [--start A1,A2,..] [--servo P1,P2,..]...
 *                  build/firmware/morolab_relay.elf
 *   --servos N    servos with bus ids 1..N on the bus (default 3)
 *   --start       the joints' angles at the start, degrees (default all 0)
 *   --servo       one servo's physical parameters, once per servo in bus-id order, as numbers in
 *                 the order of SERVO_FIELDS (sim_servo.h: the fields of
 *                 morolab.sim.servo.ServoDynamics; morolab/relay/simavr.py passes them). Default:
 *                 ServoDynamics' defaults with Table 1's speeds at PWM 8 (26.0, 27.37, 27.59 deg/s,
 *                 then repeating).
 *
 * Protocol with the caller (morolab/relay/simavr.py):
 *   1. stdout gets exactly one line, then is flushed:  UART0 /dev/pts/N  (the host port).
 *      Everything else simavr prints goes to stderr.
 *   2. The CPU starts only after the line "start" arrives on stdin (commands before it act
 *      first): open the port first (a pty drops what was written before its reader opened it,
 *      and pyserial's open flushes it anyway).
 *   3. Then stdout carries one event per line, stamped with the simulated time in microseconds
 *      since the CPU started (flushed every 10 ms of wall time):
 *        P, M, F                    the servo bus (sim_bus.h)
 *        H <us> <byte>              the relay received '\n', '!' or '?' (hex) from the host
 *        O <us> <text>              a line the relay sent to the host (without its newline)
 *        Q <us> <q1> .. <qn>        the servos' true angles, degrees, every 2 ms
 *        K <us> <n>                 the answer to "mark n": every event before it is out
 *        W <us> <free> <used>       the answer to "stack": bytes of RAM between the static data
 *                                   and the deepest the stack has reached, and the stack's depth
 *        L <us> <fault> <id> <ms>   a fault's command came <ms> after the simulated time it was to
 *                                   act from (a busy machine): it acts from now (a stuck readout
 *                                   repeats the reading of its time, within the last 256 ms)
 *   4. Commands on stdin, one per line, acted on when read; <ms> is simulated time, and an
 *      optional [until] (ms) ends a fault (for ever without it):
 *        silent <id> <ms> [until]   servo id answers nothing
 *        answer <id> <ms>           it answers again
 *        glitch <id> <ms> <angle>   its first angle reading at or after ms says angle, once
 *        offset <id> <ms> <deg> [until]   its readings are deg off (a servo that re-zeroed)
 *        stuck <id> <ms> [until]    its readings repeat the one it gave at ms (by the simulated clock)
 *        lag <id> <ms> <lag> [until]      its readings give the angle lag ms before
 *        block <id> <ms> [until]    its shaft is held: the motor pushes, nothing turns
 *        reverse <id> <ms> [until]  its motor is wired in reverse: a PWM turns it the other way
 *        drift <id> <ms> <dps> [until]    its readings drift off the truth at dps deg/s
 *        scale <id> <ms> <k> [until]      its readings show k times its travel since the window
 *                                   opened (k < 1: missed counts)
 *        miscount <id> <ms> <k_forward> <k_reverse> <dps> [until]   of the travel made faster
 *                                   than dps, its readings show k times, per direction (an
 *                                   encoder that miscounts at speed); the error made stays
 *        noise <id> <sd_mdeg> <age_ms> <outlier_permille> [fixed_ms]   honest readout noise: a
 *                                   normal error of sd before the rounding, readings fixed_ms
 *                                   and up to age_ms more old (whole ms, uniform), and that many
 *                                   per thousand a degree off
 *        corrupt <permille>         replies with one byte replaced by a random one
 *        lose <permille>            frames from the relay lost on the bus (no answer)
 *        seed <n>                   the random source of noise, corruption and loss
 *        frames <0|1>               log every bus frame (F lines) or not
 *        mark <n>                   answer with a K line (the caller knows the log is complete)
 *        stack                      answer with a W line
 *        place <id> <deg>           servo id stands still at deg (PWM 0, no fault: a fresh start)
 *        clear                      no fault injected anywhere (every servo answers again)
 *   5. The simulation runs throttled to the wall clock (millis() matches the host's clock),
 *      unless --free-run is given; after a stall of the machine it goes on from where it was
 *      rather than racing to catch up.
 *   6. It exits with status 0 on SIGTERM or SIGINT, or when stdin closes; 1 if the firmware
 *      crashes or the ELF cannot be loaded; 2 on a usage error.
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

#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_bus.h"
#include "sim_elf.h"
#include "sim_io.h"
#include "sim_servo.h"
#include "sim_time.h"
#include "uart_pty.h"

#define MCU "atmega2560"
#define F_CPU_HZ 16000000UL
#define RAM_START 0x200                /* the ATmega2560's first SRAM address */
#define STACK_PAINT 0xA5               /* SRAM above the static data holds this until the stack reaches it */
#define RUN_BATCH 2000                 /* instructions between clock checks */
#define AHEAD_NS 500000LL              /* sleep when the simulation is this far ahead */
/* When the machine stalls the simulation, it does not race to catch up: a burst of simulated
 * time with no host bytes in it would look to the firmware like a silent host (its watchdog
 * acts after 100 ms). The simulated clock just falls behind the wall clock by the stall. */
#define BEHIND_RESYNC_NS 2000000LL
#define STDIN_CHECK_NS 10000000LL      /* look at stdin and flush stdout every 10 ms */
#define STEP_US 1000                   /* servo model step, as SimBackend's dt = 1 ms */
#define TRACE_EVERY_STEPS 2            /* Q lines every 2 ms */

static volatile sig_atomic_t stop_signal;
static FILE *out;
static avr_t *avr;
static servo_t servos[SIM_BUS_MAX_SERVOS];
static int servo_count = 3;
static uint32_t static_end;            /* the first SRAM address above .data and .bss */

static void on_signal(int sig) { stop_signal = sig; }

static int64_t now_ns(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

static avr_cycle_count_t model_tick(avr_t *a, avr_cycle_count_t when, void *param) {
  (void)a;
  (void)param;
  static unsigned steps;
  long long t = sim_bus_now_us();
  for (int j = 0; j < servo_count; j++) servo_step(&servos[j], t);
  if (++steps % TRACE_EVERY_STEPS == 0) {
    fprintf(out, "Q %lld", t);
    for (int j = 0; j < servo_count; j++) fprintf(out, " %.3f", servos[j].pos);
    fputc('\n', out);
  }
  return when + avr_usec_to_cycles(avr, STEP_US);
}

/* ---- The stack watermark ------------------------------------------------------------------- */

static void paint_stack(void) {
  for (uint32_t a = static_end; a <= avr->ramend; a++) avr->data[a] = STACK_PAINT;
}

static void report_stack(void) {
  uint32_t a = static_end;
  while (a <= avr->ramend && avr->data[a] == STACK_PAINT) a++;
  fprintf(out, "W %lld %u %u\n", sim_bus_now_us(), (unsigned)(a - static_end), (unsigned)(avr->ramend + 1 - a));
}

/* ---- The host side: what the relay receives and sends, stamped -------------------------- */

static char host_line[256];
static int host_line_length;

static void host_in_hook(avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  (void)param;
  uint8_t b = value & 0xFF;
  if (b == '\n' || b == '!' || b == '?') fprintf(out, "H %lld %02x\n", sim_bus_now_us(), b);
}

static void host_out_hook(avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  (void)param;
  char c = (char)(value & 0xFF);
  if (c == '\n') {
    host_line[host_line_length] = '\0';
    fprintf(out, "O %lld %s\n", sim_bus_now_us(), host_line);
    host_line_length = 0;
  } else if (host_line_length < (int)sizeof host_line - 1) {
    host_line[host_line_length++] = (c >= 0x20 && c <= 0x7E) ? c : '.';
  }
}

/* ---- stdin: the start line, commands, EOF ------------------------------------------------ */

/* A fault on servo id: "<name> <id> <ms> <value 1> .. <value n> [<until>]"; the servo, or NULL. */
static servo_t *fault_args(const char *line, const char *name, int n, double *values, sim_window_t *w) {
  char word[16];
  int id, used;
  long long ms, until = -1;
  if (sscanf(line, "%15s %d %lld%n", word, &id, &ms, &used) < 3) return NULL;
  if (strcmp(word, name) != 0 || id < 1 || id > servo_count) return NULL;
  const char *rest = line + used;
  for (int i = 0; i < n; i++) {
    if (sscanf(rest, "%lf%n", &values[i], &used) < 1) return NULL;
    rest += used;
  }
  sscanf(rest, "%lld", &until);
  sim_window_open(w, ms * 1000, until >= 0 ? until * 1000 : -1);
  long long now = sim_bus_now_us();
  if (ms * 1000 < now) fprintf(out, "L %lld %s %d %lld\n", now, name, id, (now - ms * 1000) / 1000);
  return &servos[id - 1];
}

/* The commands that inject a fault into a servo; 1 when line was one. */
static int fault_command(const char *line) {
  sim_window_t w;
  double v[3];
  servo_t *s;
  if ((s = fault_args(line, "offset", 1, v, &w))) {
    s->offset = w;
    s->offset_deg = v[0];
  } else if ((s = fault_args(line, "stuck", 0, NULL, &w))) {
    s->stuck = w;
    s->stuck_known = 0;
  } else if ((s = fault_args(line, "lag", 1, v, &w))) {
    s->lagging = w;
    s->lag_ms = (int)v[0];
  } else if ((s = fault_args(line, "block", 0, NULL, &w))) {
    s->blocked = w;
  } else if ((s = fault_args(line, "reverse", 0, NULL, &w))) {
    s->reversed = w;
  } else if ((s = fault_args(line, "drift", 1, v, &w))) {
    s->drifting = w;
    s->drift_dps = v[0];
  } else if ((s = fault_args(line, "scale", 1, v, &w))) {
    s->scaled = w;
    s->scale = v[0];
    s->scale_known = 0;
  } else if ((s = fault_args(line, "glitch", 1, v, &w))) {
    s->glitch_us = w.from_us;
    s->glitch_angle = (int32_t)v[0];
    s->glitch_pending = 1;
  } else if ((s = fault_args(line, "miscount", 3, v, &w))) {
    s->miscounting = w;
    s->miscount_k[0] = v[0];
    s->miscount_k[1] = v[1];
    s->miscount_dps = v[2];
  } else if ((s = fault_args(line, "silent", 0, NULL, &w))) {
    sim_bus_silence((int)(s - servos) + 1, w.from_us, w.until_us);
  } else if ((s = fault_args(line, "answer", 0, NULL, &w))) {
    sim_bus_answer((int)(s - servos) + 1, w.from_us);
  } else {
    return 0;
  }
  return 1;
}

static void command(const char *line) {
  int id, a, b, c, fixed = 0;
  double deg;
  unsigned long long seed;
  if (fault_command(line)) return;
  int noise_fields = sscanf(line, "noise %d %d %d %d %d", &id, &a, &b, &c, &fixed);
  if (noise_fields >= 4 && id >= 1 && id <= servo_count) {
    if (fixed < 0) fixed = 0;
    if (b < 0) b = 0;
    if (fixed > SERVO_HISTORY_MS - 1) fixed = SERVO_HISTORY_MS - 1;
    if (fixed + b > SERVO_HISTORY_MS - 1) b = SERVO_HISTORY_MS - 1 - fixed;
    servos[id - 1].noise_sd = a / 1000.0;
    servos[id - 1].age_fixed_ms = fixed;
    servos[id - 1].age_max_ms = b;
    servos[id - 1].outlier_permille = c;
  } else if (sscanf(line, "corrupt %d", &a) == 1) {
    sim_bus_corrupt(a);
  } else if (sscanf(line, "lose %d", &a) == 1) {
    sim_bus_lose(a);
  } else if (sscanf(line, "seed %llu", &seed) == 1) {
    sim_seed(seed);
  } else if (sscanf(line, "frames %d", &a) == 1) {
    sim_bus_log_frames(a);
  } else if (sscanf(line, "mark %d", &a) == 1) {
    fprintf(out, "K %lld %d\n", sim_bus_now_us(), a);
  } else if (strcmp(line, "stack") == 0) {
    report_stack();
  } else if (sscanf(line, "place %d %lf", &id, &deg) == 2 && id >= 1 && id <= servo_count) {
    servo_place(&servos[id - 1], deg);
  } else if (strcmp(line, "clear") == 0) {
    sim_bus_clear();
    for (int j = 0; j < servo_count; j++) servo_place(&servos[j], servos[j].pos);
  } else {
    fprintf(stderr, "relay-sim: unknown command: %s\n", line);
  }
}

/* Acts on the command lines before "start"; returns 1 on "start", 0 on EOF, error or signal. */
static int wait_for_go(void) {
  char line[256];
  size_t n = 0;
  char c;
  for (;;) {
    ssize_t got = read(STDIN_FILENO, &c, 1);
    if (got == 1) {
      if (c != '\n') {
        if (n < sizeof line - 1) line[n++] = c;
        continue;
      }
      line[n] = '\0';
      n = 0;
      if (strcmp(line, "start") == 0) return 1;
      command(line);
      continue;
    }
    if (got < 0 && errno == EINTR && !stop_signal) continue;
    return 0;
  }
}

/* Reads the commands waiting on stdin; true when stdin reached EOF (or broke). */
static int stdin_poll(void) {
  static char pending[512];
  static size_t pending_length;
  struct pollfd p = {.fd = STDIN_FILENO, .events = POLLIN};
  while (poll(&p, 1, 0) > 0) {
    if ((p.revents & (POLLHUP | POLLERR | POLLNVAL)) && !(p.revents & POLLIN)) return 1;
    if (!(p.revents & POLLIN)) return 0;
    char buffer[256];
    ssize_t n = read(STDIN_FILENO, buffer, sizeof buffer);
    if (n == 0) return 1;
    if (n < 0) return errno != EINTR && errno != EAGAIN;
    for (ssize_t i = 0; i < n; i++) {
      if (buffer[i] == '\n') {
        pending[pending_length] = '\0';
        command(pending);
        pending_length = 0;
      } else if (pending_length < sizeof pending - 1) {
        pending[pending_length++] = buffer[i];
      }
    }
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

/* ---- Start-up -------------------------------------------------------------------------------- */

static int usage(const char *argv0) {
  fprintf(stderr, "usage: %s [--free-run] [--servos N] [--start A1,A2,..] [--servo P1,P2,..]... firmware.elf\n",
          argv0);
  return 2;
}

/* Parses up to max comma-separated numbers; returns how many, or -1 on a bad number. */
static int parse_numbers(const char *text, double *values, int max) {
  int n = 0;
  const char *p = text;
  while (*p && n < max) {
    char *end;
    values[n++] = strtod(p, &end);
    if (end == p || (*end && *end != ',')) return -1;
    p = *end ? end + 1 : end;
  }
  return *p ? -1 : n;
}

typedef struct {
  int free_run;
  double start[SIM_BUS_MAX_SERVOS];
  const char *elf;
} options_t;

/* 0 when the arguments are good, else the exit status. */
static int parse_args(int argc, char **argv, options_t *o) {
  int servo_params_given = 0;
  memset(o, 0, sizeof *o);
  for (int j = 0; j < SIM_BUS_MAX_SERVOS; j++) servo_defaults(&servos[j].p, j);
  for (int i = 1; i < argc; i++) {
    if (strcmp(argv[i], "--free-run") == 0) {
      o->free_run = 1;
    } else if (strcmp(argv[i], "--servos") == 0 && i + 1 < argc) {
      servo_count = atoi(argv[++i]);
      if (servo_count < 1 || servo_count > SIM_BUS_MAX_SERVOS) return usage(argv[0]);
    } else if (strcmp(argv[i], "--start") == 0 && i + 1 < argc) {
      if (parse_numbers(argv[++i], o->start, SIM_BUS_MAX_SERVOS) < 0) return usage(argv[0]);
    } else if (strcmp(argv[i], "--servo") == 0 && i + 1 < argc) {
      double v[64];
      if (servo_params_given >= SIM_BUS_MAX_SERVOS ||
          parse_numbers(argv[++i], v, servo_field_count) != servo_field_count) {
        fprintf(stderr, "relay-sim: --servo needs %d numbers:", servo_field_count);
        for (int f = 0; f < servo_field_count; f++) fprintf(stderr, " %s", servo_field_names[f]);
        fputc('\n', stderr);
        return 2;
      }
      memcpy(&servos[servo_params_given++].p, v, sizeof(servo_params_t));
    } else if (argv[i][0] == '-' || o->elf) {
      return usage(argv[0]);
    } else {
      o->elf = argv[i];
    }
  }
  return o->elf ? 0 : usage(argv[0]);
}

/* stdout carries our lines only: simavr and uart_pty print to fd 1, send that to stderr. Signals
 * go to this thread only (uart_pty's threads must not catch them): the mask is returned blocked. */
static int setup_process(sigset_t *mask) {
  int out_fd = dup(STDOUT_FILENO);
  out = out_fd >= 0 ? fdopen(out_fd, "w") : NULL;
  if (!out || dup2(STDERR_FILENO, STDOUT_FILENO) < 0) {
    perror("relay-sim: stdout");
    return 1;
  }
  setvbuf(stdout, NULL, _IONBF, 0);
  setvbuf(out, NULL, _IOFBF, 1 << 16);
  sigemptyset(mask);
  sigaddset(mask, SIGTERM);
  sigaddset(mask, SIGINT);
  pthread_sigmask(SIG_BLOCK, mask, NULL);
  struct sigaction sa;
  memset(&sa, 0, sizeof sa);
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGTERM, &sa, NULL);
  sigaction(SIGINT, &sa, NULL);
  signal(SIGPIPE, SIG_IGN);
  return 0;
}

/* The chip with the firmware, the host's pty on UART0 and the servo bus on UART2. */
static int setup_avr(const char *elf, uart_pty_t *host) {
  static elf_firmware_t firmware;
  memset(&firmware, 0, sizeof firmware);
  if (elf_read_firmware(elf, &firmware) != 0) {
    fprintf(stderr, "relay-sim: cannot load %s\n", elf);
    return 1;
  }
  /* Arduino ELFs carry no .mmcu section: force the Mega's chip and clock. */
  snprintf(firmware.mmcu, sizeof firmware.mmcu, "%s", MCU);
  firmware.frequency = F_CPU_HZ;
  avr = avr_make_mcu_by_name(firmware.mmcu);
  if (!avr) {
    fprintf(stderr, "relay-sim: simavr does not know %s\n", MCU);
    return 1;
  }
  avr_init(avr);
  avr_load_firmware(avr, &firmware);
  avr->frequency = F_CPU_HZ;
  static_end = RAM_START + firmware.datasize + firmware.bsssize;
  uart_pty_init(avr, host);
  if (!host->pty.s) {
    fprintf(stderr, "relay-sim: cannot create the pty\n");
    return 1;
  }
  uart_pty_connect(host, '0');
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT), host_in_hook, NULL);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), host_out_hook, NULL);
  sim_bus_attach(avr, out, servos, servo_count);
  return 0;
}

/* Runs the chip until a signal, EOF on stdin or a crash; the exit status. */
static int run(int free_run) {
  paint_stack();
  avr_cycle_timer_register(avr, avr_usec_to_cycles(avr, STEP_US), model_tick, NULL);
  int64_t wall_start = now_ns();
  avr_cycle_count_t cycle_start = avr->cycle;
  int64_t next_stdin_check = wall_start + STDIN_CHECK_NS;
  int state = cpu_Running;
  while (!stop_signal) {
    for (int i = 0; i < RUN_BATCH && (state == cpu_Running || state == cpu_Sleeping); i++) state = avr_run(avr);
    if (state == cpu_Done || state == cpu_Crashed) {
      fprintf(stderr, "relay-sim: the firmware %s\n", state == cpu_Done ? "stopped" : "crashed");
      return 1;
    }
    int64_t wall = now_ns();
    if (!free_run) {
      int64_t sim_ns = (int64_t)((avr->cycle - cycle_start) * (1000000000ULL / 1000) / (F_CPU_HZ / 1000));
      int64_t ahead = sim_ns - (wall - wall_start);
      if (ahead > AHEAD_NS) {
        struct timespec ts = {(time_t)(ahead / 1000000000LL), (long)(ahead % 1000000000LL)};
        nanosleep(&ts, NULL);
        wall = now_ns();
      } else if (ahead < -BEHIND_RESYNC_NS) {
        wall_start = wall - sim_ns;   /* the machine stalled: do not race to catch up */
      }
    }
    if (wall >= next_stdin_check) {
      next_stdin_check = wall + STDIN_CHECK_NS;
      fflush(out);
      if (stdin_poll()) break;
    }
  }
  return 0;
}

int main(int argc, char **argv) {
  options_t o;
  sigset_t mask;
  static uart_pty_t host;
  int status = parse_args(argc, argv, &o);
  if (status) return status;
  if (setup_process(&mask) || setup_avr(o.elf, &host)) return 1;
  for (int j = 0; j < servo_count; j++) servo_prepare(&servos[j], o.start[j]);
  pthread_sigmask(SIG_UNBLOCK, &mask, NULL);
  fprintf(out, "UART0 %s\n", host.pty.slavename);
  fflush(out);
  if (!stop_signal && wait_for_go()) status = run(o.free_run);
  remove_link('0', host.pty.slavename);
  fflush(out);
  fclose(out);
  /* The uart_pty thread and pty end with the process. */
  return status;
}
