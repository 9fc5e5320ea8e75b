// follow.cpp: see follow.h.
//
// This runs every millisecond beside the tracker and the limit checks, so it divides nothing: a
// reckoning is kept as whole degrees and a remainder (angle units, within half a degree), moved on
// by its speed each millisecond.

#include "follow.h"
#include "elapsed.h"

#include "limits.h"
#include "relay_state.h"
#include "servo_bus.h"
#include "track_core.h"
#include "tracker.h"

static const int32_t kUnit = kAngleUnit;   // angle units per degree (1e-6 degree)
static const int32_t kBandUnits = (int32_t)RELAY_FOLLOW_BAND_MDEG * 1000;
static const int32_t kBandDeg = RELAY_FOLLOW_BAND_MDEG / 1000;
// The doubt an honest model gathers every millisecond: RELAY_FOLLOW_MODEL_PERCENT of its speed (in
// 1/65536) and the drift (angle units per ms are 0.001 deg/s).
static const int32_t kDoubtQ16 = (int32_t)RELAY_FOLLOW_MODEL_PERCENT * 65536L / 100;
static const int32_t kDriftUnits = RELAY_FOLLOW_DRIFT_MDPS;
// What one honest reading may be off by (half of what two may be, RELAY_JUMP_BAND_MDEG), angle units
// and millidegrees; how old it may be, and how far a model a quarter off lags or leads its motor, ms.
static const int32_t kReadingUnits = (int32_t)RELAY_JUMP_BAND_MDEG / 2 * 1000;
static const int32_t kAgeMs = RELAY_JUMP_AGE_MS;
static const int32_t kLagMs = RELAY_FOLLOW_AGE_MS - RELAY_JUMP_AGE_MS;

// An angle as whole degrees and a remainder in angle units, |rest| <= kUnit / 2.
struct Reckoned {
  int32_t deg, rest;
};

struct Reckoning {
  // The dead reckoning since its anchor (TRACK: the host's model, from RUN; PLAY and DRIVE: the
  // slowest motor the relay allows, from where its sure motion began), never pulled back by a
  // reading that agrees with it: a readout that lies a little at every reading cannot drag it along
  // (PLAY and DRIVE: a reading ahead of the slowest motor moves it on, as it is only a least travel)
  Reckoned s;
  int32_t v;              // the model's speed in its last millisecond, speed units
  // TRACK: where the joint may be, as offsets from the dead reckoning (angle units, within
  // kBandMax), each widened every millisecond by the doubt its model gathers. The following band
  // (what any honest model may be off by) is narrowed by every reading that falls in it and left as
  // it was by one that does not (a disagreement); the limit band (the model's own stated error,
  // MOT) is where the joint at least is, either way, by the model or the readings, and every
  // reading's cell narrows it (so it may be empty: readout and model disagree)
  int32_t follow_low, follow_high, limit_low, limit_high;
  int32_t error_q16;      // the model's stated error, in 1/65536 of its speed
  int32_t follow_q16;     // the following band's doubt: what any honest model, or this one, may be off
  int32_t u;              // the steady speed of the PWM in force (the model's), speed units
  int32_t fastest;        // the fastest it may turn: the model's speed or u, the larger, within its error
  int16_t rotor_gain;     // the model's rotor lag: the part of the way to u its speed goes in 1 ms, 1/2048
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
  uint32_t sure_since;    // when the hold of the sure motion in force began
  // a drive paused by a PWM too low to be sure of (a rest between pulses, or a stop and a new
  // motion): its PWM (0: none), when its hold began and when it paused
  int16_t paused_pwm;
  uint32_t paused_since, paused_at;
  bool resumed;           // the pending drive is a paused one resumed: the dead reckoning goes on
  // PLAY and DRIVE: no reading taken in this motion yet (the relay reads the servos only while
  // something moves, so the angle a motion starts from may be the last one of the motion before)
  bool unread;
  int16_t pwm_seen;       // the PWM last sent on the bus,
  uint32_t pwm_since;     // and when it was first sent
  // PLAY and DRIVE, for the limit checks, the fast reckoning: carried on at the fastest speed the
  // joint may have (see fast_speed), pulled back toward the readings only by one that brings news
  // (hold_lead), so that a readout that sticks cannot hide a joint running on toward its limit
  // (TRACK: the dead reckoning itself)
  Reckoned fast;
  int32_t fast_v;
  // The news: the furthest reading the fast reckoning's way (mark_way) since it began to go that
  // way, and the drive since a reading last went past it: the travel of the PWMs' eq 17 speeds
  // (net, angle units, up > 0, within kBandMax), what the fastest motor would have gone
  int32_t mark, net;
  int32_t sure_net;       // the same, of the PWMs every servo turns at (RELAY_FOLLOW_CREEP_PWM or more)
  int8_t mark_way;
  bool news_since_drive;  // a reading brought news since the PWM last began to drive
  bool drove;             // the PWM drove (its line speed not 0) in the last millisecond
  // PLAY and DRIVE, the direction that counts: once the PWM drives one way (back_dir) and no joint
  // can still turn the other way (way_v), no honest joint goes back past the furthest reading since
  // (back, whole degrees) until a PWM drives it the other way; at rest (PWM 0 and the fastest
  // motor stopped) it stays put
  int8_t back_dir;
  int32_t back;
  // PLAY and DRIVE: the fastest the joint may be turning up [0] and down [1] (speed units, >= 0):
  // rising toward what the PWM gives that way no faster than any servo accelerates, and the other
  // way shedding speed no faster than the slowest servo (see bound_ways).
  int32_t way_v[2];
  bool resting;
  // TRACK: the readout's travel against the model's over windows of RELAY_FOLLOW_WINDOW_MS (a
  // disagreement late in a long move, where the doubt has grown, is still seen)
  int32_t window_reading, window_travel;
  uint32_t window_stamp;
};

