// follow.cpp: see follow.h.
//
// This runs every millisecond beside the tracker and the limit checks, so it divides nothing: a
// reckoning is kept as whole degrees and a remainder (angle units, within half a degree), moved on
// by its speed each millisecond.

#include "follow.h"

#include "limits.h"
#include "relay_state.h"
#include "servo_bus.h"
#include "track_core.h"

static const int32_t kUnit = kAngleUnit;   // angle units per degree (1e-6 degree)
static const int32_t kBandUnits = (int32_t)RELAY_FOLLOW_BAND_MDEG * 1000;

// An angle as whole degrees and a remainder in angle units, |rest| <= kUnit / 2.
struct Reckoned {
  int32_t deg, rest;
};

struct Reckoning {
  Reckoned s;             // the dead reckoning
  int32_t v;              // the model's speed in its last millisecond, speed units
  int32_t reading;        // the last reading looked at, whole degrees
  uint32_t stamp;         // and when it was read (millis())
  uint32_t over_since;    // the first reading of a disagreement still going on
  bool over;
  bool apart;             // the last reading disagreed with the dead reckoning (fault or not)
  // PLAY and DRIVE: the PWM whose slowest motor's speed (sure_v) the dead reckoning takes (0: none),
  // and a higher one it takes once that has held RELAY_FOLLOW_SURE_MS
  int16_t sure_pwm, pending_pwm;
  int32_t sure_v;
  uint32_t pending_since;
  // For the limit checks, the fast reckoning: anchored with s, carried on at the fastest speed the
  // joint may have (see fast_speed), so that a readout that sticks cannot hide a joint running on
  // toward its limit
  Reckoned fast;
  int32_t fast_v;
  // TRACK: the readout's travel against the model's over windows of RELAY_FOLLOW_WINDOW_MS (the
  // re-anchoring at each changed reading cannot see a model too slow for its motor)
  int32_t window_reading, window_travel;
  uint32_t window_stamp;
};

static Reckoning joints[RELAY_SERVO_COUNT];
static bool active;                 // the relay sets the PWMs, and the dead reckoning runs
static RelayState active_state;
static uint32_t carried_ms;         // the dead reckoning is carried up to this millis()
static uint8_t jumps, follows;      // servos to report

static int32_t abs32(int32_t x) { return x < 0 ? -x : x; }
// Speed units (0.001 deg/s) in deg/s, without a division: x 1049 / 2^20 is / 1000 within 0.05 %.
static int32_t dps(int32_t speed) { return (speed * 1049L) >> 20; }
static bool same_way(int32_t a, int32_t b) { return (a > 0 && b > 0) || (a < 0 && b < 0); }

// a moved on by units (at most a few degrees' worth), kept within the readings' reach.
static void move_on(Reckoned *a, int32_t units) {
  a->rest += units;
  while (a->rest > kUnit / 2) {
    a->rest -= kUnit;
    a->deg++;
  }
  while (a->rest < -kUnit / 2) {
    a->rest += kUnit;
    a->deg--;
  }
  if (a->deg > RELAY_READ_MAX || a->deg < -RELAY_READ_MAX) {
    a->deg = a->deg > 0 ? RELAY_READ_MAX : -RELAY_READ_MAX;
    a->rest = 0;
  }
}

static void anchor(Reckoned *a, int32_t degrees, int32_t units) {
  a->deg = degrees;
  a->rest = 0;
  move_on(a, units);
}

// ---- the plausibility gate (every reading, every state) ----------------------------------------

static bool plausible(uint8_t servo, int32_t angle) {
  if (!servo_bus_angle_known(servo)) return true;
  uint32_t dt = millis() - servo_bus_angle_stamp(servo);
  if (dt > 60000UL) return true;   // a minute apart: anything may have happened (and no sum can overflow)
  int32_t jump = abs32(angle - servo_bus_angle(servo));   // both within RELAY_READ_MAX: no overflow
  if (jump * 1000 <= RELAY_JUMP_BAND_MDEG + (int32_t)RELAY_JUMP_DPS * (int32_t)(dt + RELAY_JUMP_AGE_MS)) return true;
  jumps |= 1 << servo;
  return false;
}

// ---- the dead reckoning ------------------------------------------------------------------------

// PLAY and DRIVE: the slowest motor the relay allows turns, at a PWM of RELAY_FOLLOW_SURE_PWM or
// more held for RELAY_FOLLOW_SURE_MS, at RELAY_FOLLOW_SURE_PERCENT of the eq 17 line in its
// direction (speed units); at any other PWM it may stand still.
static int32_t sure_speed(int16_t pwm) {
  int16_t mag = pwm < 0 ? -pwm : pwm;
  if (mag < RELAY_FOLLOW_SURE_PWM) return 0;
  int32_t line = (RELAY_TRACK_SLOPE_MICRO / 1000) * mag + RELAY_TRACK_INTERCEPT_MICRO / 1000;   // 0.001 deg/s
  int32_t v = line / 100 * RELAY_FOLLOW_SURE_PERCENT;
  if (v > (int32_t)RELAY_V_MAX_DPS * 1000) v = (int32_t)RELAY_V_MAX_DPS * 1000;
  return pwm < 0 ? -v : v;
}

