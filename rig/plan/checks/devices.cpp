// The gyro link against its serial line: a data rate the protocol carries, the link budget
// (36-byte frames at the baud) and rates the DSP-1760 itself accepts (docs/plans.md, "Devices").
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include "checks.hpp"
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
  const auto lb = protocols::kvh::link_budget(rate, g.baud);
  char pct[32];
  std::snprintf(pct, sizeof pct, "%.0f %%", lb.utilisation * 100.0);
  if (rate < protocols::kvh::kMinRateHz || rate > protocols::kvh::kMaxRateHz) {
    add(Severity::error, "devices.gyro: rate_hz = " + num(rate) + " is outside " +
                             num(protocols::kvh::kMinRateHz) + ".." +
                             num(protocols::kvh::kMaxRateHz) + " Hz");
    return out;
  }
  if (!lb.feasible) {
    add(Severity::error, "devices.gyro: rate_hz = " + num(rate) + " needs " + num(lb.bits_per_s) +
                             " bit/s (36-byte frames, 10 bits a byte), " + pct + " of baud = " +
                             std::to_string(g.baud) + "; raise the baud or lower the rate");
  } else if (lb.utilisation > 0.8) {
    add(Severity::warning, "devices.gyro: rate_hz = " + num(rate) + " uses " + pct + " of baud = " +
                               std::to_string(g.baud) + "; little margin for command replies");
  }
  if (!protocols::kvh::is_device_rate(rate)) {
    std::string list;
    for (const double r : protocols::kvh::kDeviceRatesHz)
      list.append(list.empty() ? "" : ", ").append(num(r));
    add(Severity::warning, "devices.gyro: rate_hz = " + num(rate) +
                               " is not a rate the DSP-1760 accepts (" + list +
                               " Hz); only the mock or another gyro will stream it");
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
