// setpoint_buffer.cpp: a fixed ring of RELAY_SETPOINT_CAPACITY setpoints (see setpoint_buffer.h).
// Used from loop() only, so it needs no interrupt guards.

#include "setpoint_buffer.h"

static Setpoint ring[RELAY_SETPOINT_CAPACITY];
static uint8_t tail;    // index of the oldest entry
static uint8_t count;
static uint32_t total_ms;

void setpoint_buffer_clear() {
  tail = 0;
  count = 0;
  total_ms = 0;
}

uint8_t setpoint_buffer_count() { return count; }
uint8_t setpoint_buffer_free() { return RELAY_SETPOINT_CAPACITY - count; }

bool setpoint_buffer_push(const Setpoint &setpoint) {
  if (count >= RELAY_SETPOINT_CAPACITY) return false;
  uint8_t head = tail + count;
  if (head >= RELAY_SETPOINT_CAPACITY) head -= RELAY_SETPOINT_CAPACITY;
  ring[head] = setpoint;
  count++;
  total_ms += setpoint.ms;
  return true;
}

const Setpoint *setpoint_buffer_head() { return count ? &ring[tail] : nullptr; }

void setpoint_buffer_pop() {
  if (!count) return;
  total_ms -= ring[tail].ms;
  tail = (tail + 1 == RELAY_SETPOINT_CAPACITY) ? 0 : tail + 1;
  count--;
}

uint32_t setpoint_buffer_total_ms() { return total_ms; }
