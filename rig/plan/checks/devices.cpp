// The gyro link against its serial line and its description (devices.gyro.device, default
// kvh-format-a): a data rate the description carries, the link budget (its frame length at the
// baud) and the rates the real device accepts (docs/plans.md, "Devices"; docs/devices.md).
#include <algorithm>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include "checks.hpp"
#include "fogrig/devices/description.hpp"
#include "fogrig/rig/plan_loader.hpp"

namespace fogrig::rig::plan {

using detail::num;

std::vector<Diagnostic> check_devices(const Plan& plan) {
  std::vector<Diagnostic> out;
  auto add = [&out](Severity sev, std::string message) {
    Diagnostic d;
    d.severity = sev;
    d.message = std::move(message);
    out.push_back(std::move(d));
  };
  const auto& g = plan.devices.gyro;
  const double rate = g.link.rate_hz;
  if (rate == 0.0) return out;  // missing: reported by the loader
  // Against the gyro's description (devices.gyro.device; default the shipped kvh-format-a).
  const auto fp = g.format ? g.format : devices::shipped_gyro(devices::kDefaultGyro);
  const auto& f = *fp;
  const bool format_a = !g.format;  // the messages name the DSP-1760 as they always have
  const double bits_per_s = f.bits_per_s(rate);
  const double utilisation = g.baud > 0 ? bits_per_s / static_cast<double>(g.baud) : 0.0;
  char pct[32];
  std::snprintf(pct, sizeof pct, "%.0f %%", utilisation * 100.0);
  if (rate < f.rate.min_hz || rate > f.rate.max_hz) {
    add(Severity::error, "devices.gyro: rate_hz = " + num(rate) + " is outside " +
                             num(f.rate.min_hz) + ".." + num(f.rate.max_hz) + " Hz" +
                             (format_a ? "" : " (" + f.name + ")"));
    return out;
  }
  if (utilisation > 1.0) {
    add(Severity::error, "devices.gyro: rate_hz = " + num(rate) + " needs " + num(bits_per_s) +
                             " bit/s (" + std::to_string(f.length) + "-byte frames, " +
                             std::to_string(f.link.bits_per_byte) + " bits a byte), " + pct +
                             " of baud = " + std::to_string(g.baud) +
                             "; raise the baud or lower the rate");
  } else if (utilisation > 0.8) {
    add(Severity::warning, "devices.gyro: rate_hz = " + num(rate) + " uses " + pct + " of baud = " +
                               std::to_string(g.baud) + "; little margin for command replies");
  }
  const auto& accepted = f.rate.device_hz;
  if (!accepted.empty() && std::find(accepted.begin(), accepted.end(), rate) == accepted.end()) {
    std::string list;
    for (const double r : accepted) list.append(list.empty() ? "" : ", ").append(num(r));
    add(Severity::warning, "devices.gyro: rate_hz = " + num(rate) + " is not a rate " +
                               (format_a ? std::string("the DSP-1760") : f.name) + " accepts (" +
                               list + " Hz); only the mock or another gyro will stream it");
  }
  return out;
}

namespace detail {

void check_gyro(const Plan& plan, Reporter& rep, const SourceRef& rate_at) {
  for (auto& d : check_devices(plan)) {
    d.where = rate_at;  // every device check is about the data rate (against the baud)
    rep.diagnostics().push_back(std::move(d));
  }
}

}  // namespace detail
}  // namespace fogrig::rig::plan
