/*
 * sim_servo.h: one emulated Makeblock Smart Servo of the relay harness: its dynamics (the step of
 * morolab.sim.sim_backend.SimBackend, 1 ms) and its angle readout, each with the faults a test can
 * inject (a blocked shaft, a motor wired in reverse; a readout that glitches once, is offset,
 * sticks, lags, drifts, under- or over-reads its travel, or is noisy).
 *
 * A fault acts within a window of simulated time: from <= t < until (until < 0: for ever).
 */

#ifndef SIM_SERVO_H
#define SIM_SERVO_H

#include <stdint.h>

/* The fields of morolab.sim.servo.ServoDynamics, in the order --servo gives them. */
#define SERVO_FIELDS(X)                                                                      \
  X(pwm_min) X(v_min) X(slope) X(intercept) X(knee_pwm) X(v_max) X(gain)                     \
  X(reverse_gain) X(tau_driver) X(tau_rotor) X(tau_coast) X(a_max) X(coast_decel)             \
  X(stop_decel) X(regulator_gain) X(arrive_band) X(brake_decel) X(counts_per_rev)

typedef struct {
#define X(name) double name;
  SERVO_FIELDS(X)
#undef X
} servo_params_t;

extern const char *const servo_field_names[];
extern const int servo_field_count;

#define SERVO_HISTORY_MS 256   /* how far back a lagging readout can look */

typedef struct {
  long long from_us, until_us;
} sim_window_t;

typedef struct {
  servo_params_t p;
  double kd, km, kc, amax, dmax, brake, stop;
  double pos, vel, drive, target_speed, goal, set_speed;
  int pwm, mode;
  double history[SERVO_HISTORY_MS];   /* the true angle at each of the last milliseconds */
  long long steps;
  /* injected faults */
  sim_window_t blocked, stuck, lagging, offset, drifting, scaled, reversed;
  int lag_ms, stuck_known;
  int32_t stuck_value;
  double offset_deg;
  double drift_dps;                   /* a drifting readout: this many deg/s off since the window opened */
  double scale;                       /* a readout that shows this fraction of the travel since the */
  double scale_base;                  /* window opened (from the true angle then) */
  int scale_known;
  sim_window_t miscounting;           /* a readout that miscounts at speed: of the travel made */
  double miscount_k[2];               /* while faster than miscount_dps, forward [0] and reverse [1], */
  double miscount_dps;                /* it shows k times; what it got wrong stays after the window */
  double miscounted;                  /* (degrees the readout is off by, so far) */
  int wired_reversed;                 /* this step: the motor turns against its PWM */
  long long glitch_us;                /* the first reading at or after it answers glitch_angle */
  int32_t glitch_angle;
  int glitch_pending;
  double noise_sd;                    /* honest readout noise: degrees before the rounding, */
  int age_fixed_ms;                   /* a reading this old (the bus and the servo's latency) */
  int age_max_ms;                     /* and up to this much older, */
  int outlier_permille;               /* and now and then a reading a degree off */
} servo_t;

void servo_defaults(servo_params_t *p, int j);
void servo_prepare(servo_t *s, double start_deg);
/* The servo stands still at deg, at PWM 0, with no fault injected (a test's fresh start). */
void servo_place(servo_t *s, double deg);
void servo_set_pwm(servo_t *s, int pwm);
void servo_move_to(servo_t *s, int32_t angle, int rpm);
void servo_step(servo_t *s, long long t_us);
/* What the servo answers to "read angle" at t_us: whole degrees, with any injected fault. */
int32_t servo_readout(servo_t *s, long long t_us);
int sim_window_holds(const sim_window_t *w, long long t_us);
void sim_window_open(sim_window_t *w, long long from_us, long long until_us);

/* The harness's one random source (seeded, so a run repeats). */
void sim_seed(unsigned long long seed);
double sim_uniform(void);
double sim_normal(void);

#endif /* SIM_SERVO_H */
