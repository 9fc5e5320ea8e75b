// player.h: setpoint playback by the board's clock (GO, END, DONE, underrun).
//
// The setpoint at the head of the buffer plays for its ms; then the next one starts, each
// sent in full to every servo. After END and the last setpoint every servo gets PWM 0 and DONE
// follows once those frames are out. A buffer that runs dry without END is FAULT UNDERRUN.

#ifndef PLAYER_H
#define PLAYER_H

#include <Arduino.h>

void player_poll(uint32_t now);

bool player_accepts_setpoints();     // SP: IDLE or PLAY, and no END yet
void player_go(uint32_t now);
void player_end();
void player_abort();                 // buffer cleared, END forgotten (a stop or a fault)
bool player_ended();

// PWM: hold these PWMs from now on (DRIVE), until the next PWM, '!' or a fault; all 0 ends it.
void player_drive(uint32_t now, const int16_t *pwm);

// The PWMs of the setpoint playing, or held by PWM (all 0 when none plays).
const int16_t *player_pwm();

#endif  // PLAYER_H
