// The description-driven confirmation (protocols::desc::TableCodec::confirms with fogrig-v1)
// judges every telemetry as drivers::confirms does for register map v1: random axis states,
// encoded as the table sends them, decoded by the generic codec, and tickets of every goal.
#include <gtest/gtest.h>

#include <random>

#include "fogrig/devices/description.hpp"
#include "fogrig/drivers/turntable.hpp"
#include "fogrig/protocols/described_table.hpp"

namespace tt = fogrig::protocols::turntable;
namespace desc = fogrig::protocols::desc;
namespace dev = fogrig::devices;
using fogrig::drivers::AxisState;
using fogrig::drivers::MotionTicket;

TEST(DescribedConfirm, JudgesLikeTheDriversConfirmation) {
  const desc::TableCodec codec(dev::shipped_table("fogrig-v1"));
  std::mt19937 rng(31);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int confirmed = 0, trials = 0;
  for (int i = 0; i < 20000; ++i) {
    const int axis = 1 + i % 3;
    MotionTicket t;
    t.axis = axis;
    t.goal = static_cast<MotionTicket::Goal>(rng() % 4);
    t.mode = static_cast<tt::Mode>(rng() % 7);
    t.rate_dps = 100.0 * u(rng);
    t.target_deg = 720.0 * u(rng);
    t.target_on_circle = rng() % 2;
    t.at_rate_tol_dps = 0.05 * (1.0 + u(rng));
    t.in_position_tol_deg = 0.002 * (1.0 + u(rng));
    t.counter = static_cast<std::uint32_t>(rng() % 3 == 0 ? 0xFFFFFFF0u + rng() % 32 : rng());
    AxisState s;
    s.axis = axis;
    auto& r = s.raw;
    // Near the goal most of the time, so both verdicts occur.
    r.sample_counter = t.counter + static_cast<std::uint32_t>(static_cast<int>(rng() % 5) - 2);
    r.status = static_cast<std::uint16_t>(rng());
    if (rng() % 2) r.status &= static_cast<std::uint16_t>(~tt::axis_status::FAULT);
    r.mode_actual = rng() % 3 == 0 ? static_cast<std::uint16_t>(rng() % 8) : static_cast<std::uint16_t>(t.mode);
    r.rate_dps = static_cast<float>(t.rate_dps + t.at_rate_tol_dps * 3.0 * u(rng));
    const double angle = t.target_deg + t.in_position_tol_deg * 3.0 * u(rng) + (rng() % 4 == 0 ? 360.0 : 0.0);
    r.revolutions = static_cast<std::int32_t>(std::floor(angle / 360.0));
    r.position_udeg = *tt::deg_to_udeg(angle - 360.0 * r.revolutions);
    // The generic side reads the same telemetry off the wire.
    const auto words = tt::encode(r, tt::WordOrder::abcd);
    auto reading = codec.reading();
    const auto polls = codec.poll_reads();
    codec.decode(polls.at(static_cast<std::size_t>(axis)), words, reading);
    desc::Ticket g;
    g.axis = axis;
    g.goal = static_cast<desc::Ticket::Goal>(t.goal);
    g.mode = static_cast<dev::Mode>(t.mode);
    g.rate_dps = t.rate_dps;
    g.target_deg = t.target_deg;
    g.target_on_circle = t.target_on_circle;
    g.at_rate_tol_dps = t.at_rate_tol_dps;
    g.in_position_tol_deg = t.in_position_tol_deg;
    g.counter = t.counter;
    const bool want = fogrig::drivers::confirms(t, s);
    ASSERT_EQ(codec.confirms(g, reading), want)
        << "goal " << static_cast<int>(t.goal) << " status " << r.status << " counter " << r.sample_counter
        << " vs " << t.counter << " rate " << r.rate_dps << " vs " << t.rate_dps << " mode " << r.mode_actual;
    confirmed += want;
    ++trials;
  }
  // Both verdicts were exercised.
  EXPECT_GT(confirmed, trials / 50);
  EXPECT_LT(confirmed, trials - trials / 50);
}
