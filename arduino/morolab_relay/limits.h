// limits.h: the robot's joint limits, as the host sends them (LIM, SUM), and the checks that
// keep every joint inside them before it moves (PROTOCOL.md "Limits before motion").
//
// A MOVE target must lie inside the limits and the rules. While playing, each joint's
// predicted stopping point must too: from its last angle read, the time until the next read
// and a stop reach it, its speed (the larger of the measured one and the one its PWM gives, in
// the direction of each limit) and its braking distance v^2 / (2 RELAY_BRAKE_DPS2).

#ifndef LIMITS_H
#define LIMITS_H

#include <Arduino.h>

#include "relay_config.h"

static const uint8_t kNoJoint = 0xFF;

void limits_clear();                 // HELLO: no limits, so no motion, until the host sends them
bool limits_ready();                 // every joint has its limits
void limits_set(uint8_t joint, int16_t low, int16_t high);
void limits_set_sum(uint8_t a, uint8_t b, int16_t low, int16_t high);

// kNoJoint when every angle (and sum) is allowed, else the joint (0-based) that is not.
uint8_t limits_target_problem(const int32_t *angles);

// Follows the angle reads for the joints' measured speeds (call every pass).
void limits_track();
// While playing with these PWMs: kNoJoint, or the joint whose predicted stop passes a limit.
uint8_t limits_motion_problem(uint32_t now, const int16_t *pwm);

// The speed in °/s (signed, in angle terms) that a PWM drives a joint at, with headroom.
int16_t limits_pwm_speed(int16_t pwm);

#endif  // LIMITS_H
