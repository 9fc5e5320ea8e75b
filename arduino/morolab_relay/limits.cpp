// limits.cpp: see limits.h.

#include "limits.h"
#include "elapsed.h"

#include "follow.h"
#include "realtime.h"
#include "relay_state.h"
#include "safety.h"
#include "servo_bus.h"

static int16_t low[RELAY_SERVO_COUNT];
static int16_t high[RELAY_SERVO_COUNT];
static uint8_t set_mask;
static const uint8_t kAll = (uint8_t)((1u << RELAY_SERVO_COUNT) - 1);

// One rule on the sum of two joints' angles (the palletiser's elbow): low <= q_a + q_b <= high.
static bool sum_on;
static uint8_t sum_a, sum_b;
static int16_t sum_low, sum_high;

// Speed estimates: an angle sample per joint, and the speed since the one before (at least
// RELAY_SPEED_WINDOW_MS before).
static const uint16_t kSpeedWindowMs = RELAY_SPEED_WINDOW_MS;
static const int32_t kNoiseDeg = RELAY_JUMP_BAND_MDEG / 1000;   // what two honest readings may be off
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

uint8_t limits_target_problem(const int32_t *angles, int32_t per_degree) {
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    if (angles[j] < low[j] * per_degree || angles[j] > high[j] * per_degree) return j;
  }
  if (sum_on) {
    int32_t s = angles[sum_a] + angles[sum_b];
    if (s < sum_low * per_degree || s > sum_high * per_degree) return sum_b;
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
    if (!ms_passed(sample_stamp[j], stamp, kSpeedWindowMs)) continue;
    uint32_t dt = stamp - sample_stamp[j];   // (kSpeedWindowMs or more)
    int32_t a = servo_bus_angle(j);
    // less the most two honest readings can be off: a noisy readout of a joint at rest never seems to move
    int32_t d = a - sample_angle[j];
    d = d > kNoiseDeg ? d - kNoiseDeg : (d < -kNoiseDeg ? d + kNoiseDeg : 0);
    int32_t v = dt > 1000 ? 0 : d * 1000 / (int32_t)dt;
    if (v > 32000) v = 32000;
    if (v < -32000) v = -32000;
    measured[j] = (int16_t)v;
    sample_angle[j] = a;
    sample_stamp[j] = stamp;
  }
}

// A read cycle after the poll period takes this long (3 reads at 115200 baud, rounded up).
static const uint32_t kCycleMs = 2 * RELAY_SERVO_COUNT;


// What the relay believes of one coordinate (a joint's angle, or a rule's sum), for its limit
// check: by one witness, or the worst of several, in each direction.
struct Belief {
  int32_t up, down;            // the highest and the lowest angle it may be at, millidegrees
  int32_t v_up, v_down;        // the fastest it may move up (> 0) and down (< 0), deg/s
  int8_t drive;                // the way its PWM drives it (+1 up, -1 down, 0: not at all)
  uint32_t reaction;           // ms until a stop this witness calls for reaches the servo
};

// The reaction to a readout read `age` ms ago: the last moment a fresh angle could still trigger
// the stop is the next read (or the age, the longer), then the stop's way to the servo.
static uint32_t read_reaction(uint32_t age) {
  uint32_t next_read = RELAY_POLL_MS + kCycleMs;
  uint32_t reaction = (age > next_read ? age : next_read) + RELAY_STOP_LATENCY_MS;
  return reaction > 1000 ? 1000 : reaction;
}

// True when a coordinate believed as b would stop outside [lo, hi] (whole degrees) if its stop
// waited for the reaction time.
static bool passes(const Belief *b, int32_t lo, int32_t hi) {
  for (int8_t d = -1; d <= 1; d += 2) {
    int32_t v = d > 0 ? b->v_up : -b->v_down;
    int32_t room = d > 0 ? hi * 1000 - b->up : b->down - lo * 1000;   // within 2 x RELAY_READ_MAX: no overflow
    // past the limit already (on the worse of the readout and the reckonings), and not being
    // driven back in: whichever way anything says it moves
    if (room < 0 && b->drive != -d) return true;
    if (v <= 0) continue;          // nothing carries it toward this limit: it may only stand
    if (v > RELAY_V_MAX_DPS) v = RELAY_V_MAX_DPS;
    // past it, and driven back in while it may still coast on: the drive back brakes it sooner
    // than a stop would (a joint that an honest FAULT LIMIT had left a reckoning past its limit
    // could not be backed off: FAULT again 2 ms after each PWM back)
    if (room < 0) {
      if (b->drive == -d) continue;
      return true;
    }
    if (room > 500000) continue;   // far from the limit: nothing this fast can get there in time
    // room < v t + v^2 / 2b, without a division (millidegrees, all terms times 2b; fits 32 bits):
    if (room * (2L * RELAY_BRAKE_DPS2) <= v * (int32_t)b->reaction * (2L * RELAY_BRAKE_DPS2) + 1000L * v * v) {
      return true;
    }
  }
  return false;
}