static Reckoning joints[RELAY_SERVO_COUNT];
static bool active;                 // the relay sets the PWMs, and the dead reckoning runs
static RelayState active_state;
static uint32_t carried_ms;         // the dead reckoning is carried up to this millis()
static uint8_t jumps, follows;      // servos to report
static bool moved;                  // the reckonings hold a motion (PLAY or DRIVE) that ended
static uint32_t idle_since;         // at this millis()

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

// The bands' offsets from the dead reckoning reach at most this far (angle units): past any bound.
static const int32_t kBandMax = 100L * kAngleUnit;

static int32_t clip_band(int32_t x) { return x > kBandMax ? kBandMax : (x < -kBandMax ? -kBandMax : x); }

// The dead reckoning moved by `offset` units, in millidegrees, without a division (x * 1049 / 2^20
// is x / 1000 within 0.05 %; the shifts keep it within 32 bits).
static int32_t mdeg(const Reckoned *s, int32_t offset) {
  return s->deg * 1000 + ((((s->rest + offset) >> 10) * 1049L) >> 10);
}

// ... and in whole degrees, rounded outward by `way` (1 up, -1 down), with three to spare for the
// cheap test that uses it (x >> 20 is x / 1048576, nearer s than x / 1e6 by under 5 %: within the
// three degrees to 60 deg from the dead reckoning, and the outward side for an edge beyond the dead
// reckoning the way it bounds).
static int32_t whole(const Reckoned *s, int32_t offset, int8_t way) {
  return s->deg + ((s->rest + offset) >> 20) + (way > 0 ? 3 : -3);
}

// ---- the plausibility gate (every reading, every state) ----------------------------------------

static bool plausible(uint8_t servo, int32_t angle) {
  if (!servo_bus_angle_known(servo)) return true;
  int32_t dt = ms_from(servo_bus_angle_stamp(servo), millis());
  if (dt > 60000L) return true;   // a minute apart: anything may have happened (and no sum can overflow)
  if (dt < 0) dt = 0;
  int32_t jump = abs32(angle - servo_bus_angle(servo));   // both within RELAY_READ_MAX: no overflow
  if (jump * 1000 <= RELAY_JUMP_BAND_MDEG + (int32_t)RELAY_JUMP_DPS * (dt + RELAY_JUMP_AGE_MS)) return true;
  jumps |= 1 << servo;
  return false;
}

// ---- the dead reckoning ------------------------------------------------------------------------

// PLAY and DRIVE: the slowest motor the relay allows turns, at a PWM of RELAY_FOLLOW_SURE_PWM or
// more held for RELAY_FOLLOW_SURE_MS, at RELAY_FOLLOW_SURE_PERCENT of the eq 17 line in its
// direction (speed units), and at RELAY_FOLLOW_CREEP_PWM or more at RELAY_FOLLOW_CREEP_DPS; at
// any lower PWM it may stand still.
static int32_t sure_speed(int16_t pwm) {
  int16_t mag = pwm < 0 ? -pwm : pwm;
  if (mag < RELAY_FOLLOW_CREEP_PWM) return 0;
  if (mag < RELAY_FOLLOW_SURE_PWM) return pwm < 0 ? -RELAY_FOLLOW_CREEP_DPS * 1000L : RELAY_FOLLOW_CREEP_DPS * 1000L;
  int32_t line = (RELAY_TRACK_SLOPE_MICRO / 1000) * mag + RELAY_TRACK_INTERCEPT_MICRO / 1000;   // 0.001 deg/s
  int32_t v = line / 100 * RELAY_FOLLOW_SURE_PERCENT;
  if (v > (int32_t)RELAY_V_MAX_DPS * 1000) v = (int32_t)RELAY_V_MAX_DPS * 1000;
  return pwm < 0 ? -v : v;
}

