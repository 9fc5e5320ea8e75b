// track_core.h: the on-board tracking controller's arithmetic (PROTOCOL.md "On-board tracking"),
// free of the board: it builds for the Mega and natively (arduino/sim/track_replay.cpp), so a test
// can hold it to its Python mirror, morolab/control/onboard.py, function for function.
//
// Per joint, a motor model stepped every millisecond carries an interval that holds the true
// angle; each readout cuts it. Each 10-ms tick turns the plan's velocity and the position error
// into a PWM (sigma-delta between levels), cuts the drive near the goal at the millisecond whose
// predicted coast rests on it, and tops up a joint that stopped short. Units: degrees, seconds
// (the model), milliseconds (the clock).

#ifndef TRACK_CORE_H
#define TRACK_CORE_H

#include <stdint.h>

#include "relay_config.h"

#ifndef TRACK_REAL
#define TRACK_REAL float   // the Mega's only float; the native replay can build with double
#endif
typedef TRACK_REAL real;

enum TrackJointState : uint8_t { JOINT_TRACK, JOINT_SETTLE, JOINT_PULSE, JOINT_DONE, JOINT_IDLE };

// The estimator counts in whole units (the Mega has no floating-point unit, and a float step of
// three joints every millisecond would take most of its time): angles in 1e-6 degree, speeds in
// 0.001 deg/s (one millisecond at speed v moves v angle units), the lags' gains in 1/2048.
static const int32_t kAngleUnit = 1000000L;
static const int32_t kSpeedUnit = 1000;
// Half a readout's cell: where the true angle may lie about a whole-degree reading of a servo that
// rounds its encoder's 4096 counts a turn, (0.5 + 180 / 4096) degrees.
static const int32_t kCellUnits = 543945L;

struct TrackModel {
  uint8_t pwm_min;
  real v_min, gain_forward, gain_reverse, tau_driver, tau_rotor, tau_coast, coast_decel;
  int16_t kd, kr, kc;   // 1 - exp(-1 ms / tau), in 1/2048
  int32_t coast_step;   // speed units shed per ms while coasting
  real half_per_decel;  // 1 / (2 coast_decel)
  real ratio_low, ratio_high;   // the feedforward's ratio stays within these (the stated error's reach)
};

struct TrackJoint {
  int32_t x, lo, hi;    // estimate and the interval that holds the true angle, angle units
  int32_t v, d, u;      // speed, driver state, steady speed of the PWM in force, speed units
  real goal, acc;       // goal angle (degrees); the sigma-delta's accumulator
  int16_t pwm;       // in force at the motor, as far as the model knows
  int16_t pwm_out;   // what this joint was last told
  uint32_t until;    // ms: the end of a top-up pulse
  uint32_t mono_ms;  // from then on the plan only heads for the goal
  uint8_t state, topups;
  // per direction (0 forward, 1 reverse): the model's travel and how far the readouts moved the
  // estimate on past it (angle units, positive where the motor ran further than its model)
  int32_t travel[2], gap[2];
  int8_t suspect;       // the last reading missed the interval above (+1) or below (-1); else 0
  uint16_t outliers;    // readings set aside as outliers (one that missed, and the next did not)
};

struct TrackSegment {
  uint16_t ms;
  uint8_t top;                    // the highest power with a coefficient other than 0
  uint8_t last;                   // the plan's last segment
  real b[RELAY_SERVO_COUNT][6];   // degrees, ascending powers of tau = t / ms
};

// The segments of one plan as the relay holds them: a ring of `capacity` slots whose `count`
// segments from `head` on start at `base_ms` of the plan (the ones before are passed and freed).
// The plan is `complete` once its last segment is in; until then `total_ms` is what is queued.
struct TrackPlan {
  TrackSegment *ring;
  uint8_t capacity, head, count;
  bool complete;
  uint32_t base_ms, total_ms;
};

// The i-th segment from the oldest one held.
TrackSegment *track_plan_at(const TrackPlan *plan, uint8_t i);

// A timed write the tick asks for: PWM `pwm` at `after` ms into the command window.
struct TrackWrite {
  uint8_t due;
  uint8_t after;
  int16_t pwm;
};

// ---- the model (one joint) ----
void track_model_set(TrackModel *m, uint8_t pwm_min, real v_min, real gain_forward, real gain_reverse,
                     real tau_driver, real tau_rotor, real tau_coast, real coast_decel, uint8_t error_percent);
real track_steady(const TrackModel *m, int16_t pwm);
int16_t track_level(const TrackModel *m, real speed, real *frac);
real track_rest(const TrackModel *m, real v, real d);

// ---- one joint's estimator ----
void track_joint_start(TrackJoint *j, int32_t readout, real goal, bool active, uint32_t mono_ms);
void track_joint_apply(TrackJoint *j, const TrackModel *m, int16_t pwm);
void track_joint_step(TrackJoint *j, const TrackModel *m);
void track_joint_observe(TrackJoint *j, int32_t readout, int32_t age_ms);
real track_joint_landing(const TrackJoint *j, const TrackModel *m);   // where it rests if it coasts now
real track_joint_angle(const TrackJoint *j);   // degrees
real track_joint_speed(const TrackJoint *j);   // deg/s
real track_joint_drive(const TrackJoint *j);   // deg/s
// How fast the motor runs against its model in direction sign (1 or -1), from the readouts so far.
real track_joint_ratio(const TrackJoint *j, const TrackModel *m, int8_t sign);

// ---- the plan ----
void track_reference(const TrackPlan *plan, real t_ms, real *q, real *v);

// ---- one move ----
struct TrackCore {
  const TrackModel *models;
  const TrackPlan *plan;
  real t_ref, rate;   // the plan's clock (ms) and its rate
  real q_mid[RELAY_SERVO_COUNT], v_mid[RELAY_SERVO_COUNT], v_lead[RELAY_SERVO_COUNT];   // the tick's reference
  TrackJoint joints[RELAY_SERVO_COUNT];
};

// A function the controller calls between the steps of its longer computations (a landing's
// prediction, a top-up's search): the firmware serves its bus there and acts on a stop; when it
// returns true (a stop is on its way) the computation ends at once, its result unused. None by
// default (the native replay).
void track_core_on_idle(bool (*hook)());

// A joint with mono_ms kTrackIdle is idle: its plan does not move it, and it coasts throughout.
static const uint32_t kTrackIdle = 0xFFFFFFFFUL;
void track_core_start(TrackCore *c, const TrackModel *models, const TrackPlan *plan, const real *goal,
                      const uint32_t *mono_ms, const int32_t *readout);
bool track_core_finished(const TrackCore *c);
// One tick at `now` ms: a PWM per joint for the window from now + RELAY_TRACK_COMMAND_DELAY_MS, and
// the timed writes within it; then the plan's clock moves on by one period. The tick in steps,
// so that the firmware can serve the bus in between: prepare (the reference, in three parts, ahead
// of the tick), begin (the clock's rate from the joints' lag), each joint's decision, end (the
// clock moves on); track_core_decide does them all.
static const uint8_t kPrepareParts = 3;
void track_core_prepare(TrackCore *c, uint8_t part);   // part 0 .. kPrepareParts - 1, in order
void track_core_begin_tick(TrackCore *c);
int16_t track_core_decide_joint(TrackCore *c, uint8_t joint, uint32_t now, TrackWrite *write);
void track_core_end_tick(TrackCore *c);
void track_core_decide(TrackCore *c, uint32_t now, int16_t *pwm, TrackWrite *writes);

#endif  // TRACK_CORE_H
