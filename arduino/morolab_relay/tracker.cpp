// tracker.cpp: see tracker.h.

#include "tracker.h"
#include "elapsed.h"

#include "follow.h"
#include "host_serial.h"
#include "realtime.h"
#include "relay_state.h"
#include "safety.h"
#include "servo_bus.h"

static TrackModel models[RELAY_SERVO_COUNT];
static uint8_t model_error[RELAY_SERVO_COUNT];   // percent of the model's speed it may be off (MOT)
static uint8_t models_set;             // bit j: joint j has its model
static TrackSegment ring[RELAY_TRACK_SEGMENTS];
static TrackPlan plan = {ring, RELAY_TRACK_SEGMENTS, 0, 0, false, 0, 0};
static real goal[RELAY_SERVO_COUNT];   // degrees
static bool goal_known;
static uint8_t staged;                 // bit j: joint j has coefficients for the next segment
static TrackCore core;
static uint32_t started;               // millis() at RUN
static uint32_t next_tick;             // ms since RUN
static uint8_t tick_cycle;             // the read cycle count that answers the tick
static bool tick_reading;
static uint32_t model_ms;              // the models have been stepped up to this ms
static int16_t wanted[RELAY_SERVO_COUNT];
static uint32_t timed_at[RELAY_SERVO_COUNT];   // ms since RUN of a timed write, if due
static int16_t timed_pwm[RELAY_SERVO_COUNT];
static uint8_t timed_due;
static bool finishing, done_pending;
static uint16_t tick_us;               // how long the last tick's decisions took
static uint8_t ticks;
static uint8_t prepare_part;           // the next tick's reference: the part to evaluate next (kPrepareParts: ready)

// A tick is decided over several passes of the main loop: its readouts, then one joint per pass.
static const uint8_t kTickIdle = 0xFF;
static uint8_t tick_step = kTickIdle;  // the joint to decide next, or kTickIdle
static uint32_t tick_t, tick_begun;    // the tick's instant (ms since RUN), micros() at its start

// PWM changes seen on the bus, applied to the models at their millisecond.
static const uint8_t kChanges = 4;
static uint32_t change_ms[RELAY_SERVO_COUNT][kChanges];
static int16_t change_pwm[RELAY_SERVO_COUNT][kChanges];
static uint8_t change_count[RELAY_SERVO_COUNT];

static const uint8_t kAll = (uint8_t)((1u << RELAY_SERVO_COUNT) - 1);
static const uint32_t kMaxAgeMs = 5 * RELAY_TRACK_PERIOD_MS;   // the oldest reading's age the estimate takes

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
  track_core_on_idle(realtime_service);
  tracker_clear();
}

void tracker_clear() {
  models_set = 0;
  tracker_abort();
}

void tracker_drop_plan() {
  plan.head = plan.count = 0;
  plan.complete = false;
  plan.base_ms = plan.total_ms = 0;
  staged = 0;
  goal_known = false;
}

void tracker_abort() {
  tracker_drop_plan();
  timed_due = 0;
  finishing = false;
  tick_step = kTickIdle;
  tick_reading = false;
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) wanted[j] = 0;
}

// ---- the models, the goal, the segments --------------------------------------------------------

void tracker_set_model(uint8_t joint, const int32_t *v) {
  track_model_set(&models[joint], (uint8_t)v[0], v[1] / (real)100, v[2] / (real)1000, v[3] / (real)1000,
                  v[4] / (real)10000, v[5] / (real)10000, v[6] / (real)10000, (real)v[7], (uint8_t)v[8]);
  model_error[joint] = (uint8_t)v[8];
  models_set |= 1 << joint;
}

bool tracker_models_ready() { return models_set == kAll; }
uint8_t tracker_model_error(uint8_t joint) { return model_error[joint]; }
int16_t tracker_model_rotor_gain(uint8_t joint) { return models[joint].kr; }

void tracker_set_goal(const int32_t *mdeg) {
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) goal[j] = mdeg[j] / (real)1000;
  goal_known = true;
}

bool tracker_goal_set() { return goal_known; }

bool tracker_accepts_segments() { return relay_state() == STATE_IDLE || relay_state() == STATE_TRACK; }

static TrackSegment *next_slot() { return track_plan_at(&plan, plan.count); }

