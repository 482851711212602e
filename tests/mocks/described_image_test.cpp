// The server side of the description-driven table codec (protocols::desc::RegisterImage) with
// fogrig-v1 answers every request as fogrig-mock's Modbus slave does today (ModbusSlave::check):
// the same exception, or none, for every function, address and count of the map's range.
#include <gtest/gtest.h>

#include "fogrig/devices/description.hpp"
#include "fogrig/mocks/modbus_slave.hpp"
#include "fogrig/protocols/described_table.hpp"

namespace mb = fogrig::protocols::modbus;
namespace desc = fogrig::protocols::desc;

TEST(DescribedImage, SameExceptionsAsTheMocksSlave) {
  const desc::RegisterImage img(fogrig::devices::shipped_table("fogrig-v1"));
  int requests = 0;
  for (const auto fc : {mb::Function::read_holding_registers, mb::Function::read_input_registers,
                        mb::Function::write_single_register, mb::Function::write_multiple_registers}) {
    for (std::uint32_t a = 0; a < 0x0420; ++a) {
      for (const std::uint16_t n : {1, 2, 3, 5, 7, 9, 26, 30, 31}) {
        if ((fc == mb::Function::write_single_register) != (n == 1)) continue;
        mb::Request q;
        q.function = fc;
        q.address = static_cast<std::uint16_t>(a);
        q.count = n;
        if (fc == mb::Function::write_single_register || fc == mb::Function::write_multiple_registers)
          q.values.assign(n, 0);
        desc::ServerRequest r;
        r.function = static_cast<std::uint8_t>(fc);
        r.address = q.address;
        r.count = q.count;
        r.values = q.values;
        const auto want = fogrig::mocks::ModbusSlave::check(q);
        const auto got = img.check(r);
        ASSERT_EQ(got.has_value(), want.has_value()) << "fc " << int(r.function) << " at " << a << " x" << n;
        if (want) {
          ASSERT_EQ(*got, *want) << "fc " << int(r.function) << " at " << a << " x" << n;
        }
        ++requests;
      }
    }
  }
  EXPECT_GT(requests, 10000);
  // Functions the map has no area for: the mock's PDU parser answers 01 for them.
  for (const std::uint8_t fc : {0x01, 0x02, 0x05, 0x0F, 0x2B}) {
    desc::ServerRequest r;
    r.function = fc;
    r.count = 1;
    r.values = {0};
    EXPECT_EQ(img.check(r), mb::Exception::illegal_function) << int(fc);
  }
}
