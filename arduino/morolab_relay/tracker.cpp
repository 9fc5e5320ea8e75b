// tracker.cpp: see tracker.h.

#include "tracker.h"

#include "host_serial.h"
#include "relay_state.h"
#include "servo_bus.h"
#include "track_core.h"

static TrackModel models[RELAY_SERVO_COUNT];
static uint8_t models_set;             // bit j: joint j has its model
static TrackSegment segments[RELAY_TRACK_SEGMENTS];
static uint8_t count;
static uint8_t staged;                 // bit j: joint j has coefficients for segment `count`
static TrackCore core;
static uint32_t started;               // millis() at RUN
static uint32_t next_tick;             // ms since RUN
static uint8_t tick_cycle;             // the read cycle count that answers the tick
static bool tick_reading;
static uint32_t model_ms;              // the models have been stepped up to this ms
static uint32_t timeout_ms;
static int16_t wanted[RELAY_SERVO_COUNT];
static uint32_t timed_at[RELAY_SERVO_COUNT];   // ms since RUN of a timed write, if due
static int16_t timed_pwm[RELAY_SERVO_COUNT];
static uint8_t timed_due;
static bool finishing, done_pending;
static uint16_t tick_us;               // how long the last decision took
static uint8_t ticks;
static uint8_t prepare_part;           // the next tick's reference: the part to evaluate next (kPrepareParts: ready)

// PWM changes seen on the bus, applied to the models at their millisecond.
static const uint8_t kChanges = 4;
static uint32_t change_ms[RELAY_SERVO_COUNT][kChanges];
static int16_t change_pwm[RELAY_SERVO_COUNT][kChanges];
static uint8_t change_count[RELAY_SERVO_COUNT];

static const uint8_t kAll = (uint8_t)((1u << RELAY_SERVO_COUNT) - 1);

// The oldest change of a servo's queue goes into its model now, and off the queue.
static void apply_oldest_change(uint8_t servo) {
  track_joint_apply(&core.joints[servo], &models[servo], change_pwm[servo][0]);
  for (uint8_t i = 1; i < change_count[servo]; i++) {
    change_ms[servo][i - 1] = change_ms[servo][i];
    change_pwm[servo][i - 1] = change_pwm[servo][i];
  }
  change_count[servo]--;
}

static void on_pwm_sent(uint8_t servo, int16_t pwm, uint32_t at) {
  if (relay_state() != STATE_TRACK) return;
  if (change_count[servo] == kChanges) apply_oldest_change(servo);   // full: the oldest is overdue anyway
  uint8_t n = change_count[servo];
  change_ms[servo][n] = at - started + 1;   // the frame's last byte reaches the servo ~0.8 ms on
  change_pwm[servo][n] = pwm;
  change_count[servo] = n + 1;
}

void tracker_begin() {
  servo_bus_on_pwm_sent(on_pwm_sent);
  track_core_on_idle(servo_bus_poll);
  tracker_clear();
}

void tracker_clear() {
  models_set = 0;
  tracker_abort();
}

void tracker_abort() {
  count = 0;
  staged = 0;
  timed_due = 0;
  finishing = false;
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) wanted[j] = 0;
}

void tracker_set_model(uint8_t joint, const int32_t *v) {
  track_model_set(&models[joint], (uint8_t)v[0], v[1] / (real)100, v[2] / (real)1000, v[3] / (real)1000,
                  v[4] / (real)10000, v[5] / (real)10000, v[6] / (real)10000, (real)v[7]);
  models_set |= 1 << joint;
}

bool tracker_models_ready() { return models_set == kAll; }

void tracker_stage(uint8_t joint, uint8_t first, const int32_t *values, uint8_t n) {
  if (count >= RELAY_TRACK_SEGMENTS) return;
  if (staged == 0) {
    for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
      for (uint8_t k = 0; k < 6; k++) segments[count].b[j][k] = 0;
    }
  }
  for (uint8_t i = 0; i < n; i++) segments[count].b[joint][first + i] = values[i] / (real)1000;
  staged |= 1 << joint;
}

bool tracker_staged() { return staged == kAll; }

bool tracker_commit(uint16_t ms) {
  if (count >= RELAY_TRACK_SEGMENTS) return false;
  segments[count].ms = ms;
  uint8_t top = 0;
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    for (uint8_t k = 1; k < 6; k++) {
      if (segments[count].b[j][k] != 0 && k > top) top = k;
    }
  }
  segments[count].top = top;
  count++;
  staged = 0;
  return true;
}

uint8_t tracker_segments() { return count; }
uint8_t tracker_segments_free() { return RELAY_TRACK_SEGMENTS - count; }

