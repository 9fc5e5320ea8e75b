// host_serial.h: the USB link to the host, in frames.
//
// Reading: bytes are taken from the serial receive buffer one at a time. The real-time bytes '!'
// and '?' are picked off at once, wherever they occur; everything else is gathered into a line
// until '\n' ('\r' is dropped). A finished line is held, and no further bytes but real-time ones
// are consumed, until the protocol releases it, so a command whose reply is deferred (READ)
// never has its successor read over it.
//
// Writing: a frame is built word by word, then sent with its CRC-8/SMBUS and newline.

#ifndef HOST_SERIAL_H
#define HOST_SERIAL_H

#include <Arduino.h>

enum HostEvent : uint8_t {
  HOST_NOTHING,  // no complete event in the receive buffer
  HOST_STOP,     // the real-time byte '!'
  HOST_STATUS,   // the real-time byte '?'
  HOST_LINE,     // a line is ready: host_line(), then host_line_release()
};

void host_serial_begin();

// Consumes received bytes up to the next event and returns it.
HostEvent host_serial_poll();

// The held line (NUL-terminated, without '\r' and '\n'), its length, and whether it was longer
// than a frame can be (its excess was dropped). The protocol may modify the text in place.
char *host_line();
uint8_t host_line_length();
bool host_line_too_long();
void host_line_release();

// millis() when the last byte of any kind came from the host.
uint32_t host_last_heard_ms();

// CRC-8/SMBUS: polynomial 0x07, initial value 0, no reflection, no final XOR.
uint8_t host_crc8(const char *data, uint8_t length);

// Frame writer: words are separated by single spaces; host_frame_send() appends "*crc\n".
void host_frame_begin();
void host_frame_word(const char *text);    // a word in RAM
void host_frame_word_P(PGM_P text);        // a word in flash (PSTR)
void host_frame_number(int32_t value);
void host_frame_send();

// A one-word or two-word frame in one call, e.g. host_send_P(PSTR("ERR"), PSTR("CRC")).
void host_send_P(PGM_P first, PGM_P second = nullptr);

#endif  // HOST_SERIAL_H
