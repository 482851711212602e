#pragma once
#include <functional>
#include <memory>
#include <vector>

#include "fogrig/drivers/endpoints.hpp"
#include "fogrig/drivers/gyroscope.hpp"
#include "fogrig/drivers/serial_ports.hpp"
#include "fogrig/drivers/turntable.hpp"
#include "fogrig/rig/session.hpp"

namespace fogrig::cli {

/// Capabilities provided by the executable (rig/app/main.cpp), which alone links the real
/// drivers; tests provide fakes. The device makers are a session's (rig::SessionDevices:
/// make_turntable, make_gyroscope), which `fogrig run` hands to rig::Session as they are.
struct Context : rig::SessionDevices {
  std::function<std::vector<drivers::SerialPortInfo>()> list_serial_ports;
};

}  // namespace fogrig::cli
