#include "fogrig/protocols/turntable_map.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <map>
#include <set>

namespace tt = fogrig::protocols::turntable;

TEST(TurntableMap, TableIsConsistent) {
  // No two registers of one table and scope overlap; widths match types.
  std::map<std::tuple<tt::Table, bool>, std::set<std::uint16_t>> used;
  std::set<std::string_view> names;
  for (const auto& r : tt::registers()) {
    EXPECT_TRUE(names.insert(r.name).second) << "duplicate name " << r.name;
    const bool wide = r.type == tt::RegType::f32 || r.type == tt::RegType::i32 || r.type == tt::RegType::u32;
    EXPECT_EQ(r.width, wide ? 2 : 1) << r.name;
    EXPECT_EQ(r.access, r.table == tt::Table::input ? tt::Access::read_only : tt::Access::read_write) << r.name;
    for (std::uint16_t w = 0; w < r.width; ++w)
      EXPECT_TRUE((used[{r.table, r.per_axis}].insert(static_cast<std::uint16_t>(r.offset + w)).second))
          << "overlap at " << r.name;
  }
  // The axis blocks are contiguous: 30 holding registers, 26 input registers.
  EXPECT_EQ((used[{tt::Table::holding, true}].size()), tt::hold::kAxisCount);
  EXPECT_EQ((*used[{tt::Table::holding, true}].rbegin()), tt::hold::kAxisCount - 1);
  EXPECT_EQ((used[{tt::Table::input, true}].size()), tt::input::kAxisCount);
  EXPECT_EQ((used[{tt::Table::input, false}].size()), tt::input::kGlobalCount);
  EXPECT_EQ((used[{tt::Table::holding, false}].size()), tt::hold::kGlobalCount);
}

TEST(TurntableMap, AddressesFollowTheSpec) {
  EXPECT_EQ(tt::axis_base(1), 0x0100);
  EXPECT_EQ(tt::axis_base(3), 0x0300);
  EXPECT_EQ(tt::find_register("DEMAND_RATE")->address(1), 0x0104);
  EXPECT_EQ(tt::find_register("SETTLE_MS")->address(2), 0x021D);
  EXPECT_EQ(tt::find_register("FACTORY_ACCEL_MAX")->address(3), 0x0318);
  EXPECT_EQ(tt::find_register("SAMPLE_COUNTER")->address(), 0x0006);
  EXPECT_EQ(tt::find_register("RATE")->unit, "deg/s");
  EXPECT_EQ(tt::find_register("POSITION")->type, tt::RegType::i32);
  EXPECT_EQ(tt::find_register("NOPE"), nullptr);
}

TEST(TurntableMap, LocateFindsRegistersAndRefusesGaps) {
  const auto l = tt::locate(tt::Table::holding, 0x0205);
  ASSERT_TRUE(l.has_value());
  EXPECT_EQ(l->reg->name, "DEMAND_RATE");
  EXPECT_EQ(l->axis, 2);
  EXPECT_EQ(l->word, 1);
  EXPECT_EQ(tt::locate(tt::Table::input, 0x0119)->reg->name, "FACTORY_ACCEL_MAX");
  EXPECT_FALSE(tt::locate(tt::Table::input, 0x011A).has_value());   // past the axis block
  EXPECT_FALSE(tt::locate(tt::Table::holding, 0x011E).has_value());
  EXPECT_FALSE(tt::locate(tt::Table::holding, 0x0003).has_value());  // global gap
  EXPECT_FALSE(tt::locate(tt::Table::holding, 0x0400).has_value());  // no axis 4
  EXPECT_EQ(tt::locate(tt::Table::input, 0x0004)->reg->name, "UPTIME_S");
}

TEST(TurntableMap, EnumNames) {
  EXPECT_EQ(tt::to_string(tt::Mode::relative_position), "RELATIVE_POSITION");
  EXPECT_EQ(tt::to_string(tt::FaultCode::overspeed), "OVERSPEED");
  EXPECT_EQ(tt::to_string(tt::FaultCode::cable_wrap), "CABLE_WRAP");
  EXPECT_EQ(tt::to_string(tt::RejectCode::rate_over_limit), "RATE_OVER_LIMIT");
  EXPECT_EQ(tt::to_string(tt::RejectCode::not_finite), "NOT_FINITE");
  EXPECT_EQ(tt::to_string(static_cast<tt::FaultCode>(40)), "UNKNOWN(40)");
  EXPECT_EQ(tt::parse_mode("rate"), tt::Mode::rate);
  EXPECT_EQ(tt::parse_mode("relative-position"), tt::Mode::relative_position);
  EXPECT_FALSE(tt::parse_mode("spin").has_value());
  EXPECT_EQ(tt::status_bits_to_string(tt::axis_status::ENABLED | tt::axis_status::AT_RATE), "ENABLED|AT_RATE");
  EXPECT_EQ(tt::status_bits_to_string(0), "-");
  EXPECT_EQ(tt::status_bits_to_string(tt::axis_status::WATCHDOG), "WATCHDOG");
  EXPECT_EQ(tt::sys_status_bits_to_string(tt::sys_status::SIMULATION | tt::sys_status::REMOTE), "REMOTE|SIMULATION");
}

TEST(TurntableMap, Float32WordOrders) {
  // docs/protocols.md: 10.0 -> 0x4120 0x0000 (ABCD).
  std::array<std::uint16_t, 2> r{};
  tt::put_f32(r, 10.0f, tt::WordOrder::abcd);
  EXPECT_EQ(r, (std::array<std::uint16_t, 2>{0x4120, 0x0000}));
  tt::put_f32(r, 10.0f, tt::WordOrder::cdab);
  EXPECT_EQ(r, (std::array<std::uint16_t, 2>{0x0000, 0x4120}));
  EXPECT_FLOAT_EQ(tt::get_f32(r, tt::WordOrder::cdab), 10.0f);
  EXPECT_NE(tt::get_f32(r, tt::WordOrder::abcd), 10.0f);
}

TEST(TurntableMap, Int32MicroDegrees) {
  std::array<std::uint16_t, 2> r{};
  tt::put_i32(r, -1, tt::WordOrder::abcd);
  EXPECT_EQ(r, (std::array<std::uint16_t, 2>{0xFFFF, 0xFFFF}));
  tt::put_i32(r, 359999999, tt::WordOrder::abcd);
  EXPECT_EQ(r, (std::array<std::uint16_t, 2>{0x1575, 0x29FF}));
  EXPECT_EQ(tt::get_i32(r, tt::WordOrder::abcd), 359999999);
  tt::put_i32(r, 359999999, tt::WordOrder::cdab);
  EXPECT_EQ(r, (std::array<std::uint16_t, 2>{0x29FF, 0x1575}));
  EXPECT_EQ(tt::deg_to_udeg(90.0), 90000000);
  EXPECT_EQ(tt::deg_to_udeg(-0.0000005), -1);  // rounds half away from zero
  EXPECT_EQ(tt::deg_to_udeg(0.0000004), 0);
  EXPECT_FALSE(tt::deg_to_udeg(2200.0).has_value());  // beyond int32 micro-degrees
  EXPECT_FALSE(tt::deg_to_udeg(std::nan("")).has_value());
  EXPECT_DOUBLE_EQ(tt::udeg_to_deg(-45500000), -45.5);
}
