// safety.h: the faults that stop the robot, latched until '!' or HELLO (PROTOCOL.md "Safety").
//
//   FAULT TIMEOUT     the host sent nothing (not even '?') for the watchdog period while playing
//   FAULT UNDERRUN    the buffer ran dry while playing without END
//   FAULT LIMIT <j>   a setpoint would carry joint j past a limit (limits.h)
//   FAULT SERVO <j>   servo j stopped answering while playing or moving
// A fault sends PWM 0 to every servo at once, clears the buffer and enters FAULT. A servo lost
// while nothing moves is WARN SERVO <j>. Reports wait for room in the transmit ring, never lost.

#ifndef SAFETY_H
#define SAFETY_H

#include <Arduino.h>

#include "relay_codes.h"

static const uint8_t kNoServo = 0xFF;

void safety_begin();
void safety_poll(uint32_t now);

void safety_fault(Code code, uint8_t servo);   // servo 0-based, or kNoServo
Code safety_fault_code();                      // CODE_NONE when no fault is latched
bool safety_reports_pending();                 // a FAULT or WARN not sent yet
void safety_clear();                           // '!' or HELLO

void safety_set_watchdog(uint16_t ms);
void safety_reset_watchdog();                  // back to RELAY_WATCHDOG_DEFAULT_MS

#endif  // SAFETY_H
