#pragma once
/// fogrig's runtime error codes (STYLE.md §3.7): runtime I/O reports an std::error_code in the
/// completion handler, never an exception. Setup errors throw std::system_error with these codes.
#include <cstdint>
#include <optional>
#include <string>
#include <system_error>

#include "fogrig/protocols/turntable_map.hpp"

namespace fogrig {

enum class errc {
  timeout = 1,        ///< no reply / no frame within the deadline
  crc_mismatch,       ///< a frame or reply failed its CRC
  modbus_exception,   ///< the slave answered with an exception
  not_active,         ///< a motion command while the device is not Active
  rejected,           ///< the table refused a demand (CMD_REJECTED)
  fault,              ///< the table reports a fault
  limit_exceeded,     ///< refused by the client-side limit check, nothing sent
  disconnected,       ///< the link is down (unplug, connection loss)
  stalled,            ///< the gyro stopped sending frames
  bad_reply,          ///< a reply that does not fit the protocol
  not_confirmed,      ///< a command whose effect could not be read back
  operation_aborted,  ///< cancelled by stop()
  rate_mismatch,      ///< the gyro's measured data rate is not the one assumed
};

const std::error_category& fogrig_category() noexcept;

inline std::error_code make_error_code(errc e) noexcept {
  return {static_cast<int>(e), fogrig_category()};
}

inline const std::error_category& fogrig_category() noexcept {
  struct Category final : std::error_category {
    const char* name() const noexcept override { return "fogrig"; }
    std::string message(int ev) const override {
      switch (static_cast<errc>(ev)) {
        case errc::timeout:
          return "timeout";
        case errc::crc_mismatch:
          return "CRC mismatch";
        case errc::modbus_exception:
          return "Modbus exception reply";
        case errc::not_active:
          return "device not active";
        case errc::rejected:
          return "command rejected by the table";
        case errc::fault:
          return "table fault";
        case errc::limit_exceeded:
          return "demand exceeds the table limits";
        case errc::disconnected:
          return "link disconnected";
        case errc::stalled:
          return "gyro output stalled";
        case errc::bad_reply:
          return "malformed reply";
        case errc::not_confirmed:
          return "command not confirmed";
        case errc::operation_aborted:
          return "operation aborted";
        case errc::rate_mismatch:
          return "gyro data rate differs from the one assumed";
      }
      return "unknown fogrig error";
    }
  };
  static const Category category;
  return category;
}

// ---- the table's own verdicts, by name -----------------------------------------------------
//
// A refused command must reach the operator with the table's reason ("RATE_OVER_LIMIT"), so the
// reject and fault codes of the register map are error codes of their own category: the value
// encodes who refused and the code, message() names it. `ec.message()` is what the CLI prints.

/// Who produced a turntable verdict.
enum class TableVerdict : std::uint8_t {
  rejected = 1,  ///< the table set CMD_REJECTED with REJECT_CODE
  refused = 2,   ///< the driver's own limit check refused it; nothing was sent
  fault = 3,     ///< the axis is in FAULT with FAULT_CODE
};

const std::error_category& table_category() noexcept;

/// The table rejected a command: REJECT_CODE, by name.
inline std::error_code make_reject_error(protocols::turntable::RejectCode c) noexcept {
  return {static_cast<int>(TableVerdict::rejected) << 8 | static_cast<int>(c), table_category()};
}
/// The driver refused a command before sending it (the same codes as the table uses).
inline std::error_code make_refusal(protocols::turntable::RejectCode c) noexcept {
  return {static_cast<int>(TableVerdict::refused) << 8 | static_cast<int>(c), table_category()};
}
/// An axis is in FAULT: FAULT_CODE, by name.
inline std::error_code make_fault_error(protocols::turntable::FaultCode c) noexcept {
  return {static_cast<int>(TableVerdict::fault) << 8 | static_cast<int>(c), table_category()};
}

/// Which kind of verdict `ec` is; nullopt when it is not a table verdict.
[[nodiscard]] inline std::optional<TableVerdict> table_verdict(const std::error_code& ec) noexcept {
  if (ec.category() != table_category()) return std::nullopt;
  return static_cast<TableVerdict>(ec.value() >> 8);
}
/// The reject code of a rejection or refusal; nullopt otherwise.
[[nodiscard]] inline std::optional<protocols::turntable::RejectCode> reject_code(
    const std::error_code& ec) noexcept {
  const auto v = table_verdict(ec);
  if (v != TableVerdict::rejected && v != TableVerdict::refused) return std::nullopt;
  return static_cast<protocols::turntable::RejectCode>(ec.value() & 0xFF);
}
/// The fault code of a fault verdict; nullopt otherwise.
[[nodiscard]] inline std::optional<protocols::turntable::FaultCode> fault_code(
    const std::error_code& ec) noexcept {
  if (table_verdict(ec) != TableVerdict::fault) return std::nullopt;
  return static_cast<protocols::turntable::FaultCode>(ec.value() & 0xFF);
}

inline const std::error_category& table_category() noexcept {
  struct Category final : std::error_category {
    const char* name() const noexcept override { return "fogrig.turntable"; }
    std::string message(int ev) const override {
      const auto code = static_cast<std::uint16_t>(ev & 0xFF);
      using namespace protocols::turntable;
      switch (static_cast<TableVerdict>(ev >> 8)) {
        case TableVerdict::rejected:
          return "REJECT " + std::string(to_string(static_cast<RejectCode>(code)));
        case TableVerdict::refused:
          return "REJECT " + std::string(to_string(static_cast<RejectCode>(code))) +
                 " (refused by the driver's limit check, nothing sent)";
        case TableVerdict::fault:
          return "FAULT " + std::string(to_string(static_cast<FaultCode>(code)));
      }
      return "unknown turntable verdict";
    }
  };
  static const Category category;
  return category;
}

}  // namespace fogrig

template <>
struct std::is_error_code_enum<fogrig::errc> : std::true_type {};
