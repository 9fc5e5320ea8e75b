// host_serial.cpp: framing of the host link (see host_serial.h and PROTOCOL.md).

#include "host_serial.h"

#include "relay_config.h"

#if RELAY_BODY_MAX + 4 > SERIAL_RX_BUFFER_SIZE
#error "a whole frame (body, '*', two hex digits, newline) must fit the serial receive buffer"
#endif

// A line holds a body, '*' and two hex digits. Longer lines are cut and flagged.
static const uint8_t kLineMax = RELAY_BODY_MAX + 3;
// Outgoing bodies: replies with 7 servos and multi-turn angles may pass 48 bytes; never cut a
// frame in the middle of a number.
static const uint8_t kOutMax = 72;

static char line[kLineMax + 1];
static uint8_t line_length;
static bool line_overflow;
static bool line_held;
static uint32_t last_heard;

static char out[kOutMax + 4];
static uint8_t out_length;

void host_serial_begin() {
  RELAY_HOST_SERIAL.begin(RELAY_HOST_BAUD);
  line_length = 0;
  line_overflow = false;
  line_held = false;
  last_heard = millis();
}

HostEvent host_serial_poll() {
  while (RELAY_HOST_SERIAL.available() > 0) {
    int c = RELAY_HOST_SERIAL.peek();
    if (c == '!' || c == '?') {
      RELAY_HOST_SERIAL.read();
      last_heard = millis();
      return c == '!' ? HOST_STOP : HOST_STATUS;
    }
    if (line_held) return HOST_NOTHING;
    RELAY_HOST_SERIAL.read();
    last_heard = millis();
    if (c == '\r') continue;
    if (c == '\n') {
      line[line_length] = '\0';
      line_held = true;
      return HOST_LINE;
    }
    if (line_length < kLineMax) {
      line[line_length++] = (char)c;
    } else {
      line_overflow = true;
    }
  }
  return HOST_NOTHING;
}

char *host_line() { return line; }
uint8_t host_line_length() { return line_length; }
bool host_line_too_long() { return line_overflow; }

void host_line_release() {
  line_length = 0;
  line_overflow = false;
  line_held = false;
}

uint32_t host_last_heard_ms() { return last_heard; }

uint8_t host_crc8(const char *data, uint8_t length) {
  uint8_t crc = 0;
  for (uint8_t i = 0; i < length; i++) {
    crc ^= (uint8_t)data[i];
    for (uint8_t bit = 0; bit < 8; bit++) {
      crc = (crc & 0x80) ? (uint8_t)((crc << 1) ^ 0x07) : (uint8_t)(crc << 1);
    }
  }
  return crc;
}

void host_frame_begin() { out_length = 0; }

static void frame_separator() {
  if (out_length > 0 && out_length < kOutMax) out[out_length++] = ' ';
}

void host_frame_word(const char *text) {
  frame_separator();
  while (*text && out_length < kOutMax) out[out_length++] = *text++;
}

void host_frame_word_P(PGM_P text) {
  frame_separator();
  char c;
  while ((c = (char)pgm_read_byte(text++)) != '\0' && out_length < kOutMax) out[out_length++] = c;
}

void host_frame_number(int32_t value) {
  char digits[12];
  ltoa(value, digits, 10);
  host_frame_word(digits);
}

void host_frame_send() {
  static const char kHex[] PROGMEM = "0123456789abcdef";
  uint8_t crc = host_crc8(out, out_length);
  out[out_length++] = '*';
  out[out_length++] = (char)pgm_read_byte(&kHex[crc >> 4]);
  out[out_length++] = (char)pgm_read_byte(&kHex[crc & 0x0F]);
  out[out_length++] = '\n';
  RELAY_HOST_SERIAL.write((const uint8_t *)out, out_length);
  out_length = 0;
}

void host_send_P(PGM_P first, PGM_P second) {
  host_frame_begin();
  host_frame_word_P(first);
  if (second) host_frame_word_P(second);
  host_frame_send();
}
