// fogrig-mock's rate table, driven over real Modbus TCP and RTU with libmodbus as the client:
// the map, its exceptions, every mode reaching its target within the physics, the limits, the
// watchdog, several clients at once, and the reply faults.
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <thread>

#include "fogrig/protocols/modbus_adu.hpp"
#include "mock_client.hpp"

namespace {

using namespace fogrig::test;
namespace tt = fogrig::protocols::turntable;
namespace mb = fogrig::protocols::modbus;
using tt::WordOrder;

bool has(const tt::AxisTelemetry& t, std::uint16_t bit) {
  return t.has(bit);
}

// Reads from a socket or pty until `n` bytes came (or 5 s without data, or EOF).
std::vector<std::uint8_t> read_at_least(int fd, std::size_t n) {
  std::vector<std::uint8_t> got;
  while (got.size() < n) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 5000) <= 0) break;
    std::uint8_t buf[256];
    const ssize_t k = read(fd, buf, sizeof buf);
    if (k <= 0) break;
    got.insert(got.end(), buf, buf + k);
  }
  return got;
}

// A plain TCP connection to the mock (for bytes libmodbus would not send).
int connect_to(int port) {
  const int s = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  if (connect(s, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    close(s);
    return -1;
  }
  return s;
}

// Waits until the peer closes `fd` (EOF or reset); false after `limit` without that.
bool wait_closed(int fd, std::chrono::milliseconds limit) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 100) <= 0) continue;
    std::uint8_t b[64];
    const ssize_t k = recv(fd, b, sizeof b, 0);
    if (k <= 0) return true;
  }
  return false;
}

class TcpMock : public ::testing::Test {
 protected:
  void start(std::vector<std::string> extra = {}) {
    std::vector<std::string> args{"--tcp", "127.0.0.1:0", "--seed", "3"};
    args.insert(args.end(), extra.begin(), extra.end());
    mock.emplace(args, dir);
    ASSERT_TRUE(mock->ready()) << mock->log();
  }
  MbClient client() { return MbClient::tcp(mock->host(), mock->port()); }
  TempDir dir;
  std::optional<MockProcess> mock;
};

