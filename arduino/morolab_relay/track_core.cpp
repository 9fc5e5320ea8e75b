// track_core.cpp: see track_core.h. Each function mirrors the one of the same name in
// morolab/control/onboard.py (MotorModel.steady, .level, rest, TrackJoint.step, .observe,
// TrackCore.decide ...); change them together.

#include "track_core.h"

#include <math.h>

static const real kDt = (real)0.001;        // the model's step, s
static const real kSlope = (real)RELAY_TRACK_SLOPE_MICRO / (real)1e6;
static const real kIntercept = (real)RELAY_TRACK_INTERCEPT_MICRO / (real)1e6;
static const real kKp = (real)RELAY_TRACK_KP_MILLI / (real)1000;
static const real kCutBand = (real)RELAY_TRACK_CUT_BAND_MDEG / (real)1000;
static const real kCutSpeed = (real)RELAY_TRACK_CUT_SPEED_PERCENT / (real)100;
static const real kTopupBand = (real)RELAY_TRACK_TOPUP_BAND_MDEG / (real)1000;
static const real kLagBand = (real)RELAY_TRACK_LAG_BAND_MDEG / (real)1000;
static const real kLagSpan = (real)RELAY_TRACK_LAG_SPAN_MDEG / (real)1000;
static const real kRestSpeed = (real)RELAY_TRACK_REST_SPEED_MDPS / (real)1000;
static const real kVMax = 300;
static const real kKnee = 2;
static const uint8_t kKneeLevels = 16;
// The middle of the command window, ms after the decision.
static const real kAheadMs = RELAY_TRACK_COMMAND_DELAY_MS + (real)RELAY_TRACK_PERIOD_MS / 2;

// exp(-k / kKnee) for k = 0 .. kKneeLevels - 1: the knee's term, without an exp() per call.
static real knee_table[kKneeLevels];
static bool knee_ready;

static bool (*idle_hook)();   // called between the long computations' steps (the firmware serves its bus)

void track_core_on_idle(bool (*hook)()) { idle_hook = hook; }

// True when the computation must end now: a stop is on its way (the firmware's hook says so).
static bool interrupted() { return idle_hook && idle_hook(); }

static real absr(real x) { return x < 0 ? -x : x; }
static real minr(real a, real b) { return a < b ? a : b; }
static real maxr(real a, real b) { return a > b ? a : b; }

static int16_t lag_gain(real tau) { return (int16_t)floor(2048 * (1 - exp(-kDt / tau)) + (real)0.5); }

// ---- the model ------------------------------------------------------------------------------

void track_model_set(TrackModel *m, uint8_t pwm_min, real v_min, real gain_forward, real gain_reverse,
                     real tau_driver, real tau_rotor, real tau_coast, real coast_decel, uint8_t error_percent) {
  m->pwm_min = pwm_min;
  m->v_min = v_min;
  m->gain_forward = gain_forward;
  m->gain_reverse = gain_reverse;
  m->tau_driver = tau_driver;
  m->tau_rotor = tau_rotor;
  m->tau_coast = tau_coast;
  m->coast_decel = coast_decel;
  if (!knee_ready) {
    for (uint8_t k = 0; k < kKneeLevels; k++) knee_table[k] = exp(-(real)k / kKnee);
    knee_ready = true;
  }
  m->coast_step = (int32_t)coast_decel;
  m->half_per_decel = 1 / (2 * coast_decel);
  m->kd = lag_gain(tau_driver);
  m->kr = lag_gain(tau_rotor);
  m->kc = lag_gain(tau_coast);
  real reach = RELAY_TRACK_RATIO_ERRORS * ((real)error_percent / 100);
  m->ratio_low = maxr(1 - reach, (real)RELAY_TRACK_RATIO_MIN_PERCENT / 100);
  m->ratio_high = minr(1 + reach, (real)RELAY_TRACK_RATIO_MAX_PERCENT / 100);
}

real track_steady(const TrackModel *m, int16_t pwm) {
  int16_t mag = pwm < 0 ? -pwm : pwm;
  if (mag < m->pwm_min) return 0;
  real shortfall = kSlope * m->pwm_min + kIntercept - m->v_min;
  int16_t above = mag - m->pwm_min;
  real knee = above < kKneeLevels ? knee_table[above] : 0;
  real speed = kSlope * mag + kIntercept - shortfall * knee;
  speed = minr(speed * (pwm < 0 ? m->gain_reverse : m->gain_forward), kVMax);
  return pwm < 0 ? -speed : speed;
}

