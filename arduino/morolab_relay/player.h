// player.h: the relay's clock and state: plays the setpoint buffer by millis(), runs MOVEs,
// sends telemetry, and keeps the robot safe (watchdog, underrun, joint limits).
//
// States (PROTOCOL.md "?"): IDLE, PLAY (after GO), MOVE (after MOVE, until DONE) and FAULT
// (after ERR UNDERRUN or ERR TIMEOUT: the stream was aborted; '!' or HELLO clears it).

#ifndef PLAYER_H
#define PLAYER_H

#include <Arduino.h>

#include "relay_config.h"

enum PlayerState : uint8_t { STATE_IDLE, STATE_PLAY, STATE_MOVE, STATE_FAULT };

// Boot: every servo gets PWM 0 (a reset mid-play must not leave motors running). Servos that
// do not answer this first stop are not reported unless the host has spoken meanwhile.
void player_begin();
void player_poll();

PlayerState player_state();
PGM_P player_state_name();           // "IDLE", "PLAY", "MOVE", "FAULT" in flash
uint32_t player_clock_ms();          // ms since GO or MOVE, 0 otherwise

// What the protocol may do now (it replies ERR BUSY otherwise).
bool player_accepts_setpoints();     // SP: IDLE or PLAY, and no END yet
bool player_may_start();             // GO, MOVE: IDLE
bool player_may_end();               // END: IDLE or PLAY
bool player_may_reset();             // HELLO: IDLE or FAULT

// true when angle is inside servo's joint limits (RELAY_LIMITS_MIN/MAX).
bool player_target_allowed(uint8_t servo, int32_t angle);

// Actions; the protocol calls them only after validating everything.
void player_go();
void player_end();
void player_move(const int16_t *angles, uint16_t rpm);
void player_stop();                  // '!': PWM 0 now, buffer cleared, IDLE
void player_reset();                 // HELLO: buffer cleared, FAULT cleared, telemetry default
void player_set_telemetry(uint16_t period_ms);

#endif  // PLAYER_H