TEST_F(TcpMock, ServesTheMapAndItsExceptions) {
  start();
  auto c = client();
  const auto sys = c.system();
  EXPECT_EQ(sys.protocol_version, tt::kProtocolVersion);
  EXPECT_EQ(sys.axis_count, 3);
  EXPECT_TRUE(sys.has(tt::sys_status::SIMULATION));
  EXPECT_TRUE(sys.has(tt::sys_status::AMP_POWER_OK));
  const auto a1 = c.axis(1);
  EXPECT_EQ(a1.factory_rate_max_dps, 1000.0f);
  EXPECT_TRUE(has(a1, tt::axis_status::HOMED));
  std::vector<std::uint16_t> r;
  uint8_t bits[8];
  EXPECT_EQ(modbus_read_bits(c.ctx(), 0, 8, bits), -1);  // FC01: not a function of the map
  EXPECT_EQ(errno, EMBXILFUN);
  EXPECT_EQ(c.read_holding(0x0003, 1, r), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(c.read_input(0x0100, 27, r), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(modbus_write_register(c.ctx(), 0x0104, 0x4120), -1);  // half of DEMAND_RATE
  EXPECT_EQ(errno, EMBXILVAL);
  // 126 registers: libmodbus will not send that, so the request goes raw.
  const std::uint8_t raw[] = {tt::kUnitId, 0x03, 0x00, 0x00, 0x00, 0x7E};
  ASSERT_GT(modbus_send_raw_request(c.ctx(), raw, sizeof raw), 0);
  std::uint8_t rsp[MODBUS_TCP_MAX_ADU_LENGTH];
  EXPECT_EQ(modbus_receive_confirmation(c.ctx(), rsp), 9);
  EXPECT_EQ(rsp[7], 0x83);
  EXPECT_EQ(rsp[8], 0x03);
  // The connection survives exceptions.
  EXPECT_EQ(c.system().axis_count, 3);
  const auto st = mock->stats();
  EXPECT_EQ(st.at("mb_exceptions"), 5);
}

TEST_F(TcpMock, AnsweredByteForByteAsInTheProtocolSpec) {
  start();
  const int s = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(mock->port()));
  inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  ASSERT_EQ(connect(s, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  // docs/protocols.md §2: read axis-1 telemetry over TCP.
  const std::uint8_t req[] = {0x00, 0x01, 0x00, 0x00, 0x00, 0x06,
                              0x01, 0x04, 0x01, 0x00, 0x00, 0x1A};
  ASSERT_EQ(send(s, req, sizeof req, 0), static_cast<ssize_t>(sizeof req));
  std::vector<std::uint8_t> got = read_at_least(s, 9 + 52);
  ASSERT_EQ(got.size(), 61u);
  std::uint16_t tid = 0;
  std::uint8_t unit = 0;
  const auto pdu = mb::tcp_pdu(got, &tid, &unit);
  ASSERT_TRUE(pdu.has_value());
  EXPECT_EQ(tid, 1);
  EXPECT_EQ(unit, 1);
  const auto resp = mb::parse_response(*pdu);
  ASSERT_TRUE(resp.has_value());
  EXPECT_EQ(resp->registers.size(), 26u);
  // A function the map does not have, that libmodbus cannot frame either (FC 0x2B, read device
  // identification): exception 01, and the connection stays in step for the next request.
  const std::uint8_t mei[] = {0x00, 0x02, 0x00, 0x00, 0x00, 0x05, 0x01, 0x2B, 0x0E, 0x01, 0x00};
  const std::uint8_t again[] = {0x00, 0x03, 0x00, 0x00, 0x00, 0x06,
                                0x01, 0x04, 0x00, 0x01, 0x00, 0x01};
  ASSERT_EQ(send(s, mei, sizeof mei, 0), static_cast<ssize_t>(sizeof mei));
  ASSERT_EQ(send(s, again, sizeof again, 0), static_cast<ssize_t>(sizeof again));
  got = read_at_least(s, 9 + 11);
  ASSERT_EQ(got.size(), 20u);
  EXPECT_EQ(std::vector<std::uint8_t>(got.begin(), got.begin() + 9),
            (std::vector<std::uint8_t>{0x00, 0x02, 0x00, 0x00, 0x00, 0x03, 0x01, 0xAB, 0x01}));
  const auto version = mb::tcp_pdu(std::span<const std::uint8_t>(got).subspan(9), &tid, &unit);
  ASSERT_TRUE(version.has_value());
  EXPECT_EQ(tid, 3);
  EXPECT_EQ(*version, (std::vector<std::uint8_t>{0x04, 0x02, 0x01, 0x00}));  // PROTOCOL_VERSION
  close(s);
}

TEST_F(TcpMock, EveryModeReachesItsTargetWithinThePhysics) {
  start({"--speed", "5"});
  auto c = client();
  c.remote_enable(1);
  // RATE 100 deg/s at 200 deg/s^2: 0.5 s ramp + lag + 0.2 s settle, simulated.
  c.must_write(tt::rate_demand(1, 100.0, 200.0, WordOrder::abcd));
  // The go lands between t0 and t1 and AT_RATE between the last poll without it (p) and the
  // first with it (q), all in the mock's simulated time: the physics' time T obeys
  // p - t1 < T <= q - t0. Late polls or round trips only widen that bracket, so assert on its
  // ends (at --speed 5 a 100 ms stall of this thread is 0.5 s simulated).
  const auto t0 = c.axis(1).timestamp_us;
  c.go(1);
  const auto t1 = c.axis(1).timestamp_us;
  auto p = t1;
  auto a = c.wait_axis(
      1,
      [&](const auto& x) {
        if (has(x, tt::axis_status::AT_RATE)) return true;
        p = x.timestamp_us;
        return false;
      },
      10s);
  ASSERT_TRUE(a) << mock->log();
  EXPECT_NEAR(a->rate_dps, 100.0, 0.01);
  EXPECT_GT((a->timestamp_us - t0) * 1e-6, 0.7);  // not at rate before the ramp can end
  EXPECT_LT((p - t1) * 1e-6, 1.2);                // nor still short of it well after
  // STOP, then POSITION 90 deg (the short way), RELATIVE -30, SINE, HOME, PROFILE.
  c.must_write(tt::axis_control_write(1, tt::axis_control::ENABLE | tt::axis_control::STOP));
  c.must_write(tt::axis_control_write(1, tt::axis_control::ENABLE));
  ASSERT_TRUE(c.wait_axis(
      1, [](const auto& x) { return !has(x, tt::axis_status::MOVING); }, 10s));
  c.must_write(tt::position_demand(1, tt::Mode::position, 90.0, 50.0, 100.0, WordOrder::abcd));
  c.go(1);
  a = c.wait_axis(
      1, [](const auto& x) { return has(x, tt::axis_status::IN_POSITION); }, 20s);
  ASSERT_TRUE(a);
  EXPECT_NEAR(a->position_deg(), 90.0, 0.001);
  c.must_write(
      tt::position_demand(1, tt::Mode::relative_position, -30.0, 50.0, 100.0, WordOrder::abcd));
  c.go(1);
  // In position at 60, not at the 90 it started from (the move itself is ~0.2 s of real time,
  // too short to be sure a poll sees MOVING on a loaded machine).
  a = c.wait_axis(
      1,
      [](const auto& x) {
        return has(x, tt::axis_status::IN_POSITION) && std::abs(x.position_deg() - 60.0) < 1.0;
      },
      20s);
  ASSERT_TRUE(a);
  EXPECT_NEAR(a->position_deg(), 60.0, 0.001);
  c.must_write(tt::sine_demand(1, 5.0, 0.5, 0.0, 2, 0.0, WordOrder::abcd));
  c.go(1);
  // 60 + 5 sin(pi t) for two cycles. The highest polled position is within the largest poll
  // gap g (simulated) of a crest, so at least 65 - 5 (1 - cos(pi g / 2)); it never exceeds 65.
  double hi = -1e9;
  double max_gap_s = 0.0;
  std::optional<std::uint32_t> last_t;
  a = c.wait_axis(
      1,
      [&](const auto& x) {
        hi = std::max(hi, x.position_deg());
        if (last_t) max_gap_s = std::max(max_gap_s, (x.timestamp_us - *last_t) * 1e-6);
        last_t = x.timestamp_us;
        return has(x, tt::axis_status::IN_POSITION);
      },
      20s);
  ASSERT_TRUE(a);
  EXPECT_LE(hi, 65.001);
  EXPECT_GE(hi, 65.0 - 5.0 * (1.0 - std::cos(std::numbers::pi * std::min(max_gap_s, 1.0) / 2.0)) - 0.001)
      << "largest poll gap " << max_gap_s << " s";
  EXPECT_NEAR(a->position_deg(), 60.0, 0.001);
  c.must_write(tt::axis_control_write(1, tt::axis_control::ENABLE | tt::axis_control::HOME));
  c.must_write(tt::axis_control_write(1, tt::axis_control::ENABLE));
  a = c.wait_axis(
      1, [](const auto& x) { return has(x, tt::axis_status::IN_POSITION); }, 20s);
  ASSERT_TRUE(a);
  EXPECT_NEAR(a->total_angle_deg(), 0.0, 0.001);
  EXPECT_EQ(static_cast<tt::Mode>(a->mode_actual), tt::Mode::home);
  c.must_write(tt::mode_write(1, tt::Mode::profile));
  c.go(1);
  ASSERT_TRUE(c.wait_axis(
      1, [](const auto& x) { return has(x, tt::axis_status::PROFILE_ACTIVE); }, 5s));
  a = c.wait_axis(
      1, [](const auto& x) { return !has(x, tt::axis_status::PROFILE_ACTIVE); }, 20s);
  ASSERT_TRUE(a);
  EXPECT_EQ(c.axis(1).reject(), tt::RejectCode::ok);
}

TEST_F(TcpMock, LimitsRejectWithTheRightCodeAndNothingMoves) {
  start();
  auto c = client();
  c.remote_enable(2);
  c.must_write(
      tt::limits_write(2, tt::AxisLimits{100.0, 200.0, 45.0, -45.0, true}, WordOrder::abcd));
  const auto expect = [&](const tt::RegisterWrite& w, tt::RejectCode code) {
    c.must_write(w);
    c.go(2);
    const auto x = c.axis(2);
    EXPECT_EQ(x.reject(), code) << tt::to_string(x.reject());
    EXPECT_TRUE(has(x, tt::axis_status::CMD_REJECTED));
    EXPECT_FALSE(has(x, tt::axis_status::MOVING));
  };
  expect(tt::rate_demand(2, 150.0, 100.0, WordOrder::abcd), tt::RejectCode::rate_over_limit);
  expect(tt::rate_demand(2, 50.0, 500.0, WordOrder::abcd), tt::RejectCode::accel_over_limit);
  expect(*tt::position_demand(2, tt::Mode::position, 60.0, 10.0, 10.0, WordOrder::abcd),
         tt::RejectCode::position_out_of_limits);
  expect(tt::sine_demand(2, 50.0, 1.0, 0.0, 0, 0.0, WordOrder::abcd),
         tt::RejectCode::rate_over_limit);
  // 2000 deg/s is over the factory limit (500 on the middle axis) even with no user limit.
  c.must_write(tt::limits_write(2, tt::AxisLimits{0.0, 0.0, 45.0, -45.0, false}, WordOrder::abcd));
  expect(tt::rate_demand(2, 2000.0, 100.0, WordOrder::abcd), tt::RejectCode::rate_over_limit);
  EXPECT_EQ(c.axis(2).total_angle_deg(), 0.0);
  // And an accepted demand clears the rejection.
  c.must_write(tt::rate_demand(2, 10.0, 100.0, WordOrder::abcd));
  c.go(2);
  EXPECT_FALSE(has(c.axis(2), tt::axis_status::CMD_REJECTED));
}

// Issue 14: every demand that is not a usable magnitude is rejected at GO, as a controller
// does, instead of being read as "0 = use the limit": a negative DEMAND_ACCEL (4), a negative
// slew (3), a sine of 0 Hz or of negative amplitude (6); NaN/Inf stay 9. Settings, which no GO
// checks, are refused at the write (exception 03) when NaN, infinite or negative, and keep
// their value.
TEST_F(TcpMock, NegativeAndNonsenseDemandsAreRejected) {
  start();
  auto c = client();
  c.remote_enable(1);
  const auto expect = [&](const tt::RegisterWrite& w, tt::RejectCode code) {
    c.must_write(w);
    c.go(1);
    const auto x = c.axis(1);
    EXPECT_EQ(x.reject(), code) << tt::to_string(x.reject());
    EXPECT_TRUE(has(x, tt::axis_status::CMD_REJECTED));
    EXPECT_FALSE(has(x, tt::axis_status::MOVING));
  };
  const double inf = std::numeric_limits<double>::infinity();
  expect(tt::rate_demand(1, 10.0, -50.0, WordOrder::abcd), tt::RejectCode::accel_over_limit);
  expect(tt::rate_demand(1, 10.0, -1e-3, WordOrder::abcd), tt::RejectCode::accel_over_limit);
  expect(tt::rate_demand(1, 10.0, inf, WordOrder::abcd), tt::RejectCode::not_finite);
  expect(*tt::position_demand(1, tt::Mode::position, 30.0, -10.0, 10.0, WordOrder::abcd),
         tt::RejectCode::rate_over_limit);
  expect(*tt::position_demand(1, tt::Mode::position, 30.0, 10.0, -10.0, WordOrder::abcd),
         tt::RejectCode::accel_over_limit);
  expect(tt::sine_demand(1, 5.0, 0.0, 0.0, 0, 0.0, WordOrder::abcd), tt::RejectCode::bad_mode);
  expect(tt::sine_demand(1, -5.0, 0.5, 0.0, 0, 0.0, WordOrder::abcd), tt::RejectCode::bad_mode);
  expect(tt::sine_demand(1, 5.0, 0.5, 0.0, 0, -20.0, WordOrder::abcd),
         tt::RejectCode::accel_over_limit);
  EXPECT_EQ(c.axis(1).total_angle_deg(), 0.0);
  // Zero is the documented default (the effective limit), not an error.
  c.must_write(tt::rate_demand(1, 10.0, 0.0, WordOrder::abcd));
  c.go(1);
  EXPECT_FALSE(has(c.axis(1), tt::axis_status::CMD_REJECTED));
  c.must_write(tt::rate_demand(1, 0.0, 0.0, WordOrder::abcd));
  c.go(1);

  // Settings: LIMIT_RATE / LIMIT_ACCEL / AT_RATE_TOL NaN, infinite or negative, IN_POS_TOL
  // negative, LIMIT_FLAGS with undefined bits: exception 03, nothing stored.
  std::vector<std::uint16_t> before, after;
  ASSERT_EQ(c.read_holding(tt::axis_base(1), tt::hold::kAxisCount, before),
            tt::hold::kAxisCount);
  const auto refused = [&](tt::AxisLimits l, const char* what) {
    EXPECT_EQ(c.write(*tt::limits_write(1, l, WordOrder::abcd)), -1) << what;
    EXPECT_EQ(errno, EMBXILVAL) << what;
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  refused({nan, 100.0, 10.0, -10.0, false}, "LIMIT_RATE nan");
  refused({-5.0, 100.0, 10.0, -10.0, false}, "LIMIT_RATE -5");
  refused({100.0, inf, 10.0, -10.0, false}, "LIMIT_ACCEL inf");
  refused({100.0, -1.0, 10.0, -10.0, false}, "LIMIT_ACCEL -1");
  const auto tol_refused = [&](tt::AxisTolerances t, const char* what) {
    EXPECT_EQ(c.write(*tt::tolerances_write(1, t, WordOrder::abcd)), -1) << what;
    EXPECT_EQ(errno, EMBXILVAL) << what;
  };
  tol_refused({nan, 0.001, 200}, "AT_RATE_TOL nan");
  tol_refused({-0.01, 0.001, 200}, "AT_RATE_TOL -0.01");
  tol_refused({0.01, -0.001, 200}, "IN_POS_TOL -0.001");
  EXPECT_EQ(modbus_write_register(c.ctx(), tt::axis_base(1) + tt::hold::LIMIT_FLAGS, 0x0002), -1);
  EXPECT_EQ(errno, EMBXILVAL);
  ASSERT_EQ(c.read_holding(tt::axis_base(1), tt::hold::kAxisCount, after), tt::hold::kAxisCount);
  EXPECT_EQ(after, before);
  // Valid settings are stored, the factory default 0 included.
  c.must_write(tt::limits_write(1, tt::AxisLimits{0.0, 0.0, 10.0, -10.0, false}, WordOrder::abcd));
  c.must_write(tt::limits_write(1, tt::AxisLimits{100.0, 50.0, 10.0, -10.0, true}, WordOrder::abcd));
}

// Issue 14: exception replies keep the request's function code with bit 7 set, for every
// function code: a request with FC 0x83 is answered 83 01, never `03 01` (what libmodbus's
// modbus_reply_exception() sent: FC + 0x80 in a byte), which reads as a normal FC03 reply.
TEST_F(TcpMock, IllegalFunctionRepliesNeverWrapTheFunctionCode) {
  start();
  const int s = connect_to(mock->port());
  ASSERT_GE(s, 0);
  std::uint16_t tid = 0x10;
  for (const std::uint8_t fc : {0x83, 0x80, 0xFF, 0x90, 0x01, 0x00, 0x7F}) {
    ++tid;
    const std::uint8_t req[] = {static_cast<std::uint8_t>(tid >> 8),
                                static_cast<std::uint8_t>(tid),
                                0x00,
                                0x00,
                                0x00,
                                0x06,
                                0x01,
                                fc,
                                0x00,
                                0x00,
                                0x00,
                                0x01};
    ASSERT_EQ(send(s, req, sizeof req, 0), static_cast<ssize_t>(sizeof req));
    const auto got = read_at_least(s, 9);
    ASSERT_EQ(got.size(), 9u) << "FC 0x" << std::hex << int{fc};
    EXPECT_EQ(got, (std::vector<std::uint8_t>{static_cast<std::uint8_t>(tid >> 8),
                                              static_cast<std::uint8_t>(tid), 0x00, 0x00, 0x00,
                                              0x03, 0x01, static_cast<std::uint8_t>(fc | 0x80),
                                              0x01}))
        << "FC 0x" << std::hex << int{fc};
  }
  close(s);
  // The injected exception fault answers any code the same way (libmodbus refused codes >= 12).
  EXPECT_EQ(mock->control("fault exception 11 1"), "OK fault exception 11 1");
  auto c = client();
  std::vector<std::uint16_t> r;
  EXPECT_EQ(c.read_holding(0x0000, 1, r), -1);
  EXPECT_EQ(errno, EMBXGTAR);
  EXPECT_EQ(c.system().axis_count, 3);
}

// Issue 14: the MBAP header is checked: protocol id 0, a length of 2..254, and for the map's
// functions the length their PDU has. A mismatch is a framing error: the connection is dropped
// (no reply could be trusted to land on a frame boundary), counted, and others are served.
TEST_F(TcpMock, MbapLengthThatDoesNotMatchThePduDropsTheConnection) {
  start();
  struct Case {
    const char* what;
    std::vector<std::uint8_t> bytes;
  };
  const std::vector<Case> cases{
      {"FC03 with MBAP length 8 (2 bytes more than its PDU)",
       {0, 1, 0, 0, 0, 8, 1, 0x03, 0x00, 0x01, 0x00, 0x01, 0xAA, 0xBB}},
      {"FC03 with MBAP length 4 (2 bytes less)", {0, 1, 0, 0, 0, 4, 1, 0x03, 0x00, 0x01}},
      {"FC06 with MBAP length 7", {0, 1, 0, 0, 0, 7, 1, 0x06, 0x01, 0x01, 0x00, 0x03, 0x00}},
      {"FC16 whose byte count says 4 but carries 2",
       {0, 1, 0, 0, 0, 9, 1, 0x10, 0x01, 0x01, 0x00, 0x02, 0x04, 0x00, 0x03}},
      {"FC16 too short for its header", {0, 1, 0, 0, 0, 4, 1, 0x10, 0x01, 0x01}},
      {"protocol id 1", {0, 1, 0, 1, 0, 6, 1, 0x04, 0x00, 0x01, 0x00, 0x01}},
      {"MBAP length 1", {0, 1, 0, 0, 0, 1, 1}},
      {"MBAP length 0", {0, 1, 0, 0, 0, 0}},
      {"MBAP length 300", {0, 1, 0, 0, 0x01, 0x2C, 1, 0x04}},
  };
  double framing = 0;
  for (const auto& c : cases) {
    const int s = connect_to(mock->port());
    ASSERT_GE(s, 0);
    ASSERT_EQ(send(s, c.bytes.data(), c.bytes.size(), 0), static_cast<ssize_t>(c.bytes.size()));
    // Dropped, and nothing sent before (a reply would be read here instead of the EOF).
    std::uint8_t b[16];
    pollfd p{s, POLLIN, 0};
    ASSERT_EQ(poll(&p, 1, 10000), 1) << c.what << ": neither a reply nor a close";
    EXPECT_LE(recv(s, b, sizeof b, 0), 0) << c.what << ": answered instead of dropped";
    close(s);
    EXPECT_EQ(mock->stats().at("mb_framing_errors"), ++framing) << c.what;
  }
  // A well-framed request on a new connection is served, and it is the only request that
  // reached the slave (counted before its reply is sent, so this cannot race).
  auto c = client();
  EXPECT_EQ(c.system().axis_count, 3);
  EXPECT_EQ(mock->stats().at("mb_requests"), 1);
}

// Issue 14: idle connections are closed after the configured time (modbus.idle_timeout_s,
// --idle-timeout), so that forgotten clients cannot lock every other one out; until then a
// client over the limit is refused, after it a new client is served.
TEST_F(TcpMock, IdleConnectionsAreClosedSoOthersAreServed) {
  constexpr int kSlots = 3;
  write_file(dir.file("mock.toml"), "[modbus]\nmax_connections = 3\n");
  start({"--config", dir.file("mock.toml"), "--idle-timeout", "3"});
  std::vector<int> idle;
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < kSlots; ++i) {
    idle.push_back(connect_to(mock->port()));
    ASSERT_GE(idle.back(), 0);
  }
  // The mock has taken all of them (counted when accepted): the next one is over the limit.
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  while (mock->stats().at("mb_connections") < kSlots && std::chrono::steady_clock::now() < deadline) {
  }
  ASSERT_EQ(mock->stats().at("mb_connections"), kSlots);
  const int extra = connect_to(mock->port());
  ASSERT_GE(extra, 0);
  EXPECT_TRUE(wait_closed(extra, 10s)) << "over the limit: accepted and closed";
  close(extra);
  EXPECT_EQ(mock->stats().at("mb_refused"), 1);
  // The idle ones are closed by the mock (the event, not a guess of the time) ...
  for (const int fd : idle) {
    EXPECT_TRUE(wait_closed(fd, 20s)) << "an idle connection was never closed";
    close(fd);
  }
  // ... and never before the idle time has passed.
  EXPECT_GE(std::chrono::steady_clock::now() - t0, 3s);
  EXPECT_EQ(mock->stats().at("mb_idle_closed"), kSlots);
  // A client is served again.
  auto c = client();
  EXPECT_EQ(c.system().axis_count, 3);
}

TEST_F(TcpMock, WatchdogStopsTheTable) {
  start({"--speed", "2"});
  auto c = client();
  c.must_write(tt::watchdog_write(200));  // wall-clock milliseconds
  c.remote_enable(1);
  c.must_write(tt::rate_demand(1, 50.0, 500.0, WordOrder::abcd));
  c.go(1);
  // Alive: a heartbeat before every poll until the table is at speed, so no stall of this
  // thread can let the 200 ms run out before the client means it to.
  std::uint16_t hb = 0;
  for (; hb < 19; ++hb) c.must_write(tt::heartbeat_write(hb + 1));
  ASSERT_TRUE(c.wait_axis(
      1,
      [&](const auto& x) {
        c.must_write(tt::heartbeat_write(++hb));
        return x.rate_dps > 49.0f;
      },
      5s));
  EXPECT_EQ(c.axis(1).fault(), tt::FaultCode::none);
  // The client goes quiet (it only reads): within 200 ms the table trips and stops.
  const auto a = c.wait_axis(
      1, [](const auto& x) { return x.fault() == tt::FaultCode::watchdog; }, 5s);
  ASSERT_TRUE(a);
  EXPECT_TRUE(has(*a, tt::axis_status::WATCHDOG));
  EXPECT_TRUE(c.system().has(tt::sys_status::WATCHDOG_TRIPPED));
  ASSERT_TRUE(c.wait_axis(
      1, [](const auto& x) { return x.rate_dps == 0.0f; }, 5s));
  EXPECT_EQ(c.system().heartbeat_echo, hb);
}

TEST_F(TcpMock, SeveralClientsAtOnce) {
  start({"--speed", "10"});
  constexpr int kClients = 5;
  std::atomic<int> failures{0};
  std::atomic<int> reads{0};
  std::vector<std::thread> th;
  for (int i = 0; i < kClients; ++i) {
    th.emplace_back([&, i] {
      try {
        auto c = client();
        if (i == 0) {
          c.remote_enable(3);
          c.must_write(tt::rate_demand(3, 30.0, 100.0, WordOrder::abcd));
          c.go(3);
        }
        std::uint32_t last = 0;
        for (int k = 0; k < 100; ++k) {
          const auto x = c.axis(1 + k % 3);
          if (x.sample_counter < last) ++failures;  // the controller clock never runs back
          last = x.sample_counter;
          ++reads;
        }
      } catch (const std::exception&) {
        ++failures;
      }
    });
  }
  for (auto& t : th) t.join();
  EXPECT_EQ(failures, 0);
  EXPECT_EQ(reads, kClients * 100);
  auto c = client();
  EXPECT_TRUE(c.wait_axis(
      3, [](const auto& x) { return has(x, tt::axis_status::AT_RATE); }, 10s));
  EXPECT_GE(mock->stats().at("mb_connections"), kClients + 1);
}

TEST_F(TcpMock, ReplyFaultsAreSwitchedAtRunTime) {
  start();
  auto c = client();
  c.set_timeout(300ms);
  EXPECT_EQ(mock->control("fault reply_delay 600"), "OK fault reply_delay 600");
  std::vector<std::uint16_t> r;
  EXPECT_EQ(c.read_input(0, 8, r), -1);
  EXPECT_EQ(errno, ETIMEDOUT);
  EXPECT_EQ(mock->control("clear reply_delay"), "OK clear reply_delay");
  modbus_flush(c.ctx());
  c = client();  // the late reply of the timed-out request may still arrive: start clean
  c.set_timeout(300ms);
  EXPECT_EQ(mock->control("fault drop_replies 2"), "OK fault drop_replies 2");
  EXPECT_EQ(c.read_input(0, 8, r), -1);
  EXPECT_EQ(errno, ETIMEDOUT);
  EXPECT_EQ(c.read_input(0, 8, r), -1);
  EXPECT_EQ(c.read_input(0, 8, r), 8);
  EXPECT_EQ(mock->control("fault exception 6 2"), "OK fault exception 6 2");
  EXPECT_EQ(c.read_input(0, 8, r), -1);
  EXPECT_EQ(errno, EMBXSBUSY);
  EXPECT_EQ(c.read_input(0, 8, r), -1);
  EXPECT_EQ(c.read_input(0, 8, r), 8);
  EXPECT_EQ(mock->control("fault disconnect"), "OK fault disconnect");
  EXPECT_EQ(c.read_input(0, 8, r), -1);  // the connection was closed under it
  c = client();                          // a new one is served
  EXPECT_EQ(c.read_input(0, 8, r), 8);
  const auto st = mock->stats();
  EXPECT_EQ(st.at("mb_dropped"), 2);
  EXPECT_EQ(st.at("mb_injected"), 2);
  EXPECT_EQ(st.at("mb_delayed"), 1);
  EXPECT_EQ(st.at("mb_disconnects"), 1);
}

TEST_F(TcpMock, TableFaultsNeedTheirCauseGoneThenAResetAndEnable) {
  start({"--speed", "5"});
  auto c = client();
  c.remote_enable(1);
  c.must_write(tt::rate_demand(1, 20.0, 100.0, WordOrder::abcd));
  c.go(1);
  ASSERT_TRUE(c.wait_axis(
      1, [](const auto& x) { return has(x, tt::axis_status::AT_RATE); }, 10s));
  EXPECT_EQ(mock->control("fault drive 1"), "OK fault drive 1");
  auto a = c.wait_axis(
      1, [](const auto& x) { return x.fault() == tt::FaultCode::drive && x.rate_dps == 0.0f; }, 5s);
  ASSERT_TRUE(a);
  EXPECT_TRUE(has(*a, tt::axis_status::FAULT));
  EXPECT_TRUE(c.system().has(tt::sys_status::ANY_AXIS_FAULT));
  const auto reset = [&] {
    c.must_write(tt::axis_control_write(1, tt::axis_control::FAULT_RESET));
    c.must_write(tt::axis_control_write(1, 0));
  };
  reset();
  EXPECT_EQ(c.axis(1).fault(), tt::FaultCode::drive);  // the cause is still there
  EXPECT_EQ(mock->control("clear drive 1"), "OK clear drive 1");
  reset();
  EXPECT_EQ(c.axis(1).fault(), tt::FaultCode::none);
  c.must_write(tt::axis_control_write(1, tt::axis_control::GO));  // GO without raising ENABLE again
  EXPECT_EQ(c.axis(1).reject(), tt::RejectCode::not_enabled);
  c.remote_enable(1);
  c.go(1);
  EXPECT_EQ(c.axis(1).reject(), tt::RejectCode::ok);
  EXPECT_EQ(mock->control("fault estop"), "OK fault estop");
  a = c.wait_axis(
      1, [](const auto& x) { return x.fault() == tt::FaultCode::estop; }, 5s);
  ASSERT_TRUE(a);
  EXPECT_TRUE(c.system().has(tt::sys_status::HW_ESTOP_OPEN));
  EXPECT_EQ(mock->control("clear all"), "OK clear all");
}

TEST(RtuMock, SpeaksTheSameMapOverThePty) {
  TempDir dir;
  MockProcess mock({"--rtu-pty", dir.file("table"), "--speed", "5"}, dir);
  ASSERT_TRUE(mock.ready()) << mock.log();
  EXPECT_EQ(mock.rtu(), dir.file("table"));
  auto c = MbClient::rtu(mock.rtu());
  EXPECT_EQ(c.system().protocol_version, tt::kProtocolVersion);
  std::vector<std::uint16_t> r;
  EXPECT_EQ(c.read_holding(0x0050, 1, r), -1);
  EXPECT_EQ(errno, EMBXILADD);
  c.remote_enable(1);
  c.must_write(tt::rate_demand(1, -40.0, 100.0, WordOrder::abcd));
  c.go(1);
  const auto a = c.wait_axis(
      1, [](const auto& x) { return has(x, tt::axis_status::AT_RATE); }, 10s);
  ASSERT_TRUE(a);
  EXPECT_NEAR(a->rate_dps, -40.0, 0.01);
  // A frame for another slave is ignored, and the next request is still answered.
  modbus_set_slave(c.ctx(), 7);
  c.set_timeout(200ms);
  EXPECT_EQ(c.read_input(0, 8, r), -1);
  EXPECT_EQ(errno, ETIMEDOUT);
  modbus_set_slave(c.ctx(), 1);
  c.set_timeout(2s);
  EXPECT_EQ(c.read_input(0, 8, r), 8);
}

TEST(RtuMock, ThePtyVanishesAndComesBack) {
  TempDir dir;
  MockProcess mock({"--rtu-pty", dir.file("table")}, dir);
  ASSERT_TRUE(mock.ready()) << mock.log();
  {
    auto c = MbClient::rtu(mock.rtu());
    EXPECT_EQ(c.system().axis_count, 3);
    EXPECT_EQ(mock.control("fault rtu_disconnect 300"), "OK fault rtu_disconnect 300");
    c.set_timeout(200ms);
    std::vector<std::uint16_t> r;
    const auto deadline = std::chrono::steady_clock::now() + 5s;
    while (c.read_input(0, 8, r) == 8 && std::chrono::steady_clock::now() < deadline) {
    }
    EXPECT_NE(c.read_input(0, 8, r), 8);  // the old pty is gone for good
  }
  std::optional<MbClient> again;
  const auto deadline = std::chrono::steady_clock::now() + 5s;
  while (!again && std::chrono::steady_clock::now() < deadline) {
    try {
      again.emplace(MbClient::rtu(mock.rtu()));
    } catch (const std::exception&) {
      pollfd none{};
      poll(&none, 0, 10);  // bounded wait for the link to return
    }
  }
  ASSERT_TRUE(again.has_value());
  EXPECT_EQ(again->system().axis_count, 3);
}

TEST(RtuMock, AnswersTheSpecsBytesWithAValidCrc) {
  TempDir dir;
  MockProcess mock({"--rtu-pty", dir.file("table")}, dir);
  ASSERT_TRUE(mock.ready()) << mock.log();
  auto c = MbClient::rtu(mock.rtu());  // opens and configures the port (8E1, raw)
  const int fd = modbus_get_socket(c.ctx());
  // docs/protocols.md §2: RTU, read axis-1 telemetry.
  const std::uint8_t req[] = {0x01, 0x04, 0x01, 0x00, 0x00, 0x1A, 0x70, 0x3D};
  ASSERT_EQ(write(fd, req, sizeof req), static_cast<ssize_t>(sizeof req));
  const std::vector<std::uint8_t> got = read_at_least(fd, 3 + 52 + 2);
  std::uint8_t slave = 0;
  const auto pdu = mb::rtu_pdu(got, &slave);
  ASSERT_TRUE(pdu.has_value());
  EXPECT_EQ(slave, 1);
  EXPECT_EQ((*pdu)[0], 0x04);
  EXPECT_EQ((*pdu)[1], 52);
  // A corrupted CRC is ignored, as a slave must.
  std::uint8_t bad[sizeof req];
  std::copy(req, req + sizeof req, bad);
  bad[7] ^= 0xFF;
  ASSERT_EQ(write(fd, bad, sizeof bad), static_cast<ssize_t>(sizeof bad));
  pollfd p{fd, POLLIN, 0};
  EXPECT_EQ(poll(&p, 1, 300), 0);
  EXPECT_EQ(mock.stats().at("mb_crc_errors"), 1);
}

}  // namespace
