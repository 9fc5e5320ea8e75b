// host_serial.h: the USB link to the host (UART0), driven by its own interrupts.
//
// Receiving: the receive interrupt takes every byte as it arrives. The real-time bytes '!' and
// '?' never enter the receive ring: '!' raises the stop flag and '?' the status flag (any
// number of '?' before the next report are one request), so neither can be lost or delayed
// behind frames; '!' also drops the part of a line received before it (its tail, alone, then
// fails its CRC: no frame cut by a stop is ever taken). Every other byte goes into a ring of RELAY_RX_BUFFER bytes; lines are gathered
// from it by host_serial_poll() until '\n' ('\r' is dropped). A finished line is held, and no
// further bytes are consumed, until the protocol releases it.
//
// Sending: frames are built word by word and queued in a ring of RELAY_TX_BUFFER bytes that the
// transmit interrupt drains; nothing ever waits for the UART. Callers check host_tx_room()
// first (host_frame_send() drops a frame that does not fit and returns false).

#ifndef HOST_SERIAL_H
#define HOST_SERIAL_H

#include <Arduino.h>

#include "relay_codes.h"

// The longest frame the relay sends, with "*crc\n": telemetry of 7 multi-turn angles.
static const uint8_t kHostFrameMax = 80;

void host_serial_begin();

// Takes the real-time flags (each true at most once per request).
bool host_take_stop();
// A '!' has arrived that host_take_stop() has not taken yet (the flag stays).
bool host_stop_pending();
// '!' bytes received since host_reset_stop_count() (HELLO), mod 256: a PWM frame carries the
// count it expects, so a PWM sent before a stop and taken after it is refused.
uint8_t host_stop_count();
void host_reset_stop_count();
bool host_take_status();

// Gathers received bytes into the line; true when a line is ready (and held).
bool host_serial_poll();

// The held line (without '\r' and '\n', NUL-terminated, but it may hold NUL bytes itself), its
// length, and whether it was longer than a frame can be (its excess was dropped).
char *host_line();
uint8_t host_line_length();
bool host_line_too_long();
bool host_line_cut();   // a stop dropped the line's first part (the rest, even none, is refused)
void host_line_release();

// millis() when the last byte of any kind came from the host.
uint32_t host_last_heard_ms();

// Bytes free in the transmit ring.
uint8_t host_tx_room();

// CRC-8/SMBUS: polynomial 0x07, initial value 0, no reflection, no final XOR.
uint8_t host_crc8(const char *data, uint8_t length);

// Frame writer: words are separated by single spaces; host_frame_send() appends "*crc\n".
void host_frame_begin();
void host_frame_word(const char *text);    // a word in RAM
void host_frame_word_P(PGM_P text);        // a word in flash (PSTR)
void host_frame_number(int32_t value);
bool host_frame_send();

// "<kind> <code>" and "<kind> <code> <number>" frames (ERR, FAULT, WARN).
bool host_send_code(Code code);
bool host_send_code_number(Code code, int32_t number);
bool host_send_code_numbers(Code code, int32_t first, int32_t second);
bool host_send_code_word(Code code, PGM_P word);
// A frame of one kind word alone (DONE, STOPPED).
bool host_send_kind(Kind kind);

#endif  // HOST_SERIAL_H