void tracker_goal(int32_t *angles) {
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) angles[j] = lround(track_goal(&segments[count - 1], j));
}

const int16_t *tracker_pwm() { return wanted; }

static void set(uint8_t j, int16_t pwm) {
  if (pwm != wanted[j] || pwm != servo_bus_pwm(j)) servo_bus_set_pwm(j, pwm);
  wanted[j] = pwm;
}

void tracker_run(uint32_t now, const uint32_t *mono_ms) {
  int32_t readout[RELAY_SERVO_COUNT];
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    readout[j] = servo_bus_angle(j);
    change_count[j] = 0;
  }
  track_core_start(&core, models, segments, count, mono_ms, readout);
  for (uint8_t part = 0; part < kPrepareParts; part++) track_core_prepare(&core, part);
  prepare_part = kPrepareParts;
  started = now;
  next_tick = 0;
  tick_reading = false;
  model_ms = 0;
  timed_due = 0;
  finishing = false;
  timeout_ms = 3 * core.total_ms + 4000;
  relay_set_state(STATE_TRACK);
}

// Steps every joint's model to ms, applying each PWM change at its millisecond.
static void advance(uint32_t ms) {
  while (model_ms < ms) {
    for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
      while (change_count[j] && change_ms[j][0] <= model_ms) apply_oldest_change(j);
      track_joint_step(&core.joints[j], &models[j]);
    }
    model_ms++;
  }
}

static void send_estimates(uint32_t t) {
  if (host_tx_room() < 2 * kHostFrameMax) return;   // replies and T frames go first
  host_frame_begin();
  host_frame_word_P(kind_word(KIND_E));
  host_frame_number((int32_t)t);
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) host_frame_number(core.joints[j].x / 10000);
  host_frame_number(tick_us);
  host_frame_send();
}

static void finish() {
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) wanted[j] = 0;
  servo_bus_stop_all();
  timed_due = 0;
  finishing = true;
}

// A tick's read cycle is complete: the readouts, then the decisions, joint by joint with the bus
// served in between, so each PWM goes out as soon as it is known.
static void decide(uint32_t t) {
  uint32_t begun = micros();
  advance(t);
  uint32_t now_ms = millis();
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    track_joint_observe(&core.joints[j], servo_bus_angle(j), (int32_t)(now_ms - servo_bus_angle_stamp(j)));
  }
  if (track_core_finished(&core) || t > timeout_ms) return finish();
  track_core_begin_tick(&core);
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    TrackWrite write;
    set(j, track_core_decide_joint(&core, j, t, &write));
    servo_bus_poll();
    if (write.due) {
      timed_due |= 1 << j;
      timed_at[j] = t + RELAY_TRACK_COMMAND_DELAY_MS + write.after;
      timed_pwm[j] = write.pwm;
    } else {
      timed_due &= ~(1 << j);
    }
  }
  track_core_end_tick(&core);
  uint32_t took = micros() - begun;
  tick_us = took > 65535 ? 65535 : (uint16_t)took;
  prepare_part = 0;   // the next tick's reference, between bus frames
}

void tracker_poll(uint32_t now) {
  if (done_pending && host_send_kind(KIND_DONE)) done_pending = false;
  if (relay_state() != STATE_TRACK) return;
  if (finishing) {
    if (!servo_bus_writes_pending()) {
      finishing = false;
      count = 0;
      relay_set_state(STATE_IDLE);
      done_pending = !host_send_kind(KIND_DONE);
    }
    return;
  }
  uint32_t t = now - started;
  advance(t);
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    if ((timed_due & (1 << j)) && (int32_t)(t - timed_at[j]) >= 0) {
      timed_due &= ~(1 << j);
      set(j, timed_pwm[j]);
    }
  }
  if (prepare_part < kPrepareParts) {   // one part per pass: the bus is served in between
    track_core_prepare(&core, prepare_part++);
    return;
  }
  if (tick_reading && (int8_t)(servo_bus_cycles_done() - tick_cycle) >= 0) {
    tick_reading = false;
    decide(t);
    if (!finishing && ++ticks % RELAY_TRACK_E_EVERY == 0) send_estimates(t);
  }
  if (!tick_reading && !servo_bus_reading() && (int32_t)(t - next_tick) >= 0) {
    servo_bus_read_all();
    tick_cycle = servo_bus_cycles_done() + 1;
    tick_reading = true;
    next_tick += RELAY_TRACK_PERIOD_MS;
    if ((int32_t)(t - next_tick) >= 0) next_tick = t + RELAY_TRACK_PERIOD_MS;
  }
}
