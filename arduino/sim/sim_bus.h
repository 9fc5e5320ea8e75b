/*
 * sim_bus.h: the servo bus of the relay harness. The relay's frames arrive byte by byte from its
 * UART2; each complete frame reaches the emulated servo of its id, which answers as a Makeblock
 * Smart Servo does (an ACK, or its angle), byte by byte at 115200 baud in simulated time. Faults a
 * test can inject: a servo that answers nothing for a while, replies with a corrupted byte, and
 * frames from the relay that are lost on the way.
 *
 * Logged to the harness's event stream (see relay_sim.c):
 *   P <us> <id> <pwm>          a PWM frame (command 0x35) reached servo id
 *   M <us> <id> <angle> <rpm>  a move frame (command 0x33) reached servo id
 *   F <us> <hex>               every frame the relay sent on the bus (after sim_bus_log_frames(1))
 */

#ifndef SIM_BUS_H
#define SIM_BUS_H

#include <stdio.h>

#include "sim_avr.h"
#include "sim_servo.h"

#define SIM_BUS_MAX_SERVOS 7

void sim_bus_attach(avr_t *avr, FILE *log, servo_t *servos, int count);
void sim_bus_log_frames(int on);
/* Servo id answers nothing while from <= t < until (until < 0: for ever). */
void sim_bus_silence(int id, long long from_us, long long until_us);
void sim_bus_answer(int id, long long from_us);
/* Each reply has one byte replaced by a random one with probability permille / 1000; each frame
 * from the relay is lost (no answer) with probability permille / 1000. */
void sim_bus_corrupt(int permille);
void sim_bus_clear(void);   /* no fault injected: every servo answers, nothing corrupted or lost */
void sim_bus_lose(int permille);
/* Simulated time, microseconds since the CPU started. */
long long sim_bus_now_us(void);

#endif /* SIM_BUS_H */
