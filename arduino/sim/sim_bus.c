/*
 * sim_bus.c: see sim_bus.h. Frames as morolab.sim.makeblock frames them.
 * Assumption: a servo answers SERVO_TURNAROUND_US after the last byte of a frame reached it.
 */

#include "sim_bus.h"

#include <stdint.h>

#include "avr_uart.h"
#include "sim_io.h"
#include "sim_time.h"

#define BUS_BYTE_US 86.806             /* 10 bits at 115200 baud */
#define SERVO_TURNAROUND_US 150        /* assumption: a servo's reaction to a frame */

static avr_t *avr;
static FILE *out;
static servo_t *servos;
static int servo_count;
static int log_frames;
static int corrupt_permille, lose_permille;
static sim_window_t silent[SIM_BUS_MAX_SERVOS];

static avr_irq_t *bus_input;
static uint8_t reply_queue[256];
static int reply_head, reply_tail;

long long sim_bus_now_us(void) { return (long long)(avr->cycle / (avr->frequency / 1000000UL)); }

void sim_bus_log_frames(int on) { log_frames = on != 0; }
void sim_bus_corrupt(int permille) { corrupt_permille = permille; }
void sim_bus_lose(int permille) { lose_permille = permille; }
void sim_bus_silence(int id, long long from_us, long long until_us) {
  sim_window_open(&silent[id - 1], from_us, until_us);
}
void sim_bus_answer(int id, long long from_us) { silent[id - 1].until_us = from_us; }

void sim_bus_clear(void) {
  corrupt_permille = lose_permille = 0;
  for (int j = 0; j < SIM_BUS_MAX_SERVOS; j++) sim_window_open(&silent[j], -1, -1);
}

static int chance(int permille) { return permille > 0 && sim_uniform() * 1000.0 < permille; }

/* ---- answers, back byte by byte --------------------------------------------------------------- */

static avr_cycle_count_t reply_byte(avr_t *a, avr_cycle_count_t when, void *param) {
  (void)a;
  (void)param;
  if (reply_head == reply_tail) return 0;
  avr_raise_irq(bus_input, reply_queue[reply_tail]);
  reply_tail = (reply_tail + 1) & 0xFF;
  return reply_head == reply_tail ? 0 : when + avr_usec_to_cycles(avr, (uint32_t)BUS_BYTE_US + 1);
}

static void reply(uint8_t *frame, int n) {
  if (chance(corrupt_permille)) frame[1 + (int)(sim_uniform() * (n - 2))] = (uint8_t)(sim_uniform() * 256);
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

/* ---- frames from the relay ------------------------------------------------------------------- */

/* A whole frame from the relay (f[0] = 0xF0 .. f[n-1] = 0xF7). */
static void bus_frame(const uint8_t *f, int n) {
  long long t = sim_bus_now_us();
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
  int quiet = sim_window_holds(&silent[id - 1], t) || chance(lose_permille);
  if (payload[0] == 0x35 && length >= 4) {                  /* setPwmMove */
    int pwm = (int16_t)(unpack7(payload + 1, 3) & 0xFFFF);
    fprintf(out, "P %lld %d %d\n", t, id, pwm);
    if (quiet) return;
    servo_set_pwm(s, pwm);
    answer_ack(id);
  } else if (payload[0] == 0x33 && length >= 8) {           /* moveTo */
    int32_t angle = unpack7(payload + 1, 5);
    int rpm = payload[6] | (payload[7] << 7);
    fprintf(out, "M %lld %d %d %d\n", t, id, (int)angle, rpm);
    if (quiet) return;
    servo_move_to(s, angle, rpm);
    answer_ack(id);
  } else if (payload[0] == 0x36) {                          /* read the angle */
    if (!quiet) answer_angle(id, servo_readout(s, t));
  } else if (!quiet) {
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

void sim_bus_attach(avr_t *a, FILE *log, servo_t *s, int count) {
  avr = a;
  out = log;
  servos = s;
  servo_count = count;
  for (int j = 0; j < SIM_BUS_MAX_SERVOS; j++) sim_window_open(&silent[j], -1, -1);
  /* no pty: the emulated servos sit on UART2 directly */
  uint32_t flags = 0;
  avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('2'), &flags);
  flags &= ~AVR_UART_FLAG_STDIO;
  avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('2'), &flags);
  bus_input = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('2'), UART_IRQ_INPUT);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('2'), UART_IRQ_OUTPUT), bus_byte_hook, NULL);
}
