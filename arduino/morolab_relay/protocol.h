// protocol.h: the host protocol (arduino/PROTOCOL.md): real-time bytes, command frames and
// their replies.
//
// Every line is checked in this order, and the first failure is the reply; nothing changes:
//   ERR LONG (body over 48 bytes), ERR CRC (no "*xx" ending, or a wrong CRC), ERR PARSE
//   (characters, spacing, unknown command, word count, a word that is not an integer),
//   ERR RANGE, ERR LIMIT <j> (MOVE targets), ERR BUSY (not allowed in this state),
//   ERR SEQ <expected>, ERR FULL.
// Only then does the command act, and it gets exactly one reply. Empty lines are ignored.

#ifndef PROTOCOL_H
#define PROTOCOL_H

void protocol_begin();
void protocol_poll();

#endif  // PROTOCOL_H
