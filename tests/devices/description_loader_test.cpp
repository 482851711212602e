// The shipped descriptions load without a problem, and the loader's model says what the files say.
#include "fogrig/devices/description.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <set>

namespace dev = fogrig::devices;

namespace {

std::string all_diagnostics(const dev::LoadResult& r) {
  std::string s;
  for (const auto& d : r.diagnostics) s += dev::format_diagnostic(d) + "\n";
  return s;
}

}  // namespace

TEST(ShippedDescriptions, EveryOneLoadsWithoutErrorsOrWarnings) {
  ASSERT_GE(dev::shipped_descriptions().size(), 6u);
  std::set<std::string> names;
  int tables = 0, gyros = 0;
  for (const auto& s : dev::shipped_descriptions()) {
    const auto r = dev::load_description(s.name);
    EXPECT_TRUE(r.ok()) << s.path << "\n" << all_diagnostics(r);
    EXPECT_TRUE(r.diagnostics.empty()) << s.path << "\n" << all_diagnostics(r);
    if (!r.ok()) continue;
    EXPECT_EQ(r.description->name, s.name) << "[device] name must match the file name";
    EXPECT_EQ(r.description->path, "shipped:" + std::string(s.name));
    EXPECT_TRUE(names.insert(std::string(s.name)).second);
    (r.description->kind == dev::DescriptionKind::table ? tables : gyros)++;
    // The embedded text is the file in the tree, byte for byte.
    std::ifstream in(std::string(FOGRIG_SOURCE_DIR) + "/" + std::string(s.path), std::ios::binary);
    const std::string file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_EQ(file, s.text) << s.path;
  }
  EXPECT_GE(tables, 3);
  EXPECT_GE(gyros, 3);
}

TEST(ShippedDescriptions, ShippedNamesAndPaths) {
  EXPECT_TRUE(dev::is_shipped_name("fogrig-v1"));
  EXPECT_FALSE(dev::is_shipped_name("fogrig-v1.toml"));
  EXPECT_FALSE(dev::is_shipped_name("./fogrig-v1"));
  const auto r = dev::load_description("fogrig-v2");
  ASSERT_FALSE(r.ok());
  ASSERT_EQ(r.diagnostics.size(), 1u);
  EXPECT_NE(r.diagnostics[0].message.find("did you mean 'fogrig-v1'?"), std::string::npos)
      << r.diagnostics[0].message;
  // A path is read relative to the base directory.
  const auto p = dev::load_description("tables/fogrig-v1.toml",
                                       std::string(FOGRIG_SOURCE_DIR) + "/drivers/descriptions");
  EXPECT_TRUE(p.ok()) << all_diagnostics(p);
  EXPECT_THROW((void)dev::load_description("no/such/file.toml"), std::system_error);
}

TEST(FogrigV1, ModelMatchesRegisterMapV1) {
  const auto m = dev::shipped_table("fogrig-v1");
  EXPECT_EQ(m->axes, 3);
  EXPECT_EQ(m->registers.size(), 41u);
  EXPECT_EQ(m->modbus.word_order, dev::WordOrder::abcd);
  EXPECT_EQ(m->axis_base[0][2], 0x0300);
  const auto& rate = m->registers[static_cast<std::size_t>(m->role_register(dev::Role::rate))];
  EXPECT_EQ(rate.name, "RATE");
  EXPECT_EQ(rate.area, dev::Area::input);
  EXPECT_EQ(m->address(rate, 2), 0x0206);
  EXPECT_EQ(rate.type, dev::ValueType::f32);
  const int st = m->find_flag("CMD_REJECTED", true);
  ASSERT_GE(st, 0);
  EXPECT_EQ(m->flags[static_cast<std::size_t>(st)].at.bit, 13);
  EXPECT_EQ(m->flags[static_cast<std::size_t>(st)].role, dev::FlagRole::rejected);
  EXPECT_GE(m->find_flag("REMOTE", false), 0);  // the table's and the axis's REMOTE
  EXPECT_GE(m->find_flag("REMOTE", true), 0);
  EXPECT_EQ(m->faults.codes.size(), 13u);
  EXPECT_EQ(m->refusals.find(8)->name, "MODE_CHANGE_WHILE_MOVING");
  EXPECT_EQ(m->refusals.find(2)->role, static_cast<int>(dev::RefusalRole::not_enabled));
  EXPECT_EQ(m->mode_code(dev::Mode::rate)->value, 3);
  EXPECT_EQ(m->blocks.size(), 4u);
  ASSERT_NE(m->command(dev::CommandKind::rate), nullptr);
  EXPECT_EQ(m->command(dev::CommandKind::rate)->optional.size(), 1u);
  EXPECT_TRUE(m->capabilities[0].has(dev::Mode::sine));
  EXPECT_EQ(m->registers[static_cast<std::size_t>(m->confirm.counter)].name, "AXIS_SAMPLE_COUNTER");
}

TEST(KvhFormatA, ModelMatchesTheFrame) {
  const auto f = dev::shipped_gyro("kvh-format-a");
  EXPECT_EQ(f->length, 36u);
  EXPECT_EQ(f->sync, (std::vector<std::uint8_t>{0xFE, 0x81, 0xFF, 0x55}));
  EXPECT_EQ(f->checksum.kind, dev::ChecksumKind::crc32_mpeg2);
  EXPECT_EQ(f->checksum.at, 32u);
  EXPECT_EQ(f->checksum.last, 31u);
  ASSERT_EQ(f->channels.size(), 1u);
  EXPECT_EQ(f->channels[0].field.offset, 12u);
  EXPECT_EQ(f->channels[0].conv.by_value.size(), 2u);
  EXPECT_EQ(f->channels[0].conv.by_value[0].unit->name, "rad");
  EXPECT_EQ(f->sequence->modulo, 128u);
  EXPECT_EQ(f->settings.size(), 2u);
  EXPECT_EQ(f->settings[static_cast<std::size_t>(f->find_setting("tempunits"))].values[f->settings[static_cast<std::size_t>(f->find_setting("tempunits"))].default_index], "C_100");
  ASSERT_TRUE(f->commands.has_value());
  EXPECT_EQ(f->commands->binary.size(), 1u);
  EXPECT_EQ(f->rate.device_hz.size(), 12u);
}

TEST(Units, ConversionsKeepTheHandWrittenArithmetic) {
  const auto* udeg = dev::find_unit("udeg");
  ASSERT_NE(udeg, nullptr);
  for (const std::int32_t v : {0, 1, 7, 123456789, -359999999, 2147483647})
    EXPECT_EQ(udeg->to(v), static_cast<double>(v) / 1e6);
  const auto* rad = dev::find_unit("rad");
  EXPECT_EQ(rad->to(1.0), 180.0 / 3.14159265358979323846);
  EXPECT_EQ(dev::find_unit("deg/h")->to(3600.0), 1.0);
  EXPECT_EQ(dev::find_unit("rev")->to(2.0), 720.0);
  EXPECT_EQ(dev::Scale::from(0.01).apply(3000.0), 30.0);
  EXPECT_EQ(dev::Scale::from(0.01).apply(-1234.0), -12.34);
  EXPECT_EQ(dev::Scale::from(0.01).invert(30.0), 3000.0);
  EXPECT_EQ(dev::Scale::from(2.5, 1.0).apply(2.0), 6.0);
  EXPECT_EQ(dev::Scale::from(2.5, 1.0).invert(6.0), 2.0);
  EXPECT_EQ(dev::find_unit("furlong"), nullptr);
}
