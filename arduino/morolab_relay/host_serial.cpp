// host_serial.cpp: the UART0 driver and the framing of the host link (see host_serial.h and
// PROTOCOL.md). The Arduino core's Serial is not used for the host port: its receive interrupt
// cannot pick off real-time bytes.

#include "host_serial.h"

#include <avr/interrupt.h>
#include <avr/io.h>

#include "relay_config.h"

static const uint8_t kRxMask = RELAY_RX_BUFFER - 1;
static const uint8_t kTxMask = RELAY_TX_BUFFER - 1;

// A line holds a body, '*' and two hex digits. Longer lines are cut and flagged.
static const uint8_t kLineMax = RELAY_BODY_MAX + 3;

static volatile uint8_t rx_ring[RELAY_RX_BUFFER];
static volatile uint8_t rx_head;   // written by the interrupt
static uint8_t rx_tail;
static volatile uint8_t stop_count;   // '!' bytes since HELLO (mod 256)
static volatile bool stop_flag;
// '!' also goes into the receive ring, as a mark where the line in progress ends: the part of a
// frame received before a stop is dropped, so that no frame is cut in two by a stop and its tail
// (which then fails its CRC) is all that is left of it. A full ring cannot take the mark: the
// flag drops the line in progress and what the ring holds.
static const uint8_t kStopMark = '!';
static volatile bool stop_unmarked;
static volatile bool status_flag;
static volatile uint32_t last_heard;

static volatile uint8_t tx_ring[RELAY_TX_BUFFER];
static uint8_t tx_head;
static volatile uint8_t tx_tail;   // written by the interrupt

static char line[kLineMax + 1];
static uint8_t line_length;
static bool line_overflow;
static bool line_cut;   // a stop dropped the line's first part: what is left is still one frame's reply
static bool line_held;

static char out[kHostFrameMax];
static uint8_t out_length;

ISR(USART0_RX_vect) {
  bool broken = UCSR0A & ((1 << FE0) | (1 << DOR0));
  uint8_t c = UDR0;
  last_heard = millis();
  if (broken) c = 0x7F;   // a byte that arrived damaged can only fail the frame it is in
  if (c == '!') {
    stop_flag = true;
    stop_count++;
    uint8_t next = (rx_head + 1) & kRxMask;
    if (next != rx_tail) {
      rx_ring[rx_head] = kStopMark;
      rx_head = next;
    } else {
      stop_unmarked = true;
    }
  } else if (c == '?') {
    status_flag = true;
  } else {
    uint8_t next = (rx_head + 1) & kRxMask;
    if (next != rx_tail) {   // a full ring drops the byte: the host broke the flow control
      rx_ring[rx_head] = c;
      rx_head = next;
    }
  }
}

ISR(USART0_UDRE_vect) {
  uint8_t tail = tx_tail;
  if (tail == tx_head) {
    UCSR0B &= ~(1 << UDRIE0);
    return;
  }
  UDR0 = tx_ring[tail];
  tx_tail = (tail + 1) & kTxMask;
}

void host_serial_begin() {
  // 115200 baud at 16 MHz: double speed, UBRR = 16, as the Arduino core sets it.
  uint16_t ubrr = (F_CPU / 4 / RELAY_HOST_BAUD - 1) / 2;
  UCSR0A = 1 << U2X0;
  UBRR0H = ubrr >> 8;
  UBRR0L = ubrr & 0xFF;
  UCSR0C = (1 << UCSZ01) | (1 << UCSZ00);   // 8N1
  UCSR0B = (1 << RXEN0) | (1 << TXEN0) | (1 << RXCIE0);
  rx_head = rx_tail = 0;
  tx_head = tx_tail = 0;
  stop_flag = status_flag = stop_unmarked = false;
  line_length = 0;
  line_overflow = false;
  line_held = false;
  last_heard = millis();
}

static bool take_flag(volatile bool *flag) {
  uint8_t sreg = SREG;
  cli();
  bool set = *flag;
  *flag = false;
  SREG = sreg;
  return set;
}

bool host_take_stop() { return take_flag(&stop_flag); }
bool host_stop_pending() { return stop_flag; }   // one byte: read atomically

