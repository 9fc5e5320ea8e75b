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
#define RELAY_PROTOCOL_VERSION 5

// ---- Host link (USB serial) -------------------------------------------------------------------

// The port the host talks on (UART0, the USB port of the Mega) and its baud rate (PROTOCOL.md).
#define RELAY_HOST_SERIAL Serial
#define RELAY_HOST_BAUD 115200UL

// Longest frame body in bytes, without "*crc" and newline (PROTOCOL.md: 48).
#define RELAY_BODY_MAX 48

// Most words one command body may have (MOT has 11, SP with 7 servos 10).
#define RELAY_WORDS_MAX 11

// The receive ring the interrupt fills (a power of two, at most 256). The host may have this
// many bytes of command frames in flight (PROTOCOL.md "Flow control"); HELLO reports it.
#define RELAY_RX_BUFFER 128

// The transmit ring the interrupt drains (a power of two, at most 256). A command is taken
// from the receive ring only when its longest reply fits, so no reply is ever dropped.
#define RELAY_TX_BUFFER 256

// ---- Servo bus (Makeblock Smart Servos MS-12A) ------------------------------------------------

// The port the servo daisy chain hangs on (Serial2: TX 16, RX 17) and its baud rate.
#define RELAY_BUS_SERIAL Serial2
#define RELAY_BUS_BAUD 115200UL

// Number of servos, with bus ids 1..RELAY_SERVO_COUNT (PROTOCOL.md: servo j has bus id j).
#define RELAY_SERVO_COUNT 3

// The sign of the angle change that a positive PWM gives (+1 or -1). The limit checks use it to
// tell "driven further out" from "driven back in".
#define RELAY_PWM_DIRECTION 1

// How long the relay waits for a servo's answer (ACK or angle reply) before it gives up on that
// frame (PROTOCOL.md: 5 ms). A frame and its answer take about 1.5 ms at 115200 baud.
#define RELAY_SERVO_TIMEOUT_MS 5

// A servo that misses this many answers in a row is lost: during PLAY or MOVE that is
// FAULT SERVO <j> (PWM 0 to every servo, latched); otherwise WARN SERVO <j>. After one miss
// the servo is asked again at once, so a lost servo is known within about 2 x 7 ms.
#define RELAY_SERVO_LOST_MISSES 2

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

// Heartbeat watchdog (PROTOCOL.md): while playing, when the host has sent nothing (not even
// '?') for this long, every servo gets PWM 0 and the relay latches FAULT TIMEOUT, however much
// is buffered. WD sets it within MIN..MAX.
#define RELAY_WATCHDOG_DEFAULT_MS 100
#define RELAY_WATCHDOG_MIN_MS 20
#define RELAY_WATCHDOG_MAX_MS 100

// ---- Angles the protocol takes --------------------------------------------------------------------

// Limits (LIM), rules (SUM: the sum of two angles), MOVE targets and GOAL lie within
// +-RELAY_ANGLE_MAX degrees (PROTOCOL.md): the tracker counts angles in 1e-6 degree in 32 bits
// (at most +-2147 degrees) and the limit checks multiply angle differences by up to 3e6. A servo's
// reading beyond +-RELAY_READ_MAX is taken as +-RELAY_READ_MAX (past every limit, so a fault while
// anything moves); READ reports it so.
#define RELAY_ANGLE_MAX 1800
#define RELAY_READ_MAX 2100

// ---- Limits before motion -----------------------------------------------------------------------