static void take_sure(Reckoning *r, int16_t pwm) {
  r->sure_pwm = pwm;
  r->sure_v = sure_speed(pwm);
}

// A drive in direction of pwm, paused at `at`, whose hold began at `since`.
static void pause(Reckoning *r, int16_t pwm, uint32_t since, uint32_t at) {
  r->paused_pwm = pwm;
  r->paused_since = since;
  r->paused_at = at;
}

// A PWM no higher than the paused drive's, the same way, at `at`: the drive goes on, its hold
// counting the time it drove less RELAY_FOLLOW_PAUSE_COST times the pause (so a drive of pulses
// with short rests between is sure of, as a steady one is); false if there is no such drive.
static bool resume(Reckoning *r, int16_t pwm, uint32_t at) {
  int16_t paused = r->paused_pwm;
  r->paused_pwm = 0;
  if (paused == 0 || !same_way(pwm, paused) || abs32(pwm) > abs32(paused)) return false;
  int32_t gap = ms_from(r->paused_at, at);
  if (gap < 0 || gap > RELAY_FOLLOW_SURE_MS) return false;
  // (a hold counts at most twice RELAY_FOLLOW_SURE_MS: a pause of 30 ms at PWM 30 may all but stop
  // the slowest motor, which then regains its speed within 150 ms, some 4 deg behind its reckoning,
  // inside the band; a drive of seconds paused for 150 ms began afresh)
  uint32_t began = ms_passed(r->paused_since, r->paused_at, 2 * RELAY_FOLLOW_SURE_MS)
                       ? r->paused_at - 2 * RELAY_FOLLOW_SURE_MS : r->paused_since;
  uint32_t since = began + (uint32_t)(gap * RELAY_FOLLOW_PAUSE_COST);
  r->pending_pwm = pwm;
  r->pending_since = ms_from(since, at) < 0 ? at : since;   // (never later than a fresh start)
  r->resumed = true;
  return true;
}

// A PWM sent to servo j (every setpoint sends it again, however long it has held): a lower one in
// the direction of the sure motion is the slowest motor's at once; a higher one, or one in another
// direction, waits until it has held RELAY_FOLLOW_SURE_MS, from the first time it was sent (a
// lower one in the same direction takes the place of the one waiting, and its time: the drive has
// been at least that since); a PWM too low to be sure of ends the sure motion.
static void on_pwm_sent(uint8_t servo, int16_t pwm, uint32_t at) {
  Reckoning *r = &joints[servo];
  if (pwm != r->pwm_seen) {
    r->pwm_seen = pwm;
    r->pwm_since = at;
  }
  if (sure_speed(pwm) == 0) {
    if (r->sure_pwm != 0) pause(r, r->sure_pwm, r->sure_since, at);
    else if (r->pending_pwm != 0) pause(r, r->pending_pwm, r->pending_since, at);
    take_sure(r, 0);
    r->pending_pwm = 0;
    return;
  }
  if (r->sure_pwm == 0 && r->pending_pwm == 0 && resume(r, pwm, at)) return;
  if (same_way(pwm, r->sure_pwm) && abs32(pwm) <= abs32(r->sure_pwm)) {
    take_sure(r, pwm);
    r->pending_pwm = 0;
    return;
  }
  if (!same_way(pwm, r->sure_pwm)) take_sure(r, 0);
  if (r->pending_pwm == 0 || !same_way(pwm, r->pending_pwm)) {
    r->pending_pwm = pwm;
    r->pending_since = at;
    r->resumed = false;
  } else if (abs32(pwm) < abs32(r->pending_pwm)) {
    r->pending_pwm = pwm;
  }
}

void follow_begin() {
  servo_bus_on_reading(plausible);
  servo_bus_on_pwm_sent(on_pwm_sent);
  follow_clear();
}

void follow_clear() {
  active = false;
  moved = false;
  jumps = follows = 0;
}

// v moved toward target by at most step (speed units).
static int32_t toward(int32_t v, int32_t target, int32_t step) {
  if (v > target) return v - step > target ? v - step : target;
  return v + step < target ? v + step : target;
}

// How fast the fastest joint may shed speed against PWM `pwm`: braking at 0, only coasting at a PWM
// some servo's dead band holds (below RELAY_FOLLOW_CREEP_PWM), reversing beyond.
static int32_t shed_rate(int16_t pwm) {
  int16_t mag = pwm < 0 ? -pwm : pwm;
  if (pwm == 0) return RELAY_FOLLOW_BRAKE_DPS2;
  return mag < RELAY_FOLLOW_CREEP_PWM ? RELAY_FOLLOW_COAST_DPS2 : RELAY_FOLLOW_REVERSE_DPS2;
}

