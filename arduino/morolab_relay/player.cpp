// player.cpp: setpoint playback, MOVE, telemetry and the on-board safety rules (see player.h
// and PROTOCOL.md "Safety on board").

#include "player.h"

#include "host_serial.h"
#include "servo_bus.h"
#include "setpoint_buffer.h"

// ---- Joint limits ---------------------------------------------------------------------------

static constexpr int16_t kLimitMin[] = RELAY_LIMITS_MIN;
static constexpr int16_t kLimitMax[] = RELAY_LIMITS_MAX;

static_assert(sizeof(kLimitMin) / sizeof(kLimitMin[0]) == RELAY_SERVO_COUNT,
              "RELAY_LIMITS_MIN needs one value per servo (RELAY_SERVO_COUNT)");
static_assert(sizeof(kLimitMax) / sizeof(kLimitMax[0]) == RELAY_SERVO_COUNT,
              "RELAY_LIMITS_MAX needs one value per servo (RELAY_SERVO_COUNT)");

static constexpr bool limits_ordered(unsigned j) {
  return j >= RELAY_SERVO_COUNT || (kLimitMin[j] < kLimitMax[j] && limits_ordered(j + 1));
}
static_assert(limits_ordered(0), "every RELAY_LIMITS_MIN value must be below its RELAY_LIMITS_MAX");

static const uint8_t kAll = (uint8_t)((1u << RELAY_SERVO_COUNT) - 1);

bool player_target_allowed(uint8_t servo, int32_t angle) {
  return angle >= kLimitMin[servo] && angle <= kLimitMax[servo];
}

// ---- State ----------------------------------------------------------------------------------

static PlayerState state;
static bool quiet;            // boot stop running, host silent: servo timeouts are not reported
static uint32_t boot_heard;   // host_last_heard_ms() at boot
static bool ended;            // END received for the current stream
static bool finishing;        // the last setpoint is over: DONE once every PWM 0 is out
static uint32_t started;      // millis() at GO or MOVE
static uint32_t segment_started;
static uint16_t telemetry_ms;
static uint32_t next_telemetry;
static uint32_t last_poll;
static uint8_t seen_cycles;   // servo_bus_cycles_done() already looked at
static uint8_t own_cycle;     // the cycle count our telemetry cycle will finish with
static bool own_cycle_is_telemetry;
static uint8_t limited;       // servos held at PWM 0 by a joint limit (reported once)
static int16_t drive[RELAY_SERVO_COUNT];   // the PWM sent for the playing setpoint

static int16_t move_target[RELAY_SERVO_COUNT];
static int32_t move_last_angle[RELAY_SERVO_COUNT];
static uint32_t move_last_change[RELAY_SERVO_COUNT];
static uint8_t move_arrived;
static uint8_t move_first_cycle;   // cycles finishing at or after this count began after MOVE

static void send_error(PGM_P what) { host_send_P(PSTR("ERR"), what); }

static void send_error_servo(PGM_P what, uint8_t servo) {
  host_frame_begin();
  host_frame_word_P(PSTR("ERR"));
  host_frame_word_P(what);
  host_frame_number(servo + 1);
  host_frame_send();
}

// ---- Playback -------------------------------------------------------------------------------

// The PWM a servo may get: 0 when it is at or beyond a limit and pwm drives it further out.
static int16_t limit_filter(uint8_t j, int16_t pwm) {
  if (pwm == 0 || !servo_bus_angle_known(j)) return pwm;
  int32_t a = servo_bus_angle(j);
  int8_t direction = (pwm > 0) ? RELAY_PWM_DIRECTION : -RELAY_PWM_DIRECTION;
  if ((direction > 0 && a >= kLimitMax[j]) || (direction < 0 && a <= kLimitMin[j])) return 0;
  return pwm;
}

// Sends servo j the PWM wanted, limit permitting, when it differs from what it has (always when
// force is set: every new setpoint is sent in full).
static void drive_servo(uint8_t j, int16_t wanted, bool force) {
  int16_t pwm = limit_filter(j, wanted);
  uint8_t bit = 1 << j;
  if (pwm != wanted) {
    if (!(limited & bit)) {
      limited |= bit;
      send_error_servo(PSTR("LIMIT"), j);
    }
  } else {
    limited &= ~bit;
  }
  if (force || pwm != drive[j]) {
    drive[j] = pwm;
    servo_bus_set_pwm(j, pwm);
  }
}

