#include "gyro_options.hpp"

#include <charconv>
#include <system_error>

#include "cli.hpp"
#include "fogrig/devices/description.hpp"

namespace fogrig::cli {

protocols::kvh::LinkConfig LinkOptions::config() const {
  protocols::kvh::LinkConfig c;
  c.rotfmt = *protocols::kvh::parse_rotfmt(rotfmt);  // validated by CLI11 IsMember
  c.temp_units = *protocols::kvh::parse_temp_units(temp_units);
  c.rate_hz = rate_hz;
  return c;
}

void add_link_options(CLI::App& sub, LinkOptions& o, bool* rate_auto) {
  sub.add_option("--rotfmt", o.rotfmt,
                 "What the Z field holds: delta (rad per sample) or rate (deg/s)")
      ->check(CLI::IsMember({"delta", "rate"}))
      ->capture_default_str();
  if (rate_auto == nullptr) {
    sub.add_option("--rate-hz", o.rate_hz, "Device data rate [Hz] (converts delta angles to rates)")
        ->check(number_in(protocols::kvh::kMinRateHz, protocols::kvh::kMaxRateHz))
        ->capture_default_str();
  } else {
    const auto range = number_in(protocols::kvh::kMinRateHz, protocols::kvh::kMaxRateHz);
    sub.add_option_function<std::string>(
           "--rate-hz",
           [&o, rate_auto](const std::string& v) {
             *rate_auto = v == "auto";
             if (!*rate_auto) o.rate_hz = std::stod(v);  // a finite number in range (checked)
           },
           "Device data rate [Hz] (converts delta angles to rates), checked against the frames' "
           "arrival times; auto: take the measured rate")
        ->check(CLI::Validator(
            [range](std::string& v) { return v == "auto" ? std::string() : range(v); }, "HZ|auto"))
        ->default_str("1000");
  }
  sub.add_option("--temp-units", o.temp_units, "Temperature field units: C or C_100")
      ->check(CLI::IsMember({"C", "C_100"}))
      ->capture_default_str();
}

CsvOut::~CsvOut() {
  (void)flush();
}

void CsvOut::drain() {
  if (len_ > 0 && std::fwrite(buf_, 1, len_, f_) != len_) failed_ = true;
  len_ = 0;
}

bool CsvOut::flush() {
  drain();
  if (std::fflush(f_) != 0) failed_ = true;
  return !failed_;
}

void CsvOut::text(std::string_view s) {
  for (const char c : s) put(c);
}

void CsvOut::u64(std::uint64_t v) {
  char tmp[24];
  const auto r = std::to_chars(tmp, tmp + sizeof tmp, v);
  text({tmp, static_cast<std::size_t>(r.ptr - tmp)});
}

void CsvOut::f64(double v, int precision) {
  char tmp[40];
  const auto r = std::to_chars(tmp, tmp + sizeof tmp, v, std::chars_format::general, precision);
  text({tmp, static_cast<std::size_t>(r.ptr - tmp)});
}

void CsvOut::fixed(double v, int decimals) {
  char tmp[48];
  const auto r = std::to_chars(tmp, tmp + sizeof tmp, v, std::chars_format::fixed, decimals);
  text({tmp, static_cast<std::size_t>(r.ptr - tmp)});
}

std::shared_ptr<const devices::FrameFormat> load_gyro_device(const std::string& spec) {
  if (spec.empty()) return nullptr;
  return load_device_option("--gyro-device", spec, devices::DescriptionKind::gyro).gyro;
}

void write_decode_fields(CsvOut& out, const drivers::GyroReading& r) {
  out.u64(r.sequence);
  out.comma();
  out.u64(r.status);
  out.comma();
  if (r.temperature_c) out.fixed(*r.temperature_c, 2);
  out.comma();
  out.f64(r.rate().value, 10);
}

}  // namespace fogrig::cli
