/*
 * relay_sim: runs the morolab relay firmware on a simulated ATmega2560 (libsimavr): its host
 * UART (UART0) is bridged to a pseudo-terminal that pyserial opens like the Mega's USB port, and
 * its servo bus (UART2) is answered here, in simulated time, by emulated Makeblock Smart Servos.
 *
 * Usage: relay-sim [--free-run] [--servos N] [--start A1,A2,..] [--servo P1,P2,..]...
 *                  build/firmware/morolab_relay.elf
 *   --servos N    servos with bus ids 1..N on the bus (default 3)
 *   --start       the joints' angles at the start, degrees (default all 0)
 *   --servo       one servo's physical parameters, once per servo in bus-id order, as numbers in
 *                 the order of SERVO_FIELDS below (the fields of morolab.sim.servo.ServoDynamics;
 *                 morolab/relay/simavr.py passes them). Default: ServoDynamics' defaults with
 *                 Table 1's speeds at PWM 8 (26.0, 27.37, 27.59 deg/s, then repeating).
 *
 * Protocol with the caller (morolab/relay/simavr.py):
 *   1. stdout gets exactly one line, then is flushed:  UART0 /dev/pts/N  (the host port).
 *      Everything else simavr prints goes to stderr.
 *   2. The CPU starts only after the line "start" arrives on stdin (commands before it act
 *      first): open the port first (a pty drops what was written before its reader opened it,
 *      and pyserial's open flushes it anyway).
 *   3. Then stdout carries one event per line, stamped with the simulated time in microseconds
 *      since the CPU started (flushed every 10 ms of wall time):
 *        P <us> <id> <pwm>          a PWM frame (command 0x35) reached servo id
 *        M <us> <id> <angle> <rpm>  a move frame (command 0x33) reached servo id
 *        F <us> <hex>               every frame the relay sent on the bus (after "frames 1")
 *        H <us> <byte>              the relay received '\n', '!' or '?' (hex) from the host
 *        O <us> <text>              a line the relay sent to the host (without its newline)
 *        Q <us> <q1> .. <qn>        the servos' true angles, degrees, every 2 ms
 *        K <us> <n>                 the answer to "mark n": every event before it is out
 *   4. Commands on stdin, one per line, acted on when read:
 *        silent <id> <ms>   from simulated time ms on, servo id answers nothing
 *        answer <id> <ms>   from ms on, it answers again
 *        frames <0|1>       log every bus frame (F lines) or not
 *        mark <n>           answer with a K line (the caller knows the log is complete)
 *   5. The simulation runs throttled to the wall clock (millis() matches the host's clock),
 *      unless --free-run is given; after a stall of the machine it goes on from where it was
 *      rather than racing to catch up.
 *   6. It exits with status 0 on SIGTERM or SIGINT, or when stdin closes; 1 if the firmware
 *      crashes or the ELF cannot be loaded; 2 on a usage error.
 *
 * The servo model mirrors morolab.sim.backend.SimBackend's step (1 ms), and answers as
 * morolab.sim.makeblock frames them; tests/test_firmware.py holds both to the Python versions.
 * Assumption: a servo answers SERVO_TURNAROUND_US after the last byte of a frame reached it.
 *
 * simavr and its uart_pty part are GPL-3.0; this harness is a test tool and is not shipped.
 */

#include <errno.h>
#include <math.h>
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
#include "sim_elf.h"
#include "sim_io.h"
#include "sim_time.h"
#include "uart_pty.h"

#define MCU "atmega2560"
#define F_CPU_HZ 16000000UL
#define RUN_BATCH 2000                 /* instructions between clock checks */
#define AHEAD_NS 500000LL              /* sleep when the simulation is this far ahead */
/* When the machine stalls the simulation, it does not race to catch up: a burst of simulated
 * time with no host bytes in it would look to the firmware like a silent host (its watchdog
 * acts after 100 ms). The simulated clock just falls behind the wall clock by the stall. */
#define BEHIND_RESYNC_NS 2000000LL
#define STDIN_CHECK_NS 10000000LL      /* look at stdin and flush stdout every 10 ms */

#define MAX_SERVOS 7
#define BUS_BYTE_US 86.806             /* 10 bits at 115200 baud */
#define SERVO_TURNAROUND_US 150        /* assumption: a servo's reaction to a frame */
#define STEP_US 1000                   /* servo model step, as SimBackend's dt = 1 ms */
#define TRACE_EVERY_STEPS 2            /* Q lines every 2 ms */

