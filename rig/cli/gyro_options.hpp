#pragma once
/// Options and CSV rows shared by the commands that read a gyro link (`decode`, `gyro stream`).
#include <CLI/CLI.hpp>

#include <cstdio>
#include <memory>
#include <optional>
#include <string>

#include "fogrig/drivers/gyroscope.hpp"

namespace fogrig::cli {

/// --rotfmt, --rate-hz, --temp-units: how to interpret what the device sends.
struct LinkOptions {
  std::string rotfmt = "delta";
  double rate_hz = 1000.0;
  std::string temp_units = "C_100";
  [[nodiscard]] protocols::kvh::LinkConfig config() const;
};
/// With `rate_auto`, --rate-hz also takes `auto` (sets *rate_auto; the rate is measured).
void add_link_options(CLI::App& sub, LinkOptions& o, bool* rate_auto = nullptr);

/// The CSV columns of `fogrig decode` (a contract): seq,status,temperature_c,rate_dps.
inline constexpr const char* kDecodeCsvHeader = "seq,status,temperature_c,rate_dps";

/// Buffered CSV output to a FILE* (stdout or a file), with fast number formatting.
class CsvOut {
 public:
  explicit CsvOut(std::FILE* f) : f_(f) {}
  CsvOut(const CsvOut&) = delete;
  CsvOut& operator=(const CsvOut&) = delete;
  ~CsvOut();
  void text(std::string_view s);
  void u64(std::uint64_t v);
  void f64(double v, int precision);   ///< %.{precision}g
  void fixed(double v, int decimals);  ///< %.{decimals}f
  void comma() { put(','); }
  void end_row() { put('\n'); }
  /// Flushes; false when a write failed (disk full, closed pipe).
  [[nodiscard]] bool flush();
  [[nodiscard]] bool failed() const noexcept { return failed_; }

 private:
  void put(char c) {
    if (len_ == sizeof buf_) drain();
    buf_[len_++] = c;
  }
  void drain();
  std::FILE* f_;
  char buf_[1 << 16];
  std::size_t len_ = 0;
  bool failed_ = false;
};

/// --gyro-device: the description (a shipped name or a file, relative to the working
/// directory); null for "" (the shipped kvh-format-a). Its warnings go to stderr; one that does
/// not load, or is not a gyro frame, is a usage error (exit 2) after its FILE:LINE:COLUMN errors.
[[nodiscard]] std::shared_ptr<const devices::FrameFormat> load_gyro_device(const std::string& spec);

/// The four decode fields (seq,status,temperature_c,rate_dps) of a reading, without the end of
/// row (a caller appends its own columns): its recorded channel, the status as sent, an empty
/// temperature when the frame has none.
void write_decode_fields(CsvOut& out, const drivers::GyroReading& r);

}  // namespace fogrig::cli