uint8_t host_stop_count() { return stop_count; }   // one byte: read atomically
void host_reset_stop_count() { stop_count = 0; }
bool host_take_status() { return take_flag(&status_flag); }

static void drop_line() {
  line_length = 0;
  line_overflow = false;
  line_cut = false;
}

// A stop's mark: the part of the line before it goes; a line it cut stays one (refused) frame.
static void cut_line() {
  bool cut = line_length > 0 || line_overflow;
  drop_line();
  line_cut = cut;
}

bool host_serial_poll() {
  if (line_held) return true;
  if (take_flag(&stop_unmarked)) {   // the ring was full at a stop: nothing in it is kept
    rx_tail = rx_head;
    cut_line();
  }
  while (rx_tail != rx_head) {
    uint8_t c = rx_ring[rx_tail];
    rx_tail = (rx_tail + 1) & kRxMask;
    if (c == kStopMark) {
      if (line_length > 0 || line_overflow) cut_line();   // (between lines it cuts nothing)
      continue;
    }
    if (c == '\r') continue;
    if (c == '\n') {
      line[line_length] = '\0';
      line_held = true;
      return true;
    }
    if (line_length < kLineMax) {
      line[line_length++] = (char)c;
    } else {
      line_overflow = true;
    }
  }
  return false;
}

char *host_line() { return line; }
uint8_t host_line_length() { return line_length; }
bool host_line_too_long() { return line_overflow; }
bool host_line_cut() { return line_cut; }

void host_line_release() {
  drop_line();
  line_held = false;
}

uint32_t host_last_heard_ms() {
  uint8_t sreg = SREG;
  cli();
  uint32_t t = last_heard;
  SREG = sreg;
  return t;
}

uint8_t host_tx_room() {
  return (uint8_t)((tx_tail - tx_head - 1) & kTxMask);
}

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

// Room for the body: the frame's "*crc\n" takes 4 more bytes.
static const uint8_t kOutBodyMax = kHostFrameMax - 4;

void host_frame_begin() { out_length = 0; }

static void frame_separator() {
  if (out_length > 0 && out_length < kOutBodyMax) out[out_length++] = ' ';
}

void host_frame_word(const char *text) {
  frame_separator();
  while (*text && out_length < kOutBodyMax) out[out_length++] = *text++;
}

void host_frame_word_P(PGM_P text) {
  frame_separator();
  char c;
  while ((c = (char)pgm_read_byte(text++)) != '\0' && out_length < kOutBodyMax) out[out_length++] = c;
}

void host_frame_number(int32_t value) {
  char digits[12];
  ltoa(value, digits, 10);
  host_frame_word(digits);
}

bool host_frame_send() {
  static const char kHex[] PROGMEM = "0123456789abcdef";
  uint8_t crc = host_crc8(out, out_length);
  out[out_length++] = '*';
  out[out_length++] = (char)pgm_read_byte(&kHex[crc >> 4]);
  out[out_length++] = (char)pgm_read_byte(&kHex[crc & 0x0F]);
  out[out_length++] = '\n';
  uint8_t n = out_length;
  out_length = 0;
  if (host_tx_room() < n) return false;
  for (uint8_t i = 0; i < n; i++) {
    tx_ring[tx_head] = out[i];
    tx_head = (tx_head + 1) & kTxMask;
  }
  UCSR0B |= 1 << UDRIE0;   // the interrupt takes it from here
  return true;
}

static void code_begin(Code code) {
  host_frame_begin();
  host_frame_word_P(kind_word(code_kind(code)));
  host_frame_word_P(code_word(code));
}

bool host_send_code(Code code) {
  code_begin(code);
  return host_frame_send();
}

bool host_send_code_number(Code code, int32_t number) {
  code_begin(code);
  host_frame_number(number);
  return host_frame_send();
}

bool host_send_code_numbers(Code code, int32_t first, int32_t second) {
  code_begin(code);
  host_frame_number(first);
  host_frame_number(second);
  return host_frame_send();
}

bool host_send_code_word(Code code, PGM_P word) {
  code_begin(code);
  host_frame_word_P(word);
  return host_frame_send();
}

bool host_send_kind(Kind kind) {
  host_frame_begin();
  host_frame_word_P(kind_word(kind));
  return host_frame_send();
}