// The host sends each joint's limits (LIM) and any rule on two joints' sum (SUM) after HELLO;
// SP, GO and MOVE are refused (ERR CONFIG) until every joint has its limits. While playing, a
// joint's predicted stopping point must stay inside them: from its last angle read, its speed
// (the larger of the measured one and the one its PWM gives), the time a stop takes to reach it
// and its braking distance. A setpoint that would carry it past is FAULT LIMIT <j>.
//
// The speed a PWM gives, in °/s: the paper's eq 17 line v = 3.5096 |p| + 8.974 (in thousandths),
// with this much headroom in percent for a servo faster than the fit, capped at RELAY_V_MAX_DPS.
#define RELAY_SPEED_SLOPE_MILLI 3510
#define RELAY_SPEED_INTERCEPT_MILLI 8974
#define RELAY_SPEED_HEADROOM_PERCENT 5
// Below RELAY_DEAD_BAND_PWM no servo turns: the lowest dead band of an honest one, the Smart
// Servo's 8 less a quarter (the perturbed ensemble's servos turn from 6, 7, 8, 9 or 10; with 8 here
// a PWM of 7 gave no speed, and a joint whose readout stuck ran on at it unchecked, 74 deg past).
#define RELAY_DEAD_BAND_PWM 6
#define RELAY_V_MAX_DPS 330
// How hard a Smart Servo brakes on PWM 0, °/s² (an assumption, the simulator's too: measure it
// on each robot; a lower value stops earlier), and how long a stop takes to reach every servo
// once decided (the frame on the bus finishing, then one PWM 0 frame per servo).
#define RELAY_BRAKE_DPS2 1500
#define RELAY_STOP_LATENCY_MS 12

// While playing or moving, the servos' angles are read at least this often (ms), telemetry or
// not: the joint-limit checks and the MOVE arrival check depend on fresh angles.
#define RELAY_POLL_MS 20
// A joint's measured speed is its readings' change over at least this long, less what two honest
// readings may be off (RELAY_JUMP_BAND_MDEG), so that the noisiest honest readout of a joint at
// rest never seems to move: over 100 ms that noise is 60 deg/s, the least the measurement loses.
#define RELAY_SPEED_WINDOW_MS 100

// A plan's segments must stay inside the limits over their whole length, peaks included (PROTOCOL.md
// SEG). Each segment's polynomial is placed by the convex hull of its Bernstein coefficients (the
// polynomial lies within it on the segment), the segment halved where the hull crosses a limit, up
// to RELAY_PEAK_DEPTH times (1/256 of the segment, where a quintic's hull lies within a thousandth
// of a degree of the curve even when the curve bends by 600 deg over the segment); a peak beyond
// a limit by more than RELAY_PEAK_TOLERANCE_MDEG is ERR LIMIT <j>
// (a tolerance so that a plan ending exactly on a limit is not refused for a float's rounding).
#define RELAY_PEAK_DEPTH 8
#define RELAY_PEAK_TOLERANCE_MDEG 50

// ---- The readout checked for sense (follow.h; PROTOCOL.md "Safety on board") --------------------

