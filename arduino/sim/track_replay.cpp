// track_replay: the firmware's tracking controller (arduino/morolab_relay/track_core.cpp) built
// for the host, replaying what its Python mirror (morolab.control.onboard.TrackCore) saw, so a
// test can hold the two to each other decision for decision (tests/test_onboard.py).
//
// Built by script/firmware twice: track-replay with TRACK_REAL=double (the same arithmetic as the
// mirror: the logic must agree exactly) and track-replay-float with float (the Mega's precision).
//
// stdin, whitespace-separated integers:
//   segments
//   per joint: the MOT frame's numbers (pwm_min v_min gain_fwd gain_rev tau_d tau_r tau_c decel error)
//   per segment: ms, then per joint six coefficients (millidegrees, powers of tau = t / ms)
//   per joint: mono_ms (-1: the plan does not move the joint);  per joint: the goal (millidegrees);
//   per joint: the first readout
//   then per tick: now, per joint its readout, the number of PWM changes, and each change
//   (joint ms pwm) the model takes in before the readout; a tick with now < 0 ends the input.
// stdout, per tick: "D now pwm... after... wpwm..." (after -1: no timed write), or "F now" when
// the move is finished before deciding; with the estimates "X x..." in 1e-6 degree.

#include <stdio.h>
#include <stdlib.h>

#include "track_core.h"

static TrackModel models[RELAY_SERVO_COUNT];
static TrackSegment segments[RELAY_TRACK_SEGMENTS];
static TrackPlan plan = {segments, RELAY_TRACK_SEGMENTS, 0, 0, true, 0, 0};
static TrackCore core;

static long read_long() {
  long v;
  if (scanf("%ld", &v) != 1) {
    fprintf(stderr, "track_replay: input ends early\n");
    exit(2);
  }
  return v;
}

static void read_plan(int count) {
  for (int j = 0; j < RELAY_SERVO_COUNT; j++) {
    long v[9];
    for (int i = 0; i < 9; i++) v[i] = read_long();
    track_model_set(&models[j], (uint8_t)v[0], v[1] / (real)100, v[2] / (real)1000, v[3] / (real)1000,
                    v[4] / (real)10000, v[5] / (real)10000, v[6] / (real)10000, (real)v[7], (uint8_t)v[8]);
  }
  for (int i = 0; i < count; i++) {
    segments[i].ms = (uint16_t)read_long();
    plan.total_ms += segments[i].ms;
    uint8_t top = 0;
    for (int j = 0; j < RELAY_SERVO_COUNT; j++) {
      for (int k = 0; k < 6; k++) {
        segments[i].b[j][k] = read_long() / (real)1000;
        if (k > 0 && segments[i].b[j][k] != 0 && k > top) top = (uint8_t)k;
      }
    }
    segments[i].top = top;
  }
}

int main() {
  int count = (int)read_long();
  if (count < 1 || count > RELAY_TRACK_SEGMENTS) {
    fprintf(stderr, "track_replay: %d segments (1..%d)\n", count, RELAY_TRACK_SEGMENTS);
    return 2;
  }
  read_plan(count);
  plan.count = (uint8_t)count;
  uint32_t mono[RELAY_SERVO_COUNT];
  real goal[RELAY_SERVO_COUNT];
  int32_t readout[RELAY_SERVO_COUNT];
  for (int j = 0; j < RELAY_SERVO_COUNT; j++) {
    long m = read_long();
    mono[j] = m < 0 ? kTrackIdle : (uint32_t)m;
  }
  for (int j = 0; j < RELAY_SERVO_COUNT; j++) goal[j] = read_long() / (real)1000;
  for (int j = 0; j < RELAY_SERVO_COUNT; j++) readout[j] = (int32_t)read_long();
  int32_t age_ms = (int32_t)read_long();   // how old each reading is when it arrives
  track_core_start(&core, models, &plan, goal, mono, readout);
  long model_ms = 0;
  for (;;) {
    long now = read_long();
    if (now < 0) break;
    for (int j = 0; j < RELAY_SERVO_COUNT; j++) readout[j] = (int32_t)read_long();
    long changes = read_long();
    long change[64][3];
    for (long c = 0; c < changes && c < 64; c++) {
      for (int i = 0; i < 3; i++) change[c][i] = read_long();
    }
    for (; model_ms < now; model_ms++) {   // as TrackCore.advance: each change at its millisecond
      for (int j = 0; j < RELAY_SERVO_COUNT; j++) {
        for (long c = 0; c < changes && c < 64; c++) {
          if (change[c][0] == j && change[c][1] == model_ms) track_joint_apply(&core.joints[j], &models[j], (int16_t)change[c][2]);
        }
        track_joint_step(&core.joints[j], &models[j]);
      }
    }
    for (int j = 0; j < RELAY_SERVO_COUNT; j++) track_joint_observe(&core.joints[j], readout[j], age_ms);
    printf("X");
    for (int j = 0; j < RELAY_SERVO_COUNT; j++) printf(" %ld", (long)core.joints[j].x);
    printf("\n");
    if (track_core_finished(&core)) {
      printf("F %ld\n", now);
      continue;
    }
    int16_t pwm[RELAY_SERVO_COUNT];
    TrackWrite writes[RELAY_SERVO_COUNT];
    track_core_decide(&core, (uint32_t)now, pwm, writes);
    printf("D %ld", now);
    for (int j = 0; j < RELAY_SERVO_COUNT; j++) printf(" %d", pwm[j]);
    for (int j = 0; j < RELAY_SERVO_COUNT; j++) printf(" %d", writes[j].due ? writes[j].after : -1);
    for (int j = 0; j < RELAY_SERVO_COUNT; j++) printf(" %d", writes[j].due ? writes[j].pwm : 0);
    printf("\n");
  }
  return 0;
}
