// `fogrig table ...`: the technician's manual tools for the rate table (status, rate, move, stop,
// enable/disable, reset), each one connection, one command, one answer. Exit 0 when the table did
// what was asked, 1 with the table's reject/fault name when it refused, 2 on bad arguments.
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "async_run.hpp"
#include "fogrig/devices/description.hpp"
#include "cli.hpp"
#include "context.hpp"

namespace fogrig::cli {
namespace {

using namespace std::chrono_literals;
namespace tt = protocols::turntable;
using drivers::Turntable;

struct LinkArgs {
  std::string tcp;
  std::string rtu;
  unsigned baud = tt::kDefaultRtuBaud;
  std::string parity = "E";
  int stop_bits = 1;
  std::string word_order = "abcd";
  int timeout_ms = 500;
  std::string table_device;  ///< --table-device: a table map description (docs/devices.md)
  CLI::Option* baud_opt = nullptr;
  CLI::Option* parity_opt = nullptr;
  CLI::Option* stop_bits_opt = nullptr;
  CLI::Option* word_order_opt = nullptr;
};

void add_link_args(CLI::App& sub, LinkArgs& a) {
  auto* tcp = sub.add_option("--tcp", a.tcp, "Modbus TCP: HOST:PORT");
  auto* rtu = sub.add_option("--rtu", a.rtu, "Modbus RTU: serial device (e.g. /dev/ttyUSB0)");
  tcp->excludes(rtu);
  a.baud_opt = sub.add_option("--baud", a.baud, "RTU baud rate")->capture_default_str();
  a.parity_opt = sub.add_option("--parity", a.parity, "RTU parity: E, N or O")
                     ->check(CLI::IsMember({"E", "N", "O"}))
                     ->capture_default_str();
  a.stop_bits_opt = sub.add_option("--stop-bits", a.stop_bits, "RTU stop bits")
                        ->check(CLI::IsMember({1, 2}))
                        ->capture_default_str();
  a.word_order_opt =
      sub.add_option("--word-order", a.word_order, "32-bit word order of the table: abcd or cdab")
          ->check(CLI::IsMember({"abcd", "cdab", "ABCD", "CDAB"}))
          ->capture_default_str();
  sub.add_option("--table-device", a.table_device,
                 "Table map description: a shipped name or a file (docs/devices.md; default "
                 "fogrig-v1); it fixes the unit id, word orders and, unless given, the RTU settings");
  sub.add_option("--timeout-ms", a.timeout_ms, "Modbus response timeout [ms]")
      ->check(CLI::Range(10, 60000))
      ->capture_default_str();
}

std::string describe(std::error_code ec) {
  return ec.message();
}

/// What to do about a refusal, when the remedy is another `fogrig table` command.
std::string refusal_remedy(std::error_code ec, int axis) {
  const auto code = fogrig::reject_code(ec);
  if (!code || axis == 0) return {};
  const auto n = std::to_string(axis);
  switch (*code) {
    case tt::RejectCode::not_enabled:
      return " (the drive is not enabled: run `fogrig table enable --axis " + n + "` first)";
    case tt::RejectCode::mode_change_while_moving:
      return " (the axis is moving in another mode: stop it first with `fogrig table stop --axis " +
             n + " --wait`)";
    case tt::RejectCode::fault_active:
      return " (clear the fault with `fogrig table reset`, then `fogrig table enable --axis " + n +
             "`)";
    default:
      return {};
  }
}

class Session {
 public:
  Session(Context& ctx, const LinkArgs& a, bool poll) {
    std::shared_ptr<const devices::TableMap> map;
    if (!a.table_device.empty()) map = load_map(a.table_device);
    axes_ = map ? map->axes : tt::kAxisCount;
    drivers::TurntableEndpoint ep;
    if (!a.tcp.empty()) {
      try {
        const auto hp = drivers::parse_host_port(a.tcp, drivers::PortRule::required);
        ep = drivers::TurntableEndpoint::tcp(hp.host, *hp.port);
      } catch (const drivers::HostPortError& e) {
        throw Failure(kExitUsage, std::string("--tcp: expected HOST:PORT: ") + e.what());
      }
    } else if (!a.rtu.empty()) {
      ep = drivers::TurntableEndpoint::rtu(a.rtu);
      ep.baud = a.baud;
      ep.parity = a.parity[0];
      ep.stop_bits = a.stop_bits;
      if (map) {  // the description's serial settings, unless given
        if (a.baud_opt->count() == 0) ep.baud = map->modbus.rtu_baud;
        if (a.parity_opt->count() == 0) ep.parity = map->modbus.rtu_parity;
        if (a.stop_bits_opt->count() == 0) ep.stop_bits = map->modbus.rtu_stop_bits;
      }
    } else {
      throw Failure(kExitUsage, "give the table's link: --tcp HOST:PORT or --rtu DEV");
    }
    drivers::TurntableOptions o;
    o.word_order = *tt::parse_word_order(a.word_order);
    if (map) {
      ep.unit_id = map->modbus.unit_id;
      o.map = map;
      if (a.word_order_opt->count() > 0)
        std::fprintf(stderr, "fogrig table: note: --word-order is ignored: the description '%s' "
                             "fixes the word order of every register\n", map->name.c_str());
    }
    o.response_timeout = std::chrono::milliseconds(a.timeout_ms);
    o.poll_period = poll ? 20ms : 0ms;
    o.reconnect = false;  // one-shot tool: a lost link is an error, not something to wait out
    op_limit_ = o.response_timeout * 40 + 2s;
    table_ = ctx.make_turntable(io_, ep, o);
    where_ = ep.describe();
    table_->subscribe_events([this](const drivers::TableEvent& e) { on_event(e); });
    step("connect to " + where_, [this](auto d) { table_->async_configure(d); });
  }
  ~Session() {
    // Leave the table as it is (a rate set keeps running); just close the link.
    (void)run_op(
        io_, [this](auto d) { table_->async_close(d); }, 2s);
  }

