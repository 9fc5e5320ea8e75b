// relay_state.h: the relay's one state (PROTOCOL.md "?") and its clock.
//
//   IDLE   nothing moves; configuration and setpoints are taken
//   PLAY   after GO: the setpoint buffer plays by the board's clock
//   MOVE   after MOVE, until DONE: the servos regulate to their targets
//   DRIVE  after PWM: these PWMs hold until the next PWM, '!' or a fault
//   TRACK  after RUN, until DONE: the on-board controller tracks the segments
//   FAULT  after a FAULT frame: every servo got PWM 0; only '!' or HELLO clear it

#ifndef RELAY_STATE_H
#define RELAY_STATE_H

#include <Arduino.h>

enum RelayState : uint8_t { STATE_IDLE, STATE_PLAY, STATE_MOVE, STATE_DRIVE, STATE_TRACK, STATE_FAULT };

RelayState relay_state();
void relay_set_state(RelayState state);
PGM_P relay_state_name();            // "IDLE", "PLAY", "MOVE", "DRIVE", "TRACK", "FAULT" in flash
bool relay_moving();                 // PLAY, MOVE, DRIVE or TRACK
bool relay_driving();                // PLAY, DRIVE or TRACK: the relay sets the PWMs (watchdog, limits)

// The clock of T frames and of "?": ms since GO, MOVE, PWM or RUN (0 when none runs).
void relay_start_clock(uint32_t now);
uint32_t relay_clock_started();
uint32_t relay_clock_ms();

#endif  // RELAY_STATE_H
