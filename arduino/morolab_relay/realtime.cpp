// realtime.cpp: see realtime.h.

#include "realtime.h"

#include "host_serial.h"
#include "servo_bus.h"

bool realtime_service() {
  servo_bus_poll();
  if (!host_stop_pending()) return false;
  if (!servo_bus_halted()) servo_bus_halt();
  return true;
}
