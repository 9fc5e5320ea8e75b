/*
 * sim_servo.c: see sim_servo.h. The dynamics mirror morolab.sim.sim_backend.SimBackend's step and
 * the readout its angles(); tests/test_firmware.py holds both to the Python versions.
 */

#include "sim_servo.h"

#include <math.h>
#include <string.h>

#define STEP_S 0.001   /* the model's step, as SimBackend's dt = 1 ms */

enum { MODE_PWM, MODE_REGULATE, MODE_BRAKE, MODE_HOLD };

const char *const servo_field_names[] = {
#define X(name) #name,
    SERVO_FIELDS(X)
#undef X
};
const int servo_field_count = (int)(sizeof servo_field_names / sizeof servo_field_names[0]);

/* ---- random numbers: xorshift64*, seeded ------------------------------------------------- */

static unsigned long long rng_state = 0x9E3779B97F4A7C15ULL;

void sim_seed(unsigned long long seed) { rng_state = seed ? seed : 0x9E3779B97F4A7C15ULL; }

double sim_uniform(void) {
  rng_state ^= rng_state >> 12;
  rng_state ^= rng_state << 25;
  rng_state ^= rng_state >> 27;
  return (double)((rng_state * 0x2545F4914F6CDD1DULL) >> 11) / 9007199254740992.0;
}

double sim_normal(void) {   /* Box-Muller */
  double u = sim_uniform(), v = sim_uniform();
  if (u < 1e-300) u = 1e-300;
  return sqrt(-2.0 * log(u)) * cos(6.283185307179586 * v);
}

/* ---- windows of simulated time ------------------------------------------------------------ */

int sim_window_holds(const sim_window_t *w, long long t) {
  return w->from_us >= 0 && t >= w->from_us && (w->until_us < 0 || t < w->until_us);
}

void sim_window_open(sim_window_t *w, long long from_us, long long until_us) {
  w->from_us = from_us;
  w->until_us = until_us;
}

/* ---- the dynamics --------------------------------------------------------------------------- */

void servo_defaults(servo_params_t *p, int j) {
  static const double table1[3] = {26.0, 27.37, 27.59};
  p->pwm_min = 8;
  p->v_min = table1[j % 3];
  p->slope = 3.5096;
  p->intercept = 8.974;
  p->knee_pwm = 2.0;
  p->v_max = 300.0;
  p->gain = 1.0;
  p->reverse_gain = 1.0;
  p->tau_driver = 0.008;
  p->tau_rotor = 0.025;
  p->tau_coast = 0.05;
  p->a_max = 3000.0;
  p->coast_decel = 400.0;
  p->stop_decel = 1500.0;
  p->regulator_gain = 12.0;
  p->arrive_band = 0.3;
  p->brake_decel = 20000.0;
  p->counts_per_rev = 4096;
}

void servo_prepare(servo_t *s, double start_deg) {
  servo_params_t p = s->p;
  memset(s, 0, sizeof *s);
  s->p = p;
  s->kd = 1.0 - exp(-STEP_S / p.tau_driver);
  s->km = 1.0 - exp(-STEP_S / p.tau_rotor);
  s->kc = 1.0 - exp(-STEP_S / p.tau_coast);
  s->amax = p.a_max * STEP_S;
  s->dmax = p.coast_decel * STEP_S;
  s->brake = p.brake_decel * STEP_S;
  s->stop = p.stop_decel * STEP_S;
  s->mode = MODE_PWM;
  s->pos = start_deg;
  for (int i = 0; i < SERVO_HISTORY_MS; i++) s->history[i] = start_deg;
  sim_window_open(&s->blocked, -1, -1);
  sim_window_open(&s->stuck, -1, -1);
  sim_window_open(&s->lagging, -1, -1);
  sim_window_open(&s->offset, -1, -1);
  sim_window_open(&s->drifting, -1, -1);
  sim_window_open(&s->scaled, -1, -1);
  sim_window_open(&s->miscounting, -1, -1);
  s->miscounted = 0.0;
  sim_window_open(&s->reversed, -1, -1);
  s->glitch_us = -1;
}

void servo_place(servo_t *s, double deg) { servo_prepare(s, deg); }

/* ServoDynamics.steady_speed */
static double steady_speed(const servo_params_t *p, int pwm) {
  double mag = fabs((double)pwm);
  if (mag < p->pwm_min) return 0.0;
  double line = p->slope * mag + p->intercept;
  double shortfall = (p->slope * p->pwm_min + p->intercept) - p->v_min;
  double speed = (line - shortfall * exp(-(mag - p->pwm_min) / p->knee_pwm)) * p->gain;
  if (pwm < 0) speed *= p->reverse_gain;
  if (speed > p->v_max) speed = p->v_max;
  return pwm < 0 ? -speed : speed;
}

void servo_set_pwm(servo_t *s, int pwm) {
  if (pwm > 255) pwm = 255;
  if (pwm < -255) pwm = -255;
  s->pwm = pwm;
  s->mode = MODE_PWM;
  s->target_speed = steady_speed(&s->p, pwm);
}

void servo_move_to(servo_t *s, int32_t angle, int rpm) {
  if (rpm < 1) rpm = 1;
  s->goal = angle;
  s->set_speed = rpm * 6.0 < s->p.v_max ? rpm * 6.0 : s->p.v_max;
  s->mode = MODE_REGULATE;
  s->pwm = 0;
}

