// protocol.cpp: parse, validate everything, then act (see protocol.h and PROTOCOL.md).

#include "protocol.h"

#include <Arduino.h>

#include "host_serial.h"
#include "player.h"
#include "relay_config.h"
#include "servo_bus.h"
#include "setpoint_buffer.h"

static uint16_t expected_seq;   // next SP sequence number, from the last HELLO or '!'
static bool read_waiting;       // a READ waits for its read cycle: its reply is deferred
static uint8_t read_cycle;      // the servo_bus_cycles_done() count that answers it

// Parsed command words (pointers into the held line).
static char *words[RELAY_WORDS_MAX];
static uint8_t word_count;

// ---- Replies ----------------------------------------------------------------------------------

static void reply_error(PGM_P what) { host_send_P(PSTR("ERR"), what); }

static void reply_error_number(PGM_P what, int32_t number) {
  host_frame_begin();
  host_frame_word_P(PSTR("ERR"));
  host_frame_word_P(what);
  host_frame_number(number);
  host_frame_send();
}

static void reply_ok(PGM_P what) { host_send_P(PSTR("OK"), what); }

// ---- Parsing --------------------------------------------------------------------------------

static int8_t hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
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

static bool is_command(PGM_P name) { return strcmp_P(words[0], name) == 0; }

// ---- Commands -------------------------------------------------------------------------------
// Each returns after sending its one reply (READ: after arranging for it).

static void command_hello() {
  if (word_count != 1) return reply_error(PSTR("PARSE"));
  if (!player_may_reset()) return reply_error(PSTR("BUSY"));
  player_reset();
  expected_seq = 0;
  host_frame_begin();
  host_frame_word_P(PSTR("OK"));
  host_frame_word_P(PSTR("HELLO"));
  host_frame_word_P(PSTR(RELAY_FIRMWARE_NAME));
  host_frame_number(RELAY_PROTOCOL_VERSION);
  host_frame_number(RELAY_SERVO_COUNT);
  host_frame_send();
}

static void command_setpoint() {
  int32_t v[2 + RELAY_SERVO_COUNT];   // seq, ms, pwm...
  if (word_count != 3 + RELAY_SERVO_COUNT || !parse_words(1, 2 + RELAY_SERVO_COUNT, v)) {
    return reply_error(PSTR("PARSE"));
  }
  if (!in_range(v[0], 0, 65535) || !in_range(v[1], RELAY_SETPOINT_MS_MIN, RELAY_SETPOINT_MS_MAX)) {
    return reply_error(PSTR("RANGE"));
  }
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    if (!in_range(v[2 + j], -RELAY_PWM_MAX, RELAY_PWM_MAX)) return reply_error(PSTR("RANGE"));
  }
  if (!player_accepts_setpoints()) return reply_error(PSTR("BUSY"));
  if ((uint16_t)v[0] != expected_seq) return reply_error_number(PSTR("SEQ"), expected_seq);
  if (setpoint_buffer_free() == 0) return reply_error(PSTR("FULL"));

  Setpoint sp;
  sp.ms = (uint16_t)v[1];
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) sp.pwm[j] = (int16_t)v[2 + j];
  setpoint_buffer_push(sp);
  expected_seq++;
  host_frame_begin();
  host_frame_word_P(PSTR("OK"));
  host_frame_word_P(PSTR("SP"));
  host_frame_number(v[0]);
  host_frame_number(setpoint_buffer_free());
  host_frame_send();
}

static void command_go() {
  if (word_count != 1) return reply_error(PSTR("PARSE"));
  if (!player_may_start()) return reply_error(PSTR("BUSY"));
  reply_ok(PSTR("GO"));   // first, so that DONE or ERR UNDERRUN of an empty stream follow it
  player_go();
}

static void command_end() {
  if (word_count != 1) return reply_error(PSTR("PARSE"));
  if (!player_may_end()) return reply_error(PSTR("BUSY"));
  player_end();
  reply_ok(PSTR("END"));
}

static void command_move() {
  int32_t v[RELAY_SERVO_COUNT + 1];   // angles..., rpm
  if (word_count != 2 + RELAY_SERVO_COUNT || !parse_words(1, RELAY_SERVO_COUNT + 1, v)) {
    return reply_error(PSTR("PARSE"));
  }
  if (!in_range(v[RELAY_SERVO_COUNT], RELAY_RPM_MIN, RELAY_RPM_MAX)) {
    return reply_error(PSTR("RANGE"));
  }
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    if (!player_target_allowed(j, v[j])) return reply_error_number(PSTR("LIMIT"), j + 1);
  }
  if (!player_may_start()) return reply_error(PSTR("BUSY"));
  int16_t angles[RELAY_SERVO_COUNT];
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) angles[j] = (int16_t)v[j];
  player_move(angles, (uint16_t)v[RELAY_SERVO_COUNT]);
  reply_ok(PSTR("MOVE"));
}

