// realtime.h: the stop byte acted on inside any computation longer than a millisecond (PROTOCOL.md
// "Real-time bytes"), as GRBL's protocol_execute_realtime() is called inside its long loops.
//
// A long computation calls realtime_service() every millisecond or so: the servo bus is served,
// and when a '!' has arrived that the main loop has not acted on yet, every servo gets PWM 0 at
// once (servo_bus_halt: no PWM but 0 goes out until the stop has ended every move) and it returns
// true: the computation ends and its result is not used. The main loop acts on the stop in full at
// the start of its next pass (protocol_realtime).

#ifndef REALTIME_H
#define REALTIME_H

bool realtime_service();

#endif  // REALTIME_H