void tracker_stage(uint8_t joint, uint8_t first, const int32_t *values, uint8_t n) {
  if (tracker_segments_free() == 0) return;
  TrackSegment *slot = next_slot();
  if (staged == 0) {
    for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
      for (uint8_t k = 0; k < 6; k++) slot->b[j][k] = 0;
    }
  }
  for (uint8_t i = 0; i < n; i++) slot->b[joint][first + i] = values[i] / (real)1000;
  staged |= 1 << joint;
}

bool tracker_staged() { return staged == kAll && tracker_segments_free() > 0; }

const real (*tracker_staged_coefficients())[6] { return next_slot()->b; }

bool tracker_commit(uint16_t ms, bool last) {
  if (tracker_segments_free() == 0) return false;
  TrackSegment *slot = next_slot();
  slot->ms = ms;
  slot->last = last;
  uint8_t top = 0;
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    for (uint8_t k = 1; k < 6; k++) {
      if (slot->b[j][k] != 0 && k > top) top = k;
    }
  }
  slot->top = top;
  plan.count++;
  plan.total_ms += ms;
  plan.complete = last;
  staged = 0;
  return true;
}

uint8_t tracker_segments() { return plan.count; }
// No room once the plan's last segment is in.
uint8_t tracker_segments_free() { return plan.complete ? 0 : RELAY_TRACK_SEGMENTS - plan.count; }

const int16_t *tracker_pwm() { return wanted; }

// ---- the move --------------------------------------------------------------------------------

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
  track_core_start(&core, models, &plan, goal, mono_ms, readout);
  for (uint8_t part = 0; part < kPrepareParts; part++) track_core_prepare(&core, part);
  prepare_part = kPrepareParts;
  started = now;
  next_tick = 0;
  tick_reading = false;
  tick_step = kTickIdle;
  model_ms = 0;
  timed_due = 0;
  finishing = false;
  relay_set_state(STATE_TRACK);
}

// Steps every joint's model to ms, applying each PWM change at its millisecond; the dead
// reckoning takes each millisecond's speeds. After a tick's decisions it has tens of milliseconds
// to catch up, three joints' steps each: a stop is looked for every millisecond stepped, and ends
// it (false).
static bool advance(uint32_t ms) {
  int32_t speeds[RELAY_SERVO_COUNT], steady[RELAY_SERVO_COUNT];
  while (model_ms < ms) {
    if (realtime_service()) return false;
    for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
      while (change_count[j] && change_ms[j][0] <= model_ms) apply_oldest_change(j);
      track_joint_step(&core.joints[j], &models[j]);
      speeds[j] = core.joints[j].v;
      steady[j] = core.joints[j].u;
    }
    follow_carry(started + model_ms, speeds, steady);
    model_ms++;
  }
  return true;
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

// The joint furthest from its goal (0-based) and that error, degrees (goal minus estimate).
static uint8_t worst_joint(real *worst_error) {
  uint8_t worst = 0;
  *worst_error = 0;
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    if (core.joints[j].state == JOINT_IDLE) continue;
    real error = goal[j] - track_joint_angle(&core.joints[j]);
    if ((error < 0 ? -error : error) > (*worst_error < 0 ? -*worst_error : *worst_error)) {
      worst = j;
      *worst_error = error;
    }
  }
  return worst;
}

// The move did not arrive (FAULT LATE: timed out; FAULT SHORT: at rest off its goal), naming the
// joint furthest from its goal and that error in 0.01 degree.
static void not_arrived(Code code, uint8_t worst, real worst_error) {
  real hundredths = worst_error * 100;
  if (hundredths > 1e6) hundredths = 1e6;
  if (hundredths < -1e6) hundredths = -1e6;
  safety_fault_value(code, worst, (int32_t)lround(hundredths));
}

// Every joint is done: DONE when each rests within RELAY_TRACK_ARRIVE_MDEG of its goal.
static void finished() {
  real worst_error;
  uint8_t worst = worst_joint(&worst_error);
  if ((worst_error < 0 ? -worst_error : worst_error) * 1000 > (real)RELAY_TRACK_ARRIVE_MDEG) {
    return not_arrived(FAULT_SHORT, worst, worst_error);
  }
  finish();
}

static void late() {
  real worst_error;
  uint8_t worst = worst_joint(&worst_error);
  not_arrived(FAULT_LATE, worst, worst_error);
}

static uint32_t timeout_ms() { return (uint32_t)RELAY_TRACK_TIMEOUT_FACTOR * plan.total_ms + RELAY_TRACK_TIMEOUT_MS; }

