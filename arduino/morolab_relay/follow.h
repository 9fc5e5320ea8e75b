// follow.h: every servo's readout checked for sense (PROTOCOL.md "Safety on board"; the thresholds
// and why each value in relay_config.h, "The readout checked for sense").
//
//   The plausibility gate, on every reading in every state: a reading further from the last one
//   than any servo can turn in the time between them (plus two readings' honest noise) is not
//   taken, and latches FAULT JUMP <j>; only HELLO clears it.
//   The dead reckoning, while the relay sets the PWMs (PLAY, DRIVE, TRACK): each joint's angle
//   carried on every millisecond by its motor model's speed from an anchor, never moved by a
//   reading (TRACK: the tracker's model of the host's MOT, from RUN; PLAY and DRIVE: the slowest
//   motor the relay allows, from where its sure motion began, moved on by a reading ahead of it).
//   In TRACK two bands about it say where the joint may be: each widened every millisecond by how
//   far the model may be off (the following band by what any honest model may be, the limit band by
//   the model's own stated error, MOT) and narrowed by every reading that falls in it.
//   The following error: a reading that disagrees with the dead reckoning (TRACK: that falls outside
//   the following band; PLAY and DRIVE: behind the slowest motor) for RELAY_FOLLOW_MS or longer
//   latches FAULT FOLLOW <j>; so at once does a readout going against the model or the drive
//   (TRACK: over windows of readings; PLAY and DRIVE: back past the furthest reading since no joint
//   could still turn the other way).
// The limit checks (limits.h) use the worst of the readout and, in TRACK, the limit band (where the
// model, within its stated error, and the readings that agreed with it put the joint at least), in
// PLAY and DRIVE the dead reckoning and the fast reckoning (the fastest motor, pulled back toward the
// readout only by readings that bring news of the joint).

#ifndef FOLLOW_H
#define FOLLOW_H

#include <Arduino.h>

#include "relay_config.h"

void follow_begin();   // boot: the gate and the PWM listener on the bus
void follow_clear();   // HELLO: nothing to report, no dead reckoning until the relay drives again
void follow_poll(uint32_t now);

// TRACK: the tracker's model speeds and the steady speeds of the PWMs in force (0.001 deg/s) for
// millisecond `ms` (millis()); carried into the dead reckoning from the millisecond TRACK began.
void follow_carry(uint32_t ms, const int32_t *speeds, const int32_t *steady);

// Where the reckonings of joint j put it, for the limit checks: the lowest and highest angle
// (millidegrees) and the slowest and fastest speed (deg/s, signed) it may reach within `reaction_ms`
// ms with the PWMs in force. In PLAY and DRIVE the dead reckoning and the fast reckoning (the fastest
// motor the limit checks allow); in TRACK the limit band, whose edges are where the joint at least is
// either way (low above high then: `high` is the least it is at, for the upper limit) and the model's
// speed within its stated error. False while the relay does not set the PWMs (no dead reckoning).
bool follow_estimate(uint8_t j, uint32_t reaction_ms, int32_t *low, int32_t *high, int32_t *v_down, int32_t *v_up);
// The angles alone, whole degrees and each rounded outward (cheaper: no speeds).
bool follow_bounds(uint8_t j, int32_t *low, int32_t *high);
// TRACK: how many ms the dead reckoning is behind `now` (a tick's decisions hold it back), else 0.
uint32_t follow_behind(uint32_t now);
// TRACK: the fastest joint j may turn either way by its model (its speed or the PWM's steady speed,
// the larger, within its stated error; deg/s); -1 otherwise.
int32_t follow_fastest(uint8_t j);

// Joint j's last reading disagrees with its dead reckoning (the following error is building up):
// a limit the reckonings alone see coming is then named a following error.
bool follow_disagrees(uint8_t j);

// Servos whose readings broke the gate (bit j), since the last call; and the same for the
// following error.
uint8_t follow_take_jumps();
uint8_t follow_take_follows();

#endif  // FOLLOW_H
