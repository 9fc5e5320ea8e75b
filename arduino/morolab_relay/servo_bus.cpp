// servo_bus.cpp: Makeblock Smart Servo frames and the bus scheduler (see servo_bus.h).
//
// Frame: F0 | id | service | payload | checksum | F7, checksum = (id + service + payload) & 0x7F.
// Every byte between F0 and F7 is below 0x80: values are packed 7 bits per byte, little-endian.

#include "servo_bus.h"
#include "elapsed.h"

static const uint8_t kStart = 0xF0;
static const uint8_t kEnd = 0xF7;
static const uint8_t kServiceAck = 0x15;     // error-code frame: the servo's acknowledgement
static const uint8_t kServiceServo = 0x60;   // smart servo commands
static const uint8_t kMoveToAngle = 0x33;
static const uint8_t kPwmMove = 0x35;
static const uint8_t kReadAngle = 0x36;

static const uint8_t kAll = (uint8_t)((1u << RELAY_SERVO_COUNT) - 1);

// ---- Frames ---------------------------------------------------------------------------------

// Appends checksum and end byte to buffer[0..length-1] (buffer[0] is the start byte).
static uint8_t frame_close(uint8_t *buffer, uint8_t length) {
  uint8_t sum = 0;
  for (uint8_t i = 1; i < length; i++) sum += buffer[i];
  buffer[length++] = sum & 0x7F;
  buffer[length++] = kEnd;
  return length;
}

static uint8_t frame_open(uint8_t *buffer, uint8_t id, uint8_t command) {
  buffer[0] = kStart;
  buffer[1] = id;
  buffer[2] = kServiceServo;
  buffer[3] = command;
  return 4;
}

uint8_t servo_frame_pwm(uint8_t *buffer, uint8_t id, int16_t pwm) {
  uint8_t n = frame_open(buffer, id, kPwmMove);
  uint16_t v = (uint16_t)pwm;
  uint8_t b0 = v & 0xFF, b1 = v >> 8;
  buffer[n++] = b0 & 0x7F;
  buffer[n++] = ((b1 << 1) | (b0 >> 7)) & 0x7F;
  buffer[n++] = (b1 >> 6) & 0x7F;
  return frame_close(buffer, n);
}

uint8_t servo_frame_move(uint8_t *buffer, uint8_t id, int32_t angle, uint16_t rpm) {
  uint8_t n = frame_open(buffer, id, kMoveToAngle);
  uint32_t v = (uint32_t)angle;
  uint8_t b0 = v & 0xFF, b1 = (v >> 8) & 0xFF, b2 = (v >> 16) & 0xFF, b3 = v >> 24;
  buffer[n++] = b0 & 0x7F;
  buffer[n++] = ((b1 << 1) | (b0 >> 7)) & 0x7F;
  buffer[n++] = ((b2 << 2) | (b1 >> 6)) & 0x7F;
  buffer[n++] = ((b3 << 3) | (b2 >> 5)) & 0x7F;
  buffer[n++] = (b3 >> 4) & 0x7F;
  uint8_t s0 = rpm & 0xFF, s1 = rpm >> 8;   // a short without its top bits: 0..16383
  buffer[n++] = s0 & 0x7F;
  buffer[n++] = ((s1 << 1) | (s0 >> 7)) & 0x7F;
  return frame_close(buffer, n);
}

uint8_t servo_frame_read_angle(uint8_t *buffer, uint8_t id) {
  uint8_t n = frame_open(buffer, id, kReadAngle);
  buffer[n++] = 0x00;
  return frame_close(buffer, n);
}

static int32_t unpack_long(const uint8_t *a) {
  uint32_t b0 = (a[0] | (a[1] << 7)) & 0xFF;
  uint32_t b1 = ((a[1] >> 1) | (a[2] << 6)) & 0xFF;
  uint32_t b2 = ((a[2] >> 2) | (a[3] << 5)) & 0xFF;
  uint32_t b3 = ((a[3] >> 3) | (a[4] << 4)) & 0xFF;
  return (int32_t)(b0 | (b1 << 8) | (b2 << 16) | (b3 << 24));
}

// ---- State ----------------------------------------------------------------------------------

enum Job : uint8_t { JOB_NONE, JOB_PWM, JOB_MOVE, JOB_READ };

