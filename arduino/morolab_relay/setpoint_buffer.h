// setpoint_buffer.h: the ring buffer of timed PWM setpoints between the host and the player.
//
// The oldest entry is the one playing; it keeps its slot until its time is up, so that
// count + free == RELAY_SETPOINT_CAPACITY always holds (PROTOCOL.md's "free").

#ifndef SETPOINT_BUFFER_H
#define SETPOINT_BUFFER_H

#include <Arduino.h>

#include "relay_config.h"

struct Setpoint {
  uint16_t ms;                      // hold time, RELAY_SETPOINT_MS_MIN..RELAY_SETPOINT_MS_MAX
  int16_t pwm[RELAY_SERVO_COUNT];   // one PWM per servo, -RELAY_PWM_MAX..RELAY_PWM_MAX
};

void setpoint_buffer_clear();
uint8_t setpoint_buffer_count();
uint8_t setpoint_buffer_free();

// Appends a copy; false (and nothing changes) when the buffer is full.
bool setpoint_buffer_push(const Setpoint &setpoint);

// The oldest setpoint (the one playing), or nullptr when empty.
const Setpoint *setpoint_buffer_head();
void setpoint_buffer_pop();

// Sum of the hold times of every buffered setpoint, the playing one included, in ms.
uint32_t setpoint_buffer_total_ms();

#endif  // SETPOINT_BUFFER_H
