// follow.h: every servo's readout checked for sense (PROTOCOL.md "Safety on board"; the thresholds
// and why each value in relay_config.h, "The readout checked for sense").
//
//   The plausibility gate, on every reading in every state: a reading further from the last one
//   than any servo can turn in the time between them (plus two readings' honest noise) is not
//   taken, and latches FAULT JUMP <j>; only HELLO clears it.
//   The dead reckoning, while the relay sets the PWMs (PLAY, DRIVE, TRACK): each joint's angle
//   carried on every millisecond by its motor model's speed from an anchor, never pulled back by
//   a reading (TRACK: the tracker's model of the host's MOT, from RUN; PLAY and DRIVE: the slowest
//   motor the relay allows, from where its sure motion began, moved on by a reading ahead of it).
//   The following error: a reading that disagrees with the dead reckoning by more than the band,
//   the speed times the age allowance and (TRACK) the doubt gathered since RUN, for RELAY_FOLLOW_MS
//   or longer, latches FAULT FOLLOW <j>; so at once does a readout going against the model or the
//   drive (TRACK: over windows of readings; PLAY and DRIVE: back past where the drive turned it).
// The limit checks (limits.h) use the worst of the readout, the dead reckoning (TRACK: 3 deg toward
// the readout) and the fast reckoning (PLAY and DRIVE: leading the readout by at most 60 ms of its
// speed).

#ifndef FOLLOW_H
#define FOLLOW_H

#include <Arduino.h>

#include "relay_config.h"

void follow_begin();   // boot: the gate and the PWM listener on the bus
void follow_clear();   // HELLO: nothing to report, no dead reckoning until the relay drives again
void follow_poll(uint32_t now);

// TRACK: the tracker's model speeds (0.001 deg/s) for millisecond `ms` (millis()); carried into
// the dead reckoning from the millisecond TRACK began.
void follow_carry(uint32_t ms, const int32_t *speeds);

// Where the reckonings of joint j put it: the lowest and highest angle (whole degrees; in TRACK the
// model since RUN, RELAY_FOLLOW_LIMIT_SLACK_DEG toward the readout: low above high then) and the
// slowest and fastest speed (deg/s, signed) of the dead reckoning and the fast reckoning (in PLAY
// and DRIVE the fastest motor the limit checks allow; in TRACK the dead reckoning itself), for the
// limit checks; false while the relay does not set the PWMs (no dead reckoning then).
bool follow_estimate(uint8_t j, int32_t *low, int32_t *high, int32_t *v_down, int32_t *v_up);
// The angles alone (cheaper: no speeds).
bool follow_bounds(uint8_t j, int32_t *low, int32_t *high);

// Joint j's last reading disagrees with its dead reckoning (the following error is building up):
// a limit the reckonings alone see coming is then named a following error.
bool follow_disagrees(uint8_t j);

// Servos whose readings broke the gate (bit j), since the last call; and the same for the
// following error.
uint8_t follow_take_jumps();
uint8_t follow_take_follows();

#endif  // FOLLOW_H
