// relay_state.cpp: see relay_state.h.

#include "relay_state.h"

static RelayState state = STATE_IDLE;
static uint32_t started;

RelayState relay_state() { return state; }
void relay_set_state(RelayState s) { state = s; }
bool relay_moving() { return state != STATE_IDLE && state != STATE_FAULT; }
bool relay_driving() { return state == STATE_PLAY || state == STATE_DRIVE || state == STATE_TRACK; }

PGM_P relay_state_name() {
  switch (state) {
    case STATE_PLAY: return PSTR("PLAY");
    case STATE_MOVE: return PSTR("MOVE");
    case STATE_DRIVE: return PSTR("DRIVE");
    case STATE_TRACK: return PSTR("TRACK");
    case STATE_FAULT: return PSTR("FAULT");
    default: return PSTR("IDLE");
  }
}

void relay_start_clock(uint32_t now) { started = now; }
uint32_t relay_clock_started() { return started; }
uint32_t relay_clock_ms() { return relay_moving() ? millis() - started : 0; }