// The travel (angle units, signed) of a joint at speed v braking at RELAY_FOLLOW_BRAKE_DPS2 for ms
// milliseconds (at most 1000: 330 deg/s stops within 330; the sums fit 32 bits).
static int32_t braking(int32_t v, int32_t ms) {
  int32_t speed = abs32(v);
  int32_t n = speed / RELAY_FOLLOW_BRAKE_DPS2 + 1;
  if (n > ms) n = ms;
  int32_t travel = n * speed - (int32_t)RELAY_FOLLOW_BRAKE_DPS2 * (n * (n + 1) / 2);
  if (travel < 0) travel = 0;
  return v < 0 ? -travel : travel;
}

// Joint r's reckonings, news and disagreement begin afresh at `reading`.
static void afresh(Reckoning *r, int32_t reading) {
  anchor(&r->s, reading, 0);
  anchor(&r->fast, reading, 0);
  r->over = false;
  r->mark = reading;
  r->net = r->sure_net = 0;
  r->mark_way = 0;
  r->news_since_drive = false;
}

static void start(uint32_t now) {
  // A joint may still be moving from the motion before (a stop, or a play that ended, and at once
  // a new one): the fast reckoning goes on from its speed then, braked as PWM 0 brakes over the
  // time between, so that no check takes a joint still braking for one at rest, or turned the new
  // way. (It began at rest: a stop and at once PWM the other way was FAULT FOLLOW 42 ms later.)
  // The fast reckoning's place and its news go on from the motion before too, however long ago,
  // for a joint whose readout has not moved since by more than the band: a readout that stuck then
  // may be stuck still, and a host that began a new motion every few degrees (or stopped and went
  // on) had the fast reckoning start afresh at the stuck reading each time (238 deg past the limit
  // in 60 DRIVEs of 45 ms). It moves on by the braking the joint may have coasted in between. So
  // does the dead reckoning, the slowest motor's least travel, with its disagreement if one goes
  // on, and its drive, paused (see resume): a readout that shows a fifth of the travel was never
  // behind it by more than a pulse's worth when each new motion began it afresh at the reading.
  uint32_t gap = active ? 0 : now - idle_since;   // (unsigned: a gap of 49 days is not a small one)
  bool after_play = active_state != STATE_TRACK && relay_state() != STATE_TRACK && (active || moved);
  bool carry_on = after_play && (active || gap < 1000);
  int32_t braked = carry_on ? (int32_t)gap * (int32_t)RELAY_FOLLOW_BRAKE_DPS2 : 0;
  int32_t coast_ms = gap < 1000 ? (int32_t)gap : 1000;
  active = true;
  active_state = relay_state();
  carried_ms = now;
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    Reckoning *r = &joints[j];
    int32_t reading = servo_bus_angle(j);
    bool same_place = after_play && abs32(reading - r->reading) <= kBandDeg;
    // (the fast reckoning's lead only where PWMs every servo turns at drove it further than the
    // band since the last news: a joint held at a PWM inside its own dead band stands, honestly,
    // and carried on from motion to motion its reckoning's lead had added up to FAULT LIMIT on a
    // joint standing 100 deg inside its limit)
    bool lead_on = same_place && abs32(r->sure_net) > kBandUnits;
    r->reading = reading;
    r->stamp = servo_bus_angle_stamp(j);
    if (!same_place) {
      afresh(r, reading);
    } else if (lead_on) {
      move_on(&r->fast, braking(r->fast_v, coast_ms));
    } else {
      anchor(&r->fast, reading, 0);
    }
    r->fast_v = carry_on ? toward(r->fast_v, 0, braked) : 0;
    for (uint8_t k = 0; k < 2; k++) r->way_v[k] = carry_on ? toward(r->way_v[k], 0, braked) : 0;
    r->drove = false;
    r->v = r->u = r->fastest = 0;
    r->apart = false;
    // the following band: wherever an honest reading may put the joint; the limit band: the start
    // reading's cell (the joint has stood still before RUN)
    r->follow_low = -kReadingUnits;
    r->follow_high = kReadingUnits;
    r->limit_low = -kCellUnits;
    r->limit_high = kCellUnits;
    r->error_q16 = (int32_t)tracker_model_error(j) * 65536L / 100;
    r->follow_q16 = r->error_q16 > kDoubtQ16 ? r->error_q16 : kDoubtQ16;   // (a model is held to no less than it states)
    r->rotor_gain = tracker_model_rotor_gain(j);
    r->back_dir = 0;
    r->resting = false;
    r->unread = relay_state() != STATE_TRACK;
    // the slowest motor: after a PLAY or DRIVE its drive goes on (a sure motion the new one cuts
    // short pauses now, and a paused drive resumes: see resume; a hold begun by a PWM sent since
    // keeps its time); else its hold starts now
    int16_t pwm = servo_bus_pwm(j);
    if (after_play) {
      if (r->sure_pwm != 0) {
        pause(r, r->sure_pwm, r->sure_since, now);
        take_sure(r, 0);
        r->pending_pwm = 0;
      }
      if (r->pending_pwm == 0 && sure_speed(pwm) != 0 && !resume(r, pwm, now)) {
        r->pending_pwm = pwm;
        r->pending_since = now;
        r->resumed = false;
      }
    } else {
      take_sure(r, 0);
      r->paused_pwm = 0;
      r->pending_pwm = sure_speed(pwm) ? pwm : 0;
      r->pending_since = now;
      r->resumed = false;
    }
    r->window_reading = r->reading;
    r->window_stamp = now;
    r->window_travel = 0;
  }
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
  if (v != 0 && !same_way(by_pwm, v)) return toward(v, 0, shed_rate(pwm));
  return by_pwm;
}

