// limits.h: the robot's joint limits, as the host sends them (LIM, SUM), and the checks that
// keep every joint inside them before it moves (PROTOCOL.md "Limits before motion").
//
// A MOVE target and a plan's goal must lie inside the limits and the rules, and so must a plan's
// segments everywhere (their peaks). While the relay sets the PWMs, each joint's predicted stopping
// point must too: from the worse of its last angle read and its dead reckoning (follow.h), the time
// until the next read and a stop reach it, its speed (the largest of the measured one, the one its
// PWM gives and the dead reckoning's, toward each limit) and its braking distance
// v^2 / (2 RELAY_BRAKE_DPS2).

#ifndef LIMITS_H
#define LIMITS_H

#include <Arduino.h>

#include "relay_config.h"
#include "track_core.h"

static const uint8_t kNoJoint = 0xFF;

void limits_clear();                 // HELLO: no limits, so no motion, until the host sends them
bool limits_ready();                 // every joint has its limits
void limits_set(uint8_t joint, int16_t low, int16_t high);
void limits_set_sum(uint8_t a, uint8_t b, int16_t low, int16_t high);

// kNoJoint when every angle (and sum) is allowed, else the joint (0-based) that is not; angles
// in 1/per_degree degree (1: whole degrees, 1000: millidegrees).
uint8_t limits_target_problem(const int32_t *angles, int32_t per_degree);

// Follows the angle reads for the joints' measured speeds (call every pass).
void limits_track();
// Joint j's speed as its readings measured it, less what their noise explains (deg/s, signed).
int16_t limits_measured_speed(uint8_t j);
// While playing with these PWMs: kNoJoint, or the joint whose predicted stop passes a limit.
uint8_t limits_motion_problem(uint32_t now, const int16_t *pwm);

// The speed in °/s (signed, in angle terms) that a PWM drives a joint at, with headroom.
int16_t limits_pwm_speed(int16_t pwm);

// A plan's segment (b[joint][power], degrees, powers of tau = t / T) whose polynomial leaves the
// limits or the rule anywhere on the segment (its peaks, not only its ends): the joint (0-based),
// or kNoJoint. The stop byte is acted on while it computes, and the per-millisecond checks run
// (follow_poll, safety_watch); the caller looks at host_stop_pending() and the state after it: a
// check cut short refuses the segment.
uint8_t limits_segment_problem(const real (*b)[6]);

#endif  // LIMITS_H
