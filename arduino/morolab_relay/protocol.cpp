// protocol.cpp: parse, validate everything, then act (see protocol.h and PROTOCOL.md).

#include "protocol.h"

#include <Arduino.h>

#include "follow.h"
#include "host_serial.h"
#include "limits.h"
#include "move.h"
#include "player.h"
#include "relay_codes.h"
#include "relay_config.h"
#include "relay_state.h"
#include "safety.h"
#include "servo_bus.h"
#include "setpoint_buffer.h"
#include "telemetry.h"
#include "track_core.h"
#include "tracker.h"

static uint16_t expected_seq;   // next SP sequence number, from the last HELLO or '!'
static uint16_t expected_seg;   // next SEG sequence number, from the last HELLO or '!'
static bool read_waiting;       // a READ waits for its read cycle: its reply is deferred
static uint8_t read_cycle;      // the servo_bus_cycles_done() count that answers it
static bool stopped_pending;    // STOPPED waits for room in the transmit ring
static bool status_pending;     // so does the status report ('?'s coalesce)

// Parsed command words (pointers into the held line).
static char *words[RELAY_WORDS_MAX];
static uint8_t word_count;

// ---- Replies ----------------------------------------------------------------------------------

static void reply_error(Code code) { host_send_code(code); }
static void reply_busy() { host_send_code_word(ERR_BUSY, relay_state_name()); }

// "OK <command>" followed by numbers.
static void reply_ok(Command command, const int32_t *numbers = nullptr, uint8_t count = 0) {
  host_frame_begin();
  host_frame_word_P(kind_word(KIND_OK));
  host_frame_word_P(command_word(command));
  for (uint8_t i = 0; i < count; i++) host_frame_number(numbers[i]);
  host_frame_send();
}

// ---- Parsing --------------------------------------------------------------------------------

static int8_t hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;   // one case only: PROTOCOL.md's CRC digits are lowercase
}

// Splits body into words at single spaces; false on any character outside 0x21..0x7E (other
// than the separating spaces), on a leading, trailing or double space, or on too many words.
static bool split_words(char *body) {
  word_count = 0;
  char *p = body;
  if (*p == '\0') return false;
  for (;;) {
    if (*p == ' ' || *p == '\0') return false;   // empty word
    if (word_count >= RELAY_WORDS_MAX) return false;
    words[word_count++] = p;
    while (*p > ' ' && *p <= '~') p++;
    if (*p == '\0') return true;
    if (*p != ' ') return false;                 // a control or non-ASCII byte
    *p++ = '\0';
  }
}

// A decimal integer: optional '-', then digits, nothing else. Magnitudes above 10^7 are kept
// as 10^7 + 1 (outside every range the protocol has) so they can never overflow.
static bool parse_integer(const char *text, int32_t *value) {
  bool negative = false;
  if (*text == '-') {
    negative = true;
    text++;
  }
  if (*text == '\0') return false;
  int32_t v = 0;
  for (; *text; text++) {
    if (*text < '0' || *text > '9') return false;
    if (v <= 10000000L) v = v * 10 + (*text - '0');
  }
  if (v > 10000000L) v = 10000001L;
  *value = negative ? -v : v;
  return true;
}

static bool parse_words(uint8_t first, uint8_t count, int32_t *values) {
  for (uint8_t i = 0; i < count; i++) {
    if (!parse_integer(words[first + i], &values[i])) return false;
  }
  return true;
}

static bool in_range(int32_t v, int32_t low, int32_t high) { return v >= low && v <= high; }


// ---- Commands -------------------------------------------------------------------------------
// Each returns after sending its one reply (READ: after arranging for it).