static void take_sure(Reckoning *r, int16_t pwm) {
  r->sure_pwm = pwm;
  r->sure_v = sure_speed(pwm);
}

// A new PWM for servo j: a lower one in the same direction is the slowest motor's at once, a higher
// one once it has held; another direction (or a PWM too low to be sure of) ends the sure motion.
static void on_pwm_sent(uint8_t servo, int16_t pwm, uint32_t at) {
  Reckoning *r = &joints[servo];
  bool sure = sure_speed(pwm) != 0;
  if (!sure || !same_way(pwm, r->sure_pwm)) {
    take_sure(r, 0);
    r->pending_pwm = sure ? pwm : 0;
    r->pending_since = at;
  } else if (abs32(pwm) <= abs32(r->sure_pwm)) {
    take_sure(r, pwm);
    r->pending_pwm = 0;
  } else if (r->pending_pwm == 0 || !same_way(pwm, r->pending_pwm) || abs32(pwm) < abs32(r->pending_pwm)) {
    r->pending_pwm = pwm;
    r->pending_since = at;
  }
}

void follow_begin() {
  servo_bus_on_reading(plausible);
  servo_bus_on_pwm_sent(on_pwm_sent);
  follow_clear();
}

void follow_clear() {
  active = false;
  jumps = follows = 0;
}

static void start(uint32_t now) {
  active = true;
  active_state = relay_state();
  carried_ms = now;
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    Reckoning *r = &joints[j];
    r->reading = servo_bus_angle(j);
    r->stamp = servo_bus_angle_stamp(j);
    anchor(&r->s, r->reading, 0);
    anchor(&r->fast, r->reading, 0);
    r->v = r->fast_v = 0;
    r->over = r->apart = false;
    take_sure(r, 0);
    r->pending_pwm = sure_speed(servo_bus_pwm(j)) ? servo_bus_pwm(j) : 0;
    r->pending_since = now;
    r->window_reading = r->reading;
    r->window_stamp = now;
    r->window_travel = 0;
  }
}

// v moved toward target by at most step (speed units).
static int32_t toward(int32_t v, int32_t target, int32_t step) {
  if (v > target) return v - step > target ? v - step : target;
  return v + step < target ? v + step : target;
}

// The speed (units) the eq 17 line (+5 %) gives servo j's PWM in force, worked out again only
// when that PWM changes.
static int32_t line_speed(uint8_t j) {
  static int16_t pwm[RELAY_SERVO_COUNT];
  static int32_t speed[RELAY_SERVO_COUNT];   // (PWM 0 gives 0: the cache starts right)
  int16_t now = servo_bus_pwm(j);
  if (now != pwm[j]) {
    pwm[j] = now;
    speed[j] = (int32_t)limits_pwm_speed(now) * 1000;
  }
  return speed[j];
}

// The fast reckoning's next speed: in TRACK the model's (the host's model is trusted, and it
// knows what the tracker's alternating PWMs make of the motor); in PLAY and DRIVE the fastest
// motor the limit checks allow (relay_config.h).
static int32_t fast_speed(const Reckoning *r, int16_t pwm, int32_t by_pwm, int32_t model_v) {
  int32_t v = r->fast_v;
  if (active_state == STATE_TRACK) return model_v;
  if (pwm == 0) return toward(v, 0, RELAY_FOLLOW_BRAKE_DPS2);
  if (by_pwm == 0 || (same_way(by_pwm, v) && abs32(v) > abs32(by_pwm))) {
    return toward(v, by_pwm, RELAY_FOLLOW_COAST_DPS2);
  }
  if (v != 0 && !same_way(by_pwm, v)) return toward(v, 0, RELAY_FOLLOW_REVERSE_DPS2);
  return by_pwm;
}

static void carry(const int32_t *speeds) {
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    Reckoning *r = &joints[j];
    r->v = speeds[j];
    move_on(&r->s, speeds[j]);
    if (active_state == STATE_TRACK) r->window_travel += speeds[j];   // (reset every window there)
    r->fast_v = fast_speed(r, servo_bus_pwm(j), line_speed(j), speeds[j]);
    move_on(&r->fast, r->fast_v);
  }
  carried_ms++;
}

void follow_carry(uint32_t ms, const int32_t *speeds) {
  if (active && active_state == STATE_TRACK && (int32_t)(ms - carried_ms) >= 0) carry(speeds);
}

// PLAY and DRIVE: the slowest motor's speeds, carried to now.
static void carry_slowest(uint32_t now) {
  int32_t speeds[RELAY_SERVO_COUNT];
  while ((int32_t)(now - carried_ms) > 0) {
    for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
      Reckoning *r = &joints[j];
      if (r->pending_pwm && (uint32_t)(carried_ms - r->pending_since) >= RELAY_FOLLOW_SURE_MS) {
        take_sure(r, r->pending_pwm);
        r->pending_pwm = 0;
      }
      speeds[j] = r->sure_v;
    }
    carry(speeds);
  }
}

