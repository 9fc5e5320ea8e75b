// servo_bus.h: the Makeblock Smart Servo bus (Serial2), without ever blocking.
//
// Callers state what they want; servo_bus_poll() does it one frame at a time:
//   - a PWM per servo (command 0x35): the latest value wins, so a fast stream of setpoints
//     never queues up stale frames;
//   - a move to an angle (command 0x33);
//   - a read cycle: the angle of every servo (command 0x36).
// Each frame waits for its answer (an ACK on service 0x15, or the angle reply) for at most
// RELAY_SERVO_TIMEOUT_MS; then the bus gives up on it, asks that servo again at once (an angle
// read), and counts the miss: RELAY_SERVO_LOST_MISSES in a row and the servo is lost. Received
// frames whose checksum fails are ignored.
// Servos take turns (round robin) within each kind of work, so no servo's update waits while
// another's is sent twice. Writes go before reads, but never more than RELAY_SERVO_COUNT writes
// in a row while a read is waiting, so telemetry and limit checks keep going under a fast
// stream. After a stop, every PWM 0 goes out before anything else.
//
// Servos are numbered 0..RELAY_SERVO_COUNT-1 here; bus id = number + 1.

#ifndef SERVO_BUS_H
#define SERVO_BUS_H

#include <Arduino.h>

#include "relay_config.h"

void servo_bus_begin();
void servo_bus_poll();

void servo_bus_set_pwm(uint8_t servo, int16_t pwm);
int16_t servo_bus_pwm(uint8_t servo);   // the PWM last asked for
// PWM 0 to every servo, ahead of everything else; pending moves are dropped.
void servo_bus_stop_all();
// A stop from within a long computation: servo_bus_stop_all(), and until servo_bus_release() every
// PWM other than 0 asked for is not sent (the computation's results must not start a motor again
// before the stop has ended every move).
void servo_bus_halt();
void servo_bus_release();
bool servo_bus_halted();
void servo_bus_move(uint8_t servo, int16_t angle, uint16_t rpm);
// true while a PWM or move frame is waiting to go out or for its ACK (repeats of an unanswered
// stop excepted: they go on in the background).
bool servo_bus_writes_pending();

// Called with (servo, pwm, millis()) as each PWM frame goes out on the bus (the tracker and the
// dead reckoning step their models with each PWM from then on). Up to two listeners.
typedef void (*ServoPwmListener)(uint8_t servo, int16_t pwm, uint32_t at);
void servo_bus_on_pwm_sent(ServoPwmListener listener);

// Called with each angle read, before it is taken: false refuses it (the last angle stays; the
// servo did answer). One filter (follow.h's plausibility gate); nullptr for none.
typedef bool (*ServoReadingFilter)(uint8_t servo, int32_t angle);
void servo_bus_on_reading(ServoReadingFilter filter);

// Starts a read cycle over every servo; does nothing while one runs.
void servo_bus_read_all();
bool servo_bus_reading();
// Counts finished read cycles (wraps at 256); the figures below describe the last one.
uint8_t servo_bus_cycles_done();
uint32_t servo_bus_cycle_stamp();     // millis() when that cycle was started
uint8_t servo_bus_cycle_failed();     // bit j set: servo j did not answer in that cycle

// The last angle read from a servo in degrees (within +-RELAY_READ_MAX: a reading beyond is taken
// as that), and whether any read succeeded yet; servo_bus_forget_angles() (HELLO) makes every angle
// unknown again, so the next reading is taken as it is.
int32_t servo_bus_angle(uint8_t servo);
void servo_bus_forget_angles();
uint32_t servo_bus_angle_stamp(uint8_t servo);   // millis() of that read
bool servo_bus_angle_known(uint8_t servo);

// Servos lost since the last call (bit j = servo j), each reported once per outage: a servo
// counts as answering again after its next answer, or after servo_bus_rearm().
uint8_t servo_bus_take_lost();
bool servo_bus_lost_pending();   // lost servos not yet taken
void servo_bus_rearm();

// Frame builders (the Makeblock frame F0 id service payload checksum F7); each returns the
// frame length. buffer must hold 13 bytes.
uint8_t servo_frame_pwm(uint8_t *buffer, uint8_t id, int16_t pwm);
uint8_t servo_frame_move(uint8_t *buffer, uint8_t id, int32_t angle, uint16_t rpm);
uint8_t servo_frame_read_angle(uint8_t *buffer, uint8_t id);

#endif  // SERVO_BUS_H