static void start_setpoint() {
  const Setpoint *sp = setpoint_buffer_head();
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) drive_servo(j, sp->pwm[j], true);
}

static void stop_everything() {
  servo_bus_stop_all();
  setpoint_buffer_clear();
  ended = false;
  finishing = false;
  limited = 0;
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) drive[j] = 0;
}

static void fault(PGM_P reason) {
  stop_everything();
  state = STATE_FAULT;
  send_error(reason);
}

static void finish_stream() {
  servo_bus_stop_all();
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) drive[j] = 0;
  finishing = true;   // DONE follows once the stops are out (play_poll)
}
// An empty buffer ends the stream: cleanly after END, as an underrun (PWM 0, FAULT) without.
// Returns true when it did.
static bool end_if_dry() {
  if (setpoint_buffer_count() != 0) return false;
  if (ended) {
    finish_stream();
  } else {
    fault(PSTR("UNDERRUN"));
  }
  return true;
}


static void play_poll(uint32_t now) {
  if (finishing) {
    if (!servo_bus_writes_pending()) {
      finishing = false;
      ended = false;
      state = STATE_IDLE;
      host_send_P(PSTR("DONE"));
    }
    return;
  }
  const Setpoint *sp;
  while ((sp = setpoint_buffer_head()) != nullptr && (uint32_t)(now - segment_started) >= sp->ms) {
    segment_started += sp->ms;
    setpoint_buffer_pop();
    if (end_if_dry()) return;
    start_setpoint();
  }
  if (!ended) {
    uint32_t elapsed = now - segment_started;
    uint32_t total = setpoint_buffer_total_ms();
    uint32_t remaining = total > elapsed ? total - elapsed : 0;
    if (remaining < RELAY_LOW_WATER_MS &&
        (uint32_t)(now - host_last_heard_ms()) >= RELAY_HOST_SILENCE_MS) {
      fault(PSTR("TIMEOUT"));
    }
  }
}

// ---- Reads: telemetry, limits, arrival --------------------------------------------------------

static void schedule_reads(uint32_t now) {
  if (servo_bus_reading()) return;
  bool telemetry_due = telemetry_ms && (int32_t)(now - next_telemetry) >= 0;
  bool poll_due = (uint32_t)(now - last_poll) >= RELAY_POLL_MS;
  if (!telemetry_due && !poll_due) return;
  servo_bus_read_all();
  last_poll = now;
  own_cycle = servo_bus_cycles_done() + 1;
  own_cycle_is_telemetry = telemetry_due;
  if (telemetry_due) {
    next_telemetry += telemetry_ms;
    if ((int32_t)(now - next_telemetry) >= 0) next_telemetry = now + telemetry_ms;
  }
}

static void send_telemetry(uint32_t stamp) {
  host_frame_begin();
  host_frame_word_P(PSTR("T"));
  host_frame_number((int32_t)(stamp - started));
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) host_frame_number(servo_bus_angle(j));
  host_frame_send();
}

static void check_limits() {
  const Setpoint *sp = setpoint_buffer_head();
  if (!sp) return;
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) drive_servo(j, sp->pwm[j], false);
}

static void check_arrival(uint32_t now, uint8_t failed) {
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    uint8_t bit = 1 << j;
    if (move_arrived & bit) continue;
    if (failed & bit) {           // reported as ERR SERVO, not waited on
      move_arrived |= bit;
      continue;
    }
    int32_t a = servo_bus_angle(j);
    int32_t error = a - move_target[j];
    if (error < 0) error = -error;
    if (error <= RELAY_MOVE_TOLERANCE_DEG) {
      move_arrived |= bit;
    } else if (a != move_last_angle[j]) {
      move_last_angle[j] = a;
      move_last_change[j] = now;
    } else if ((uint32_t)(now - move_last_change[j]) >= RELAY_MOVE_SETTLE_MS) {
      move_arrived |= bit;        // stopped short of the target
    }
  }
  if (move_arrived == kAll) {
    state = STATE_IDLE;
    host_send_P(PSTR("DONE"));
  }
}

