// move.h: MOVE, the servos' own position control (group A), until every servo has arrived.
//
// A servo has arrived when its angle is within RELAY_MOVE_TOLERANCE_DEG of its target, or when
// its angle has not changed for RELAY_MOVE_SETTLE_MS (it stopped short, e.g. blocked). DONE
// follows when every servo has arrived.

#ifndef MOVE_H
#define MOVE_H

#include <Arduino.h>

void move_start(uint32_t now, const int16_t *angles, uint16_t rpm);
void move_poll(uint32_t now);
void move_abort();

#endif  // MOVE_H
