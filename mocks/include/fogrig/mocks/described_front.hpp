#pragma once
/// The table's Modbus front end for any table map description (`fogrig-mock --table-device
/// FILE`, docs/mock.md "Serving a description"): a protocols::desc::RegisterImage holds every
/// register the description declares, with its addresses, areas, types, word orders and
/// scales; requests are checked and executed against it. What a client writes is handed to the
/// simulated table (TurntableSim, the existing physics) by meaning, not by address: each
/// register's role (a demand, a limit, a tolerance, the watchdog...) and each control's command
/// (the GO of `rate`, the STOP of `stop`, the level ENABLE of `enable`...) become the
/// simulation's own inputs; the simulation's state comes back as the described telemetry
/// (position, rate, flags by role, fault and refusal codes by role, the counter at its width).
///
/// The simulation speaks fogrig's map v1 internally; its registers are reached through the
/// shipped fogrig-v1 description, so nothing here knows a register address. Not thread-safe:
/// the caller holds the bench's lock.
#include <chrono>
#include <memory>
#include <optional>
#include <vector>

#include "fogrig/devices/readings.hpp"
#include "fogrig/devices/table_map.hpp"
#include "fogrig/protocols/described_table.hpp"

namespace fogrig::mocks {

class TurntableSim;

class DescribedFront {
 public:
  using WallTime = std::chrono::steady_clock::time_point;
  explicit DescribedFront(std::shared_ptr<const devices::TableMap> map);

  [[nodiscard]] const devices::TableMap& map() const noexcept { return *map_; }
  [[nodiscard]] int unit_id() const noexcept { return map_->modbus.unit_id; }

  /// At power-up: a table whose description has no remote request (a PLC in remote from the
  /// start) grants remote control at once.
  void attach(TurntableSim& sim, WallTime now);
  /// The request's verdict by the map's address rules (nullopt: execute it).
  [[nodiscard]] std::optional<protocols::modbus::Exception> check(
      const protocols::desc::ServerRequest& r) const {
    return image_.check(r);
  }
  /// Executes a checked request: the image refreshed from the simulation's last update, a read
  /// answered from it, a write stored and handed to the simulation. nullopt: the simulation
  /// refuses a written value (a NaN limit: exception 03), and nothing was stored.
  std::optional<std::vector<std::uint16_t>> execute(const protocols::desc::ServerRequest& r,
                                                    TurntableSim& sim, WallTime now);

 private:
  void refresh(const TurntableSim& sim);
  bool apply(const std::vector<protocols::desc::RegisterImage::Change>& changes,
             TurntableSim& sim, WallTime now);
  /// Writes a value of role `role` to the simulation's register of that role; false when it
  /// refuses it.
  bool put(devices::Role role, int axis, double canonical, TurntableSim& sim, WallTime now,
           bool check_only);
  void follow_demands(const protocols::desc::ServerRequest& r, TurntableSim& sim, WallTime now);
  void pulse_v1(const char* control, int axis, TurntableSim& sim, WallTime now);
  void level_v1(const char* control, int axis, bool on, TurntableSim& sim, WallTime now);
  [[nodiscard]] int command_of_control(int control) const;

  std::shared_ptr<const devices::TableMap> map_;
  protocols::desc::RegisterImage image_;
  std::shared_ptr<const devices::TableMap> v1_;  // the simulation's own map
  protocols::desc::TableCodec v1_codec_;
  devices::TableReading v1_reading_;
  std::vector<std::uint16_t> v1_levels_;
  std::vector<int> go_rose_;  // per axis: this request raised its GO  // (axis 0..3) level bits of SYS_CONTROL / AXIS_CONTROL
};

}  // namespace fogrig::mocks
