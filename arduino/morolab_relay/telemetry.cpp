// telemetry.cpp: see telemetry.h.

#include "telemetry.h"
#include "elapsed.h"

#include "host_serial.h"
#include "relay_config.h"
#include "relay_state.h"
#include "servo_bus.h"

static uint16_t period_ms = RELAY_TELEMETRY_DEFAULT_MS;
static uint32_t next_due;
static uint32_t last_poll;
static uint8_t own_cycle;       // the cycle count our telemetry cycle will finish with
static bool own_is_telemetry;
static uint8_t seen_cycles;
static uint16_t skipped;

void telemetry_start(uint32_t now) {
  relay_start_clock(now);
  next_due = now;
  last_poll = now - RELAY_POLL_MS;   // read at once
  seen_cycles = servo_bus_cycles_done();
  servo_bus_rearm();
}

void telemetry_set(uint16_t ms) {
  period_ms = ms;
  next_due = millis();
}

void telemetry_reset() { telemetry_set(RELAY_TELEMETRY_DEFAULT_MS); }
uint16_t telemetry_skipped() { return skipped; }

static void schedule_reads(uint32_t now) {
  if (servo_bus_reading()) return;
  bool due = period_ms && ms_passed(next_due, now, 0);
  bool poll_due = ms_passed(last_poll, now, RELAY_POLL_MS);
  if (!due && !poll_due) return;
  servo_bus_read_all();
  last_poll = now;
  own_cycle = servo_bus_cycles_done() + 1;
  own_is_telemetry = due;
  if (due) {
    next_due += period_ms;
    if (ms_passed(next_due, now, 0)) next_due = now + period_ms;
  }
}

static void send_frame(uint32_t stamp) {
  if (host_tx_room() < 2 * kHostFrameMax) {
    skipped++;
    return;
  }
  host_frame_begin();
  host_frame_word_P(kind_word(KIND_T));
  host_frame_number(ms_from(relay_clock_started(), stamp));
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) host_frame_number(servo_bus_angle(j));
  host_frame_send();
}

void telemetry_poll(uint32_t now) {
  uint8_t done = servo_bus_cycles_done();
  bool tracking = relay_state() == STATE_TRACK;   // the tracker reads every period itself
  if (done != seen_cycles) {
    seen_cycles = done;
    if (tracking && period_ms && ms_passed(next_due, now, 0)) {
      send_frame(servo_bus_cycle_stamp());
      next_due += period_ms;
      if (ms_passed(next_due, now, 0)) next_due = now + period_ms;
    } else if (relay_moving() && period_ms && own_is_telemetry && done == own_cycle) {
      send_frame(servo_bus_cycle_stamp());
    }
  }
  if (relay_moving() && !tracking) schedule_reads(now);
}