// PLAY and DRIVE: the fastest joint j may be turning each way (way_v), carried on a millisecond:
// driven that way, toward what the PWM gives, rising at RELAY_FOLLOW_ACCEL_DPS2 (no servo is
// faster: a one-tick blip the other way does not hold the direction check off for long) or
// coasting down to it; the other way at shed_rate (coasting while no PWM drives either way). (The fast reckoning's sign is no such bound: a PWM's instant answer after a
// short pulse one way left it "up" for 145 ms while a joint ran down fast under the next PWM.)
static void bound_ways(Reckoning *r, int16_t pwm, int32_t by_pwm) {
  int32_t shed = shed_rate(pwm);
  for (uint8_t k = 0; k < 2; k++) {
    int32_t drive = k ? -by_pwm : by_pwm;   // > 0: the PWM drives this way
    int32_t *w = &r->way_v[k];
    if (drive > 0) {
      *w = toward(*w, drive, *w > drive ? RELAY_FOLLOW_COAST_DPS2 : RELAY_FOLLOW_ACCEL_DPS2);
    } else {
      *w = toward(*w, 0, drive < 0 || pwm == 0 ? shed : RELAY_FOLLOW_COAST_DPS2);
    }
  }
}

static int8_t sign(int32_t x) { return x > 0 ? 1 : (x < 0 ? -1 : 0); }

// PLAY and DRIVE: the direction the PWM drives joint j (by_pwm: its line speed), and whether no
// joint can still be turning the other way (then even the slowest-braking joint has turned): from
// then on, until the PWM drives it the other way, the furthest reading that way is where it cannot
// honestly go back past.
static void follow_direction(uint8_t j, Reckoning *r, int16_t pwm, int32_t by_pwm) {
  int8_t d = sign(by_pwm);
  // (a PWM of 0, or one too low to drive the same way, keeps the direction: no honest joint turns
  // back while it coasts or stands, and a drive of pulses with rests between is checked across its
  // pulses; any PWM the other way ends it, even one inside every dead band)
  int8_t raw = sign(pwm);
  if ((d != 0 && d != r->back_dir) || (raw != 0 && raw != r->back_dir)) r->back_dir = 0;
  if (d != 0 && r->back_dir == 0 && !r->unread && r->way_v[d > 0 ? 1 : 0] == 0) {
    r->back_dir = d;
    r->back = servo_bus_angle(j);
  }
}

// The doubt a model gathers in a millisecond at speed v: q16 of its speed (fits 32 bits to 9000 deg/s
// and a doubt of 100 %).
static int32_t doubt(int32_t v, int32_t q16) { return ((abs32(v) >> 8) * q16) >> 8; }

// TRACK: a band (offsets from the dead reckoning, which the model's speed carries on) widened.
static void widen(int32_t *low, int32_t *high, int32_t by) {
  *low = clip_band(*low - by);
  *high = clip_band(*high + by);
}

static void carry(const int32_t *speeds, const int32_t *steady) {
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    Reckoning *r = &joints[j];
    int32_t v = speeds[j];
    r->v = v;
    move_on(&r->s, v);
    if (active_state == STATE_TRACK) {
      r->u = steady[j];
      r->window_travel += v;   // (reset every window)
      widen(&r->follow_low, &r->follow_high, doubt(v, r->follow_q16) + kDriftUnits);   // (any honest model)
      widen(&r->limit_low, &r->limit_high, doubt(v, r->error_q16));                // (this one: at rest, exact)
      int32_t most = abs32(v) > abs32(steady[j]) ? abs32(v) : abs32(steady[j]);
      r->fastest = most + doubt(most, r->error_q16);
    } else {   // (in TRACK the limit band serves the limit checks: no fast reckoning)
      int32_t by_pwm = line_speed(j);
      int16_t pwm = servo_bus_pwm(j);
      r->fast_v = fast_speed(r, pwm, by_pwm, v);
      move_on(&r->fast, r->fast_v);
      bound_ways(r, pwm, by_pwm);
      follow_direction(j, r, pwm, by_pwm);
      r->net = clip_band(r->net + by_pwm);
      if (pwm >= RELAY_FOLLOW_CREEP_PWM || pwm <= -RELAY_FOLLOW_CREEP_PWM) r->sure_net = clip_band(r->sure_net + by_pwm);
      if (by_pwm != 0 && !r->drove) r->news_since_drive = false;
      r->drove = by_pwm != 0;
    }
  }
  carried_ms++;
}

