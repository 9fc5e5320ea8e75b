// relay_config.h: every tunable of the morolab relay in one place.
//
// The values marked "PROTOCOL.md" are part of the contract with the host (morolab.relay):
// change them only together with arduino/PROTOCOL.md and the host's codec. The #error guards at
// the end refuse settings the firmware cannot honour.

#ifndef RELAY_CONFIG_H
#define RELAY_CONFIG_H

// ---- Identity ---------------------------------------------------------------------------------

// Firmware name and protocol version, as HELLO reports them (PROTOCOL.md).
#define RELAY_FIRMWARE_NAME "morolab-relay"
#define RELAY_PROTOCOL_VERSION 1

// ---- Host link (USB serial) -------------------------------------------------------------------

// The port the host talks on (UART0, the USB port of the Mega) and its baud rate (PROTOCOL.md).
#define RELAY_HOST_SERIAL Serial
#define RELAY_HOST_BAUD 115200UL

// Longest frame body in bytes, without "*crc" and newline (PROTOCOL.md: 48).
#define RELAY_BODY_MAX 48

// Most words one command body may have (SP with 7 servos has 10).
#define RELAY_WORDS_MAX 10

// ---- Servo bus (Makeblock Smart Servos MS-12A) ------------------------------------------------

// The port the servo daisy chain hangs on (Serial2: TX 16, RX 17) and its baud rate.
#define RELAY_BUS_SERIAL Serial2
#define RELAY_BUS_BAUD 115200UL

// Number of servos, with bus ids 1..RELAY_SERVO_COUNT (PROTOCOL.md: servo j has bus id j).
#define RELAY_SERVO_COUNT 3

// Joint limits in whole degrees of each servo's own angle reading, one value per servo. The
// defaults are the RRR SCARA's (morobot_s_rrr). MOVE targets outside them are refused; while
// playing, a servo at or beyond a limit that is driven further out gets PWM 0.
#define RELAY_LIMITS_MIN { -100, -100, -180 }
#define RELAY_LIMITS_MAX {  100,  100,  180 }

// The sign of the angle change that a positive PWM gives (+1 or -1). The limit checks use it to
// tell "driven further out" from "driven back in".
#define RELAY_PWM_DIRECTION 1

// How long the relay waits for a servo's answer (ACK or angle reply) before it gives up on that
// frame and reports ERR SERVO <j> (PROTOCOL.md: 20 ms).
#define RELAY_SERVO_TIMEOUT_MS 20

// How many times an unanswered PWM 0 (a stop) is sent again, after every other servo had its
// turn. Other frames are not repeated: the next setpoint or read replaces them.
#define RELAY_STOP_RETRIES 2

// ---- Playback -----------------------------------------------------------------------------------

// Setpoints the ring buffer holds, including the one playing. 32 x 8 bytes = 256 bytes of RAM
// with 3 servos. The host learns the free room from every "OK SP".
#define RELAY_SETPOINT_CAPACITY 32

// Range of a setpoint's hold time in ms and of a PWM value (PROTOCOL.md: 1..1000, -255..255).
#define RELAY_SETPOINT_MS_MIN 1
#define RELAY_SETPOINT_MS_MAX 1000
#define RELAY_PWM_MAX 255

// Watchdog (PROTOCOL.md): while playing without END, when the host has sent nothing for
// RELAY_HOST_SILENCE_MS and the buffer holds less than RELAY_LOW_WATER_MS of setpoints, every
// servo gets PWM 0 and the relay reports ERR TIMEOUT.
#define RELAY_HOST_SILENCE_MS 80
#define RELAY_LOW_WATER_MS 100

// While playing or moving, the servos' angles are read at least this often (ms), telemetry or
// not: the joint-limit checks and the MOVE arrival check depend on fresh angles.
#define RELAY_POLL_MS 20

// ---- Telemetry ----------------------------------------------------------------------------------

// Period of "T" frames while playing or moving; TEL sets it: 0 (off) or MIN..MAX (PROTOCOL.md).
#define RELAY_TELEMETRY_DEFAULT_MS 20
#define RELAY_TELEMETRY_MIN_MS 10
#define RELAY_TELEMETRY_MAX_MS 1000

// ---- MOVE (the servos' own position control) --------------------------------------------------

// Speed range for MOVE in rpm (PROTOCOL.md: 1..50).
#define RELAY_RPM_MIN 1
#define RELAY_RPM_MAX 50