int16_t track_level(const TrackModel *m, real speed, real *frac) {
  bool negative = speed < 0;
  real s = minr(absr(speed), 2 * kVMax);   // any speed a plan asks for fits the arithmetic below
  real gain = negative ? m->gain_reverse : m->gain_forward;
  int16_t k = (int16_t)((s / gain - kIntercept) / kSlope);
  if (k < m->pwm_min) k = m->pwm_min;
  if (k > 254) k = 254;
  int16_t sign = negative ? -1 : 1;
  real low = absr(track_steady(m, sign * k));
  while (k > m->pwm_min && low > s) {
    k--;
    low = absr(track_steady(m, sign * k));
  }
  real high = absr(track_steady(m, sign * (k + 1)));
  while (k < 254 && high <= s) {
    k++;
    low = high;
    high = absr(track_steady(m, sign * (k + 1)));
  }
  *frac = high <= low ? 0 : minr(1, maxr(0, (s - low) / (high - low)));
  return k;
}

real track_rest(const TrackModel *m, real v, real d) {
  real s = absr(v);
  real knee = m->coast_decel * m->tau_coast;
  real coast = s <= knee ? s * m->tau_coast : (s * s - knee * knee) * m->half_per_decel + knee * m->tau_coast;
  return d * m->tau_driver + (v >= 0 ? coast : -coast);
}

// ---- one joint's estimator (whole units) ------------------------------------------------------

static const uint8_t kGainBits = 11;
static const int32_t kAStep = 3000;        // 3000 deg/s^2 for 1 ms, in speed units
static const int32_t kStopStep = 1500;     // PWM 0 brakes at 1500 deg/s^2
static const int32_t kDoubtQ16 = (int32_t)RELAY_TRACK_SPEED_DOUBT_PERCENT * 65536L / 100;
static const int32_t kDriftUnits = RELAY_TRACK_DRIFT_MDPS;   // deg/s x 1 ms in 1e-6 degree

static int32_t gain(int32_t x, int16_t k) { return (x * k + (1L << (kGainBits - 1))) >> kGainBits; }
static int32_t abs32(int32_t x) { return x < 0 ? -x : x; }
static const int32_t kAdaptSpeed = RELAY_TRACK_ADAPT_SPEED_MDPS;   // speed units
static const int32_t kAdaptUnits = (int32_t)RELAY_TRACK_ADAPT_TRAVEL_MDEG * 1000;
static const int32_t kForgetUnits = (int32_t)RELAY_TRACK_FORGET_TRAVEL_MDEG * 1000;
// Half a reading's cell widened by the noise the estimator expects of it (RELAY_TRACK_READ_NOISE).
static const int32_t kReadUnits = kCellUnits + (int32_t)RELAY_TRACK_READ_NOISE_MDEG * 1000;

void track_joint_start(TrackJoint *j, int32_t readout, real goal, bool active, uint32_t mono_ms) {
  j->x = readout * kAngleUnit;
  j->lo = j->x - kReadUnits;
  j->hi = j->x + kReadUnits;
  j->suspect = 0;
  j->outliers = 0;
  j->v = j->d = j->u = 0;
  j->pwm = j->pwm_out = 0;
  j->goal = goal;
  j->mono_ms = mono_ms;
  j->state = active ? JOINT_TRACK : JOINT_IDLE;
  j->acc = 0;
  j->topups = 0;
  j->until = 0;
  for (uint8_t k = 0; k < 2; k++) j->travel[k] = j->gap[k] = 0;
}

// (Multiplying by the reciprocals: a float division costs the AVR three multiplications.)
real track_joint_angle(const TrackJoint *j) { return (real)j->x * ((real)1 / kAngleUnit); }
real track_joint_speed(const TrackJoint *j) { return (real)j->v * ((real)1 / kSpeedUnit); }
real track_joint_drive(const TrackJoint *j) { return (real)j->d * ((real)1 / kSpeedUnit); }