void follow_carry(uint32_t ms, const int32_t *speeds, const int32_t *steady) {
  if (active && active_state == STATE_TRACK && ms_passed(carried_ms, ms, 0)) carry(speeds, steady);
}

// PLAY and DRIVE: the slowest motor's speeds, carried to now.
static void carry_slowest(uint32_t now) {
  int32_t speeds[RELAY_SERVO_COUNT];
  while (ms_from(carried_ms, now) > 0) {
    for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
      Reckoning *r = &joints[j];
      if (r->pending_pwm && ms_passed(r->pending_since, carried_ms, RELAY_FOLLOW_SURE_MS)) {
        // a sure motion begins: the slowest motor from where the joint was last read (while the
        // motion lasts, a reading can only move it on, never back), or from where it stood when a
        // drive paused and now resumes (a readout that lags it must not pull it back at each rest)
        if (r->sure_pwm == 0 && !r->resumed) anchor(&r->s, servo_bus_angle(j), 0);
        r->resumed = false;
        r->sure_since = r->pending_since;
        take_sure(r, r->pending_pwm);
        r->pending_pwm = 0;
      }
      speeds[j] = r->sure_v;
    }
    carry(speeds, speeds);
  }
}

// ---- the following error --------------------------------------------------------------------

// TRACK: over a window of readings, the readout's travel and the model's must agree within the
// band, the speed's age allowance and, when both go the same way, RELAY_FOLLOW_MODEL_PERCENT of the
// model's travel (readout and model going opposite ways is a disagreement once beyond the band and
// the age allowance); true when they did not.
static bool window_disagrees(Reckoning *r, int32_t reading, uint32_t stamp, int32_t speed) {
  if (!ms_passed(r->window_stamp, stamp, RELAY_FOLLOW_WINDOW_MS)) return false;
  int32_t degrees = reading - r->window_reading;
  if (degrees > 100 || degrees < -100) degrees = degrees > 0 ? 100 : -100;
  int32_t error = abs32(degrees * kUnit - r->window_travel);
  int32_t bound = kBandUnits + speed * RELAY_FOLLOW_AGE_MS;
  if (sign(degrees) != -sign(r->window_travel)) bound += (abs32(r->window_travel) >> 16) * r->follow_q16;
  r->window_reading = reading;
  r->window_stamp = stamp;
  r->window_travel = 0;
  return error > bound;
}

// PLAY and DRIVE: the reading against the slowest motor, the direction of the drive and a joint at
// rest; 1: it disagrees (for a while, it is a fault), 2: it went back against the drive (a fault
// at once), 0: it agrees.
static uint8_t drive_disagrees(uint8_t j, Reckoning *r, int32_t reading, int32_t error) {
  int32_t allowance = kBandUnits + abs32(r->v) * RELAY_FOLLOW_AGE_MS;   // an old reading: the joint was behind
  bool behind = (r->v > 0 && error < -allowance) || (r->v < 0 && error > allowance);
  // back past the furthest reading since, by more than the band and what readings of different
  // ages may differ by at the speed its readings measure that way (whole degrees, cut at 100 to
  // fit; not the speed the PWM may give: a motor wired in reverse runs the other way at it)
  int32_t back = (reading - r->back) * r->back_dir;
  int32_t cut = back < -100 ? -100 : (back > 100 ? 100 : back);
  int32_t way = (int32_t)limits_measured_speed(j) * r->back_dir;   // deg/s
  int32_t turned = kBandUnits + (way > 0 ? way : 0) * 1000L * kAgeMs;
  if (r->back_dir != 0 && cut * kUnit < -turned) return 2;
  if (back > 0) r->back = reading;   // (a ratchet: a joint driven one way never comes back)
  bool held = r->resting && servo_bus_pwm(j) == 0;   // (a perturbed motor may creep at PWM 6 or 7)
  if (held && (error > kBandUnits || error < -kBandUnits)) return 1;
  return behind ? 1 : 0;
}