// A servo has arrived when its angle is within this many degrees of the target, or when its
// angle has not changed for RELAY_MOVE_SETTLE_MS (it stopped short, e.g. blocked). DONE follows
// when every servo has arrived. At 1 rpm a servo turns 1 degree in 167 ms, so the settle time
// must stay well above that.
#define RELAY_MOVE_TOLERANCE_DEG 1
#define RELAY_MOVE_SETTLE_MS 500

// ---- Guards -------------------------------------------------------------------------------------

#if RELAY_SERVO_COUNT < 1 || RELAY_SERVO_COUNT > 7
#error "RELAY_SERVO_COUNT must be 1..7: an SP frame for 8 servos exceeds the 48-byte body"
#endif
#if RELAY_BODY_MAX != 48
#error "RELAY_BODY_MAX is fixed at 48 by PROTOCOL.md"
#endif
#if RELAY_WORDS_MAX < RELAY_SERVO_COUNT + 3
#error "RELAY_WORDS_MAX must hold an SP frame: 3 + RELAY_SERVO_COUNT words"
#endif
#if RELAY_PWM_DIRECTION != 1 && RELAY_PWM_DIRECTION != -1
#error "RELAY_PWM_DIRECTION must be 1 or -1"
#endif
#if RELAY_SERVO_TIMEOUT_MS < 2 || RELAY_SERVO_TIMEOUT_MS > 100
#error "RELAY_SERVO_TIMEOUT_MS must be 2..100: a servo frame and its answer take about 1.5 ms"
#endif
#if (RELAY_SERVO_COUNT + 1) * RELAY_SERVO_TIMEOUT_MS > 100
#error "a stop must reach every servo within 100 ms even when none answers: (servos + 1) x timeout <= 100"
#endif
#if RELAY_STOP_RETRIES < 0 || RELAY_STOP_RETRIES > 10
#error "RELAY_STOP_RETRIES must be 0..10"
#endif
#if RELAY_SETPOINT_CAPACITY < 2 || RELAY_SETPOINT_CAPACITY > 128
#error "RELAY_SETPOINT_CAPACITY must be 2..128 (the Mega has 8 KB of RAM)"
#endif
#if RELAY_SETPOINT_MS_MIN < 1 || RELAY_SETPOINT_MS_MAX > 1000 || RELAY_SETPOINT_MS_MIN > RELAY_SETPOINT_MS_MAX
#error "setpoint hold times must lie within 1..1000 ms (PROTOCOL.md)"
#endif
#if RELAY_PWM_MAX < 1 || RELAY_PWM_MAX > 255
#error "RELAY_PWM_MAX must be 1..255 (PROTOCOL.md)"
#endif
#if RELAY_HOST_SILENCE_MS < 20 || RELAY_LOW_WATER_MS < 0
#error "RELAY_HOST_SILENCE_MS must be at least 20 ms, RELAY_LOW_WATER_MS not negative"
#endif
#if RELAY_POLL_MS < 5 || RELAY_POLL_MS > 100
#error "RELAY_POLL_MS must be 5..100: limit checks need fresh angles"
#endif
#if RELAY_TELEMETRY_MIN_MS < 1 || RELAY_TELEMETRY_MAX_MS > 60000 || RELAY_TELEMETRY_MIN_MS > RELAY_TELEMETRY_MAX_MS
#error "telemetry period range is wrong"
#endif
#if RELAY_TELEMETRY_DEFAULT_MS != 0 && (RELAY_TELEMETRY_DEFAULT_MS < RELAY_TELEMETRY_MIN_MS || RELAY_TELEMETRY_DEFAULT_MS > RELAY_TELEMETRY_MAX_MS)
#error "RELAY_TELEMETRY_DEFAULT_MS must be 0 or within RELAY_TELEMETRY_MIN_MS..RELAY_TELEMETRY_MAX_MS"
#endif
#if RELAY_RPM_MIN < 1 || RELAY_RPM_MAX > 16383 || RELAY_RPM_MIN > RELAY_RPM_MAX
#error "MOVE speed range is wrong: 1..16383 rpm fit the servo frame"
#endif
#if RELAY_MOVE_TOLERANCE_DEG < 0 || RELAY_MOVE_SETTLE_MS < 200
#error "RELAY_MOVE_SETTLE_MS below 200 ms would call a slow servo settled while it still moves"
#endif

#endif  // RELAY_CONFIG_H
