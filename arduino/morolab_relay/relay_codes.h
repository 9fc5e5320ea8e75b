// relay_codes.h: every word the relay understands or answers with, in one table each
// (PROTOCOL.md). The host mirrors these tables as enums in morolab/relay/protocol.py, and a test
// reads this file to prove the two agree: change them together.
//
// Each X() line is one entry; the last argument names the fields that follow the word.

#ifndef RELAY_CODES_H
#define RELAY_CODES_H

#include <Arduino.h>

// Commands (the first word of a host frame); "OK <command> ..." answers each.
#define RELAY_COMMANDS(X)                                  \
  X(HELLO, "-> name version servos rx_buffer")             \
  X(LIM, "joint low high")                                 \
  X(SUM, "joint_a joint_b low high")                       \
  X(WD, "ms")                                              \
  X(SP, "seq ms pwm... -> seq free")                       \
  X(GO, "")                                                \
  X(END, "")                                               \
  X(MOVE, "angle... rpm")                                  \
  X(READ, "-> angle...")                                   \
  X(TEL, "ms")                                             \
  X(PWM, "stops pwm...")                                   \
  X(MOT, "joint pwm_min v_min gain_fwd gain_rev tau_d tau_r tau_c decel error") \
  X(CO, "joint first coefficient...")                      \
  X(GOAL, "angle_mdeg...")                                 \
  X(SEG, "seq ms last -> seq free")                        \
  X(RUN, "mono_ms...")

// Frame kinds (the first word of a relay frame).
#define RELAY_KINDS(X)                                     \
  X(OK, "command fields...")                               \
  X(ERR, "code [field]: a command was refused")            \
  X(FAULT, "code [joint]: every servo got PWM 0, latched")  \
  X(WARN, "code joint: reported, nothing stopped")         \
  X(S, "state buffered free ms fault")                     \
  X(T, "ms angle...")                                      \
  X(E, "ms estimate... tick_us")                         \
  X(DONE, "")                                              \
  X(STOPPED, "")

// Codes after ERR, FAULT and WARN: X(kind, code, fields).
#define RELAY_CODES(X)          \
  X(ERR, LONG, "")              \
  X(ERR, CRC, "")               \
  X(ERR, PARSE, "")             \
  X(ERR, RANGE, "")             \
  X(ERR, CONFIG, "")            \
  X(ERR, LIMIT, "joint")        \
  X(ERR, BUSY, "state")         \
  X(ERR, SEQ, "expected")       \
  X(ERR, FULL, "")              \
  X(FAULT, UNDERRUN, "")        \
  X(FAULT, TIMEOUT, "")         \
  X(FAULT, LIMIT, "joint")      \
  X(FAULT, SERVO, "joint")      \
  X(FAULT, FOLLOW, "joint")     \
  X(FAULT, JUMP, "joint")       \
  X(FAULT, LATE, "joint error") \
  X(FAULT, SHORT, "joint error") \
  X(WARN, SERVO, "joint")

#define RELAY_X_ENUM(name, fields) KIND_##name,
enum Kind : uint8_t { RELAY_KINDS(RELAY_X_ENUM) KIND_COUNT };
#undef RELAY_X_ENUM

#define RELAY_X_ENUM(kind, name, fields) kind##_##name,
enum Code : uint8_t { RELAY_CODES(RELAY_X_ENUM) CODE_COUNT, CODE_NONE = 0xFF };
#undef RELAY_X_ENUM

#define RELAY_X_ENUM(name, fields) COMMAND_##name,
enum Command : uint8_t { RELAY_COMMANDS(RELAY_X_ENUM) COMMAND_COUNT, COMMAND_NONE = 0xFF };
#undef RELAY_X_ENUM

// The words in flash.
PGM_P kind_word(Kind kind);
PGM_P code_word(Code code);
Kind code_kind(Code code);
PGM_P command_word(Command command);
// The command named by text, or COMMAND_NONE.
Command command_from(const char *text);

#endif  // RELAY_CODES_H
