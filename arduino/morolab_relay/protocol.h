// protocol.h: the host protocol (arduino/PROTOCOL.md): real-time bytes, command frames and
// their replies.
//
// Every line is checked in this order, and the first failure is the reply; nothing changes:
//   ERR LONG (body over 48 bytes), ERR CRC (no "*xx" ending with lowercase hex, or a wrong
//   CRC), ERR PARSE (a byte outside printable ASCII, spacing, unknown command, word count, a
//   word that is not an integer), ERR RANGE, ERR CONFIG (no joint limits since HELLO),
//   ERR LIMIT <j> (MOVE targets), ERR BUSY <state> (not allowed in this state),
//   ERR SEQ <expected>, ERR FULL.
// Only then does the command act, and it gets exactly one reply. Empty lines are ignored.

#ifndef PROTOCOL_H
#define PROTOCOL_H

void protocol_begin();
// '!' and '?', taken by the receive interrupt: the stop acts here, first thing in every pass.
void protocol_realtime();
void protocol_poll();

#endif  // PROTOCOL_H