  Turntable& table() { return *table_; }
  /// The table's axes (its description's; 3 for fogrig-v1).
  [[nodiscard]] int axes() const noexcept { return axes_; }
  boost::asio::io_context& io() { return io_; }

  /// Runs one operation; a failure ends the command with the table's verdict (and, for a
  /// refusal on `axis`, what to run about it).
  void step(const std::string& what, const std::function<void(Turntable::Done)>& start,
            int axis = 0) {
    const auto r = run_op(io_, start, op_limit_);
    if (!r) throw Failure(kExitFailure, what + ": no answer from " + where_);
    if (*r) throw Failure(kExitFailure, what + ": " + describe(*r) + refusal_remedy(*r, axis));
  }

  /// Waits until the telemetry confirms the last command on each axis (drivers::confirms: a
  /// controller update after its GO, and the goal reached at the demanded value, never a flag
  /// left from an earlier demand); fails on FAULT, link loss or safety stop meanwhile.
  void wait_confirmed(const std::vector<int>& axes, std::chrono::milliseconds limit) {
    failure_.clear();
    const auto done = [&] {
      for (const int a : axes) {
        const auto t = table_->last_command(a);
        if (!t || !drivers::confirms(*t, table_->telemetry().axis(a))) return false;
      }
      return true;
    };
    const bool ok = run_until(
        io_, [&] { return !failure_.empty() || done(); }, limit);
    if (!failure_.empty()) throw Failure(kExitFailure, failure_);
    if (ok) return;
    for (const int a : axes) {
      const auto t = table_->last_command(a);
      const auto& ax = table_->telemetry().axis(a);
      if (t && drivers::confirms(*t, ax)) continue;
      char now[160];
      std::snprintf(now, sizeof now, "mode=%s rate_dps=%.4f position_deg=%.6f flags=%s",
                    std::string(tt::to_string(ax.mode())).c_str(), ax.rate().value,
                    ax.position().value, tt::status_bits_to_string(ax.raw.status).c_str());
      throw Failure(kExitFailure, "timed out waiting for " +
                                      (t ? drivers::describe(*t) : std::string("the command")) +
                                      " on axis " + std::to_string(a) + " (the table shows " + now +
                                      ")");
    }
  }