static int16_t pwm_wanted[RELAY_SERVO_COUNT];
static int16_t move_angle[RELAY_SERVO_COUNT];
static uint16_t move_rpm[RELAY_SERVO_COUNT];
static int32_t angle[RELAY_SERVO_COUNT];
static uint32_t angle_stamp[RELAY_SERVO_COUNT];   // millis() when each angle was read
static uint8_t stop_retries[RELAY_SERVO_COUNT];
static uint8_t misses[RELAY_SERVO_COUNT];         // answers missed in a row

static uint8_t pwm_dirty;      // servos whose PWM has to go out
static uint8_t retry_mask;     // servos whose unanswered PWM 0 goes out again
static uint8_t move_mask;      // servos with a move to send
static uint8_t read_mask;      // servos still to read in this cycle
static uint8_t probe_mask;     // servos that just missed an answer: asked again at once
static uint8_t angle_known;
static uint8_t lost;           // servos that missed RELAY_SERVO_LOST_MISSES answers in a row
static uint8_t lost_new;       // newly lost, for servo_bus_take_lost()
static bool urgent;            // a stop: every PWM first
static uint8_t writes_in_row;
static uint8_t turn;           // round robin: the servo whose turn is next

static bool cycle_running;
static bool cycle_stamped;     // the cycle's first read has gone out (and cycle_started holds when)
static uint32_t cycle_started;
static uint8_t cycle_failures;
static uint8_t cycles_done;
static uint32_t done_stamp;
static uint8_t done_failed;

static Job job;
static bool job_is_retry;
static uint8_t job_servo;
static uint32_t job_sent;

static ServoPwmListener pwm_listeners[2];
static ServoReadingFilter reading_filter;
static bool halted;            // a stop from within a computation: no PWM but 0 until released

static uint8_t rx[16];
static uint8_t rx_length;
static bool rx_in_frame;

// The first servo in mask at or after the round robin's turn (*at), or 0xFF when mask is empty.
// The turn moves past the servo served, so no servo waits while another is served twice.
static uint8_t take_turn_of(uint8_t *mask, uint8_t *at) {
  if (!*mask) return 0xFF;
  for (uint8_t i = 0; i < RELAY_SERVO_COUNT; i++) {
    uint8_t j = *at + i;
    if (j >= RELAY_SERVO_COUNT) j -= RELAY_SERVO_COUNT;
    if (*mask & (1 << j)) {
      *mask &= ~(1 << j);
      *at = (j + 1 >= RELAY_SERVO_COUNT) ? 0 : j + 1;
      return j;
    }
  }
  return 0xFF;
}

// Reads, moves and stop repeats share one turn. PWMs take turns of their own, and a round that
// starts with no PWM waiting starts at servo 1: a setpoint's PWMs go out servo 1, 2, ... from its
// time, so the host knows when each servo's change lands (PROTOCOL.md, "Servo bus"); under a
// stream of setpoints faster than the bus the round robin goes on, and no servo is starved.
static uint8_t write_turn;
static uint8_t take_turn(uint8_t *mask) { return take_turn_of(mask, &turn); }
static uint8_t take_write(uint8_t *mask) { return take_turn_of(mask, &write_turn); }

// ---- Public ---------------------------------------------------------------------------------

void servo_bus_begin() {
  RELAY_BUS_SERIAL.begin(RELAY_BUS_BAUD);
  pwm_dirty = retry_mask = move_mask = read_mask = probe_mask = angle_known = 0;
  lost = lost_new = 0;
  urgent = false;
  writes_in_row = 0;
  turn = write_turn = 0;
  cycle_running = cycle_stamped = false;
  cycles_done = 0;
  done_stamp = 0;
  done_failed = 0;
  job = JOB_NONE;
  rx_length = 0;
  rx_in_frame = false;
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    pwm_wanted[j] = 0;
    angle[j] = 0;
    angle_stamp[j] = 0;
    stop_retries[j] = 0;
    misses[j] = 0;
  }
}

void servo_bus_on_pwm_sent(ServoPwmListener listener) {
  for (uint8_t i = 0; i < 2; i++) {
    if (pwm_listeners[i] == nullptr || pwm_listeners[i] == listener) {
      pwm_listeners[i] = listener;
      return;
    }
  }
}