// ---- the following error --------------------------------------------------------------------

// TRACK: over a window of readings, the readout's travel and the model's must agree within the
// band, half the model's travel and the speed's age allowance; true when they did not.
static bool window_disagrees(Reckoning *r, int32_t reading, uint32_t stamp, int32_t speed) {
  if ((uint32_t)(stamp - r->window_stamp) < RELAY_FOLLOW_WINDOW_MS) return false;
  int32_t degrees = reading - r->window_reading;
  if (degrees > 100 || degrees < -100) degrees = degrees > 0 ? 100 : -100;
  int32_t error = abs32(degrees * kUnit - r->window_travel);
  int32_t travel = abs32(r->window_travel);
  int32_t bound = kBandUnits + travel / 100 * RELAY_FOLLOW_MODEL_PERCENT + speed * RELAY_FOLLOW_AGE_MS;
  r->window_reading = reading;
  r->window_stamp = stamp;
  r->window_travel = 0;
  return error > bound;
}

static void check(uint8_t j) {
  Reckoning *r = &joints[j];
  uint32_t stamp = servo_bus_angle_stamp(j);
  if (stamp == r->stamp || !servo_bus_angle_known(j)) return;
  int32_t reading = servo_bus_angle(j);
  int32_t late = (int32_t)(carried_ms - stamp);   // ms the dead reckoning is past the reading
  if (late > 1000 || late < -1000) late = late > 0 ? 1000 : -1000;
  // the reading against the dead reckoning when it was read; whole degrees beyond 100 are far
  // past any bound, and cut there so that the sum fits 32 bits
  int32_t degrees = reading - r->s.deg;
  if (degrees > 100 || degrees < -100) degrees = degrees > 0 ? 100 : -100;
  int32_t error = degrees * kUnit - r->s.rest + r->v * late;
  // the speed the joint may have: its model's, or what the PWM in force gives by the eq 17 line
  int32_t by_pwm = line_speed(j);
  int32_t speed = abs32(r->v) > abs32(by_pwm) ? abs32(r->v) : abs32(by_pwm);
  int32_t bound = kBandUnits + speed * RELAY_FOLLOW_AGE_MS;
  // In TRACK the dead reckoning is the host's motor model, trusted both ways; in PLAY and DRIVE it
  // is the slowest motor's, and only a readout behind it (in its direction) disagrees.
  bool behind = (r->v > 0 && error < -bound) || (r->v < 0 && error > bound);
  bool ahead = (error > bound || error < -bound) && !behind;
  r->apart = behind || ahead;   // (a limit the reckonings see coming then is named a following error)
  if (active_state == STATE_TRACK && window_disagrees(r, reading, stamp, speed)) follows |= 1 << j;
  if (behind || (ahead && active_state == STATE_TRACK)) {
    if (!r->over) {
      r->over = true;
      r->over_since = stamp;
    } else if ((uint32_t)(stamp - r->over_since) >= RELAY_FOLLOW_MS) {
      follows |= 1 << j;
    }
  } else {
    r->over = false;
    // a reading that changed and agrees: both reckonings start from it; in PLAY and DRIVE (no model
    // of the motor) the fast one from every agreeing reading too while the PWM is below the sure
    // PWM, where the joint may creep at any pace (see relay_config.h)
    if (reading != r->reading) anchor(&r->s, reading, r->v * late);
    int16_t pwm = servo_bus_pwm(j);
    bool creeping = pwm < RELAY_FOLLOW_SURE_PWM && pwm > -RELAY_FOLLOW_SURE_PWM;
    if (reading != r->reading || (active_state != STATE_TRACK && creeping)) anchor(&r->fast, reading, r->fast_v * late);
  }
  r->reading = reading;
  r->stamp = stamp;
}

void follow_poll(uint32_t now) {
  bool driving = relay_driving();
  if (driving && (!active || relay_state() != active_state)) start(now);
  if (!driving) active = false;
  if (!active) return;
  if (active_state != STATE_TRACK) carry_slowest(now);
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) check(j);
}

bool follow_bounds(uint8_t j, int32_t *low, int32_t *high) {
  if (!active) return false;
  int32_t s = joints[j].s.deg, f = joints[j].fast.deg;
  *low = s < f ? s : f;
  *high = s > f ? s : f;
  return true;
}

bool follow_estimate(uint8_t j, int32_t *low, int32_t *high, int32_t *v_down, int32_t *v_up) {
  if (!follow_bounds(j, low, high)) return false;
  const Reckoning *r = &joints[j];
  int32_t v = dps(r->v), fv = dps(r->fast_v);
  *v_down = v < fv ? v : fv;
  *v_up = v > fv ? v : fv;
  return true;
}

bool follow_disagrees(uint8_t j) { return active && joints[j].apart; }

uint8_t follow_take_jumps() {
  uint8_t t = jumps;
  jumps = 0;
  return t;
}

uint8_t follow_take_follows() {
  uint8_t t = follows;
  follows = 0;
  return t;
}
