// move.cpp: see move.h.

#include "move.h"
#include "elapsed.h"

#include "host_serial.h"
#include "relay_config.h"
#include "relay_state.h"
#include "servo_bus.h"

static const uint8_t kAll = (uint8_t)((1u << RELAY_SERVO_COUNT) - 1);

static int16_t target[RELAY_SERVO_COUNT];
static int32_t last_angle[RELAY_SERVO_COUNT];
static uint32_t last_change[RELAY_SERVO_COUNT];
static uint8_t arrived;
static uint8_t first_cycle;     // cycles finishing at or after this count began after MOVE
static uint8_t seen_cycles;
static bool done_pending;

void move_start(uint32_t now, const int16_t *angles, uint16_t rpm) {
  relay_set_state(STATE_MOVE);
  arrived = 0;
  seen_cycles = servo_bus_cycles_done();
  first_cycle = seen_cycles + (servo_bus_reading() ? 2 : 1);
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    target[j] = angles[j];
    last_angle[j] = servo_bus_angle(j);
    last_change[j] = now;
    servo_bus_move(j, angles[j], rpm);
  }
}

void move_abort() { arrived = kAll; }

static void check_arrival(uint32_t now) {
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    uint8_t bit = 1 << j;
    if (arrived & bit) continue;
    int32_t a = servo_bus_angle(j);
    int32_t error = a - target[j];
    if (error < 0) error = -error;
    if (error <= RELAY_MOVE_TOLERANCE_DEG) {
      arrived |= bit;
    } else if (a != last_angle[j]) {
      last_angle[j] = a;
      last_change[j] = now;
    } else if (ms_passed(last_change[j], now, RELAY_MOVE_SETTLE_MS)) {
      arrived |= bit;   // stopped short of the target
    }
  }
  if (arrived == kAll) {
    relay_set_state(STATE_IDLE);
    done_pending = !host_send_kind(KIND_DONE);
  }
}

void move_poll(uint32_t now) {
  if (done_pending && host_send_kind(KIND_DONE)) done_pending = false;
  if (relay_state() != STATE_MOVE) return;
  uint8_t done = servo_bus_cycles_done();
  if (done == seen_cycles) return;
  seen_cycles = done;
  // A servo that did not answer is lost (FAULT SERVO, safety.cpp), never waited on here.
  if (!servo_bus_writes_pending() && (int8_t)(done - first_cycle) >= 0) check_arrival(now);
}
