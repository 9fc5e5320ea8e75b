// elapsed.h: how long ago, between two millis() readings, the one way every module compares times.
//
// The difference is signed. Readings taken in different places may come in either order: the
// dead reckoning's clock lags the bus's by a millisecond or more, a command's millis() is later
// than the main loop pass's `now`, a reading's stamp may be later than a tick's start. As an
// unsigned number, a time a millisecond in the future is 49 days in the past, and a check that
// asks "held for 150 ms?" or "is the setpoint over?" says yes at once. Signed, it is -1: not yet.
// (Differences stay exact up to 24 days, far past any span the relay times.)

#ifndef ELAPSED_H
#define ELAPSED_H

#include <stdint.h>

// Milliseconds from `since` to `now` (< 0: `since` is later).
static inline int32_t ms_from(uint32_t since, uint32_t now) { return (int32_t)(now - since); }

// Whether `ms` or more have passed from `since` to `now`.
static inline bool ms_passed(uint32_t since, uint32_t now, uint32_t ms) { return ms_from(since, now) >= (int32_t)ms; }

#endif  // ELAPSED_H