void servo_bus_on_reading(ServoReadingFilter filter) { reading_filter = filter; }

void servo_bus_set_pwm(uint8_t servo, int16_t pwm) {
  if (halted && pwm != 0) return;
  uint8_t bit = 1 << servo;
  if (!pwm_dirty) write_turn = 0;   // a new round of PWMs: servo 1 first
  pwm_wanted[servo] = pwm;
  pwm_dirty |= bit;
  retry_mask &= ~bit;
  stop_retries[servo] = pwm == 0 ? RELAY_STOP_RETRIES : 0;
}

int16_t servo_bus_pwm(uint8_t servo) { return pwm_wanted[servo]; }

void servo_bus_stop_all() {
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) servo_bus_set_pwm(j, 0);
  move_mask = 0;
  urgent = true;
  // The frame waiting for its answer is given up (not counted as a miss): the stops go out
  // now. A late answer is taken for the stop's only if it comes from the same servo, which
  // is then there anyway.
  if (job != JOB_NONE && !(job == JOB_PWM && pwm_wanted[job_servo] == 0)) {
    if (job == JOB_READ && cycle_running) read_mask |= 1 << job_servo;
    job = JOB_NONE;
  }
}

void servo_bus_halt() {
  servo_bus_stop_all();
  halted = true;
}

void servo_bus_release() { halted = false; }
bool servo_bus_halted() { return halted; }

void servo_bus_move(uint8_t servo, int16_t target, uint16_t rpm) {
  if (halted) return;
  move_angle[servo] = target;
  move_rpm[servo] = rpm;
  move_mask |= 1 << servo;
  retry_mask &= ~(1 << servo);   // a stale stop must not cancel the move
}

bool servo_bus_writes_pending() {
  // Repeats of an unanswered stop (retry_mask) run in the background and do not count.
  return pwm_dirty || move_mask || (job == JOB_PWM && !job_is_retry) || job == JOB_MOVE;
}

void servo_bus_read_all() {
  if (cycle_running) return;
  cycle_running = true;
  cycle_stamped = false;
  cycle_started = millis();
  cycle_failures = 0;
  read_mask = kAll;
}

bool servo_bus_reading() { return cycle_running; }
uint8_t servo_bus_cycles_done() { return cycles_done; }
uint32_t servo_bus_cycle_stamp() { return done_stamp; }
uint8_t servo_bus_cycle_failed() { return done_failed; }
int32_t servo_bus_angle(uint8_t servo) { return angle[servo]; }
uint32_t servo_bus_angle_stamp(uint8_t servo) { return angle_stamp[servo]; }
bool servo_bus_angle_known(uint8_t servo) { return angle_known & (1 << servo); }
void servo_bus_forget_angles() { angle_known = 0; }

bool servo_bus_lost_pending() { return lost_new != 0; }

uint8_t servo_bus_take_lost() {
  uint8_t t = lost_new;
  lost_new = 0;
  return t;
}

void servo_bus_rearm() {
  lost = 0;
  lost_new = 0;
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) misses[j] = 0;
}

// ---- Scheduler ------------------------------------------------------------------------------

static void send(Job what, uint8_t servo) {
  uint8_t frame[13];
  uint8_t id = servo + 1;
  uint8_t n;
  if (what == JOB_PWM) {
    n = servo_frame_pwm(frame, id, pwm_wanted[servo]);
    uint32_t now = millis();
    for (uint8_t i = 0; i < 2; i++) {
      if (pwm_listeners[i]) pwm_listeners[i](servo, pwm_wanted[servo], now);
    }
  } else if (what == JOB_MOVE) {
    n = servo_frame_move(frame, id, move_angle[servo], move_rpm[servo]);
  } else {
    n = servo_frame_read_angle(frame, id);
  }
  RELAY_BUS_SERIAL.write(frame, n);
  job = what;
  job_is_retry = false;
  job_servo = servo;
  job_sent = millis();
}

static void finish_cycle_if_done() {
  // Called with no job running. A servo that missed in this cycle is asked again first.
  if (cycle_running && read_mask == 0 && probe_mask == 0) {
    cycle_running = false;
    done_stamp = cycle_started;
    done_failed = cycle_failures;
    cycles_done++;
  }
}