// Every reading of every servo is checked against what no honest reading can do. The thresholds
// allow for the worst honest readout the project models (an error of up to 0.2 deg sd before the
// rounding to whole degrees, readings up to 30 ms old, up to one reading in ten a degree off), so
// such a readout never trips them, while a servo that re-zeroed, a readout that sticks, a blocked
// joint or a far wrong motor model does.
//
// The plausibility gate: between two readings dt ms apart a servo turns at most
// RELAY_JUMP_DPS x (dt + RELAY_JUMP_AGE_MS) / 1000 degrees (its top speed, the morobot's 50 rpm
// with 10 % headroom, for the time between the readings plus the most their ages can differ:
// 30 ms, and 5 ms for the read cycle's spread), plus RELAY_JUMP_BAND_MDEG (two readings each off
// by the most honest noise gives: 0.54 deg of rounding and encoder count, 1.2 deg of noise at
// 6 sd, and a 1 deg outlier, 2.74 deg, twice, rounded up). A larger jump latches FAULT JUMP <j>,
// and only HELLO clears it (the servo's zero moved: its limits mean nothing until the host has
// looked). At 10 ms between readings that is 20.9 deg; at 20 ms, 24.2 deg.
#define RELAY_JUMP_DPS 330
#define RELAY_JUMP_AGE_MS 35
#define RELAY_JUMP_BAND_MDEG 6000
//
// The following error: each joint's dead reckoning (its angle carried on from an anchor by its motor
// model's speed alone) and its readings must agree. The dead reckoning is never moved by a reading
// that agrees with it (a readout that lies a little at every reading would drag it along, and a
// drift, a scale or a re-zero below the gate would never build up): in TRACK it runs from RUN, in
// PLAY and DRIVE from where each sure motion of the slowest motor began (below). A reading further
// from it than RELAY_FOLLOW_BAND_MDEG plus the joint's speed (its model's, or the eq 17 line's at its
// PWM, the faster) times RELAY_FOLLOW_AGE_MS plus the doubt gathered since the anchor, for
// RELAY_FOLLOW_MS or longer, latches FAULT FOLLOW <j> (a blocked joint, a readout that sticks, lags,
// drifts or under-reads, a servo that re-zeroed by less than the gate sees, a motor wired in
// reverse, a motor model far from the motor: the causes CiA 402 names).
//   band 6 deg: the reading and the one the dead reckoning was anchored to are each off by up to
//     the most honest noise gives (2.74 deg, as above): 5.48 deg, rounded up;
//   age 45 ms: an honest reading is up to 30 ms old, a read cycle spreads over 5 ms, and a model
//     whose lags are a quarter off is behind or ahead by about 10 ms of its speed while it
//     speeds up;
//   time 30 ms: three readings in TRACK, two in PLAY and DRIVE, so one bad reading is no fault.
// The limit checks use the worst of the readout and the reckonings (in TRACK the limit band below, in
// PLAY and DRIVE the dead reckoning and a fast reckoning), none of which a readout can drag along,
// so a readout that sticks, drifts or under-reads cannot hide a joint running on toward its limit.
#define RELAY_FOLLOW_BAND_MDEG 6000
#define RELAY_FOLLOW_AGE_MS 45
#define RELAY_FOLLOW_MS 30
// In TRACK the dead reckoning is the host's motor model (MOT), trusted both ways: a model whose dead
// band or gains are far from the servo's is a following error, as CiA 402 counts "wrong closed-loop
// coefficients" (calibrate on the robot: ml.OnBoardLoop(calibrate=True)). Two bands about it say
// where the joint may be. Each is carried on by the model's speed and widened every millisecond by
// how far the model may be off, and each reading narrows it to where the reading's cell lies (the
// cell: half the band, RELAY_FOLLOW_AGE_MS - RELAY_JUMP_AGE_MS of the speed for a model's lags, and
// the way the joint moves RELAY_JUMP_AGE_MS of it for the reading's age). No reading moves the dead
// reckoning.
//   The following band is widened by RELAY_FOLLOW_MODEL_PERCENT of the model's speed (or the model's
//   stated error, if more: a model is held to no less than it states) and RELAY_FOLLOW_DRIFT_MDPS,
//   more than an honest model is off (a self-calibrated model on the perturbed ensemble is within
//   16 % of its travel, and the band's readings leave it room beyond),
//   and starts wherever an honest reading may put the joint. A reading whose cell misses it leaves
//   it as it was, and disagrees: a readout that sticks, or a joint held, misses it once the model has
//   gone some 6 deg on (at speed, the cell's age allowance more), however long the move before.
//   The limit band is widened by the model's own stated error (MOT, percent of its speed; at rest
//   the model is exact) and starts at the start reading's cell (the joint stood still before RUN).
//   Its edges are where the joint at least is, each way, by the model within what it states or by
//   the readings: each reading's cell narrows it, even one that misses it (each edge is the worse of
//   the two; the band is empty while they disagree). The limit checks take its edges, so an honest
//   move, whose model is within its stated error, never meets a limit it does not reach, however
//   long (a plan may end on a limit); and a readout that lies (sticks, drifts, under-reads,
//   re-zeroed below the gate) hides from them at most the band's reach below the joint: the start
//   cell and the stated error over the travel since RUN, or, once honest readings narrowed it, what
//   one honest reading may be off and the stated error over the travel since. With a model that
//   states little (the nominal one of the paper's servo, 2 %) that keeps a joint within 3 deg of its
//   limit; with one that states much (self-calibrated, 30 %) a lie slower than the stated error
//   cannot be told from an honest move, and the band lets it carry a joint up to that much of its
//   travel past a limit (PROTOCOL.md, "Safety on board").
// Over every RELAY_FOLLOW_WINDOW_MS of readings too, the readout's travel and the model's must agree
// within the band, the speed's age allowance and (both going the same way) RELAY_FOLLOW_MODEL_PERCENT
// of the model's travel; a window that does not (a readout going one way while the model goes the
// other) is FAULT FOLLOW at once.
#define RELAY_FOLLOW_MODEL_PERCENT 15
#define RELAY_FOLLOW_DRIFT_MDPS 500
#define RELAY_FOLLOW_WINDOW_MS 100
// In PLAY and DRIVE the host's PWMs drive motors the relay has no model of: their dead reckoning
// is the slowest motor the relay allows, and only a readout that falls behind it is a following
// error there (a readout ahead of it is any faster motor, and only the gate bounds it). That
// motor may stand still below PWM RELAY_FOLLOW_SURE_PWM (the paper's motors turn from PWM 8, a
// perturbed one from 10); at that PWM or more, held in one direction for RELAY_FOLLOW_SURE_MS (the
// Smart Servo's lags, 8 + 25 ms, three times over, a quarter slower), it turns at least at
// RELAY_FOLLOW_SURE_PERCENT of the eq 17 line's speed (a motor a quarter slower than the line,
// with room to spare); a higher PWM counts once it has held that long, a lower one at once (held
// from the first setpoint that sends it: a PLAY resends its PWMs with every setpoint). Its
// anchor is the reading when such a sure motion begins, and a reading ahead of it moves it on (it is
// the least the joint travelled: a readout that lags or under-reads cannot pull it back). Direction counts at any PWM outside the
// dead band, below RELAY_FOLLOW_SURE_PWM too: once no joint can still be turning against the way
// the PWM drives (follow.cpp, bound_ways: so even the slowest-braking joint has turned), a reading
// more than the band back past the furthest one since is FAULT FOLLOW at once (a motor wired in
// reverse, a hand pushing against it); and a
// joint at rest (the PWM at 0 and the fastest motor stopped) that moves by more than the band is a
// following error.
// Below that PWM, from RELAY_FOLLOW_CREEP_PWM on (the most a perturbed dead band reaches), it creeps
// at least at RELAY_FOLLOW_CREEP_DPS (the slowest honest servo turns at some 14 deg/s there: its
// Table 1 speed with gains a quarter low both ways, some 14.6; 60 % of that, so that a joint held
// at PWM 10 is a following error within 0.9 s), so a readout that stands while a
// joint creeps at PWM 10 or 11 is a following error too.
#define RELAY_FOLLOW_CREEP_PWM 10
#define RELAY_FOLLOW_CREEP_DPS 9
#define RELAY_FOLLOW_SURE_PWM 12
#define RELAY_FOLLOW_SURE_PERCENT 50
#define RELAY_FOLLOW_SURE_MS 150
// A drive paused by a PWM too low to be sure of (PWM 0 between pulses, or a stop and at once a new
// motion) resumes with its hold: the time it drove, less this many times the pause. The slowest
// motor gains its sure speed over RELAY_FOLLOW_SURE_MS, some 400 deg/s^2 at PWM 30, and any servo
// sheds it no faster than some 1900 deg/s^2 at PWM 0 (the simulator's 1500, a quarter more): a
// millisecond's pause undoes at most five of drive. (The hold began afresh at each pause: pulses of
// 140 ms with rests of 10 ms never made the slowest motor move, and a readout that showed a fifth of
// the travel carried a joint 348 deg past its limit.)
#define RELAY_FOLLOW_PAUSE_COST 5
// The fast reckoning of PLAY and DRIVE is the fastest motor the limit checks allow: at the eq 17
// line's speed (+5 %) while driven, and shedding speed no faster than the slowest Smart Servo
// once its PWM drops. It is not re-anchored to each reading: it is pushed up to a reading ahead of
// it, and a reading pulls it back to lead by up to RELAY_FOLLOW_LEAD_MS of its speed once the PWM in
// force has held RELAY_FOLLOW_SURE_MS (before, its instant answer to a new PWM says nothing of the
// readout; a host's closed loop that changes the PWM every tick keeps it at the readings). 60 ms is
// an honest readout's age (35 ms) and the Smart Servo's lags (8 + 25 ms) that the fastest motor does
// not have. Once the PWMs since the last news (a reading past the furthest yet the way it goes)
// have driven it, at their eq 17 speeds, further than the band that way, only news pulls it back (a
// readout that sticks, or flickers about a value: the joint may run on), and a joint coming to rest
// with no news since its PWM began to drive pulls nothing back; a drive netting no further than the band (a
// host's loop dithering about a goal) lets any reading. Without a model of the motor
// (PLAY and DRIVE have none) a readout that shows a fixed fraction of the travel no smaller than
// the slowest honest motor's (some 55 % of the line) cannot be told from that motor, and is bounded
// only so; in TRACK the host's model tells them apart. Its decelerations:
// coasting (a dead-band PWM) at RELAY_FOLLOW_COAST_DPS2 (400 deg/s^2, the
// simulator's assumption, less a quarter, and some), braking (PWM 0) at RELAY_FOLLOW_BRAKE_DPS2
// (1500, less a quarter), reversing at RELAY_FOLLOW_REVERSE_DPS2 (the 3000 deg/s^2 acceleration
// limit, less a quarter; at a PWM below RELAY_FOLLOW_CREEP_PWM, which some servo's dead band
// holds, only coasting). (In TRACK the tracker's model coasts as the host's MOT says.)
// The fastest any servo may gain speed, for the direction check's bounds (follow.cpp, bound_ways):
// the simulator's 3000 deg/s^2 acceleration limit, a quarter more, and some.
#define RELAY_FOLLOW_ACCEL_DPS2 4000
#define RELAY_FOLLOW_LEAD_MS 60
#define RELAY_FOLLOW_COAST_DPS2 250
#define RELAY_FOLLOW_BRAKE_DPS2 1000
#define RELAY_FOLLOW_REVERSE_DPS2 2000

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