// PLAY and DRIVE: the fastest motor has stopped with the PWM in the dead band: every honest joint
// has stopped too, and the dead reckoning starts again from where it stands (at PWM 0 it stays
// there), and so does the fast reckoning if the readout moved while the PWM last drove. If it did
// not, the fast reckoning stays where it stopped, the furthest the joint may have gone (a readout
// stuck under drive pulses with rests between would otherwise hide each pulse's travel).
static void rest(uint8_t j, Reckoning *r, int32_t reading) {
  bool resting = r->fast_v == 0 && line_speed(j) == 0;
  if (resting && !r->resting) {
    anchor(&r->s, reading, 0);
    if (r->news_since_drive) anchor(&r->fast, reading, 0);
  }
  r->resting = resting;
}

// PLAY and DRIVE: the fast reckoning, while it moves, never trails the reading (as it was when
// read), and a reading pulls it back to lead by at most what it covers in RELAY_FOLLOW_LEAD_MS at
// its speed once the PWM in force has held RELAY_FOLLOW_SURE_MS (before, the fastest motor's instant
// answer to a new PWM says nothing of the readout): the slack an honest slower motor builds up does
// not grow unbounded. But only a reading that brings news of the joint, one past the furthest yet
// the way the reckoning goes, pulls it back once the PWMs since the last news have driven the
// fastest motor further than the band that way: then a reading that repeats, or flickers about a
// value, may come from a readout that stuck while the joint ran on as fast as the reckoning allows.
// (When every reading pulled it back, a readout stuck under a drive of short pulses hid 280 deg of
// travel from the limit checks; when any PWM against the reckoning let them, a dither of 20 ms at 30
// and 10 ms at -12 or -6 hid 110-160 deg.) A drive that nets no further than the band, a host's
// loop dithering about a goal whose joint may stand, lets any reading pull it back.
static void hold_lead(Reckoning *r, int32_t reading, int32_t late) {
  int32_t lead_ms = ms_passed(r->pwm_since, carried_ms, RELAY_FOLLOW_SURE_MS) ? RELAY_FOLLOW_LEAD_MS : 0;
  int32_t degrees = reading - r->fast.deg;
  if (degrees > 100 || degrees < -100) degrees = degrees > 0 ? 100 : -100;
  int32_t behind = degrees * kUnit - r->fast.rest + r->fast_v * late;   // > 0: the reading is above it
  int32_t lead = r->fast_v >= 0 ? -behind : behind;                       // how far it leads, its way
  int8_t way = sign(r->fast_v);
  if (way != r->mark_way) {   // (the furthest the new way starts from the last reading)
    r->mark_way = way;
    r->mark = r->reading;
  }
  bool news = way != 0 && (reading - r->mark) * way > 0;
  if (news) {
    r->mark = reading;
    r->net = r->sure_net = 0;
    r->news_since_drive = true;
  }
  int8_t drive = way != 0 ? way : sign(r->net);
  if ((news || r->net * drive <= kBandUnits) && lead > abs32(r->fast_v) * lead_ms) {
    anchor(&r->fast, reading, r->fast_v * (late + lead_ms));
  } else if (lead < 0 && r->fast_v != 0) {
    anchor(&r->fast, reading, r->fast_v * late);
  }
}

// TRACK: where a reading puts the joint now, `at` units from the dead reckoning (the reading brought
// on by the model's travel since it was read): its cell, widened by what an honest reading may be
// off, the lag of a model a quarter off and, the way the joint moves, the reading's age. It narrows
// the limit band to where they overlap (or past, as the worse of the two each way), and the
// following band if they overlap; true when they do (the reading agrees with the model).
static bool narrow(Reckoning *r, int32_t at) {
  int32_t reach = kReadingUnits + abs32(r->v) * kLagMs;
  int32_t from = at - reach - (r->v < 0 ? -r->v * kAgeMs : 0);
  int32_t to = at + reach + (r->v > 0 ? r->v * kAgeMs : 0);
  if (from > r->limit_low) r->limit_low = from;
  if (to < r->limit_high) r->limit_high = to;
  if (to < r->follow_low || from > r->follow_high) return false;
  if (from > r->follow_low) r->follow_low = from;
  if (to < r->follow_high) r->follow_high = to;
  return true;
}

