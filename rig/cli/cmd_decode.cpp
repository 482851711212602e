#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <system_error>
#include <vector>

#include "cli_util.hpp"
#include "fogrig/devices/description.hpp"
#include "fogrig/drivers/gyro_decoder.hpp"
#include "cli.hpp"
#include "gyro_options.hpp"

namespace fogrig::cli {
namespace {

struct DecodeOptions {
  std::string file;
  LinkOptions link;
  std::string csv;
  std::string gyro_device;  ///< --gyro-device ("" = kvh-format-a)
};


void run_decode(const DecodeOptions& o) {
  FilePtr in(std::fopen(o.file.c_str(), "rb"));
  if (!in) throw Failure(kExitUsage, "cannot open '" + o.file + "': " + std::strerror(errno));
  FilePtr out_file;
  std::FILE* out = stdout;
  if (!o.csv.empty()) {
    out_file.reset(std::fopen(o.csv.c_str(), "wb"));
    if (!out_file)
      throw Failure(kExitUsage, "cannot create '" + o.csv + "': " + std::strerror(errno));
    out = out_file.get();
  }
  drivers::GyroDecoder parser(load_gyro_device(o.gyro_device), o.link.config());
  CsvOut csv(out);
  csv.text(kDecodeCsvHeader);
  csv.end_row();
  std::vector<std::uint8_t> buf(1 << 16);
  // A capture has no arrival times; every frame gets the same (zero) host time.
  const std::chrono::steady_clock::time_point t0{};
  for (;;) {
    const std::size_t n = std::fread(buf.data(), 1, buf.size(), in.get());
    if (n > 0) {
      parser.feed(std::span<const std::uint8_t>(buf.data(), n), t0,
                  [&csv](const drivers::GyroReading& r) {
                    write_decode_fields(csv, r);
                    csv.end_row();
                  });
    }
    if (n < buf.size()) {
      if (std::ferror(in.get()))
        throw Failure(kExitUsage, "error reading '" + o.file + "': " + std::strerror(errno));
      break;
    }
  }
  if (!csv.flush())
    throw Failure(kExitFailure, "error writing '" +
                                    (o.csv.empty() ? std::string("stdout") : o.csv) +
                                    "': " + std::strerror(errno));
  std::fprintf(stderr, "%s\n", devices::format_summary(parser.counters()).c_str());
}

}  // namespace

void add_decode_command(CLI::App& app, Context&) {
  auto o = std::make_shared<DecodeOptions>();
  auto* sub = app.add_subcommand(
      "decode", "Decode a raw binary capture of a gyro link (KVH Format A) into CSV");
  sub->add_option("FILE", o->file, "Raw capture (bytes as received on the serial line)")
      ->required();
  add_link_options(*sub, o->link);
  sub->add_option("--csv", o->csv, "Write the CSV here instead of stdout");
  sub->add_option("--gyro-device", o->gyro_device,
                  "Frame description: a shipped name or a file (docs/devices.md; default "
                  "kvh-format-a)");
  sub->footer(
      "CSV columns: seq,status,temperature_c,rate_dps (one row per good frame).\n"
      "Summary on stderr: frames=N crc_errors=N resync_bytes=N seq_gaps=N missed=N invalid=N\n"
      "Exit status: 0 when the file was read (errors in it included), 2 on bad arguments or an\n"
      "unreadable file.");
  sub->callback([o] { run_decode(*o); });
}

}  // namespace fogrig::cli