void track_joint_apply(TrackJoint *j, const TrackModel *m, int16_t pwm) {
  j->pwm = pwm;
  j->u = (int32_t)floor(track_steady(m, pwm) * kSpeedUnit + (real)0.5);
}

void track_joint_step(TrackJoint *j, const TrackModel *m) {
  int32_t v = j->v, d = j->d, nv;
  if (j->pwm == 0) {   // PWM 0 brakes
    d = 0;
    nv = v >= 0 ? v - (v < kStopStep ? v : kStopStep) : v + (-v < kStopStep ? -v : kStopStep);
  } else {
    d += gain(j->u - d, m->kd);
    bool slowing = ((d >= 0 && v >= 0) || (d <= 0 && v <= 0)) && abs32(d) < abs32(v);   // as coasting()
    int32_t lim = slowing ? m->coast_step : kAStep;
    int32_t dv = gain(d - v, slowing ? m->kc : m->kr);
    nv = v + (dv < -lim ? -lim : (dv > lim ? lim : dv));
  }
  int32_t move = (v + nv) >> 1;
  int32_t doubt = ((abs32(nv) * kDoubtQ16) >> 16) + kDriftUnits;
  j->x += move;
  j->lo += move - doubt;
  j->hi += move + doubt;
  j->v = nv;
  j->d = d;
  if (move != 0) {
    uint8_t k = move < 0;
    j->travel[k] += abs32(move);
    if (j->travel[k] > kForgetUnits) {   // the ratio follows the recent travel
      j->travel[k] /= 2;
      j->gap[k] /= 2;
    }
  }
}

real track_joint_ratio(const TrackJoint *j, const TrackModel *m, int8_t sign) {
  uint8_t k = sign < 0;
  int32_t travel = j->travel[k] > kAdaptUnits ? j->travel[k] : kAdaptUnits;
  return minr(maxr(1 + (real)j->gap[k] / (real)travel, m->ratio_low), m->ratio_high);
}

// A prediction's copy runs r times the model's speed, drive and steady speed.
static void scale(TrackJoint *j, real r) {
  j->v = (int32_t)floor(j->v * r + (real)0.5);
  j->d = (int32_t)floor(j->d * r + (real)0.5);
  j->u = (int32_t)floor(j->u * r + (real)0.5);
}

void track_joint_observe(TrackJoint *j, int32_t readout, int32_t age_ms) {
  int32_t shift = j->v * age_ms;
  int32_t low = readout * kAngleUnit - kReadUnits + shift, high = readout * kAngleUnit + kReadUnits + shift;
  int32_t lo = j->lo > low ? j->lo : low, hi = j->hi < high ? j->hi : high;
  if (lo > hi) {
    int8_t side = j->hi < low ? 1 : -1;
    // ahead of a moving model is where a motor faster than its model shows: believed at once;
    // elsewhere a reading is an outlier unless the next one misses on the same side too
    bool ahead = abs32(j->v) > kAdaptSpeed && (j->v > 0 ? 1 : -1) == side;
    bool confirmed = j->suspect == side;
    if (!ahead && !confirmed) {
      j->suspect = side;
      if (j->outliers < 0xFFFF) j->outliers++;
      return;
    }
    if (confirmed && j->outliers) j->outliers--;   // it was not one: the joint is where the two say
    int32_t reach = abs32(j->v) * ((confirmed ? 2 : 1) * RELAY_TRACK_PERIOD_MS) + kAngleUnit / 20;
    if (j->hi < low) {
      lo = low;
      hi = high < low + reach ? high : low + reach;
    } else {
      lo = low > high - reach ? low : high - reach;
      hi = high;
    }
  }
  j->suspect = 0;
  int32_t before = j->x;
  j->lo = lo;
  j->hi = hi;
  j->x = lo + ((hi - lo) >> 1);   // (lo + hi) >> 1, which could overflow near the readings' reach
  if (abs32(j->v) > kAdaptSpeed) {   // the readout's say on the model's speed
    uint8_t k = j->v < 0;
    // (64 bits: a reading at the far end of the readout's reach moves the estimate by up to 4200 deg)
    int64_t gap = (int64_t)j->gap[k] + (k ? (int64_t)before - j->x : (int64_t)j->x - before);
    j->gap[k] = (int32_t)(gap < -j->travel[k] ? -j->travel[k] : (gap > j->travel[k] ? j->travel[k] : gap));
  }
}