// How old a joint's angle is for the prediction: from its read, or from GO when it was read
// before (the joint stood still at PWM 0 until GO).
static uint32_t age(uint32_t now, uint8_t j) {
  uint32_t stamp = servo_bus_angle_stamp(j), started = relay_clock_started();
  return now - (ms_from(started, stamp) > 0 ? stamp : started);
}

static int32_t max3(int32_t a, int32_t b, int32_t c) { return a > b ? (a > c ? a : c) : (b > c ? b : c); }
static int32_t min3(int32_t a, int32_t b, int32_t c) { return a < b ? (a < c ? a : c) : (b < c ? b : c); }

// Joint j: in PLAY and DRIVE its readout with the speed measured and the speed its PWM gives, and its
// dead reckonings with their speeds (follow.h), the worst of them in each direction, until the next
// read and the stop's way to the servo. In TRACK the limit band (follow.h), where the model within
// its stated error and every reading put the joint at least, carried on every millisecond: until
// the stop's way (and the ms the tracker holds its model back), at the speed the model gives within
// its stated error or the measured one (the eq 17 line's speed of the PWM in force overrates the
// tracker's alternating PWMs).
static void believe(uint32_t now, uint8_t j, int16_t pwm, Belief *b) {
  int32_t a = servo_bus_angle(j) * 1000, v_pwm = limits_pwm_speed(pwm);
  bool tracking = relay_state() == STATE_TRACK;
  b->reaction = tracking ? RELAY_STOP_LATENCY_MS + 1 + follow_behind(now) : read_reaction(age(now, j));
  int32_t low = a, high = a, v_down = v_pwm, v_up = v_pwm;
  follow_estimate(j, b->reaction, &low, &high, &v_down, &v_up);
  b->up = tracking ? high : (a > high ? a : high);
  b->down = tracking ? low : (a < low ? a : low);
  b->v_up = tracking ? (v_up > measured[j] ? v_up : measured[j]) : max3(v_pwm, measured[j], v_up);
  b->v_down = tracking ? (v_down < measured[j] ? v_down : measured[j]) : min3(v_pwm, measured[j], v_down);
  b->drive = v_pwm > 0 ? 1 : (v_pwm < 0 ? -1 : 0);
}

// Nothing can carry joint j to a limit before its next check: it lies further from both than it
// can stop from in the longest reaction, at the top speed (in TRACK at the fastest its model or its
// readings allow), with room (a cheap test, so that the full one runs only near a limit: this runs
// every millisecond beside the tracker).
static bool far_from_limits(uint32_t now, uint8_t j) {
  int32_t a = servo_bus_angle(j), down = a, up = a;
  follow_bounds(j, &down, &up);   // (whole degrees, rounded outward)
  if (a < down) down = a;
  if (a > up) up = a;
  uint32_t reaction = age(now, j) + RELAY_POLL_MS + kCycleMs + RELAY_STOP_LATENCY_MS;
  if (reaction > 1000) reaction = 1000;
  int32_t v = follow_fastest(j), m = measured[j] < 0 ? -measured[j] : measured[j];
  if (v < 0 || v > RELAY_V_MAX_DPS) v = RELAY_V_MAX_DPS;   // (none in PLAY and DRIVE)
  if (m > v) v = m > RELAY_V_MAX_DPS ? RELAY_V_MAX_DPS : m;
  // (>> 9: twice v t at the most; x 11 >> 15: v^2 / 2979, more than v^2 / (2 x 1500))
  int32_t far = (int32_t)((v * reaction) >> 9) + ((v * v * 11) >> 15) + 1;
  return up + far < high[j] && down - far > low[j];
}

int16_t limits_measured_speed(uint8_t j) { return measured[j]; }

