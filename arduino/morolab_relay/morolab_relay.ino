// morolab_relay: the Arduino Mega 2560 relay between morolab (the host, on USB) and the
// Makeblock Smart Servos of a morobot (on Serial2).
//
// The host streams timed PWM setpoints; the relay plays them by its own clock, so USB timing
// jitter never reaches the motors, reads the servos' angles back as telemetry, and stops the
// robot by itself when the host goes silent or a joint reaches a limit. The wire protocol is in
// ../PROTOCOL.md; every tunable is in relay_config.h.
//
// Files (one concern each, GRBL style):
//   relay_config.h     tunables and their guards
//   host_serial.*      USB link: real-time bytes, lines, frame writer, CRC-8
//   protocol.*         commands: parse, validate, act, reply
//   setpoint_buffer.*  ring buffer of setpoints
//   servo_bus.*        Smart Servo frames and the non-blocking bus scheduler
//   player.*           playback clock, MOVE, telemetry, watchdog, joint limits
//
// Opens and uploads from the Arduino IDE as is (board: Arduino Mega or Mega 2560); builds
// without the IDE with script/firmware.

#include <Arduino.h>

#include "host_serial.h"
#include "player.h"
#include "protocol.h"
#include "relay_config.h"
#include "servo_bus.h"
#include "setpoint_buffer.h"

void setup();
void loop();

void setup() {
  host_serial_begin();       // the host link: USB serial at 115200 baud, 8N1
  servo_bus_begin();         // the servo bus: Serial2 at 115200 baud
  setpoint_buffer_clear();   // no setpoints yet
  player_begin();            // every servo gets PWM 0: a reset never leaves a motor running
  protocol_begin();          // SP sequence numbers count from 0
}

void loop() {
  servo_bus_poll();   // one frame at a time out, answers in, 20 ms timeouts
  player_poll();      // the clock: setpoints, watchdog, limits, telemetry, DONE
  protocol_poll();    // real-time bytes, command frames, replies
}