static void command_hello() {
  if (word_count != 1) return reply_error(ERR_PARSE);
  RelayState state = relay_state();
  if (state != STATE_IDLE && state != STATE_FAULT) return reply_busy();
  player_abort();
  safety_clear();
  safety_reset_watchdog();
  limits_clear();
  telemetry_reset();
  follow_clear();
  servo_bus_rearm();
  servo_bus_forget_angles();   // the next readings are taken as they are (a servo that re-zeroed)
  servo_bus_read_all();        // angles known before anything moves
  tracker_clear();
  host_reset_stop_count();
  expected_seq = 0;
  expected_seg = 0;
  host_frame_begin();
  host_frame_word_P(kind_word(KIND_OK));
  host_frame_word_P(command_word(COMMAND_HELLO));
  host_frame_word_P(PSTR(RELAY_FIRMWARE_NAME));
  host_frame_number(RELAY_PROTOCOL_VERSION);
  host_frame_number(RELAY_SERVO_COUNT);
  host_frame_number(RELAY_RX_BUFFER);
  host_frame_send();
}

static const int32_t kAngleMax = RELAY_ANGLE_MAX;   // every angle fits the arithmetic that uses it

static void command_limit() {
  int32_t v[3];   // joint, low, high
  if (word_count != 4 || !parse_words(1, 3, v)) return reply_error(ERR_PARSE);
  if (!in_range(v[0], 1, RELAY_SERVO_COUNT) || !in_range(v[1], -kAngleMax, kAngleMax) ||
      !in_range(v[2], -kAngleMax, kAngleMax) || v[1] >= v[2]) {
    return reply_error(ERR_RANGE);
  }
  if (relay_state() != STATE_IDLE) return reply_busy();
  limits_set((uint8_t)(v[0] - 1), (int16_t)v[1], (int16_t)v[2]);
  tracker_drop_plan();   // its segments and goal were checked against the old limits
  reply_ok(COMMAND_LIM, v, 3);
}

static void command_sum() {
  int32_t v[4];   // joint a, joint b, low, high
  if (word_count != 5 || !parse_words(1, 4, v)) return reply_error(ERR_PARSE);
  if (!in_range(v[0], 1, RELAY_SERVO_COUNT) || !in_range(v[1], 1, RELAY_SERVO_COUNT) ||
      v[0] == v[1] || !in_range(v[2], -2 * kAngleMax, 2 * kAngleMax) ||
      !in_range(v[3], -2 * kAngleMax, 2 * kAngleMax) || v[2] >= v[3]) {
    return reply_error(ERR_RANGE);
  }
  if (relay_state() != STATE_IDLE) return reply_busy();
  limits_set_sum((uint8_t)(v[0] - 1), (uint8_t)(v[1] - 1), (int16_t)v[2], (int16_t)v[3]);
  tracker_drop_plan();
  reply_ok(COMMAND_SUM, v, 4);
}

static void command_watchdog() {
  int32_t ms;
  if (word_count != 2 || !parse_integer(words[1], &ms)) return reply_error(ERR_PARSE);
  if (!in_range(ms, RELAY_WATCHDOG_MIN_MS, RELAY_WATCHDOG_MAX_MS)) return reply_error(ERR_RANGE);
  if (relay_state() != STATE_IDLE) return reply_busy();
  safety_set_watchdog((uint16_t)ms);
  reply_ok(COMMAND_WD, &ms, 1);
}

static void command_setpoint() {
  int32_t v[2 + RELAY_SERVO_COUNT];   // seq, ms, pwm...
  if (word_count != 3 + RELAY_SERVO_COUNT || !parse_words(1, 2 + RELAY_SERVO_COUNT, v)) {
    return reply_error(ERR_PARSE);
  }
  if (!in_range(v[0], 0, 65535) || !in_range(v[1], RELAY_SETPOINT_MS_MIN, RELAY_SETPOINT_MS_MAX)) {
    return reply_error(ERR_RANGE);
  }
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    if (!in_range(v[2 + j], -RELAY_PWM_MAX, RELAY_PWM_MAX)) return reply_error(ERR_RANGE);
  }
  if (!limits_ready()) return reply_error(ERR_CONFIG);
  if (!player_accepts_setpoints()) return reply_busy();
  if ((uint16_t)v[0] != expected_seq) {
    return (void)host_send_code_number(ERR_SEQ, expected_seq);
  }
  if (setpoint_buffer_free() == 0) return reply_error(ERR_FULL);

  Setpoint sp;
  sp.ms = (uint16_t)v[1];
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) sp.pwm[j] = (int16_t)v[2 + j];
  setpoint_buffer_push(sp);
  expected_seq++;
  int32_t answer[2] = {v[0], setpoint_buffer_free()};
  reply_ok(COMMAND_SP, answer, 2);
}