uint8_t limits_motion_problem(uint32_t now, const int16_t *pwm) {
  Belief b[RELAY_SERVO_COUNT];
  // A joint at PWM 0 is being stopped already: nothing sooner can be done for it.
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    if (!servo_bus_angle_known(j) || pwm[j] == 0 || far_from_limits(now, j)) continue;
    believe(now, j, pwm[j], &b[j]);
    if (passes(&b[j], low[j], high[j])) return j;
  }
  if (sum_on && servo_bus_angle_known(sum_a) && servo_bus_angle_known(sum_b) &&
      (pwm[sum_a] != 0 || pwm[sum_b] != 0)) {
    Belief s, x, y;
    believe(now, sum_a, pwm[sum_a], &x);
    believe(now, sum_b, pwm[sum_b], &y);
    s.up = x.up + y.up;
    s.down = x.down + y.down;
    s.v_up = x.v_up + y.v_up;
    s.v_down = x.v_down + y.v_down;
    s.reaction = x.reaction > y.reaction ? x.reaction : y.reaction;
    s.drive = x.drive == y.drive ? x.drive : (x.drive == 0 ? y.drive : (y.drive == 0 ? x.drive : 0));
    if (passes(&s, sum_low, sum_high)) return sum_b;
  }
  return kNoJoint;
}


// ---- a plan's segments: every peak inside the limits ----------------------------------------

static const real kTolerance = (real)RELAY_PEAK_TOLERANCE_MDEG / 1000;

static RelayState checking_in;   // the state the check began in

// Between the check's steps (it may take some 16 ms): the bus, the stop byte, and everything the
// main loop does every millisecond for safety (the readout's checks, the watchdog, the limits), so
// that none of them waits longer than the reaction time it assumes; true when the check must end
// (a stop is on its way, or a fault stopped the robot).
static bool serve() {
  if (realtime_service()) return true;
  uint32_t now = millis();
  follow_poll(now);
  safety_watch(now);
  return relay_state() != checking_in;
}

// True when the polynomial with Bernstein coefficients c[0..5] (over an interval of its segment)
// provably stays within [lo, hi]: its hull does, or each half's does, depth times over.
static bool hull_within(const real *c, real lo, real hi, uint8_t depth) {
  real top = c[0], bottom = c[0];
  for (uint8_t i = 1; i < 6; i++) {
    if (c[i] > top) top = c[i];
    if (c[i] < bottom) bottom = c[i];
  }
  if (bottom >= lo - kTolerance && top <= hi + kTolerance) return true;
  // an end itself outside (the polynomial passes there), or no depth left: refused
  if (depth == 0 || c[0] < lo - kTolerance || c[0] > hi + kTolerance || c[5] < lo - kTolerance ||
      c[5] > hi + kTolerance || serve()) {
    return false;
  }
  // de Casteljau at 1/2, in place: left collects the first half's coefficients, and what is left
  // in right at the end is the second half's
  real left[6], right[6];
  for (uint8_t i = 0; i < 6; i++) right[i] = c[i];
  for (uint8_t r = 0; r < 6; r++) {
    left[r] = right[0];
    for (uint8_t i = 0; i + r < 5; i++) right[i] = (right[i] + right[i + 1]) * (real)0.5;
  }
  return hull_within(left, lo, hi, depth - 1) && hull_within(right, lo, hi, depth - 1);
}

// Bernstein coefficients of the quintic b[0..5] (powers of tau) on [0, 1].
static void bernstein(const real *b, real *c) {
  static const uint8_t kBinomial[6][6] = {{1}, {1, 1}, {1, 2, 1}, {1, 3, 3, 1}, {1, 4, 6, 4, 1}, {1, 5, 10, 10, 5, 1}};
  for (uint8_t i = 0; i < 6; i++) {
    c[i] = 0;
    for (uint8_t k = 0; k <= i; k++) c[i] += b[k] * kBinomial[i][k] / kBinomial[5][k];
  }
}

uint8_t limits_segment_problem(const real (*b)[6]) {
  real c[6];
  checking_in = relay_state();
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    bernstein(b[j], c);
    if (!hull_within(c, low[j], high[j], RELAY_PEAK_DEPTH)) return j;
  }
  if (sum_on) {
    real sum[6];
    for (uint8_t k = 0; k < 6; k++) sum[k] = b[sum_a][k] + b[sum_b][k];
    bernstein(sum, c);
    if (!hull_within(c, sum_low, sum_high, RELAY_PEAK_DEPTH)) return sum_b;
  }
  return kNoJoint;
}
