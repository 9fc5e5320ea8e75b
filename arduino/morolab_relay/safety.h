// safety.h: the faults that stop the robot, latched until '!' or HELLO (PROTOCOL.md "Safety").
//
//   FAULT TIMEOUT     the host sent nothing (not even '?') for the watchdog period while playing,
//                     driving or tracking
//   FAULT UNDERRUN    the buffer ran dry while playing without END, or a tracked plan's segments
//                     ran out before its last (tracker.h)
//   FAULT LIMIT <j>   joint j would stop past a limit (limits.h)
//   FAULT SERVO <j>   servo j stopped answering while playing or moving
//   FAULT FOLLOW <j>  joint j's readings and its dead reckoning disagree, and went on disagreeing
//                     (follow.h)
//   FAULT JUMP <j>    servo j's reading jumped further than a servo turns (follow.h); only HELLO
//                     clears it
//   FAULT LATE <j> <e>  a tracked move timed out; joint j was furthest from its goal, e in 0.01 deg
//   FAULT SHORT <j> <e> a tracked move came to rest with joint j off its goal by e (0.01 deg)
// A fault sends PWM 0 to every servo at once, clears the buffer and enters FAULT. A servo lost
// while nothing moves is WARN SERVO <j>. Reports wait for room in the transmit ring, never lost.

#ifndef SAFETY_H
#define SAFETY_H

#include <Arduino.h>

#include "relay_codes.h"

static const uint8_t kNoServo = 0xFF;

void safety_begin();
void safety_poll(uint32_t now);    // safety_watch, then the reports that wait
void safety_watch(uint32_t now);   // the checks alone (inside a long computation: no reply's room taken)

void safety_fault(Code code, uint8_t servo);   // servo 0-based, or kNoServo
void safety_fault_value(Code code, uint8_t servo, int32_t value);   // a fault with a number (LATE, SHORT)
Code safety_fault_code();                      // CODE_NONE when no fault is latched
bool safety_reports_pending();                 // a FAULT or WARN not sent yet
void safety_clear();                           // HELLO: every fault
void safety_clear_on_stop();                   // '!': every fault but JUMP

void safety_set_watchdog(uint16_t ms);
void safety_reset_watchdog();                  // back to RELAY_WATCHDOG_DEFAULT_MS

#endif  // SAFETY_H