// ---- the plan -------------------------------------------------------------------------------

TrackSegment *track_plan_at(const TrackPlan *plan, uint8_t i) {
  uint16_t k = (uint16_t)plan->head + i;
  return &plan->ring[k >= plan->capacity ? k - plan->capacity : k];
}

// (The segments already passed start the plan's time at base_ms: t_ms - base_ms is what
// subtracting each passed segment's ms in turn gives, exactly, as the mirror does.)
void track_reference(const TrackPlan *plan, real t_ms, real *q, real *v) {
  real t = maxr(0, t_ms - (real)plan->base_ms);
  uint8_t i = 0;
  const TrackSegment *segment = track_plan_at(plan, 0);
  while (i + 1 < plan->count && t >= segment->ms) {
    t -= segment->ms;
    segment = track_plan_at(plan, ++i);
  }
  real T = segment->ms;
  real per_T = 1 / T;
  real tau = minr(t * per_T, 1);
  uint8_t top = segment->top;
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    const real *b = segment->b[j];
    real qj = b[top], vj = 0;   // Horner's rule for the polynomial and its derivative at once
    for (int8_t k = top - 1; k >= 0; k--) {
      vj = vj * tau + qj;
      qj = qj * tau + b[k];
    }
    q[j] = qj;
    v[j] = vj * 1000 * per_T;
  }
}

// ---- one move -------------------------------------------------------------------------------

void track_core_start(TrackCore *c, const TrackModel *models, const TrackPlan *plan, const real *goal,
                      const uint32_t *mono_ms, const int32_t *readout) {
  c->models = models;
  c->plan = plan;
  c->t_ref = 0;
  c->rate = 1;
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    bool active = mono_ms[j] != kTrackIdle;
    track_joint_start(&c->joints[j], readout[j], goal[j], active, active ? mono_ms[j] : 0);
  }
}

bool track_core_finished(const TrackCore *c) {
  if (!c->plan->complete || c->t_ref < (real)c->plan->total_ms) return false;
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    if (c->joints[j].state != JOINT_DONE && c->joints[j].state != JOINT_IDLE) return false;
  }
  return true;
}

// The PWM for speed (deg/s) by a sigma-delta between the neighbouring levels.
static int16_t level(TrackJoint *j, const TrackModel *m, real speed, real direction) {
  int16_t sign = (speed > 0 || (speed == 0 && direction > 0)) ? 1 : -1;
  real floor_speed = absr(track_steady(m, sign * m->pwm_min));
  real s = absr(speed), frac;
  int16_t low, high;
  if (s < floor_speed) {
    low = RELAY_TRACK_COAST_PWM;
    high = m->pwm_min;
    frac = s / floor_speed;
  } else {
    low = track_level(m, sign * s, &frac);
    high = low + 1;
  }
  j->acc += frac;
  if (j->acc >= (real)0.5) {
    j->acc -= 1;
    return sign * high;
  }
  return sign * low;
}

static bool coasting(const TrackJoint *j) {
  int32_t d = j->d, v = j->v;
  return ((d >= 0 && v >= 0) || (d <= 0 && v <= 0)) && abs32(d) < abs32(v);
}

// Where a joint comes to rest if its drive drops into the dead band now, degrees: the model is
// stepped while the drive still outruns the rotor or the coast is limited by its deceleration
// (at most RELAY_TRACK_LANDING_STEPS ms), then track_rest closes the last part.
real track_joint_landing(const TrackJoint *joint, const TrackModel *m) {
  TrackJoint j = *joint;
  track_joint_apply(&j, m, RELAY_TRACK_COAST_PWM);
  real knee = m->coast_decel * m->tau_coast * kSpeedUnit;
  for (uint8_t i = 0; i < RELAY_TRACK_LANDING_STEPS; i++) {
    if (coasting(&j) && (real)abs32(j.v) <= knee) break;
    if ((i & 3) == 3 && interrupted()) break;   // (a stop is looked for every few steps: see cut())
    track_joint_step(&j, m);
  }
  return track_joint_angle(&j) + track_rest(m, track_joint_speed(&j), track_joint_drive(&j));
}