// ---- On-board tracking (PROTOCOL.md "On-board tracking"; morolab/control/onboard.py) -----------

// Segments the relay holds at once (MOT, GOAL, CO, SEG, then RUN; a longer plan's segments follow
// during TRACK, as the tracker frees the ones it has passed). One segment is
// 3 + 4 x 6 x RELAY_SERVO_COUNT bytes: 40 x 75 = 3000 bytes with 3 servos.
#define RELAY_TRACK_SEGMENTS 40
// Longest segment, ms, and the largest coefficient, millidegrees (CO).
#define RELAY_TRACK_SEGMENT_MS_MAX 30000
// RUN, and the plan's first SEG, refuse a joint whose readout lies outside its limits or further
// than this from where the plan starts it, degrees (the host plans from the rounded readout and
// refuses more than 3 deg itself): the segments' peaks are checked, not a lurch to the start.
#define RELAY_RUN_START_DEG 5
#define RELAY_TRACK_COEFFICIENT_MAX 9999999L
// The model's stated error (MOT's last number): how far its speed may be off, percent. The host
// says it: the nominal model of a servo of the paper's own kind, the project's figure for
// self-calibration on the perturbed ensemble, or what a lab measured on its robot.
#define RELAY_TRACK_ERROR_MIN_PERCENT 1
#define RELAY_TRACK_ERROR_MAX_PERCENT 50

