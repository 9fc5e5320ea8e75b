// player.cpp: see player.h.

#include "player.h"
#include "elapsed.h"

#include "host_serial.h"
#include "relay_state.h"
#include "safety.h"
#include "servo_bus.h"
#include "setpoint_buffer.h"

static bool ended;               // END received for the current stream
static bool finishing;           // the last setpoint is over: DONE once every PWM 0 is out
static bool done_pending;        // DONE waits for room in the transmit ring
static uint32_t segment_started;
static int16_t playing[RELAY_SERVO_COUNT];

static void start_setpoint() {
  const Setpoint *sp = setpoint_buffer_head();
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    playing[j] = sp->pwm[j];
    servo_bus_set_pwm(j, sp->pwm[j]);
  }
}

static void silence() {
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) playing[j] = 0;
}

// An empty buffer ends the stream: cleanly after END, as an underrun without. True when it did.
static bool end_if_dry() {
  if (setpoint_buffer_count() != 0) return false;
  if (ended) {
    servo_bus_stop_all();
    silence();
    finishing = true;
  } else {
    safety_fault(FAULT_UNDERRUN, kNoServo);
  }
  return true;
}

void player_poll(uint32_t now) {
  if (done_pending && host_send_kind(KIND_DONE)) done_pending = false;
  if (relay_state() != STATE_PLAY) return;
  if (finishing) {
    if (!servo_bus_writes_pending()) {
      finishing = false;
      ended = false;
      relay_set_state(STATE_IDLE);
      done_pending = !host_send_kind(KIND_DONE);
    }
    return;
  }
  const Setpoint *sp;
  while ((sp = setpoint_buffer_head()) != nullptr && ms_passed(segment_started, now, sp->ms)) {
    segment_started += sp->ms;
    setpoint_buffer_pop();
    if (end_if_dry()) return;
    start_setpoint();
  }
}

bool player_accepts_setpoints() {
  RelayState s = relay_state();
  return (s == STATE_IDLE || (s == STATE_PLAY && !finishing)) && !ended;
}

void player_go(uint32_t now) {
  relay_set_state(STATE_PLAY);
  segment_started = now;
  if (end_if_dry()) return;
  start_setpoint();
}

void player_drive(uint32_t now, const int16_t *pwm) {
  setpoint_buffer_clear();
  bool any = false;
  for (uint8_t j = 0; j < RELAY_SERVO_COUNT; j++) {
    if (pwm[j] != playing[j] || relay_state() != STATE_DRIVE) servo_bus_set_pwm(j, pwm[j]);
    playing[j] = pwm[j];
    any = any || pwm[j] != 0;
  }
  if (!any) {
    relay_set_state(STATE_IDLE);
  } else if (relay_state() != STATE_DRIVE) {
    relay_set_state(STATE_DRIVE);
    segment_started = now;
  }
}

void player_end() { ended = true; }
bool player_ended() { return ended; }

void player_abort() {
  setpoint_buffer_clear();
  ended = false;
  finishing = false;
  silence();
}

const int16_t *player_pwm() { return playing; }