// Near the goal: true when the drive is cut (now, or by the timed write), with the window's PWM.
static bool cut(TrackJoint *j, const TrackModel *m, const TrackJoint *ahead, int16_t *pwm, real t_ref,
                real direction, TrackWrite *write) {
  real x = track_joint_angle(j), v = track_joint_speed(j);
  real near = absr(v) * (real)0.08 + v * v * ((real)1 / 500) + (real)0.6;
  if (t_ref < (real)j->mono_ms || absr(j->goal - x) >= near) return false;
  real r = track_joint_ratio(j, m, j->v >= 0 ? 1 : -1);   // the coast starts at the speed the readouts found
  TrackJoint now = *ahead;
  scale(&now, r);
  real rest_now = track_joint_landing(&now, m);
  TrackJoint later = *ahead;
  track_joint_apply(&later, m, *pwm);
  scale(&later, r);
  for (uint8_t i = 0; i < RELAY_TRACK_PERIOD_MS; i++) {
    if ((i & 3) == 3 && interrupted()) return false;   // a stop: the move ends, nothing is cut
    track_joint_step(&later, m);
  }
  real rest_later = track_joint_landing(&later, m);
  real short_now = direction * (j->goal - rest_now);
  real short_later = direction * (j->goal - rest_later);
  real floor_speed = absr(track_steady(m, (int16_t)direction * m->pwm_min));
  if (absr(v) > kCutSpeed * floor_speed && short_later > -kCutBand) return false;   // still fast
  if (short_now <= kCutBand) {
    j->state = JOINT_SETTLE;
    *pwm = RELAY_TRACK_COAST_PWM;
    return true;
  }
  if (short_later <= kCutBand) {
    j->state = JOINT_SETTLE;
    real span = short_now - short_later;
    int16_t ms = span > 0 ? (int16_t)floor(RELAY_TRACK_PERIOD_MS * short_now / span + (real)0.5) : RELAY_TRACK_PERIOD_MS;
    if (ms < 1) ms = 1;
    if (ms > RELAY_TRACK_PERIOD_MS) ms = RELAY_TRACK_PERIOD_MS;
    write->due = 1;
    write->after = (uint8_t)ms;
    write->pwm = RELAY_TRACK_COAST_PWM;
    return true;
  }
  return false;
}

// A joint at rest away from its goal: the floor pulse whose predicted rest is nearest the goal.
static int16_t top_up(TrackJoint *j, const TrackModel *m, const TrackJoint *ahead, uint32_t now, TrackWrite *write) {
  if (absr(track_joint_speed(j)) > kRestSpeed || absr(track_joint_drive(j)) > kRestSpeed) return RELAY_TRACK_COAST_PWM;
  real error = j->goal - track_joint_angle(j);
  if (absr(error) <= kTopupBand || j->topups >= RELAY_TRACK_MAX_TOPUPS) {
    j->state = JOINT_DONE;
    return RELAY_TRACK_COAST_PWM;
  }
  int16_t sign = error > 0 ? 1 : -1;
  TrackJoint pulse = *ahead;
  track_joint_apply(&pulse, m, sign * m->pwm_min);
  scale(&pulse, track_joint_ratio(j, m, (int8_t)sign));
  uint8_t best_ms = 0;
  real best = absr(error);
  for (uint8_t ms = 1; ms <= RELAY_TRACK_MAX_PULSE_MS; ms++) {
    track_joint_step(&pulse, m);
    if (ms % RELAY_TRACK_PULSE_STEP_MS) continue;
    if (interrupted()) break;
    real landing = track_joint_landing(&pulse, m);
    real miss = absr(j->goal - landing);
    if (miss < best - (real)1e-3) {
      best_ms = ms;
      best = miss;
    }
    if (sign * (j->goal - landing) < 0) break;
  }
  if (best_ms == 0) {
    j->state = JOINT_DONE;
    return RELAY_TRACK_COAST_PWM;
  }
  j->topups++;
  j->state = JOINT_PULSE;
  j->until = now + RELAY_TRACK_COMMAND_DELAY_MS + best_ms;
  write->due = 1;
  write->after = best_ms;
  write->pwm = RELAY_TRACK_COAST_PWM;
  return sign * m->pwm_min;
}

