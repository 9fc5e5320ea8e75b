// safety.cpp: see safety.h.

#include "safety.h"
#include "elapsed.h"

#include "follow.h"
#include "host_serial.h"
#include "limits.h"
#include "move.h"
#include "player.h"
#include "relay_config.h"
#include "relay_state.h"
#include "servo_bus.h"
#include "tracker.h"

static Code fault_code = CODE_NONE;
static uint8_t fault_servo;
static int32_t fault_value;
static bool fault_has_value;
static bool fault_unreported;
static uint8_t warn_pending;      // servos to report with WARN SERVO
static uint16_t watchdog_ms = RELAY_WATCHDOG_DEFAULT_MS;
static bool quiet;                // boot: servos silent before the host speaks are not reported
static uint32_t boot_heard;
static uint32_t last_check;       // millis() of the last watchdog and limit check

void safety_begin() {
  fault_code = CODE_NONE;
  fault_unreported = false;
  warn_pending = 0;
  watchdog_ms = RELAY_WATCHDOG_DEFAULT_MS;
  quiet = true;
  boot_heard = host_last_heard_ms();
}

void safety_fault_value(Code code, uint8_t servo, int32_t value) {
  servo_bus_stop_all();
  player_abort();
  move_abort();
  tracker_abort();
  relay_set_state(STATE_FAULT);
  if (fault_code == CODE_NONE) {   // the first cause is the one latched and reported
    fault_code = code;
    fault_servo = servo;
    fault_value = value;
    fault_has_value = code == FAULT_LATE || code == FAULT_SHORT;
    fault_unreported = true;
  }
}

void safety_fault(Code code, uint8_t servo) { safety_fault_value(code, servo, 0); }

Code safety_fault_code() { return fault_code; }
bool safety_reports_pending() { return fault_unreported || warn_pending || servo_bus_lost_pending(); }

void safety_clear() {
  fault_code = CODE_NONE;
  fault_unreported = false;
  if (relay_state() == STATE_FAULT) relay_set_state(STATE_IDLE);
}

void safety_clear_on_stop() {
  if (fault_code == FAULT_JUMP) {   // the servo's zero moved: only HELLO (limits, angles anew) clears it
    relay_set_state(STATE_FAULT);
    return;
  }
  safety_clear();
}

void safety_set_watchdog(uint16_t ms) { watchdog_ms = ms; }
void safety_reset_watchdog() { watchdog_ms = RELAY_WATCHDOG_DEFAULT_MS; }

static void report() {
  if (fault_unreported && host_tx_room() >= kHostFrameMax) {
    if (fault_servo == kNoServo) {
      host_send_code(fault_code);
    } else if (fault_has_value) {
      host_send_code_numbers(fault_code, fault_servo + 1, fault_value);
    } else {
      host_send_code_number(fault_code, fault_servo + 1);
    }
    fault_unreported = false;
  }
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT && warn_pending; j++) {
    if ((warn_pending & (1 << j)) && host_tx_room() >= kHostFrameMax) {
      host_send_code_number(WARN_SERVO, j + 1);
      warn_pending &= ~(1 << j);
    }
  }
}

void safety_poll(uint32_t now) {
  safety_watch(now);
  report();
}

void safety_watch(uint32_t now) {
  // Quiet ends when the boot stop is out or the host speaks.
  if (quiet && (host_last_heard_ms() != boot_heard || !servo_bus_writes_pending())) quiet = false;
  uint8_t jumps = follow_take_jumps(), follows = follow_take_follows();
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    if (jumps & (1 << j)) safety_fault(FAULT_JUMP, j);
    if (follows & (1 << j)) safety_fault(FAULT_FOLLOW, j);
  }
  uint8_t lost = servo_bus_take_lost();
  if (lost && !quiet) {
    for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
      if (!(lost & (1 << j))) continue;
      if (relay_moving()) {
        safety_fault(FAULT_SERVO, j);
      } else if (fault_code != FAULT_SERVO || fault_servo != j) {
        warn_pending |= 1 << j;
      }
    }
  }
  // The readings' speed, from every reading in any state (a READ, a MOVE's), not only while driving
  limits_track();
  if (relay_driving() && now != last_check) {   // once per millisecond
    last_check = now;
    // Signed: the receive interrupt may have stamped a byte after now was read.
    if (ms_passed(host_last_heard_ms(), now, watchdog_ms)) {
      safety_fault(FAULT_TIMEOUT, kNoServo);
    } else {
      uint8_t j = limits_motion_problem(now, relay_state() == STATE_TRACK ? tracker_pwm() : player_pwm());
      // a limit seen coming while the readout disagrees with the model: the disagreement is the cause
      if (j != kNoJoint) safety_fault(follow_disagrees(j) ? FAULT_FOLLOW : FAULT_LIMIT, j);
    }
  }
}
