// tracker.h: on-board tracking (PROTOCOL.md "On-board tracking"): the motor models (MOT), the
// plan's goal (GOAL) and segments (CO, SEG), and the move (RUN, until DONE) that track_core's
// controller plays from the relay's own servo-bus readings, every RELAY_TRACK_PERIOD_MS.
//
// While tracking, every millisecond steps the joints' models (with each PWM from the moment its
// frame went out on the bus); each period starts a read cycle, and when it completes the
// readouts cut the estimates and the controller decides the next PWMs and any timed write within
// the window (a cut, the end of a top-up pulse), one joint per pass of the main loop so that a
// stop is never held up behind three joints' searches. E frames report the estimates every other
// tick. A plan longer than the relay holds is refilled during TRACK: the segments the plan's
// clock has passed are freed for the host's next CO and SEG; segments that run out before the
// last is FAULT UNDERRUN. When every joint is done every servo gets PWM 0 and DONE follows; a move
// not done within RELAY_TRACK_TIMEOUT_FACTOR x the plan + RELAY_TRACK_TIMEOUT_MS is FAULT LATE; one
// whose joints came to rest with one further than RELAY_TRACK_ARRIVE_MDEG from its goal, FAULT SHORT.

#ifndef TRACKER_H
#define TRACKER_H

#include <Arduino.h>

#include "relay_config.h"
#include "track_core.h"

void tracker_begin();
void tracker_clear();       // HELLO: no models, no plan
void tracker_abort();       // '!' or a fault: the move ends, the plan is dropped (models kept)
void tracker_drop_plan();   // LIM, SUM: the goal and segments, checked against the old limits, go

// MOT: joint (0-based), pwm_min (PWM), v_min (0.01 deg/s), gains (1/1000), lags (0.1 ms),
// coasting deceleration (deg/s^2), the model's stated error (percent of its speed). Values already
// range-checked.
void tracker_set_model(uint8_t joint, const int32_t *values);
bool tracker_models_ready();
// A joint's model: its stated error (percent of its speed), and its rotor lag's gain per ms (1/2048).
uint8_t tracker_model_error(uint8_t joint);
int16_t tracker_model_rotor_gain(uint8_t joint);

// GOAL: each joint's angle at the plan's end, millidegrees (already checked against the limits).
void tracker_set_goal(const int32_t *mdeg);
bool tracker_goal_set();

// CO and SEG are taken in IDLE, and in TRACK until the plan's last segment is in.
bool tracker_accepts_segments();
// CO: coefficients first..first+count-1 of joint's next segment, in millidegrees.
void tracker_stage(uint8_t joint, uint8_t first, const int32_t *values, uint8_t count);
bool tracker_staged();   // every joint has coefficients for the next segment
const real (*tracker_staged_coefficients())[6];   // b[joint][power], degrees
// SEG: the staged coefficients become a segment of ms (the plan's last when last); false when the
// segments are full.
bool tracker_commit(uint16_t ms, bool last);
uint8_t tracker_segments();
uint8_t tracker_segments_free();

// RUN: track the plan from now; mono_ms per joint (from then on the plan only heads for its
// goal; kTrackIdle: the plan does not move the joint).
void tracker_run(uint32_t now, const uint32_t *mono_ms);
void tracker_poll(uint32_t now);

// The PWMs the tracker has set (for the limit checks).
const int16_t *tracker_pwm();

#endif  // TRACKER_H