static void cycle_poll(uint32_t now) {
  uint8_t done = servo_bus_cycles_done();
  if (done == seen_cycles) return;
  seen_cycles = done;
  if (state == STATE_PLAY && !finishing) check_limits();
  if ((state == STATE_PLAY || state == STATE_MOVE) && telemetry_ms && own_cycle_is_telemetry &&
      done == own_cycle) {
    send_telemetry(servo_bus_cycle_stamp());
  }
  if (state == STATE_MOVE && !servo_bus_writes_pending() &&
      (int8_t)(done - move_first_cycle) >= 0) {
    check_arrival(now, servo_bus_cycle_failed());
  }
}

static void report_timeouts() {
  uint8_t silent = servo_bus_take_timeouts();
  if (quiet) return;
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    if (silent & (1 << j)) send_error_servo(PSTR("SERVO"), j);
  }
}

// ---- Public ---------------------------------------------------------------------------------

void player_begin() {
  state = STATE_IDLE;
  telemetry_ms = RELAY_TELEMETRY_DEFAULT_MS;
  seen_cycles = servo_bus_cycles_done();
  stop_everything();
  quiet = true;
  boot_heard = host_last_heard_ms();
}

void player_poll() {
  uint32_t now = millis();
  report_timeouts();
  // Quiet ends when the boot stop is out or the host speaks. Servos found silent by the boot
  // stop stay marked: they are reported after the next HELLO, GO, MOVE, READ or '!' re-arms.
  if (quiet && (host_last_heard_ms() != boot_heard || !servo_bus_writes_pending())) {
    quiet = false;
  }
  cycle_poll(now);
  if (state == STATE_PLAY) play_poll(now);
  if (state == STATE_PLAY || state == STATE_MOVE) schedule_reads(now);
}

PlayerState player_state() { return state; }

PGM_P player_state_name() {
  switch (state) {
    case STATE_PLAY: return PSTR("PLAY");
    case STATE_MOVE: return PSTR("MOVE");
    case STATE_FAULT: return PSTR("FAULT");
    default: return PSTR("IDLE");
  }
}

uint32_t player_clock_ms() {
  return (state == STATE_PLAY || state == STATE_MOVE) ? millis() - started : 0;
}

bool player_accepts_setpoints() {
  return (state == STATE_IDLE || (state == STATE_PLAY && !finishing)) && !ended;
}
bool player_may_start() { return state == STATE_IDLE; }
bool player_may_end() { return state == STATE_IDLE || state == STATE_PLAY; }
bool player_may_reset() { return state == STATE_IDLE || state == STATE_FAULT; }

static void start_clock(uint32_t now) {
  started = now;
  next_telemetry = now;
  last_poll = now - RELAY_POLL_MS;   // read at once
  servo_bus_rearm();
}

void player_go() {
  uint32_t now = millis();
  state = STATE_PLAY;
  start_clock(now);
  segment_started = now;
  limited = 0;
  if (end_if_dry()) return;
  start_setpoint();
}

void player_end() { ended = true; }

void player_move(const int16_t *angles, uint16_t rpm) {
  uint32_t now = millis();
  state = STATE_MOVE;
  start_clock(now);
  move_arrived = 0;
  move_first_cycle = servo_bus_cycles_done() + (servo_bus_reading() ? 2 : 1);
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    move_target[j] = angles[j];
    move_last_angle[j] = servo_bus_angle(j);
    move_last_change[j] = now;
    servo_bus_move(j, angles[j], rpm);
  }
}

void player_stop() {
  stop_everything();
  state = STATE_IDLE;
  servo_bus_rearm();
}

void player_reset() {
  setpoint_buffer_clear();
  ended = false;
  finishing = false;
  state = STATE_IDLE;
  telemetry_ms = RELAY_TELEMETRY_DEFAULT_MS;
  servo_bus_rearm();
}

void player_set_telemetry(uint16_t period_ms) {
  telemetry_ms = period_ms;
  next_telemetry = millis();
}
