// tracker.h: on-board tracking (PROTOCOL.md "On-board tracking"): the motor models (MOT), the
// segments (CO, SEG), and the move (RUN, until DONE) that track_core's controller plays from the
// relay's own servo-bus readings, every RELAY_TRACK_PERIOD_MS.
//
// While tracking, every millisecond steps the joints' models (with each PWM from the moment its
// frame went out on the bus); each period starts a read cycle, and when it completes the
// readouts cut the estimates and the controller decides the next PWMs and any timed write
// within the window (a cut, the end of a top-up pulse). E frames report the estimates at the
// telemetry period. When every joint is done (or after 3 x the plan + 4 s) every servo gets
// PWM 0 and DONE follows.

#ifndef TRACKER_H
#define TRACKER_H

#include <Arduino.h>

#include "relay_config.h"

void tracker_begin();
void tracker_clear();    // HELLO: no models, no segments
void tracker_abort();    // '!' or a fault: the move ends, the segments are dropped (models kept)

// MOT: joint (0-based), pwm_min (PWM), v_min (0.01 deg/s), gains (1/1000), lags (0.1 ms),
// coasting deceleration (deg/s^2). Values already range-checked.
void tracker_set_model(uint8_t joint, const int32_t *values);
bool tracker_models_ready();

// CO: coefficients first..first+count-1 of joint's next segment, in millidegrees.
void tracker_stage(uint8_t joint, uint8_t first, const int32_t *values, uint8_t count);
bool tracker_staged();   // every joint has coefficients for the next segment
// SEG: the staged coefficients become a segment of ms; false when the segments are full.
bool tracker_commit(uint16_t ms);
uint8_t tracker_segments();
uint8_t tracker_segments_free();
// The end of the last segment, whole degrees, for the limit check of RUN.
void tracker_goal(int32_t *angles);

// RUN: track the segments from now; mono_ms per joint (from then on the plan only heads for
// its goal).
void tracker_run(uint32_t now, const uint32_t *mono_ms);
void tracker_poll(uint32_t now);

// The PWMs the tracker has set (for the limit checks).
const int16_t *tracker_pwm();

#endif  // TRACKER_H