static void command_go() {
  if (word_count != 1) return reply_error(ERR_PARSE);
  if (!limits_ready()) return reply_error(ERR_CONFIG);
  if (relay_state() != STATE_IDLE) return reply_busy();
  reply_ok(COMMAND_GO);   // first, so that DONE or FAULT UNDERRUN of an empty stream follow it
  uint32_t now = millis();
  telemetry_start(now);
  player_go(now);
}

static void command_end() {
  if (word_count != 1) return reply_error(ERR_PARSE);
  RelayState state = relay_state();
  if ((state != STATE_IDLE && state != STATE_PLAY) || player_ended()) return reply_busy();
  player_end();
  reply_ok(COMMAND_END);
}

static void command_move() {
  int32_t v[RELAY_SERVO_COUNT + 1];   // angles..., rpm
  if (word_count != 2 + RELAY_SERVO_COUNT || !parse_words(1, RELAY_SERVO_COUNT + 1, v)) {
    return reply_error(ERR_PARSE);
  }
  if (!in_range(v[RELAY_SERVO_COUNT], RELAY_RPM_MIN, RELAY_RPM_MAX)) return reply_error(ERR_RANGE);
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    if (!in_range(v[j], -kAngleMax, kAngleMax)) return reply_error(ERR_RANGE);
  }
  if (!limits_ready()) return reply_error(ERR_CONFIG);
  uint8_t bad = limits_target_problem(v, 1);
  if (bad != kNoJoint) return (void)host_send_code_number(ERR_LIMIT, bad + 1);
  if (relay_state() != STATE_IDLE) return reply_busy();
  int16_t angles[RELAY_SERVO_COUNT];
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) angles[j] = (int16_t)v[j];
  uint32_t now = millis();
  telemetry_start(now);
  move_start(now, angles, (uint16_t)v[RELAY_SERVO_COUNT]);
  reply_ok(COMMAND_MOVE);
}

// READ's reply waits for a read cycle; a cycle already running serves it.
static bool command_read() {
  if (word_count != 1) {
    reply_error(ERR_PARSE);
    return false;
  }
  read_cycle = servo_bus_cycles_done() + 1;
  servo_bus_rearm();   // a servo that does not answer this READ is reported again
  servo_bus_read_all();
  read_waiting = true;
  return true;
}

static void finish_read() {
  // Servos that did not answer were reported with WARN SERVO <j> (or FAULT SERVO while
  // moving); their angle here is the last one read.
  host_frame_begin();
  host_frame_word_P(kind_word(KIND_OK));
  host_frame_word_P(command_word(COMMAND_READ));
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) host_frame_number(servo_bus_angle(j));
  host_frame_send();
  read_waiting = false;
}

static void command_telemetry() {
  int32_t ms;
  if (word_count != 2 || !parse_integer(words[1], &ms)) return reply_error(ERR_PARSE);
  if (ms != 0 && !in_range(ms, RELAY_TELEMETRY_MIN_MS, RELAY_TELEMETRY_MAX_MS)) {
    return reply_error(ERR_RANGE);
  }
  telemetry_set((uint16_t)ms);
  reply_ok(COMMAND_TEL, &ms, 1);
}

