// telemetry.h: the read cycles while playing or moving, and the T frames they give.
//
// While PLAY or MOVE, the servos' angles are read at least every RELAY_POLL_MS (the limit and
// arrival checks need fresh angles) and reported every TEL ms. A T frame is sent only when the
// transmit ring has room for it beside the longest reply: telemetry never delays a reply.

#ifndef TELEMETRY_H
#define TELEMETRY_H

#include <Arduino.h>

void telemetry_start(uint32_t now);   // GO or MOVE: read at once
void telemetry_poll(uint32_t now);
void telemetry_set(uint16_t period_ms);
void telemetry_reset();               // HELLO: the default period
uint16_t telemetry_skipped();         // T frames left out for want of room (wraps)

#endif  // TELEMETRY_H
