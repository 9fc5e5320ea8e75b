// morolab_relay: the Arduino Mega 2560 relay between morolab (the host, on USB) and the
// Makeblock Smart Servos of a morobot (on Serial2).
//
// The host streams timed PWM setpoints, holds PWMs, or hands the relay a plan to track itself;
// the relay plays them by its own clock, so USB timing jitter never reaches the motors, reads the
// servos' angles back as telemetry, and stops the robot by itself when the host goes silent, a
// joint nears a limit, a servo stops answering or a readout makes no sense. The wire protocol is
// in ../PROTOCOL.md; every tunable is in relay_config.h.
//
// Files (one concern each, GRBL style):
//   relay_config.h     tunables, why each value, and their guards
//   relay_codes.*      the one table of commands, frame kinds and codes (the host mirrors it)
//   host_serial.*      USB link: UART0 interrupts, real-time bytes, lines, frame writer, CRC-8
//   protocol.*         commands: parse, validate, act, reply
//   realtime.*         the stop byte acted on inside long computations
//   relay_state.*      IDLE / PLAY / MOVE / DRIVE / TRACK / FAULT and the clock
//   setpoint_buffer.*  ring buffer of setpoints
//   player.*           playback of the buffer (GO, END, DONE, underrun) and held PWMs (DRIVE)
//   move.*             MOVE and its arrival
//   track_core.*       the on-board tracking controller's arithmetic (mirrored in Python)
//   tracker.*          on-board tracking: models, goal, segments (refilled while tracking), RUN, ticks
//   telemetry.*        read cycles and T frames
//   limits.*           joint limits from the host, checked before and during motion, plans' peaks
//   follow.*           the readout checked for sense: plausibility gate, dead reckoning, following error
//   safety.*           faults (watchdog, underrun, limits, lost servos, readouts, time-outs), latched
//   servo_bus.*        Smart Servo frames and the non-blocking, round-robin bus scheduler
//
// Opens and uploads from the Arduino IDE as is (board: Arduino Mega or Mega 2560); builds
// without the IDE with script/firmware.

#include <Arduino.h>

#include "follow.h"
#include "host_serial.h"
#include "move.h"
#include "player.h"
#include "protocol.h"
#include "relay_config.h"
#include "safety.h"
#include "servo_bus.h"
#include "setpoint_buffer.h"
#include "telemetry.h"
#include "tracker.h"

void setup();
void loop();

void setup() {
  host_serial_begin();       // the host link: USB serial at 115200 baud, 8N1
  servo_bus_begin();         // the servo bus: Serial2 at 115200 baud
  setpoint_buffer_clear();   // no setpoints yet
  servo_bus_stop_all();      // every servo gets PWM 0: a reset never leaves a motor running
  safety_begin();            // no fault; servos silent at boot are reported once the host speaks
  follow_begin();            // every reading checked for sense from the first one on
  protocol_begin();          // SP sequence numbers count from 0; no limits: no motion yet
  tracker_begin();           // no motor models, no segments
}

// The bus is polled between the other steps too: a frame's answer is taken, and the next frame
// sent, without waiting for the rest of the pass (the bus is the relay's bottleneck).
void loop() {
  protocol_realtime();   // '!' first: it acts within one pass
  servo_bus_poll();      // one frame at a time out, answers in, timeouts
  uint32_t now = millis();
  follow_poll(now);      // dead reckoning, following error
  safety_poll(now);      // watchdog, lost servos, readouts, limits before motion; fault reports
  player_poll(now);      // the clock: setpoints, underrun, DONE
  servo_bus_poll();
  move_poll(now);        // MOVE arrival, DONE
  servo_bus_poll();
  tracker_poll(now);     // on-board tracking: models, readouts, decisions, DONE
  telemetry_poll(now);   // read cycles, T frames
  servo_bus_poll();
  protocol_poll();       // command frames and replies, STOPPED, status
}