static void command_pwm() {
  int32_t v[1 + RELAY_SERVO_COUNT];   // stops, pwm...
  if (word_count != 2 + RELAY_SERVO_COUNT || !parse_words(1, 1 + RELAY_SERVO_COUNT, v)) return reply_error(ERR_PARSE);
  if (!in_range(v[0], 0, 255)) return reply_error(ERR_RANGE);
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    if (!in_range(v[1 + j], -RELAY_PWM_MAX, RELAY_PWM_MAX)) return reply_error(ERR_RANGE);
  }
  if (!limits_ready()) return reply_error(ERR_CONFIG);
  RelayState state = relay_state();
  if (state != STATE_IDLE && state != STATE_DRIVE) return reply_busy();
  uint8_t stops = host_stop_count();
  if ((uint8_t)v[0] != stops) return (void)host_send_code_number(ERR_SEQ, stops);   // sent before a stop
  int16_t pwm[RELAY_SERVO_COUNT];
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) pwm[j] = (int16_t)v[1 + j];
  uint32_t now = millis();
  if (state == STATE_IDLE) telemetry_start(now);
  player_drive(now, pwm);
  reply_ok(COMMAND_PWM);
}

static void command_model() {
  int32_t v[10];   // joint, pwm_min, v_min, gain forward, gain reverse, three lags, coasting, error
  if (word_count != 11 || !parse_words(1, 10, v)) return reply_error(ERR_PARSE);
  if (!in_range(v[0], 1, RELAY_SERVO_COUNT) || !in_range(v[1], 1, 40) || !in_range(v[2], 100, 20000) ||
      !in_range(v[3], 200, 5000) || !in_range(v[4], 200, 5000) || !in_range(v[5], 5, 5000) ||
      !in_range(v[6], 5, 5000) || !in_range(v[7], 5, 5000) || !in_range(v[8], 10, 20000) ||
      !in_range(v[9], RELAY_TRACK_ERROR_MIN_PERCENT, RELAY_TRACK_ERROR_MAX_PERCENT)) {
    return reply_error(ERR_RANGE);
  }
  if (relay_state() != STATE_IDLE) return reply_busy();
  tracker_set_model((uint8_t)(v[0] - 1), &v[1]);
  reply_ok(COMMAND_MOT, v, 1);
}

static void command_coefficients() {
  int32_t v[6];   // joint, first, up to four coefficients
  if (word_count < 4 || word_count > 7 || !parse_words(1, word_count - 1, v)) return reply_error(ERR_PARSE);
  uint8_t n = word_count - 3;
  if (!in_range(v[0], 1, RELAY_SERVO_COUNT) || !in_range(v[1], 0, 5) || v[1] + n > 6) return reply_error(ERR_RANGE);
  for (uint8_t i = 0; i < n; i++) {
    if (!in_range(v[2 + i], -RELAY_TRACK_COEFFICIENT_MAX, RELAY_TRACK_COEFFICIENT_MAX)) return reply_error(ERR_RANGE);
  }
  if (!tracker_accepts_segments()) return reply_busy();
  if (tracker_segments_free() == 0) return reply_error(ERR_FULL);
  tracker_stage((uint8_t)(v[0] - 1), (uint8_t)v[1], &v[2], n);
  reply_ok(COMMAND_CO, v, 1);
}

static void command_goal() {
  int32_t v[RELAY_SERVO_COUNT];   // millidegrees
  if (word_count != 1 + RELAY_SERVO_COUNT || !parse_words(1, RELAY_SERVO_COUNT, v)) return reply_error(ERR_PARSE);
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    if (!in_range(v[j], -1000L * kAngleMax, 1000L * kAngleMax)) return reply_error(ERR_RANGE);
  }
  if (!limits_ready()) return reply_error(ERR_CONFIG);
  uint8_t bad = limits_target_problem(v, 1000);
  if (bad != kNoJoint) return (void)host_send_code_number(ERR_LIMIT, bad + 1);
  if (relay_state() != STATE_IDLE) return reply_busy();
  tracker_set_goal(v);
  reply_ok(COMMAND_GOAL);
}

static int32_t plan_start[RELAY_SERVO_COUNT];   // the plan's first segment's start, whole degrees