static double decelerate(double v, double b) { return fabs(v) <= b ? 0.0 : (v > 0 ? v - b : v + b); }

/* The drive's next velocity from v: SimBackend.wait's step for one joint. */
static double next_velocity(servo_t *s, double v) {
  double u = 0.0;
  int m = s->mode;
  if (m == MODE_PWM) {
    if (s->pwm == 0) {
      s->drive = 0.0;
      return decelerate(v, s->stop);
    }
    u = s->wired_reversed ? -s->target_speed : s->target_speed;   /* (the PWM alone: MOVE uses the servo's own loop) */
  } else if (m == MODE_REGULATE) {
    double err = s->goal - s->pos;
    if (fabs(err) <= s->p.arrive_band || (v != 0.0 && err * v < 0.0)) {
      s->mode = m = MODE_BRAKE;
    } else {
      double speed = s->p.regulator_gain * fabs(err);
      if (speed < s->p.v_min) speed = s->p.v_min;
      if (speed > s->set_speed) speed = s->set_speed;
      u = err > 0 ? speed : -speed;
    }
  }
  if (m == MODE_BRAKE || m == MODE_HOLD) {
    s->drive = 0.0;
    double nv = decelerate(v, s->brake);
    if (nv == 0.0) s->mode = MODE_HOLD;
    return nv;
  }
  double d = s->drive + (u - s->drive) * s->kd;
  s->drive = d;
  int coasting = d * v >= 0.0 && fabs(d) < fabs(v);   /* slowing down on a lower PWM */
  double dv = (d - v) * (coasting ? s->kc : s->km);
  double a = coasting ? s->dmax : s->amax;
  if (dv > a) dv = a;
  if (dv < -a) dv = -a;
  return v + dv;
}

void servo_step(servo_t *s, long long t_us) {
  s->wired_reversed = sim_window_holds(&s->reversed, t_us);
  double v = s->vel, new_v = next_velocity(s, v);
  if (sim_window_holds(&s->blocked, t_us)) {
    new_v = 0.0;   /* the shaft is held: the drive pushes on, nothing turns */
    v = 0.0;
  }
  double dx = 0.5 * (v + new_v) * STEP_S;
  if (sim_window_holds(&s->miscounting, t_us) && fabs(new_v) > s->miscount_dps) {
    s->miscounted += (s->miscount_k[new_v > 0 ? 0 : 1] - 1.0) * dx;
  }
  s->pos += dx;
  s->vel = new_v;
  s->history[s->steps % SERVO_HISTORY_MS] = s->pos;
  s->steps++;
}

/* ---- the readout ---------------------------------------------------------------------------- */

/* SimBackend.angles: whole degrees from the encoder's counts (Python's round: half to even). */
static int32_t whole_degrees(const servo_t *s, double deg) {
  double counts = nearbyint(deg / 360.0 * s->p.counts_per_rev);
  return (int32_t)nearbyint(counts * 360.0 / s->p.counts_per_rev);
}

/* The true angle age_ms ago (the history holds one angle per step). */
static double angle_ago(const servo_t *s, int age_ms) {
  if (age_ms <= 0 || s->steps == 0) return s->pos;
  if (age_ms >= SERVO_HISTORY_MS) age_ms = SERVO_HISTORY_MS - 1;
  if (age_ms > s->steps - 1) age_ms = (int)(s->steps - 1);
  return s->history[(s->steps - 1 - age_ms) % SERVO_HISTORY_MS];
}

int32_t servo_readout(servo_t *s, long long t_us) {
  if (s->glitch_pending && t_us >= s->glitch_us) {
    s->glitch_pending = 0;
    return s->glitch_angle;
  }
  int stuck = sim_window_holds(&s->stuck, t_us);
  if (stuck && s->stuck_known) return s->stuck_value;
  int age = sim_window_holds(&s->lagging, t_us) ? s->lag_ms : 0;
  /* the reading that sticks is the one the servo gave when the window opened, by the simulated
   * clock, even when the command came later (on a busy machine) */
  if (stuck) age += (int)((t_us - s->stuck.from_us) / 1000);
  age += s->age_fixed_ms;
  if (s->age_max_ms > 0) age += (int)(sim_uniform() * (s->age_max_ms + 1));
  double deg = angle_ago(s, age);
  if (s->noise_sd > 0) deg += s->noise_sd * sim_normal();
  if (sim_window_holds(&s->offset, t_us)) deg += s->offset_deg;
  if (sim_window_holds(&s->drifting, t_us)) deg += s->drift_dps * (double)(t_us - s->drifting.from_us) / 1e6;
  deg += s->miscounted;
  if (sim_window_holds(&s->scaled, t_us)) {   /* the travel since the first reading in the window, scaled */
    if (!s->scale_known) {
      s->scale_base = deg;
      s->scale_known = 1;
    }
    deg = s->scale_base + s->scale * (deg - s->scale_base);
  }
  int32_t reading = whole_degrees(s, deg);
  if (s->outlier_permille > 0 && sim_uniform() * 1000.0 < s->outlier_permille) reading += sim_uniform() < 0.5 ? -1 : 1;
  if (stuck) {   /* the reading once stuck is the one repeated */
    s->stuck_value = reading;
    s->stuck_known = 1;
  }
  return reading;
}
