// relay_codes.cpp: the words of relay_codes.h's tables, in flash.

#include "relay_codes.h"

#define RELAY_X_TEXT(name, fields) static const char kKind_##name[] PROGMEM = #name;
RELAY_KINDS(RELAY_X_TEXT)
#undef RELAY_X_TEXT
#define RELAY_X_TEXT(name, fields) kKind_##name,
static PGM_P const kKinds[] PROGMEM = {RELAY_KINDS(RELAY_X_TEXT)};
#undef RELAY_X_TEXT

#define RELAY_X_TEXT(kind, name, fields) static const char kCode_##kind##_##name[] PROGMEM = #name;
RELAY_CODES(RELAY_X_TEXT)
#undef RELAY_X_TEXT
#define RELAY_X_TEXT(kind, name, fields) kCode_##kind##_##name,
static PGM_P const kCodes[] PROGMEM = {RELAY_CODES(RELAY_X_TEXT)};
#undef RELAY_X_TEXT
#define RELAY_X_TEXT(kind, name, fields) KIND_##kind,
static const uint8_t kCodeKinds[] PROGMEM = {RELAY_CODES(RELAY_X_TEXT)};
#undef RELAY_X_TEXT

#define RELAY_X_TEXT(name, fields) static const char kCommand_##name[] PROGMEM = #name;
RELAY_COMMANDS(RELAY_X_TEXT)
#undef RELAY_X_TEXT
#define RELAY_X_TEXT(name, fields) kCommand_##name,
static PGM_P const kCommands[] PROGMEM = {RELAY_COMMANDS(RELAY_X_TEXT)};
#undef RELAY_X_TEXT

PGM_P kind_word(Kind kind) { return (PGM_P)pgm_read_ptr(&kKinds[kind]); }
PGM_P code_word(Code code) { return (PGM_P)pgm_read_ptr(&kCodes[code]); }
Kind code_kind(Code code) { return (Kind)pgm_read_byte(&kCodeKinds[code]); }
PGM_P command_word(Command command) { return (PGM_P)pgm_read_ptr(&kCommands[command]); }

Command command_from(const char *text) {
  for (uint8_t c = 0; c < COMMAND_COUNT; c++) {
    if (strcmp_P(text, command_word((Command)c)) == 0) return (Command)c;
  }
  return COMMAND_NONE;
}