// Where the joints stand, for a plan that starts at start (degrees; the first segment's b[j][0]):
// kNoJoint, or the first joint whose readout lies outside its limits, or further than
// RELAY_RUN_START_DEG from where the plan starts it (the plan's peaks were checked, not the lurch
// from where the joint stands to its start).
static uint8_t standing_problem(const int32_t *start) {
  int32_t here[RELAY_SERVO_COUNT];
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) here[j] = servo_bus_angle(j);
  uint8_t bad = limits_target_problem(here, 1);
  if (bad != kNoJoint) return bad;
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    int32_t off = here[j] - start[j];   // both within some 10000 degrees: no overflow
    if (off > RELAY_RUN_START_DEG || off < -RELAY_RUN_START_DEG) return j;
  }
  return kNoJoint;
}

// SEG: the staged segment, every peak inside the limits (limits_segment_problem acts on a stop
// while it computes, and a check cut short by a stop or a fault refuses the segment); the plan's
// first segment also where the joints stand.
static void command_segment() {
  int32_t v[3];   // seq, ms, last
  if (word_count != 4 || !parse_words(1, 3, v)) return reply_error(ERR_PARSE);
  if (!in_range(v[0], 0, 65535) || !in_range(v[1], 1, RELAY_TRACK_SEGMENT_MS_MAX) || !in_range(v[2], 0, 1)) {
    return reply_error(ERR_RANGE);
  }
  if (!limits_ready() || !tracker_staged() || (v[2] && !tracker_goal_set())) return reply_error(ERR_CONFIG);
  RelayState before = relay_state();
  const real (*b)[6] = tracker_staged_coefficients();
  uint8_t bad = limits_segment_problem(b);
  if (host_stop_pending() || relay_state() != before) return reply_busy();
  if (bad != kNoJoint) return (void)host_send_code_number(ERR_LIMIT, bad + 1);
  if (!tracker_accepts_segments()) return reply_busy();
  bool first = tracker_segments() == 0;
  if (first) {
    int32_t start[RELAY_SERVO_COUNT];
    for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) start[j] = (int32_t)lround(b[j][0]);
    bad = standing_problem(start);
    if (bad != kNoJoint) return (void)host_send_code_number(ERR_LIMIT, bad + 1);
    for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) plan_start[j] = start[j];
  }
  if ((uint16_t)v[0] != expected_seg) return (void)host_send_code_number(ERR_SEQ, expected_seg);
  if (!tracker_commit((uint16_t)v[1], v[2] != 0)) return reply_error(ERR_FULL);
  expected_seg++;
  int32_t answer[2] = {v[0], tracker_segments_free()};
  reply_ok(COMMAND_SEG, answer, 2);
}

static void command_run() {
  int32_t v[RELAY_SERVO_COUNT];
  if (word_count != 1 + RELAY_SERVO_COUNT || !parse_words(1, RELAY_SERVO_COUNT, v)) return reply_error(ERR_PARSE);
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    if (!in_range(v[j], -1, 600000L)) return reply_error(ERR_RANGE);
  }
  if (!limits_ready() || !tracker_models_ready() || !tracker_goal_set() || tracker_segments() == 0) {
    return reply_error(ERR_CONFIG);
  }
  if (relay_state() != STATE_IDLE) return reply_busy();
  uint8_t bad = standing_problem(plan_start);   // (the joints may have moved since the first SEG)
  if (bad != kNoJoint) return (void)host_send_code_number(ERR_LIMIT, bad + 1);
  uint32_t mono[RELAY_SERVO_COUNT];
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) mono[j] = v[j] < 0 ? kTrackIdle : (uint32_t)v[j];
  reply_ok(COMMAND_RUN);
  uint32_t now = millis();
  telemetry_start(now);
  tracker_run(now, mono);
}