static volatile sig_atomic_t stop_signal;
static FILE *out;
static avr_t *avr;

static void on_signal(int sig) { stop_signal = sig; }

static int64_t now_ns(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

static long long sim_us(void) { return (long long)(avr->cycle / (F_CPU_HZ / 1000000UL)); }

/* ---- The Smart Servo model: SimBackend's step, one servo at a time ---------------------- */

/* The fields of morolab.sim.servo.ServoDynamics, in the order --servo gives them. */
#define SERVO_FIELDS(X)                                                                      \
  X(pwm_min) X(v_min) X(slope) X(intercept) X(knee_pwm) X(v_max) X(gain)           \
  X(reverse_gain) X(tau_driver) X(tau_rotor) X(tau_coast) X(a_max) X(coast_decel)             \
  X(stop_decel) X(regulator_gain) X(arrive_band) X(brake_decel) X(counts_per_rev)

typedef struct {
#define X(name) double name;
  SERVO_FIELDS(X)
#undef X
} servo_params_t;

static const char *const field_names[] = {
#define X(name) #name,
    SERVO_FIELDS(X)
#undef X
};
#define FIELD_COUNT (sizeof field_names / sizeof field_names[0])

enum { MODE_PWM, MODE_REGULATE, MODE_BRAKE, MODE_HOLD };

typedef struct {
  servo_params_t p;
  double kd, km, kc, amax, dmax, brake, stop;
  double pos, vel, drive, target_speed, goal, set_speed;
  int pwm, mode;
  long long silent_from_us, answer_from_us;   /* silent while from <= t < answer_from */
  uint8_t rx[32];
  int rx_length, rx_in_frame;
} servo_t;

static servo_t servos[MAX_SERVOS];
static int servo_count = 3;
static int log_frames;

static void servo_defaults(servo_params_t *p, int j) {
  static const double table1[3] = {26.0, 27.37, 27.59};
  p->pwm_min = 8;
  p->v_min = table1[j % 3];
  p->slope = 3.5096;
  p->intercept = 8.974;
  p->knee_pwm = 2.0;
  p->v_max = 300.0;
  p->gain = 1.0;
  p->reverse_gain = 1.0;
  p->tau_driver = 0.008;
  p->tau_rotor = 0.025;
  p->tau_coast = 0.05;
  p->a_max = 3000.0;
  p->coast_decel = 400.0;
  p->stop_decel = 1500.0;
  p->regulator_gain = 12.0;
  p->arrive_band = 0.3;
  p->brake_decel = 20000.0;
  p->counts_per_rev = 4096;
}

static void servo_prepare(servo_t *s) {
  double dt = STEP_US / 1e6;
  s->kd = 1.0 - exp(-dt / s->p.tau_driver);
  s->km = 1.0 - exp(-dt / s->p.tau_rotor);
  s->kc = 1.0 - exp(-dt / s->p.tau_coast);
  s->amax = s->p.a_max * dt;
  s->dmax = s->p.coast_decel * dt;
  s->brake = s->p.brake_decel * dt;
  s->stop = s->p.stop_decel * dt;
  s->mode = MODE_PWM;
  s->silent_from_us = -1;
  s->answer_from_us = -1;
}

/* ServoDynamics.steady_speed */
static double steady_speed(const servo_params_t *p, int pwm) {
  double mag = fabs((double)pwm);
  if (mag < p->pwm_min) return 0.0;
  double line = p->slope * mag + p->intercept;
  double shortfall = (p->slope * p->pwm_min + p->intercept) - p->v_min;
  double speed = (line - shortfall * exp(-(mag - p->pwm_min) / p->knee_pwm)) * p->gain;
  if (pwm < 0) speed *= p->reverse_gain;
  if (speed > p->v_max) speed = p->v_max;
  return pwm < 0 ? -speed : speed;
}

static double decelerate(double v, double b) { return fabs(v) <= b ? 0.0 : (v > 0 ? v - b : v + b); }

/* One step of SimBackend.wait for one joint. */
static void servo_step(servo_t *s) {
  double dt = STEP_US / 1e6, v = s->vel, u = 0.0, new_v;
  int m = s->mode, stopping = 0;
  if (m == MODE_PWM) {
    u = s->target_speed;
    if (s->pwm == 0) stopping = 1;
  } else if (m == MODE_REGULATE) {
    double err = s->goal - s->pos;
    if (fabs(err) <= s->p.arrive_band || (v != 0.0 && err * v < 0.0)) {
      s->mode = m = MODE_BRAKE;
    } else {
      double speed = s->p.regulator_gain * fabs(err);
      if (speed < s->p.v_min) speed = s->p.v_min;
      if (speed > s->set_speed) speed = s->set_speed;
      u = err > 0 ? speed : -speed;
    }
  }
  if (stopping) {
    s->drive = 0.0;
    new_v = decelerate(v, s->stop);
  } else if (m == MODE_BRAKE || m == MODE_HOLD) {
    s->drive = 0.0;
    new_v = decelerate(v, s->brake);
    if (new_v == 0.0) s->mode = MODE_HOLD;
  } else {
    double d = s->drive + (u - s->drive) * s->kd;
    s->drive = d;
    int coasting = d * v >= 0.0 && fabs(d) < fabs(v);   /* slowing down on a lower PWM */
    double dv = (d - v) * (coasting ? s->kc : s->km);
    double a = coasting ? s->dmax : s->amax;
    if (dv > a) dv = a;
    if (dv < -a) dv = -a;
    new_v = v + dv;
  }
  s->pos += 0.5 * (v + new_v) * dt;
  s->vel = new_v;
}

/* SimBackend.angles: whole degrees from the encoder's counts (Python's round: half to even). */
static int32_t servo_angle(const servo_t *s) {
  double counts = nearbyint(s->pos / 360.0 * s->p.counts_per_rev);
  return (int32_t)nearbyint(counts * 360.0 / s->p.counts_per_rev);
}

static avr_cycle_count_t model_tick(avr_t *a, avr_cycle_count_t when, void *param) {
  (void)a;
  static unsigned steps;
  (void)param;
  for (int j = 0; j < servo_count; j++) servo_step(&servos[j]);
  if (++steps % TRACE_EVERY_STEPS == 0) {
    fprintf(out, "Q %lld", sim_us());
    for (int j = 0; j < servo_count; j++) fprintf(out, " %.3f", servos[j].pos);
    fputc('\n', out);
  }
  return when + avr_usec_to_cycles(avr, STEP_US);
}

/* ---- The bus: frames in from UART2, answers back byte by byte ---------------------------- */

static avr_irq_t *bus_input;
static uint8_t reply_queue[256];
static int reply_head, reply_tail;

static avr_cycle_count_t reply_byte(avr_t *a, avr_cycle_count_t when, void *param) {
  (void)a;
  (void)param;
  if (reply_head == reply_tail) return 0;
  avr_raise_irq(bus_input, reply_queue[reply_tail]);
  reply_tail = (reply_tail + 1) & 0xFF;
  return reply_head == reply_tail ? 0 : when + avr_usec_to_cycles(avr, (uint32_t)BUS_BYTE_US + 1);
}

static void reply(const uint8_t *frame, int n) {
  int idle = reply_head == reply_tail;
  for (int i = 0; i < n; i++) {
    reply_queue[reply_head] = frame[i];
    reply_head = (reply_head + 1) & 0xFF;
  }
  /* The frame's last byte finishes one byte time after the AVR wrote it, then the turnaround. */
  if (idle) {
    avr_cycle_timer_register(avr, avr_usec_to_cycles(avr, (uint32_t)BUS_BYTE_US + SERVO_TURNAROUND_US),
                             reply_byte, NULL);
  }
}

/* F0 id service payload.. checksum F7, checksum = (id + service + payload) & 0x7F. */
static int frame_close(uint8_t *f, int n) {
  unsigned sum = 0;
  for (int i = 1; i < n; i++) sum += f[i];
  f[n++] = sum & 0x7F;
  f[n++] = 0xF7;
  return n;
}

static void answer_ack(int id) {
  uint8_t f[8] = {0xF0, (uint8_t)id, 0x15, 0x0F};
  reply(f, frame_close(f, 4));
}

static void answer_angle(int id, int32_t angle) {
  uint32_t v = (uint32_t)angle;
  uint8_t b0 = v & 0xFF, b1 = (v >> 8) & 0xFF, b2 = (v >> 16) & 0xFF, b3 = v >> 24;
  uint8_t f[16] = {0xF0, (uint8_t)id, 0x60, 0x36, (uint8_t)(b0 & 0x7F),
                   (uint8_t)(((b1 << 1) | (b0 >> 7)) & 0x7F), (uint8_t)(((b2 << 2) | (b1 >> 6)) & 0x7F),
                   (uint8_t)(((b3 << 3) | (b2 >> 5)) & 0x7F), (uint8_t)((b3 >> 4) & 0x7F)};
  reply(f, frame_close(f, 9));
}

static int32_t unpack7(const uint8_t *p, int n) {
  uint32_t v = 0;
  for (int i = 0; i < n; i++) v |= (uint32_t)p[i] << (7 * i);
  return (int32_t)v;
}

static int servo_silent(const servo_t *s, long long t) {
  return s->silent_from_us >= 0 && t >= s->silent_from_us &&
         (s->answer_from_us < s->silent_from_us || t < s->answer_from_us);
}

/* A whole frame from the relay (f[0] = 0xF0 .. f[n-1] = 0xF7). */
static void bus_frame(const uint8_t *f, int n) {
  long long t = sim_us();
  if (log_frames) {
    fprintf(out, "F %lld ", t);
    for (int i = 0; i < n; i++) fprintf(out, "%02x", f[i]);
    fputc('\n', out);
  }
  if (n < 5) return;
  unsigned sum = 0;
  for (int i = 1; i < n - 2; i++) sum += f[i];
  if ((sum & 0x7F) != f[n - 2]) return;                    /* a corrupt frame: no answer */
  int id = f[1];
  if (id < 1 || id > servo_count || f[2] != 0x60 || n < 6) return;
  servo_t *s = &servos[id - 1];
  const uint8_t *payload = f + 3;
  int length = n - 5;
  int silent = servo_silent(s, t);
  if (payload[0] == 0x35 && length >= 4) {                  /* setPwmMove */
    int pwm = (int16_t)(unpack7(payload + 1, 3) & 0xFFFF);
    fprintf(out, "P %lld %d %d\n", t, id, pwm);
    if (silent) return;
    if (pwm > 255) pwm = 255;
    if (pwm < -255) pwm = -255;
    s->pwm = pwm;
    s->mode = MODE_PWM;
    s->target_speed = steady_speed(&s->p, pwm);
    answer_ack(id);
  } else if (payload[0] == 0x33 && length >= 8) {           /* moveTo */
    int32_t angle = unpack7(payload + 1, 5);
    int rpm = payload[6] | (payload[7] << 7);
    fprintf(out, "M %lld %d %d %d\n", t, id, (int)angle, rpm);
    if (silent) return;
    if (rpm < 1) rpm = 1;
    s->goal = angle;
    s->set_speed = rpm * 6.0 < s->p.v_max ? rpm * 6.0 : s->p.v_max;
    s->mode = MODE_REGULATE;
    s->pwm = 0;
    answer_ack(id);
  } else if (payload[0] == 0x36) {                          /* read the angle */
    if (!silent) answer_angle(id, servo_angle(s));
  } else if (!silent) {
    answer_ack(id);
  }
}

static uint8_t bus_rx[64];
static int bus_rx_length;

static void bus_byte_hook(avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  (void)param;
  uint8_t b = value & 0xFF;
  if (b == 0xF0) {
    bus_rx_length = 0;
  } else if (bus_rx_length == 0) {
    return;   /* noise between frames */
  }
  if (bus_rx_length < (int)sizeof bus_rx) bus_rx[bus_rx_length++] = b;
  if (b == 0xF7 && bus_rx_length > 1) {
    bus_frame(bus_rx, bus_rx_length);
    bus_rx_length = 0;
  }
}

/* ---- The host side: what the relay receives and sends, stamped -------------------------- */

static char host_line[256];
static int host_line_length;

static void host_in_hook(avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  (void)param;
  uint8_t b = value & 0xFF;
  if (b == '\n' || b == '!' || b == '?') fprintf(out, "H %lld %02x\n", sim_us(), b);
}

static void host_out_hook(avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  (void)param;
  char c = (char)(value & 0xFF);
  if (c == '\n') {
    host_line[host_line_length] = '\0';
    fprintf(out, "O %lld %s\n", sim_us(), host_line);
    host_line_length = 0;
  } else if (host_line_length < (int)sizeof host_line - 1) {
    host_line[host_line_length++] = (c >= 0x20 && c <= 0x7E) ? c : '.';
  }
}

/* ---- stdin: the start line, commands, EOF ------------------------------------------------ */

static void command(const char *line) {
  int id, ms;
  if (sscanf(line, "silent %d %d", &id, &ms) == 2 && id >= 1 && id <= servo_count) {
    servos[id - 1].silent_from_us = (long long)ms * 1000;
  } else if (sscanf(line, "answer %d %d", &id, &ms) == 2 && id >= 1 && id <= servo_count) {
    servos[id - 1].answer_from_us = (long long)ms * 1000;
  } else if (sscanf(line, "frames %d", &id) == 1) {
    log_frames = id != 0;
  } else if (sscanf(line, "mark %d", &id) == 1) {
    fprintf(out, "K %lld %d\n", sim_us(), id);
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

int main(int argc, char **argv) {
  int free_run = 0, servo_params_given = 0;
  double start[MAX_SERVOS] = {0};
  const char *elf = NULL;
  for (int j = 0; j < MAX_SERVOS; j++) servo_defaults(&servos[j].p, j);
  for (int i = 1; i < argc; i++) {
    if (strcmp(argv[i], "--free-run") == 0) {
      free_run = 1;
    } else if (strcmp(argv[i], "--servos") == 0 && i + 1 < argc) {
      servo_count = atoi(argv[++i]);
      if (servo_count < 1 || servo_count > MAX_SERVOS) return usage(argv[0]);
    } else if (strcmp(argv[i], "--start") == 0 && i + 1 < argc) {
      if (parse_numbers(argv[++i], start, MAX_SERVOS) < 0) return usage(argv[0]);
    } else if (strcmp(argv[i], "--servo") == 0 && i + 1 < argc) {
      double v[FIELD_COUNT];
      if (servo_params_given >= MAX_SERVOS || parse_numbers(argv[++i], v, FIELD_COUNT) != (int)FIELD_COUNT) {
        fprintf(stderr, "relay-sim: --servo needs %d numbers:", (int)FIELD_COUNT);
        for (size_t f = 0; f < FIELD_COUNT; f++) fprintf(stderr, " %s", field_names[f]);
        fputc('\n', stderr);
        return 2;
      }
      memcpy(&servos[servo_params_given++].p, v, sizeof v);
    } else if (argv[i][0] == '-' || elf) {
      return usage(argv[0]);
    } else {
      elf = argv[i];
    }
  }
  if (!elf) return usage(argv[0]);
  for (int j = 0; j < servo_count; j++) {
    servo_prepare(&servos[j]);
    servos[j].pos = start[j];
  }

  /* stdout carries our lines only: simavr and uart_pty print to fd 1, send that to stderr. */
  int out_fd = dup(STDOUT_FILENO);
  out = out_fd >= 0 ? fdopen(out_fd, "w") : NULL;
  if (!out || dup2(STDERR_FILENO, STDOUT_FILENO) < 0) {
    perror("relay-sim: stdout");
    return 1;
  }
  setvbuf(stdout, NULL, _IONBF, 0);
  setvbuf(out, NULL, _IOFBF, 1 << 16);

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

  avr = avr_make_mcu_by_name(firmware.mmcu);
  if (!avr) {
    fprintf(stderr, "relay-sim: simavr does not know %s\n", MCU);
    return 1;
  }
  avr_init(avr);
  avr_load_firmware(avr, &firmware);
  avr->frequency = F_CPU_HZ;

  static uart_pty_t host;
  uart_pty_init(avr, &host);
  if (!host.pty.s) {
    fprintf(stderr, "relay-sim: cannot create the pty\n");
    return 1;
  }
  uart_pty_connect(&host, '0');
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT), host_in_hook, NULL);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), host_out_hook, NULL);
  /* The servo bus: no pty, the emulated servos sit on UART2 directly. */
  uint32_t flags = 0;
  avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('2'), &flags);
  flags &= ~AVR_UART_FLAG_STDIO;
  avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('2'), &flags);
  bus_input = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('2'), UART_IRQ_INPUT);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('2'), UART_IRQ_OUTPUT), bus_byte_hook, NULL);
  pthread_sigmask(SIG_UNBLOCK, &mask, NULL);

  fprintf(out, "UART0 %s\n", host.pty.slavename);
  fflush(out);

  int status = 0;
  if (!stop_signal && wait_for_go()) {
    avr_cycle_timer_register(avr, avr_usec_to_cycles(avr, STEP_US), model_tick, NULL);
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
          wall_start = wall - sim_ns;   /* the machine stalled: do not race to catch up */
        }
      }
      if (wall >= next_stdin_check) {
        next_stdin_check = wall + STDIN_CHECK_NS;
        fflush(out);
        if (stdin_poll()) break;
      }
    }
  }

  remove_link('0', host.pty.slavename);
  fflush(out);
  fclose(out);
  /* The uart_pty thread and pty end with the process. */
  return status;
}