// The segments the plan's clock has passed are freed for the host's next ones (the reference is
// never evaluated before the clock).
static void free_passed() {
  while (plan.count > 1 && core.t_ref >= (real)(plan.base_ms + track_plan_at(&plan, 0)->ms)) {
    plan.base_ms += track_plan_at(&plan, 0)->ms;
    plan.head = plan.head + 1 == plan.capacity ? 0 : plan.head + 1;
    plan.count--;
  }
}

// The reference's look-ahead would pass the segments queued before the plan's last is in.
static bool underrun() {
  return !plan.complete && core.t_ref + RELAY_TRACK_AHEAD_MS * core.rate >= (real)plan.total_ms;
}

// A tick's read cycle is complete: its readouts cut the estimates; then the move is finished,
// timed out, or its decisions follow, one joint per pass (tick_continue).
static void tick_begin(uint32_t t) {
  tick_begun = micros();
  tick_t = t;
  uint32_t now_ms = millis();
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    // (a reading is at most a few ms old here, or its servo is lost; the cap keeps the estimate's
    // arithmetic within 32 bits at the readings' reach)
    int32_t age = ms_from(servo_bus_angle_stamp(j), now_ms);
    track_joint_observe(&core.joints[j], servo_bus_angle(j), age < 0 ? 0 : (age > (int32_t)kMaxAgeMs ? (int32_t)kMaxAgeMs : age));
  }
  if (track_core_finished(&core)) return finished();
  if (t > timeout_ms()) return late();
  track_core_begin_tick(&core);
  tick_step = 0;
}

static void tick_continue() {
  uint8_t j = tick_step;
  TrackWrite write;
  int16_t pwm = track_core_decide_joint(&core, j, tick_t, &write);
  if (servo_bus_halted()) return;   // a stop came during the decision: it ends the move next pass
  set(j, pwm);
  if (write.due) {
    timed_due |= 1 << j;
    timed_at[j] = tick_t + RELAY_TRACK_COMMAND_DELAY_MS + write.after;
    timed_pwm[j] = write.pwm;
  } else {
    timed_due &= ~(1 << j);
  }
  if (++tick_step < RELAY_SERVO_COUNT) return;
  track_core_end_tick(&core);
  uint32_t took = micros() - tick_begun;
  tick_us = took > 65535 ? 65535 : (uint16_t)took;
  tick_step = kTickIdle;
  free_passed();
  prepare_part = 0;   // the next tick's reference, between bus frames
  if (++ticks % RELAY_TRACK_E_EVERY == 0) send_estimates(tick_t);
}

void tracker_poll(uint32_t now) {
  if (done_pending && host_send_kind(KIND_DONE)) done_pending = false;
  if (relay_state() != STATE_TRACK) return;
  if (finishing) {
    if (!servo_bus_writes_pending()) {
      finishing = false;
      tracker_drop_plan();
      relay_set_state(STATE_IDLE);
      done_pending = !host_send_kind(KIND_DONE);
    }
    return;
  }
  uint32_t t = now - started;
  // while a tick is decided its models stay at its instant
  if (tick_step == kTickIdle && !advance(t)) return;   // (a stop: the main loop ends the move)
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    if ((timed_due & (1 << j)) && ms_passed(timed_at[j], t, 0)) {
      timed_due &= ~(1 << j);
      set(j, timed_pwm[j]);
    }
  }
  // the next tick's read cycle starts on time, while this tick's decisions are still being made
  if (!tick_reading && !servo_bus_reading() && ms_passed(next_tick, t, 0)) {
    servo_bus_read_all();
    tick_cycle = servo_bus_cycles_done() + 1;
    tick_reading = true;
    next_tick += RELAY_TRACK_PERIOD_MS;
    if (ms_passed(next_tick, t, 0)) next_tick = t + RELAY_TRACK_PERIOD_MS;
  }
  if (tick_step != kTickIdle) return tick_continue();
  if (prepare_part < kPrepareParts) {   // one part per pass: the bus is served in between
    if (prepare_part == 0 && underrun()) return safety_fault(FAULT_UNDERRUN, kNoServo);
    track_core_prepare(&core, prepare_part++);
    return;
  }
  if (tick_reading && (int8_t)(servo_bus_cycles_done() - tick_cycle) >= 0) {
    tick_reading = false;
    tick_begin(t);
  }
}