// Checks the frame around the body, then dispatches. Returns true when the reply is deferred
// (the line stays held until then).
static bool handle_line() {
  char *line = host_line();
  uint8_t length = host_line_length();
  if (host_line_too_long()) {
    reply_error(ERR_LONG);
    return false;
  }
  if (length == 0) {   // an empty line is not a frame, unless a stop cut a frame's every byte but its end
    if (host_line_cut()) reply_error(ERR_CRC);
    return false;
  }
  int8_t high = length >= 3 ? hex_value(line[length - 2]) : -1;
  int8_t low = length >= 3 ? hex_value(line[length - 1]) : -1;
  if (length < 3 || line[length - 3] != '*' || high < 0 || low < 0) {
    reply_error(ERR_CRC);
    return false;
  }
  uint8_t body_length = length - 3;
  if (body_length > RELAY_BODY_MAX) {
    reply_error(ERR_LONG);
    return false;
  }
  if (host_crc8(line, body_length) != (uint8_t)((high << 4) | low)) {
    reply_error(ERR_CRC);
    return false;
  }
  // Strict: every body byte printable ASCII (a NUL would end the words early otherwise).
  for (uint8_t i = 0; i < body_length; i++) {
    if (line[i] < 0x20 || line[i] > 0x7E) {
      reply_error(ERR_PARSE);
      return false;
    }
  }
  line[body_length] = '\0';
  if (!split_words(line)) {
    reply_error(ERR_PARSE);
    return false;
  }
  switch (command_from(words[0])) {
    case COMMAND_HELLO: command_hello(); break;
    case COMMAND_LIM: command_limit(); break;
    case COMMAND_SUM: command_sum(); break;
    case COMMAND_WD: command_watchdog(); break;
    case COMMAND_SP: command_setpoint(); break;
    case COMMAND_GO: command_go(); break;
    case COMMAND_END: command_end(); break;
    case COMMAND_MOVE: command_move(); break;
    case COMMAND_READ: return command_read();
    case COMMAND_TEL: command_telemetry(); break;
    case COMMAND_PWM: command_pwm(); break;
    case COMMAND_MOT: command_model(); break;
    case COMMAND_CO: command_coefficients(); break;
    case COMMAND_GOAL: command_goal(); break;
    case COMMAND_SEG: command_segment(); break;
    case COMMAND_RUN: command_run(); break;
    default: reply_error(ERR_PARSE); break;
  }
  return false;
}

// ---- Real-time bytes ------------------------------------------------------------------------

static void send_status() {
  host_frame_begin();
  host_frame_word_P(kind_word(KIND_S));
  host_frame_word_P(relay_state_name());
  bool tracking = relay_state() == STATE_TRACK;   // then the buffer is the segments'
  host_frame_number(tracking ? tracker_segments() : setpoint_buffer_count());
  host_frame_number(tracking ? tracker_segments_free() : setpoint_buffer_free());
  host_frame_number((int32_t)relay_clock_ms());
  Code fault = safety_fault_code();
  if (fault == CODE_NONE) {
    host_frame_word_P(PSTR("-"));
  } else {
    host_frame_word_P(code_word(fault));
  }
  host_frame_send();
}

// ---- Public ---------------------------------------------------------------------------------

void protocol_begin() {
  expected_seq = 0;
  read_waiting = false;
  stopped_pending = false;
  status_pending = false;
}

void protocol_realtime() {
  if (host_take_stop()) {
    servo_bus_stop_all();
    player_abort();
    move_abort();
    tracker_abort();
    relay_set_state(STATE_IDLE);
    safety_clear_on_stop();   // (a JUMP stays latched until HELLO)
    servo_bus_release();      // a stop acted on inside a computation has now ended every move
    servo_bus_rearm();
    expected_seq = 0;
    expected_seg = 0;
    stopped_pending = true;
  }
  if (host_take_status()) status_pending = true;
}

void protocol_poll() {
  if (stopped_pending && host_tx_room() >= kHostFrameMax) {
    host_send_kind(KIND_STOPPED);
    stopped_pending = false;
  }
  if (status_pending && host_tx_room() >= kHostFrameMax) {
    send_status();
    status_pending = false;
  }
  // One command per pass, and only when its longest reply fits the transmit ring.
  if (!read_waiting && host_tx_room() >= kHostFrameMax && host_serial_poll()) {
    if (!handle_line()) host_line_release();
  }
  // READ's answer follows the WARN SERVO of a servo that did not answer it.
  if (read_waiting && (int8_t)(servo_bus_cycles_done() - read_cycle) >= 0 &&
      !safety_reports_pending() && host_tx_room() >= kHostFrameMax) {
    finish_read();
    host_line_release();
  }
}