// The controller's constants. The Python mirror (morolab/control/onboard.py) has the same values
// and a test reads this header to prove it: change them together.
// The readout and control period, ms: three angle reads take about 5 ms of the bus, and a tick
// waits for its read cycle, so with a PWM write per servo (each answered) the ticks come about 13 ms
// apart. The plan's clock moves on one period a tick (kept on the ticks' time, it made the board's
// lines worse: README, "closed loop").
#define RELAY_TRACK_PERIOD_MS 10
// A decision's PWMs act this long after it (the writes go out within 0-4.5 ms).
#define RELAY_TRACK_COMMAND_DELAY_MS 3
// Position-error gain, 1/1000 s^-1 (8 /s: a 1 degree error is corrected in about 0.12 s).
#define RELAY_TRACK_KP_MILLI 8000
// Feedforward look-ahead, ms: the driver and rotor lags while a joint speeds up, the driver and
// coasting lags while it slows down (the plan's speed at the later instant is the lower one).
#define RELAY_TRACK_LEAD_MS 30
#define RELAY_TRACK_LEAD_COAST_MS 60
// A PWM inside the dead band: the motor coasts (PWM 0 brakes at 1500 deg/s^2, with a jerk).
#define RELAY_TRACK_COAST_PWM 2
// A predicted rest this close short of the goal is good enough to cut, millidegrees.
#define RELAY_TRACK_CUT_BAND_MDEG 30
// The drive is cut only below this many percent of the floor speed (unless it overshoots anyway).
#define RELAY_TRACK_CUT_SPEED_PERCENT 150
// A joint at rest further than this from its goal gets a floor pulse, millidegrees; at most
// RELAY_TRACK_MAX_TOPUPS of them, each at most RELAY_TRACK_MAX_PULSE_MS long.
#define RELAY_TRACK_TOPUP_BAND_MDEG 80
#define RELAY_TRACK_MAX_TOPUPS 4
#define RELAY_TRACK_MAX_PULSE_MS 40
// A pulse's length is chosen in steps of this many ms; a predicted landing steps the model at most
// LANDING_STEPS ms (while the drive outruns the rotor, or the coast is limited) before its closed form.
#define RELAY_TRACK_PULSE_STEP_MS 2
#define RELAY_TRACK_LANDING_STEPS 60
// The plan's clock runs at full rate while every joint lags it by less than LAG_BAND and slows
// to a tenth as the worst lag grows by LAG_SPAN more, millidegrees.
#define RELAY_TRACK_LAG_BAND_MDEG 400
#define RELAY_TRACK_LAG_SPAN_MDEG 1500
// The estimate's interval widens by this much of the modelled speed, percent, plus DRIFT
// (millidegrees per second): how far the model is trusted between readouts.
#define RELAY_TRACK_SPEED_DOUBT_PERCENT 5
#define RELAY_TRACK_DRIFT_MDPS 300
// What the estimator expects of a reading (issue 25: the readout's stated model, morolab.readout):
// its cell is widened by READ_NOISE, millidegrees, the 0.05 deg noise (1 sd) assumed of a Smart
// Servo's encoder; and a reading whose widened cell misses the estimate's interval, other than
// ahead of a moving model (where a motor faster than its model shows), is set aside as an outlier
// until the next reading misses it on the same side too (then the estimate is pinned to it, as far
// as the joint can have moved in the two periods).
#define RELAY_TRACK_READ_NOISE_MDEG 50
// A joint believed slower than this is at rest, millidegrees per second.
#define RELAY_TRACK_REST_SPEED_MDPS 300
// The feedforward learns how fast each motor really runs against its model, per direction: the
// readouts' corrections of the estimate while the joint runs faster than ADAPT_SPEED (millidegrees
// per second), against the model's travel, trusted in proportion below ADAPT_TRAVEL of it and
// halved past FORGET_TRAVEL (millidegrees), the ratio held within RATIO_ERRORS times the error the
// model states (MOT: a model is corrected by at most twice what it claims) and RATIO_MIN..RATIO_MAX
// percent.
// The PWMs and the cut's and top-ups' predictions use it; the estimate and the safety checks keep
// the model as sent (a readout that lies can change how hard the relay drives, never where its
// checks reckon the joint is).
#define RELAY_TRACK_ADAPT_SPEED_MDPS 3000
#define RELAY_TRACK_ADAPT_TRAVEL_MDEG 3000
#define RELAY_TRACK_FORGET_TRAVEL_MDEG 90000
#define RELAY_TRACK_RATIO_MIN_PERCENT 60
#define RELAY_TRACK_RATIO_MAX_PERCENT 160
#define RELAY_TRACK_RATIO_ERRORS 2
// E frames (the estimates, and how long the tick's decision took) every this many ticks.
#define RELAY_TRACK_E_EVERY 2
// A tracked move not finished this many times its plan's duration plus TIMEOUT_MS after RUN is
// FAULT LATE <j> <error>: the joint furthest from its goal, and that error in 0.01 degree (a
// timed-out move is not an arrival). The plan's clock slows to a tenth at the most, so a joint
// that lags that long is held back by something the plan does not know.
#define RELAY_TRACK_TIMEOUT_FACTOR 3
#define RELAY_TRACK_TIMEOUT_MS 4000
// A tracked move whose joints are all done (at rest, their top-ups spent) with a joint's estimate
// further than this from its goal, millidegrees, is FAULT SHORT <j> <error>, not DONE: a move that
// came to rest off its goal did not arrive (a motor model far from its servo, a readout that
// stuck in the last degrees). An honest move rests within TOPUP_BAND after at most MAX_TOPUPS
// pulses, but the noisiest honest readout the project models (see the readout's checks below)
// can leave the estimate that far off: half the readout's 1-degree cell, a one-degree outlier
// and 5 sd of 0.2 degree (up to 1.24 degrees seen). Beyond that the move did not arrive.
#define RELAY_TRACK_ARRIVE_MDEG 2500
// The reference's look-ahead past the plan's clock, ms at full rate (the middle of the command
// window, 3 + 5 ms, plus the coasting lead): the segments queued must reach this far, or the
// host fell behind the robot (FAULT UNDERRUN).
#define RELAY_TRACK_AHEAD_MS 68
// The calibration line every motor model bends from (the paper's eq 17), in millionths.
#define RELAY_TRACK_SLOPE_MICRO 3509600L
#define RELAY_TRACK_INTERCEPT_MICRO 8974000L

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
#if RELAY_SERVO_TIMEOUT_MS < 2 || RELAY_SERVO_TIMEOUT_MS > 20
#error "RELAY_SERVO_TIMEOUT_MS must be 2..20: a servo frame and its answer take about 1.5 ms"
#endif
#if RELAY_SERVO_LOST_MISSES < 1 || RELAY_SERVO_LOST_MISSES > 5
#error "RELAY_SERVO_LOST_MISSES must be 1..5"
#endif
#if (RELAY_RX_BUFFER & (RELAY_RX_BUFFER - 1)) || RELAY_RX_BUFFER < 64 || RELAY_RX_BUFFER > 256
#error "RELAY_RX_BUFFER must be a power of two within 64..256"
#endif
#if (RELAY_TX_BUFFER & (RELAY_TX_BUFFER - 1)) || RELAY_TX_BUFFER < 128 || RELAY_TX_BUFFER > 256
#error "RELAY_TX_BUFFER must be a power of two within 128..256"
#endif
#if RELAY_BRAKE_DPS2 < 100 || RELAY_V_MAX_DPS < 50 || RELAY_STOP_LATENCY_MS < 1
#error "limit prediction constants are out of range"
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
#if RELAY_WATCHDOG_MIN_MS < 10 || RELAY_WATCHDOG_MAX_MS > 100 || RELAY_WATCHDOG_DEFAULT_MS < RELAY_WATCHDOG_MIN_MS || RELAY_WATCHDOG_DEFAULT_MS > RELAY_WATCHDOG_MAX_MS
#error "the watchdog acts within at most 100 ms: RELAY_WATCHDOG_* must lie within 10..100"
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
#if RELAY_TRACK_SEGMENTS < 1 || RELAY_TRACK_SEGMENTS > 64
#error "RELAY_TRACK_SEGMENTS must be 1..64 (the Mega has 8 KB of RAM)"
#endif
#if RELAY_TRACK_PERIOD_MS < 5 || RELAY_TRACK_PERIOD_MS > 50 || RELAY_TRACK_COMMAND_DELAY_MS >= RELAY_TRACK_PERIOD_MS
#error "the tracker's period must be 5..50 ms and longer than its command delay"
#endif
#if RELAY_TRACK_MAX_PULSE_MS > 255 || RELAY_TRACK_COAST_PWM >= RELAY_DEAD_BAND_PWM
#error "top-up pulses fit a byte, and the coasting PWM lies inside the dead band"
#endif
#if RELAY_RPM_MIN < 1 || RELAY_RPM_MAX > 16383 || RELAY_RPM_MIN > RELAY_RPM_MAX
#error "MOVE speed range is wrong: 1..16383 rpm fit the servo frame"
#endif
#if RELAY_ANGLE_MAX > 2000 || RELAY_READ_MAX > 2140 || RELAY_READ_MAX < RELAY_ANGLE_MAX
#error "angles must fit 1e-6 degree units in 32 bits: RELAY_ANGLE_MAX <= RELAY_READ_MAX <= 2140"
#endif
#if RELAY_FOLLOW_MODEL_PERCENT < 1 || RELAY_FOLLOW_MODEL_PERCENT > 100 || RELAY_FOLLOW_WINDOW_MS < 50 || RELAY_RUN_START_DEG < 1
#error "the model's doubt is 1..100 % of its speed, its windows at least 50 ms, and a plan may start a degree off"
#endif
#if RELAY_FOLLOW_BAND_MDEG < 1000 || RELAY_FOLLOW_MS < 10 || RELAY_FOLLOW_AGE_MS < 30
#error "the following error must allow at least an honest reading's error: band >= 1 deg, age >= 30 ms, time >= 10 ms"
#endif
#if RELAY_JUMP_DPS < RELAY_V_MAX_DPS || RELAY_JUMP_AGE_MS < 30 || RELAY_JUMP_BAND_MDEG < RELAY_FOLLOW_BAND_MDEG
#error "the plausibility gate must allow every motion a servo can make and the noise of two readings"
#endif
#if RELAY_FOLLOW_SURE_PWM < RELAY_DEAD_BAND_PWM || RELAY_FOLLOW_CREEP_PWM < RELAY_DEAD_BAND_PWM || \
    RELAY_FOLLOW_CREEP_PWM > RELAY_FOLLOW_SURE_PWM || RELAY_FOLLOW_SURE_PERCENT > 100 || \
    RELAY_FOLLOW_SURE_PERCENT < 10 || RELAY_FOLLOW_SURE_MS < 100
#error "the slowest motor of PLAY and DRIVE must be at most as fast as any honest one"
#endif
#if RELAY_TRACK_AHEAD_MS < RELAY_TRACK_COMMAND_DELAY_MS + RELAY_TRACK_PERIOD_MS / 2 + RELAY_TRACK_LEAD_COAST_MS
#error "RELAY_TRACK_AHEAD_MS must cover the reference's whole look-ahead"
#endif
#if RELAY_PEAK_DEPTH < 4 || RELAY_PEAK_DEPTH > 10
#error "RELAY_PEAK_DEPTH must be 4..10 (each level costs some 60 bytes of stack)"
#endif
#if RELAY_MOVE_TOLERANCE_DEG < 0 || RELAY_MOVE_SETTLE_MS < 200
#error "RELAY_MOVE_SETTLE_MS below 200 ms would call a slow servo settled while it still moves"
#endif

#endif  // RELAY_CONFIG_H
