// limits.cpp: see limits.h.

#include "limits.h"

#include "relay_state.h"
#include "servo_bus.h"

static int16_t low[RELAY_SERVO_COUNT];
static int16_t high[RELAY_SERVO_COUNT];
static uint8_t set_mask;
static const uint8_t kAll = (uint8_t)((1u << RELAY_SERVO_COUNT) - 1);

// One rule on the sum of two joints' angles (the palletiser's elbow): low <= q_a + q_b <= high.
static bool sum_on;
static uint8_t sum_a, sum_b;
static int16_t sum_low, sum_high;

// Speed estimates: an angle sample per joint, and the speed since the one before.
static const uint16_t kSpeedWindowMs = 20;
static int32_t sample_angle[RELAY_SERVO_COUNT];
static uint32_t sample_stamp[RELAY_SERVO_COUNT];
static bool sample_taken[RELAY_SERVO_COUNT];
static int16_t measured[RELAY_SERVO_COUNT];   // °/s

void limits_clear() {
  set_mask = 0;
  sum_on = false;
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    sample_taken[j] = false;
    measured[j] = 0;
  }
}

bool limits_ready() { return set_mask == kAll; }

void limits_set(uint8_t joint, int16_t lo, int16_t hi) {
  low[joint] = lo;
  high[joint] = hi;
  set_mask |= 1 << joint;
}

void limits_set_sum(uint8_t a, uint8_t b, int16_t lo, int16_t hi) {
  sum_on = true;
  sum_a = a;
  sum_b = b;
  sum_low = lo;
  sum_high = hi;
}

uint8_t limits_target_problem(const int32_t *angles) {
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    if (angles[j] < low[j] || angles[j] > high[j]) return j;
  }
  if (sum_on) {
    int32_t s = angles[sum_a] + angles[sum_b];
    if (s < sum_low || s > sum_high) return sum_b;
  }
  return kNoJoint;
}

// The eq 17 line with its headroom in 1/1024 °/s: a multiply and a shift, no division (a 32-bit
// division costs the AVR some 600 cycles, and this runs every millisecond).
static const int32_t kSlopeQ10 =
    (int32_t)RELAY_SPEED_SLOPE_MILLI * (100 + RELAY_SPEED_HEADROOM_PERCENT) * 1024L / 100000L;
static const int32_t kInterceptQ10 =
    (int32_t)RELAY_SPEED_INTERCEPT_MILLI * (100 + RELAY_SPEED_HEADROOM_PERCENT) * 1024L / 100000L + 1;

int16_t limits_pwm_speed(int16_t pwm) {
  int16_t magnitude = pwm < 0 ? -pwm : pwm;
  if (magnitude < RELAY_DEAD_BAND_PWM) return 0;
  int32_t v = (kSlopeQ10 * magnitude + kInterceptQ10 + 1023) >> 10;   // rounded up
  if (v > RELAY_V_MAX_DPS) v = RELAY_V_MAX_DPS;
  return (int16_t)((pwm > 0) == (RELAY_PWM_DIRECTION > 0) ? v : -v);
}

void limits_track() {
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    if (!servo_bus_angle_known(j)) continue;
    uint32_t stamp = servo_bus_angle_stamp(j);
    if (!sample_taken[j]) {
      sample_taken[j] = true;
      sample_angle[j] = servo_bus_angle(j);
      sample_stamp[j] = stamp;
      continue;
    }
    uint32_t dt = stamp - sample_stamp[j];
    if (dt < kSpeedWindowMs) continue;
    int32_t a = servo_bus_angle(j);
    int32_t v = dt > 500 ? 0 : (a - sample_angle[j]) * 1000 / (int32_t)dt;
    if (v > 32000) v = 32000;
    if (v < -32000) v = -32000;
    measured[j] = (int16_t)v;
    sample_angle[j] = a;
    sample_stamp[j] = stamp;
  }
}

// A read cycle after the poll period takes this long (3 reads at 115200 baud, rounded up).
static const uint32_t kCycleMs = 2 * RELAY_SERVO_COUNT;

// True when a coordinate read at angle a age_ms ago, moving with these speed estimates, would
// stop outside [lo, hi] if its stop waited for the next read: the last moment a fresh angle
// could still trigger it.
static bool passes(int32_t a, int32_t v_command, int32_t v_measured, uint32_t age_ms, int32_t lo,
                   int32_t hi) {
  uint32_t next_read = RELAY_POLL_MS + kCycleMs;
  uint32_t reaction = (age_ms > next_read ? age_ms : next_read) + RELAY_STOP_LATENCY_MS;
  if (reaction > 1000) reaction = 1000;
  for (int8_t d = -1; d <= 1; d += 2) {
    int32_t v = d * v_command;
    if (d * v_measured > v) v = d * v_measured;
    if (v <= 0) continue;
    if (v > RELAY_V_MAX_DPS) v = RELAY_V_MAX_DPS;
    // room < v t + v^2 / 2b, without a division (all terms times 1000 * 2b; fits 32 bits):
    int32_t room = d > 0 ? hi - a : a - lo;
    if (room > 500) continue;   // far from the limit: nothing this fast can get there in time
    if (room * (2000L * RELAY_BRAKE_DPS2) <= v * (int32_t)reaction * (2L * RELAY_BRAKE_DPS2) + 1000L * v * v) {
      return true;
    }
  }
  return false;
}

// How old a joint's angle is for the prediction: from its read, or from GO when it was read
// before (the joint stood still at PWM 0 until GO).
static uint32_t age(uint32_t now, uint8_t j) {
  uint32_t stamp = servo_bus_angle_stamp(j), started = relay_clock_started();
  return now - ((int32_t)(stamp - started) > 0 ? stamp : started);
}

uint8_t limits_motion_problem(uint32_t now, const int16_t *pwm) {
  // A joint at PWM 0 is being stopped already: nothing sooner can be done for it.
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    if (!servo_bus_angle_known(j) || pwm[j] == 0) continue;
    if (passes(servo_bus_angle(j), limits_pwm_speed(pwm[j]), measured[j], age(now, j), low[j], high[j])) {
      return j;
    }
  }
  if (sum_on && servo_bus_angle_known(sum_a) && servo_bus_angle_known(sum_b) &&
      (pwm[sum_a] != 0 || pwm[sum_b] != 0)) {
    uint32_t age_a = age(now, sum_a), age_b = age(now, sum_b);
    if (passes(servo_bus_angle(sum_a) + servo_bus_angle(sum_b),
               (int32_t)limits_pwm_speed(pwm[sum_a]) + limits_pwm_speed(pwm[sum_b]),
               (int32_t)measured[sum_a] + measured[sum_b], age_a > age_b ? age_a : age_b, sum_low,
               sum_high)) {
      return sum_b;
    }
  }
  return kNoJoint;
}