 private:
  void on_event(const drivers::TableEvent& e) {
    using K = drivers::TableEvent::Kind;
    if (e.kind == K::fault)
      failure_ =
          "axis " + std::to_string(e.axis) + ": FAULT " + std::string(tt::to_string(e.fault));
    if (e.kind == K::link_down || e.kind == K::safety_stop) failure_ = describe_event(e);
    if (e.kind != K::at_rate && e.kind != K::in_position)
      std::fprintf(stderr, "fogrig table: %s\n", drivers::describe(e).c_str());
  }
  static std::string describe_event(const drivers::TableEvent& e) { return drivers::describe(e); }

  static std::shared_ptr<const devices::TableMap> load_map(const std::string& spec) {
    return load_device_option("--table-device", spec, devices::DescriptionKind::table).table;
  }

  boost::asio::io_context io_;
  std::unique_ptr<Turntable> table_;
  int axes_ = tt::kAxisCount;
  std::string where_;
  std::chrono::milliseconds op_limit_{};
  std::string failure_;
};

// ---- status ---------------------------------------------------------------------------------

nlohmann::json axis_json(const drivers::AxisState& a) {
  return {{"axis", a.axis},
          {"mode", std::string(tt::to_string(a.mode()))},
          {"rate_dps", a.rate().value},
          {"position_deg", a.position().value},
          {"revolutions", a.raw.revolutions},
          {"accel_dps2", a.accel().value},
          {"following_error_deg", a.raw.following_error_deg},
          {"status", a.raw.status},
          {"flags", tt::status_bits_to_string(a.raw.status)},
          {"fault", std::string(tt::to_string(a.fault()))},
          {"reject", std::string(tt::to_string(a.reject()))},
          {"factory_rate_max_dps", a.factory_rate_max().value},
          {"factory_accel_max_dps2", a.factory_accel_max().value},
          {"temperature_c", a.raw.temperature_c},
          {"sample_counter", a.raw.sample_counter}};
}

void print_status(const drivers::TableTelemetry& t, bool json, int axes) {
  if (json) {
    nlohmann::json j;
    j["system"] = {{"status", t.system.sys_status},
                   {"flags", tt::sys_status_bits_to_string(t.system.sys_status)},
                   {"protocol_version", t.system.protocol_version},
                   {"axis_count", t.system.axis_count},
                   {"heartbeat_echo", t.system.heartbeat_echo},
                   {"uptime_s", t.system.uptime_s}};
    j["axes"] = nlohmann::json::array();
    for (const auto& a : t.axes)
      if (a.axis <= axes) j["axes"].push_back(axis_json(a));
    std::printf("%s\n", j.dump(2).c_str());
    return;
  }
  for (const auto& a : t.axes) {
    if (a.axis > axes) continue;  // an axis the table does not have
    std::printf("axis %d: mode=%s rate_dps=%.4f position_deg=%.6f flags=%s fault=%s reject=%s\n",
                a.axis, std::string(tt::to_string(a.mode())).c_str(), a.rate().value,
                a.position().value, tt::status_bits_to_string(a.raw.status).c_str(),
                std::string(tt::to_string(a.fault())).c_str(),
                std::string(tt::to_string(a.reject())).c_str());
  }
  std::printf("system: flags=%s protocol=0x%04x axes=%u uptime_s=%u heartbeat=%u\n",
              tt::sys_status_bits_to_string(t.system.sys_status).c_str(), t.system.protocol_version,
              t.system.axis_count, t.system.uptime_s, t.system.heartbeat_echo);
}

// ---- the subcommands ------------------------------------------------------------------------

struct Args {
  LinkArgs link;
  bool json = false;
  int axis = 0;
  double value = 0.0;  // RATE [deg/s] or DEG
  std::optional<double> accel;
  double slew = 10.0;
  bool wait = false;
  double wait_s = 120.0;
  bool all = false;
};

CLI::App* add_sub(CLI::App& table, const char* name, const char* help, std::shared_ptr<Args> a) {
  auto* sub = table.add_subcommand(name, help);
  add_link_args(*sub, a->link);
  return sub;
}

void add_axis(CLI::App* sub, Args& a, bool required = true) {
  auto* o = sub->add_option("--axis", a.axis, "Axis: 1 inner, 2 middle, 3 outer")
                ->check(CLI::Range(1, tt::kAxisCount));
  if (required) o->required();
}

}  // namespace

void add_table_command(CLI::App& app, Context& ctx) {
  auto* table = app.add_subcommand("table", "Manual turntable tools (Modbus TCP or RTU)");
  table->require_subcommand(1);
  table->footer(
      "Every subcommand takes --tcp HOST:PORT or --rtu DEV. Exit status: 0 done, 1 the table "
      "refused\n"
      "(the reject or fault name is printed) or the link failed, 2 bad arguments.");

  {
    auto a = std::make_shared<Args>();
    auto* sub =
        add_sub(*table, "status",
                "One line per axis (mode, rate, position, flags, fault) and the system status", a);
    sub->add_flag("--json", a->json, "Print JSON instead");
    sub->callback([&ctx, a] {
      Session s(ctx, a->link, false);
      print_status(s.table().telemetry(), a->json, s.axes());
    });
  }
  {
    auto a = std::make_shared<Args>();
    auto* sub = add_sub(*table, "rate", "Run an axis at a constant rate (MODE=RATE, GO)", a);
    add_axis(sub, *a);
    sub->add_option("RATE", a->value, "Rate [deg/s]")->required()->check(float32_number());
    sub->add_option("--accel", a->accel,
                    "Ramp acceleration [deg/s^2] (default: the table's LIMIT_ACCEL)")
        ->check(float32_number(true));
    sub->add_flag("--wait", a->wait,
                  "Wait until the axis reports AT_RATE at this rate, in an update after the GO");
    sub->add_option("--wait-s", a->wait_s, "Longest wait for AT_RATE [s]")
        ->check(duration_s())
        ->capture_default_str();
    sub->callback([&ctx, a] {
      Session s(ctx, a->link, a->wait);
      s.step("activate", [&](auto d) { s.table().async_activate(d); });
      s.step(
          "axis " + std::to_string(a->axis) + " rate",
          [&](auto d) {
            const auto accel =
                a->accel ? std::optional<DegPerSec2>(DegPerSec2{*a->accel}) : std::nullopt;
            s.table().async_set_rate(a->axis, DegPerSec{a->value}, accel, d);
          },
          a->axis);
      if (a->wait) {
        s.wait_confirmed({a->axis},
                         std::chrono::milliseconds(static_cast<long long>(a->wait_s * 1000)));
        std::printf("axis %d: AT_RATE %.4f deg/s\n", a->axis,
                    s.table().telemetry().axis(a->axis).rate().value);
      }
    });
  }
  {
    auto a = std::make_shared<Args>();
    auto* sub =
        add_sub(*table, "move", "Move an axis to an absolute position (MODE=POSITION, GO)", a);
    add_axis(sub, *a);
    sub->add_option("DEG", a->value, "Target position [deg]")->required()->check(finite_number());
    sub->add_option("--slew", a->slew, "Slew rate [deg/s]")
        ->check(float32_number(true))
        ->capture_default_str();
    a->accel = 10.0;
    sub->add_option("--accel", a->accel, "Acceleration [deg/s^2]")
        ->check(float32_number(true))
        ->capture_default_str();
    sub->add_flag("--wait", a->wait,
                  "Wait until the axis reports IN_POSITION at this target, in an update after "
                  "the GO");
    sub->add_option("--wait-s", a->wait_s, "Longest wait for IN_POSITION [s]")
        ->check(duration_s())
        ->capture_default_str();
    sub->callback([&ctx, a] {
      Session s(ctx, a->link, a->wait);
      s.step("activate", [&](auto d) { s.table().async_activate(d); });
      s.step(
          "axis " + std::to_string(a->axis) + " move",
          [&](auto d) {
            s.table().async_move_to(a->axis, Deg{a->value}, DegPerSec{a->slew},
                                    DegPerSec2{a->accel.value_or(10.0)}, d);
          },
          a->axis);
      if (a->wait) {
        s.wait_confirmed({a->axis},
                         std::chrono::milliseconds(static_cast<long long>(a->wait_s * 1000)));
        std::printf("axis %d: IN_POSITION %.6f deg\n", a->axis,
                    s.table().telemetry().axis(a->axis).position().value);
      }
    });
  }
  {
    auto a = std::make_shared<Args>();
    auto* sub = add_sub(*table, "stop",
                        "Controlled stop of one axis (--axis N) or of all (--all, the default)", a);
    add_axis(sub, *a, false);
    sub->add_flag("--all", a->all, "Stop every axis (SYS_CONTROL STOP_ALL)");
    sub->get_option("--axis")->excludes(sub->get_option("--all"));
    sub->add_flag("--wait", a->wait,
                  "Wait until the axis (every axis with --all) is at rest (MOVING clear), in an "
                  "update after the stop");
    sub->add_option("--wait-s", a->wait_s, "Longest wait for the axes at rest [s]")
        ->check(duration_s())
        ->capture_default_str();
    sub->callback([&ctx, a] {
      Session s(ctx, a->link, a->wait);
      if (a->axis != 0)
        s.step("axis " + std::to_string(a->axis) + " stop",
               [&](auto d) { s.table().async_stop(a->axis, d); });
      else
        s.step("stop all", [&](auto d) { s.table().async_stop_all(d); });
      if (a->wait) {
        std::vector<int> axes;
        if (a->axis != 0)
          axes.push_back(a->axis);
        else
          for (int n = 1; n <= s.axes(); ++n) axes.push_back(n);
        s.wait_confirmed(axes, std::chrono::milliseconds(static_cast<long long>(a->wait_s * 1000)));
        for (const int n : axes)
          std::printf("axis %d: at rest, rate %.4f deg/s\n", n,
                      s.table().telemetry().axis(n).rate().value);
      }
    });
  }
  for (const bool on : {true, false}) {
    auto a = std::make_shared<Args>();
    auto* sub = add_sub(*table, on ? "enable" : "disable",
                        on ? "Enable an axis's drive" : "Disable an axis's drive", a);
    add_axis(sub, *a);
    sub->callback([&ctx, a, on] {
      Session s(ctx, a->link, false);
      s.step("activate", [&](auto d) { s.table().async_activate(d); });
      s.step(std::string("axis ") + std::to_string(a->axis) + (on ? " enable" : " disable"),
             [&](auto d) { s.table().async_enable(a->axis, on, d); });
    });
  }
  {
    auto a = std::make_shared<Args>();
    auto* sub = add_sub(*table, "reset",
                        "Fault reset of the table and every axis (re-enable afterwards)", a);
    sub->callback([&ctx, a] {
      Session s(ctx, a->link, false);
      s.step("activate", [&](auto d) { s.table().async_activate(d); });
      s.step("fault reset", [&](auto d) { s.table().async_fault_reset(d); });
      // The reset may not clear a fault whose cause remains: report what is left.
      const auto r = run_op(
          s.io(),
          [&](auto d) {
            s.table().async_read_telemetry(
                [d](std::error_code ec, const drivers::TableTelemetry&) { d(ec); });
          },
          5s);
      for (const auto& ax : s.table().telemetry().axes)
        if (ax.faulted())
          throw Failure(kExitFailure, "axis " + std::to_string(ax.axis) + ": FAULT " +
                                          std::string(tt::to_string(ax.fault())) +
                                          " remains after the reset");
      if (r && *r) throw Failure(kExitFailure, "reading back after the reset: " + r->message());
    });
  }
}

}  // namespace fogrig::cli
