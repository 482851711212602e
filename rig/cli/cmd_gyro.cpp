// `fogrig gyro stream`: acquires samples from a gyro on a serial port (or pty) through the real
// driver, optionally configuring the device first, and prints the counters with the summary line
// of `fogrig decode`. --csv writes the decode columns plus t_host_s.
#include <utility>  // before Asio: GCC 12 + C++20

#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/asio/steady_timer.hpp>

#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <memory>
#include <optional>
#include <string>

#include "cli_util.hpp"
#include "async_run.hpp"
#include "cli.hpp"
#include "context.hpp"
#include "fogrig/devices/description.hpp"
#include "fogrig/protocols/kvh_commands.hpp"
#include "gyro_options.hpp"

namespace fogrig::cli {
namespace {

using namespace std::chrono_literals;
namespace kvh = protocols::kvh;

struct StreamArgs {
  std::string port;
  unsigned baud = kvh::kDefaultBaud;
  std::string parity = "N";
  LinkOptions link;
  bool configure = false;
  std::uint64_t samples = 0;
  double seconds = 0.0;
  std::string csv;
  double stall_ms = 0.0;
  bool rate_auto = false;  ///< --rate-hz auto
  double speed = 1.0;      ///< --speed: fogrig-mock's, the device clock's factor
  std::string gyro_device;  ///< --gyro-device: the frame description ("" = kvh-format-a)
  bool baud_given = false;
};

// What the acquisition itself parsed: the counters now minus those of the frames the rate check
// timed before the first sample was delivered.
drivers::GyroLinkCounters counters_since(const drivers::GyroLinkCounters& now,
                                         const drivers::GyroLinkCounters& before) {
  drivers::GyroLinkCounters c;
  c.bytes = now.bytes - before.bytes;
  c.frames = now.frames - before.frames;
  c.crc_errors = now.crc_errors - before.crc_errors;
  c.resync_bytes = now.resync_bytes - before.resync_bytes;
  c.seq_gaps = now.seq_gaps - before.seq_gaps;
  c.missed = now.missed - before.missed;
  c.invalid = now.invalid - before.invalid;
  c.suspect = now.suspect - before.suspect;
  return c;
}

std::string gyro_rate_text(double hz) {
  char b[32];
  std::snprintf(b, sizeof b, "%g Hz", hz);
  return b;
}

void run_stream(Context& ctx, const StreamArgs& a) {
  std::unique_ptr<std::FILE, FileCloser> file;
  std::unique_ptr<CsvOut> csv;
  if (!a.csv.empty()) {
    std::FILE* f = stdout;
    if (a.csv != "-") {
      file.reset(std::fopen(a.csv.c_str(), "wb"));
      if (!file)
        throw Failure(kExitUsage, "cannot create '" + a.csv + "': " + std::strerror(errno));
      f = file.get();
    }
    csv = std::make_unique<CsvOut>(f);
    csv->text(kDecodeCsvHeader);
    csv->text(",t_host_s");
    csv->end_row();
  }

  drivers::GyroOptions o;
  o.link = a.link.config();
  o.configure = a.configure;
  unsigned baud = a.baud;
  o.format = load_gyro_device(a.gyro_device);
  if (o.format && !a.baud_given) baud = o.format->link.baud;  // the description's line
  if (a.stall_ms > 0)
    o.stall_timeout = std::chrono::milliseconds(static_cast<long long>(a.stall_ms));
  if (a.rate_auto && a.configure)
    throw Failure(kExitUsage,
                  "--rate-hz auto measures the rate the device sends; --configure would send it "
                  "one: give --rate-hz N with --configure");
  if (!(a.speed > 0.0) || !std::isfinite(a.speed)) throw Failure(kExitUsage, "--speed must be > 0");
  // A delta-angle stream is scaled by the rate: the rate the frames come at is measured first
  // (docs/drivers.md, "Checking the data rate").
  o.rate_check = a.rate_auto ? drivers::GyroOptions::RateCheck::adopt
                             : drivers::GyroOptions::RateCheck::refuse;
  o.device_speed = a.speed;
  const auto format = o.format ? o.format : devices::shipped_gyro(devices::kDefaultGyro);
  const double bits_per_s = format->bits_per_s(o.link.rate_hz);
  if (!a.rate_auto && bits_per_s > static_cast<double>(baud))
    throw Failure(kExitUsage, "--rate-hz " + kvh::format_rate(o.link.rate_hz) + " needs " +
                                  std::to_string(static_cast<long long>(bits_per_s)) +
                                  " bit/s, more than --baud " + std::to_string(baud) +
                                  " carries");

  boost::asio::io_context io;
  auto gyro = ctx.make_gyroscope(io, drivers::GyroEndpoint{a.port, baud, a.parity[0]}, o);
  bool finished = false;
  std::uint64_t got = 0;
  std::optional<drivers::GyroCounters> at_finish;
  Timestamp t0{};
  gyro->subscribe_events([](const drivers::GyroEvent& e) {
    std::string line = std::string(drivers::to_string(e.kind));
    if (e.kind == drivers::GyroEvent::Kind::gap ||
        e.kind == drivers::GyroEvent::Kind::stall_cleared) {
      line += " duration_s=" + std::to_string(Seconds(e.end - e.start).count()) +
              " frames_missed=" + std::to_string(e.frames_missed);
    }
    if (e.error) line += " (" + e.error.message() + ")";
    if (!e.detail.empty()) line += ": " + e.detail;
    std::fprintf(stderr, "fogrig gyro: %s\n", line.c_str());
  });
  gyro->subscribe_samples([&](const drivers::GyroReading& r) {
    if (finished) return;
    if (csv) {
      write_decode_fields(*csv, r);
      csv->comma();
      csv->fixed(Seconds(r.host_arrival() - t0).count(), 6);
      csv->end_row();
    }
    if (a.samples > 0 && ++got >= a.samples) {
      finished = true;
      // The rest of this read's bytes are still parsed (and counted) after this callback; the
      // summary describes the samples this command took, so it is taken here.
      at_finish = gyro->counters();
    }
  });

  const auto where = "'" + a.port + "'";
  // Activate right behind configure (the port is open when async_configure returns, and
  // frames are only parsed once configuration is over): no frame is counted but not delivered.
  t0 = std::chrono::steady_clock::now();
  std::optional<std::error_code> configured;
  gyro->async_configure([&](std::error_code ec) { configured = ec; });
  gyro->async_activate([](std::error_code) {});
  // The rate check's own deadline bounds it: its window plus ten periods (at least 2 s).
  const auto rate_limit =
      o.rate_window + 3s +
      std::chrono::milliseconds(static_cast<long long>(10'000.0 / (o.link.rate_hz * a.speed)));
  if (!run_until(
          io, [&] { return configured.has_value(); },
          (a.configure ? o.command_timeout * 6 + 2s : 5s) + rate_limit))
    throw Failure(kExitFailure, "opening " + where + ": no answer");
  const auto rate = gyro->counters().rate;
  if (*configured == errc::rate_mismatch)
    throw Failure(kExitFailure,
                  where + " sends frames at " + rate.describe() + ", not at the " +
                      gyro_rate_text(rate.assumed_hz) + " assumed (--rate-hz" +
                      (a.link.rate_hz == 1000.0 ? ", default 1000" : "") +
                      "): every rate and time would be off by their ratio. Give --rate-hz " +
                      kvh::format_rate(std::round(rate.measured_hz)) +
                      " (the device's rate), or --rate-hz auto to take the measured one" +
                      (a.speed == 1.0 ? " (a fogrig-mock at --speed X: give --speed X)" : ""));
  if (*configured == errc::timeout && !rate.measured())
    throw Failure(kExitFailure, "opening " + where + ": too few frames (" +
                                    std::to_string(rate.frames) +
                                    ") to measure the data rate; is the device sending?");
  if (*configured) throw Failure(kExitFailure, "opening " + where + ": " + configured->message());
  if (rate.adopted)
    std::fprintf(stderr, "fogrig gyro: data rate %s adopted, measured %s\n",
                 gyro_rate_text(gyro->link_config().rate_hz).c_str(), rate.describe().c_str());
  else
    std::fprintf(stderr, "fogrig gyro: data rate %s checked, measured %s\n",
                 gyro_rate_text(rate.assumed_hz).c_str(), rate.describe().c_str());

  boost::asio::steady_timer stop_timer(io);
  if (a.seconds > 0) {
    stop_timer.expires_after(
        std::chrono::duration_cast<std::chrono::steady_clock::duration>(Seconds(a.seconds)));
    stop_timer.async_wait([&](boost::system::error_code ec) {
      if (!ec) finished = true;
    });
  }
  boost::asio::signal_set signals(io, SIGINT, SIGTERM);
  signals.async_wait([&](boost::system::error_code ec, int) {
    if (!ec) finished = true;
  });
  // No bound when neither --samples nor --seconds is given: the user stops it (Ctrl-C).
  while (!finished) {
    if (io.stopped()) io.restart();
    if (io.run_one_for(1s) == 0 && io.stopped()) break;
  }
  signals.cancel();
  stop_timer.cancel();
  const auto counters = at_finish ? *at_finish : gyro->counters();
  (void)run_op(
      io, [&](auto d) { gyro->async_close(d); }, 1s);

  if (csv && !csv->flush())
    throw Failure(kExitFailure, "error writing '" + a.csv + "': " + std::strerror(errno));
  std::fprintf(stderr, "%s\n",
               devices::format_summary(counters_since(counters.parser, rate.parser_at_end)).c_str());
  if (counters.stalls + counters.unplugs > 0)
    std::fprintf(stderr, "stalls=%llu unplugs=%llu reconnects=%llu gap_frames=%llu\n",
                 static_cast<unsigned long long>(counters.stalls),
                 static_cast<unsigned long long>(counters.unplugs),
                 static_cast<unsigned long long>(counters.reconnects),
                 static_cast<unsigned long long>(counters.gap_frames));
}

}  // namespace

void add_gyro_command(CLI::App& app, Context& ctx) {
  auto* gyro = app.add_subcommand("gyro", "Gyro tools (KVH Format A on a serial port)");
  gyro->require_subcommand(1);
  auto a = std::make_shared<StreamArgs>();
  auto* sub =
      gyro->add_subcommand("stream", "Acquire samples from a gyro and print the link counters");
  sub->add_option("--port", a->port, "Serial port or pty (e.g. /dev/ttyUSB0)")->required();
  auto* baud_opt = sub->add_option("--baud", a->baud,
                                   "Baud rate (default: the description's; Format A 921600)");
  sub->add_option("--gyro-device", a->gyro_device,
                  "Frame description: a shipped name or a file (docs/devices.md; default "
                  "kvh-format-a)");
  sub->add_option("--parity", a->parity, "N (8N1) or E (8E1)")
      ->check(CLI::IsMember({"N", "E"}))
      ->capture_default_str();
  add_link_options(*sub, a->link, &a->rate_auto);
  sub->add_flag(
      "--configure", a->configure,
      "Also send --rate-hz, --rotfmt and --temp-units to the device (=config,1 ... =config,0), "
      "each waiting for its echo");
  auto* n =
      sub->add_option("--samples", a->samples, "Stop after N samples")->check(CLI::PositiveNumber);
  auto* s =
      sub->add_option("--seconds", a->seconds, "Stop after S seconds")->check(duration_s());
  n->excludes(s);
  sub->add_option("--csv", a->csv, "Write the samples as CSV here ('-' for stdout)");
  sub->add_option("--speed", a->speed,
                  "Device speed: a fogrig-mock's --speed (frames come X times faster; the rate "
                  "measured from their arrival times is divided by it; 0.001 .. 100000, as "
                  "fogrig-mock takes it)")
      ->check(number_in(1e-3, 1e5))
      ->capture_default_str();
  sub->add_option(
      "--stall-ms", a->stall_ms,
      "Report a stall after this long without a frame (default: max(200 ms, 10 periods))")
      ->check(number_in(0.0, 1e12));
  sub->footer(
      "CSV columns: seq,status,temperature_c,rate_dps,t_host_s (host arrival, seconds since the "
      "start).\n"
      "Summary on stderr: frames=N crc_errors=N resync_bytes=N seq_gaps=N missed=N invalid=N\n"
      "(the frames of the first 0.5 s are timed to check the data rate, and not delivered; a rate\n"
      "off --rate-hz by more than 10 % is refused, naming both)\n"
      "Without --samples or --seconds it runs until interrupted (Ctrl-C). Exit status: 0 after "
      "the\n"
      "acquisition, 1 when the port cannot be opened, the device does not confirm its "
      "configuration\n"
      "or sends at another rate than --rate-hz, 2 on bad arguments.");
  sub->callback([&ctx, a, baud_opt] {
    a->baud_given = baud_opt->count() > 0;
    run_stream(ctx, *a);
  });
}

}  // namespace fogrig::cli