static void check(uint8_t j) {
  Reckoning *r = &joints[j];
  uint32_t stamp = servo_bus_angle_stamp(j);
  if (stamp == r->stamp || !servo_bus_angle_known(j)) return;
  int32_t reading = servo_bus_angle(j);
  bool tracking = active_state == STATE_TRACK;
  if (r->unread) {
    // the motion's first reading: a joint that moved by more than the band since the last one (a
    // stop's coasting, a hand) begins afresh here; the direction check arms from here (from the
    // angle before, a joint that had coasted 17 deg on after a FAULT LIMIT was FAULT FOLLOW as soon
    // as it was backed off)
    r->unread = false;
    if (abs32(reading - r->reading) > kBandDeg) afresh(r, reading);
  }
  if (!tracking) rest(j, r, reading);
  int32_t late = ms_from(stamp, carried_ms);   // ms the dead reckoning is past the reading
  if (late > 1000 || late < -1000) late = late > 0 ? 1000 : -1000;
  // the reading against the dead reckoning when it was read; whole degrees beyond 100 are far
  // past any bound, and cut there so that the sum fits 32 bits
  int32_t degrees = reading - r->s.deg;
  if (degrees > 100 || degrees < -100) degrees = degrees > 0 ? 100 : -100;
  int32_t error = degrees * kUnit - r->s.rest + r->v * late;
  // the speed the joint may have: its model's, or what the PWM in force gives by the eq 17 line
  int32_t by_pwm = line_speed(j);
  int32_t speed = abs32(r->v) > abs32(by_pwm) ? abs32(r->v) : abs32(by_pwm);
  uint8_t apart;
  if (tracking) {
    apart = !narrow(r, error);
    if (window_disagrees(r, reading, stamp, speed)) apart = 2;
  } else {
    apart = drive_disagrees(j, r, reading, error);
    // the slowest motor is what the joint did at least: a reading ahead of it moves it on (a
    // ratchet: a readout that lags or under-reads cannot pull it back, only leave it ahead)
    if (!apart && ((r->v > 0 && error > 0) || (r->v < 0 && error < 0))) anchor(&r->s, reading, r->v * late);
    hold_lead(r, reading, late);
  }
  r->apart = apart != 0;   // (a limit the reckonings see coming then is named a following error)
  if (apart == 2) follows |= 1 << j;
  if (apart) {
    if (!r->over) {
      r->over = true;
      r->over_since = stamp;
    } else if (ms_passed(r->over_since, stamp, RELAY_FOLLOW_MS)) {
      follows |= 1 << j;
    }
  } else {
    r->over = false;
  }
  r->reading = reading;
  r->stamp = stamp;
}

void follow_poll(uint32_t now) {
  bool driving = relay_driving();
  if (relay_state() == STATE_MOVE) moved = false;   // (a MOVE between: the next motion begins afresh)
  if (driving && (!active || relay_state() != active_state)) start(now);
  if (!driving && active) {
    active = false;
    moved = true;   // (start() carries nothing from TRACK)
    idle_since = now;
  }
  if (!active) return;
  if (active_state != STATE_TRACK) carry_slowest(now);
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) check(j);
}

bool follow_bounds(uint8_t j, int32_t *low, int32_t *high) {
  if (!active) return false;
  const Reckoning *r = &joints[j];
  if (active_state == STATE_TRACK) {   // where the limit band puts the joint at least, each way
    *low = whole(&r->s, r->limit_high, -1);
    *high = whole(&r->s, r->limit_low, 1);
    return true;
  }
  int32_t s = r->s.deg, f = r->fast.deg;
  *low = s < f ? s : f;
  *high = s > f ? s : f;
  return true;
}

uint32_t follow_behind(uint32_t now) {
  return active && active_state == STATE_TRACK && ms_from(carried_ms, now) > 0 ? now - carried_ms : 0;
}

// TRACK: the fastest joint j may turn (speed units, signed: `way` 1 up, -1 down; 0 if it turns the
// other way) within reaction_ms with the PWM in force: its model's speed, or the speed it reaches
// on its way to the PWM's steady speed (each millisecond the rotor's gain of the rest of the way),
// with the model's stated error.
static int32_t track_speed(const Reckoning *r, uint32_t reaction_ms, int8_t way) {
  int32_t v = r->v * way, u = r->u * way;
  if (u > v) {
    int32_t part = (int32_t)r->rotor_gain * (int32_t)(reaction_ms > 100 ? 100 : reaction_ms);   // 1/2048
    v += part >= 2048 ? u - v : (((u - v) >> 3) * part) >> 8;   // (fits 32 bits to 8000 deg/s)
  }
  if (v < 0) v = 0;
  return v + doubt(v, r->error_q16);
}

int32_t follow_fastest(uint8_t j) {
  if (!active || active_state != STATE_TRACK) return -1;
  return dps(joints[j].fastest) + 1;
}

bool follow_estimate(uint8_t j, uint32_t reaction_ms, int32_t *low, int32_t *high, int32_t *v_down, int32_t *v_up) {
  if (!active) return false;
  const Reckoning *r = &joints[j];
  if (active_state == STATE_TRACK) {
    *low = mdeg(&r->s, r->limit_high);   // the least it is at going down,
    *high = mdeg(&r->s, r->limit_low);   // and going up
    *v_up = dps(track_speed(r, reaction_ms, 1)) + 1;      // (rounded up)
    *v_down = -dps(track_speed(r, reaction_ms, -1)) - 1;
    return true;
  }
  int32_t s = r->s.deg, f = r->fast.deg;
  *low = (s < f ? s : f) * 1000;
  *high = (s > f ? s : f) * 1000;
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