int16_t track_core_decide_joint(TrackCore *c, uint8_t index, uint32_t now, TrackWrite *write) {
  TrackJoint *j = &c->joints[index];
  const TrackModel *m = &c->models[index];
  write->due = 0;
  real direction = j->goal - track_joint_angle(j) >= 0 ? 1 : -1;
  TrackJoint ahead = *j;   // where the joint will be when the command acts
  ahead.x += j->v * RELAY_TRACK_COMMAND_DELAY_MS;
  int16_t pwm = RELAY_TRACK_COAST_PWM;
  bool over = c->plan->complete && c->t_ref >= (real)c->plan->total_ms;
  if (j->state == JOINT_TRACK && over && c->t_ref >= (real)j->mono_ms && absr(track_joint_speed(j)) <= kRestSpeed &&
      absr(track_joint_drive(j)) <= kRestSpeed) {
    // The plan is over (past the joint's last reversal too, where the cut may act) and the joint
    // at rest by its model: the bounded top-ups finish it. Left
    // tracking, a noisy readout that flips the estimate's cell would keep it hunting about its
    // goal with floor pulses, for as long as the cut's chance takes (FAULT LATE on an honest move).
    j->state = JOINT_SETTLE;
  }
  if (j->state == JOINT_TRACK) {
    real x_mid = track_joint_angle(&ahead) + track_joint_speed(&ahead) * ((real)RELAY_TRACK_PERIOD_MS / 2000);
    real wanted = c->v_lead[index] * c->rate + kKp * (c->q_mid[index] - x_mid);
    int8_t sign = (wanted > 0 || (wanted == 0 && direction > 0)) ? 1 : -1;
    pwm = level(j, m, wanted / track_joint_ratio(j, m, sign), direction);
    cut(j, m, &ahead, &pwm, c->t_ref, direction, write);
  } else if (j->state == JOINT_PULSE && now + RELAY_TRACK_COMMAND_DELAY_MS < j->until) {
    pwm = j->pwm_out;   // the pulse runs on into this window; its end is a timed write
  } else {
    if (j->state == JOINT_PULSE) j->state = JOINT_SETTLE;
    if (j->state == JOINT_SETTLE && over) {
      pwm = top_up(j, m, &ahead, now, write);
    }
  }
  j->pwm_out = pwm;
  return pwm;
}

// The reference at the next tick's window: its middle, at the rate of the tick before (as
// TrackCore.decide in the mirror), evaluated ahead of the tick, while the bus is busy.
void track_core_prepare(TrackCore *c, uint8_t part) {
  real mid = c->t_ref + kAheadMs * c->rate;
  real unused[RELAY_SERVO_COUNT], v_slow[RELAY_SERVO_COUNT];
  if (part == 0) {
    track_reference(c->plan, mid, c->q_mid, c->v_mid);
  } else if (part == 1) {
    track_reference(c->plan, mid + RELAY_TRACK_LEAD_MS * c->rate, unused, c->v_lead);
  } else {   // slowing down, a joint coasts: its lag is the longer one
    track_reference(c->plan, mid + RELAY_TRACK_LEAD_COAST_MS * c->rate, unused, v_slow);
    for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
      if (absr(v_slow[j]) < absr(c->v_lead[j])) c->v_lead[j] = v_slow[j];
    }
  }
}

void track_core_begin_tick(TrackCore *c) {
  real lag = 0;
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    const TrackJoint *tj = &c->joints[j];
    if (tj->state == JOINT_TRACK && c->v_mid[j] != 0) {
      real x_mid = track_joint_angle(tj) + track_joint_speed(tj) * (kAheadMs * ((real)1 / 1000));
      lag = maxr(lag, (c->v_mid[j] > 0 ? 1 : -1) * (c->q_mid[j] - x_mid));
    }
  }
  c->rate = minr(1, maxr((real)0.1, 1 - (lag - kLagBand) / kLagSpan));
}

void track_core_end_tick(TrackCore *c) {
  c->t_ref = minr((real)c->plan->total_ms, c->t_ref + RELAY_TRACK_PERIOD_MS * c->rate);
}

void track_core_decide(TrackCore *c, uint32_t now, int16_t *pwm, TrackWrite *writes) {
  for (uint8_t part = 0; part < kPrepareParts; part++) track_core_prepare(c, part);
  track_core_begin_tick(c);
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) pwm[j] = track_core_decide_joint(c, j, now, &writes[j]);
  track_core_end_tick(c);
}