// READ's reply waits for a read cycle; a cycle already running serves it.
static bool command_read() {
  if (word_count != 1) {
    reply_error(PSTR("PARSE"));
    return false;
  }
  read_cycle = servo_bus_cycles_done() + 1;
  servo_bus_rearm();   // a servo that does not answer this READ is reported again
  servo_bus_read_all();
  read_waiting = true;
  return true;
}

static void finish_read() {
  // Servos that did not answer were just reported with ERR SERVO <j> (player_poll runs
  // first); their angle here is the last one read.
  host_frame_begin();
  host_frame_word_P(PSTR("OK"));
  host_frame_word_P(PSTR("READ"));
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) host_frame_number(servo_bus_angle(j));
  host_frame_send();
  read_waiting = false;
}

static void command_telemetry() {
  int32_t ms;
  if (word_count != 2 || !parse_integer(words[1], &ms)) return reply_error(PSTR("PARSE"));
  if (ms != 0 && !in_range(ms, RELAY_TELEMETRY_MIN_MS, RELAY_TELEMETRY_MAX_MS)) {
    return reply_error(PSTR("RANGE"));
  }
  player_set_telemetry((uint16_t)ms);
  host_frame_begin();
  host_frame_word_P(PSTR("OK"));
  host_frame_word_P(PSTR("TEL"));
  host_frame_number(ms);
  host_frame_send();
}

// Checks the frame around the body, then dispatches. Returns true when the reply is deferred
// (the line stays held until then).
static bool handle_line() {
  char *line = host_line();
  uint8_t length = host_line_length();
  if (host_line_too_long()) {
    reply_error(PSTR("LONG"));
    return false;
  }
  if (length == 0) return false;   // an empty line is not a frame
  int8_t high = length >= 3 ? hex_value(line[length - 2]) : -1;
  int8_t low = length >= 3 ? hex_value(line[length - 1]) : -1;
  if (length < 3 || line[length - 3] != '*' || high < 0 || low < 0) {
    reply_error(PSTR("CRC"));
    return false;
  }
  uint8_t body_length = length - 3;
  if (body_length > RELAY_BODY_MAX) {
    reply_error(PSTR("LONG"));
    return false;
  }
  if (host_crc8(line, body_length) != (uint8_t)((high << 4) | low)) {
    reply_error(PSTR("CRC"));
    return false;
  }
  line[body_length] = '\0';
  if (!split_words(line)) {
    reply_error(PSTR("PARSE"));
    return false;
  }
  if (is_command(PSTR("SP"))) {
    command_setpoint();
  } else if (is_command(PSTR("HELLO"))) {
    command_hello();
  } else if (is_command(PSTR("GO"))) {
    command_go();
  } else if (is_command(PSTR("END"))) {
    command_end();
  } else if (is_command(PSTR("MOVE"))) {
    command_move();
  } else if (is_command(PSTR("READ"))) {
    return command_read();
  } else if (is_command(PSTR("TEL"))) {
    command_telemetry();
  } else {
    reply_error(PSTR("PARSE"));
  }
  return false;
}

// ---- Real-time bytes ------------------------------------------------------------------------

static void realtime_stop() {
  player_stop();
  expected_seq = 0;
  host_send_P(PSTR("STOPPED"));
}

static void realtime_status() {
  host_frame_begin();
  host_frame_word_P(PSTR("S"));
  host_frame_word_P(player_state_name());
  host_frame_number(setpoint_buffer_count());
  host_frame_number(setpoint_buffer_free());
  host_frame_number((int32_t)player_clock_ms());
  host_frame_send();
}

// ---- Public ---------------------------------------------------------------------------------

void protocol_begin() {
  expected_seq = 0;
  read_waiting = false;
}

void protocol_poll() {
  // A few events per pass, so that the player's clock is never starved by a busy host.
  for (uint8_t events = 0; events < 4; events++) {
    HostEvent event = host_serial_poll();
    if (event == HOST_NOTHING) break;
    if (event == HOST_STOP) {
      realtime_stop();
    } else if (event == HOST_STATUS) {
      realtime_status();
    } else if (!handle_line()) {
      host_line_release();
    }
  }
  if (read_waiting && (int8_t)(servo_bus_cycles_done() - read_cycle) >= 0) {
    finish_read();
    host_line_release();
  }
}