static void job_finished(bool answered) {
  uint8_t j = job_servo;
  uint8_t bit = 1 << j;
  if (answered) {
    misses[j] = 0;
    lost &= ~bit;
  } else {
    if (misses[j] < 255) misses[j]++;
    if (misses[j] >= RELAY_SERVO_LOST_MISSES) {
      if (!(lost & bit)) lost_new |= bit;   // reported once per outage
      lost |= bit;
    } else {
      probe_mask |= bit;   // ask again at once: a lost servo is known quickly
    }
    if (job == JOB_PWM && pwm_wanted[j] == 0 && !(pwm_dirty & bit) && stop_retries[j] > 0) {
      stop_retries[j]--;
      retry_mask |= bit;
    }
    if (job == JOB_READ) cycle_failures |= bit;
  }
  job = JOB_NONE;
  finish_cycle_if_done();
}

// A complete frame between F0 and F7: id, service, payload..., checksum.
static void frame_received(const uint8_t *f, uint8_t n) {
  if (n < 3) return;
  uint8_t sum = 0;
  for (uint8_t i = 0; i + 1 < n; i++) sum += f[i];
  if ((sum & 0x7F) != f[n - 1]) return;                 // corrupt: ignore
  if (job == JOB_NONE || f[0] != job_servo + 1) return;   // not the answer we wait for
  if (job == JOB_READ) {
    if (n == 9 && f[1] == kServiceServo && f[2] == kReadAngle) {
      int32_t a = unpack_long(&f[3]);
      if (a > RELAY_READ_MAX) a = RELAY_READ_MAX;
      if (a < -RELAY_READ_MAX) a = -RELAY_READ_MAX;
      if (reading_filter == nullptr || reading_filter(job_servo, a)) {
        angle[job_servo] = a;
        angle_stamp[job_servo] = millis();
        angle_known |= 1 << job_servo;
      }
      job_finished(true);
    }
  } else if (n == 4 && f[1] == kServiceAck) {
    // Any error code counts as an answer: the servo is there (0x0F success, 0x10 busy, ...).
    job_finished(true);
  }
}

static void receive() {
  while (RELAY_BUS_SERIAL.available() > 0) {
    uint8_t b = (uint8_t)RELAY_BUS_SERIAL.read();
    if (b == kStart) {
      rx_in_frame = true;
      rx_length = 0;
    } else if (!rx_in_frame) {
      // noise between frames
    } else if (b == kEnd) {
      rx_in_frame = false;
      frame_received(rx, rx_length);
    } else if ((b & 0x80) || rx_length >= sizeof(rx)) {
      rx_in_frame = false;   // not a frame we know
    } else {
      rx[rx_length++] = b;
    }
  }
}

static void start_next() {
  uint8_t j;
  if (urgent) {   // a stop: every PWM 0 first, servo after servo
    if ((j = take_write(&pwm_dirty)) != 0xFF) {
      if (!pwm_dirty) urgent = false;
      return send(JOB_PWM, j);
    }
    urgent = false;
  }
  if ((j = take_turn(&probe_mask)) != 0xFF) return send(JOB_READ, j);
  uint8_t writes = pwm_dirty | move_mask;
  if (writes && (!read_mask || writes_in_row < RELAY_SERVO_COUNT)) {
    writes_in_row++;
    if ((j = take_write(&pwm_dirty)) != 0xFF) return send(JOB_PWM, j);
    if ((j = take_turn(&move_mask)) != 0xFF) return send(JOB_MOVE, j);
  }
  if ((j = take_turn(&read_mask)) != 0xFF) {
    writes_in_row = 0;
    // The cycle is stamped when its first read goes out, not when it was asked for: PWMs
    // written first (a setpoint's change falls on the read timer's tick) would otherwise put
    // every reading of the cycle some 5 ms after the time the telemetry gives it.
    if (!cycle_stamped) {
      cycle_started = millis();
      cycle_stamped = true;
    }
    return send(JOB_READ, j);
  }
  if ((j = take_turn(&retry_mask)) != 0xFF) {
    send(JOB_PWM, j);
    job_is_retry = true;
  }
}

void servo_bus_poll() {
  receive();
  if (job != JOB_NONE && ms_from(job_sent, millis()) > (int32_t)RELAY_SERVO_TIMEOUT_MS) {
    job_finished(false);
  }
  if (job == JOB_NONE) start_next();
}
