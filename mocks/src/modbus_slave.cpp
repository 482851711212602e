#include "fogrig/mocks/modbus_slave.hpp"

#include <sstream>
#include <variant>

#include "fogrig/protocols/turntable_map.hpp"

namespace fogrig::mocks {
namespace {

namespace mb = protocols::modbus;
namespace tt = protocols::turntable;

}  // namespace

std::string ModbusStats::text() const {
  std::ostringstream s;
  s << "mb_requests=" << requests << " mb_replies=" << replies << " mb_dropped=" << dropped
    << " mb_delayed=" << delayed << " mb_exceptions=" << exceptions << " mb_injected=" << injected
    << " mb_crc_errors=" << crc_errors << " mb_connections=" << connections
    << " mb_refused=" << refused << " mb_disconnects=" << disconnects
    << " mb_framing_errors=" << framing_errors << " mb_idle_closed=" << idle_closed;
  return s.str();
}

ModbusFaults::Plan ModbusFaults::next() {
  std::lock_guard lock(mu_);
  Plan p;
  p.delay = delay_;
  if (exception_ != 0 && (exception_unlimited_ || exception_left_ > 0)) {
    p.exception = exception_;
    if (!exception_unlimited_ && --exception_left_ == 0) exception_ = 0;
    return p;
  }
  ++reply_counter_;
  if (drop_next_ > 0) {
    --drop_next_;
    p.drop = true;
  } else if (drop_every_ > 0 && reply_counter_ % drop_every_ == 0) {
    p.drop = true;
  }
  return p;
}

void ModbusFaults::set_reply_delay(std::chrono::milliseconds d) {
  std::lock_guard lock(mu_);
  delay_ = d;
}
void ModbusFaults::set_drop_replies(std::uint64_t n) {
  std::lock_guard lock(mu_);
  drop_next_ = n;
}
void ModbusFaults::set_drop_every(std::uint64_t n) {
  std::lock_guard lock(mu_);
  drop_every_ = n;
  reply_counter_ = 0;
}
void ModbusFaults::set_exception(std::uint8_t code, std::uint64_t count) {
  std::lock_guard lock(mu_);
  exception_ = code;
  exception_left_ = count;
  exception_unlimited_ = count == 0;
}

ModbusSlave::ModbusSlave(Bench& bench, const SimClock& clock, ModbusFaults& faults,
                         ModbusStats& stats)
    : bench_(bench), clock_(clock), faults_(faults), stats_(stats) {}

std::optional<mb::Exception> ModbusSlave::check(const mb::Request& r) {
  switch (r.function) {
    case mb::Function::read_holding_registers:
    case mb::Function::read_input_registers: {
      const auto table = r.function == mb::Function::read_holding_registers ? tt::Table::holding
                                                                            : tt::Table::input;
      if (std::uint32_t{r.address} + r.count > 0x10000u) return mb::Exception::illegal_data_address;
      for (std::uint32_t a = r.address; a < std::uint32_t{r.address} + r.count; ++a)
        if (!tt::locate(table, static_cast<std::uint16_t>(a)))
          return mb::Exception::illegal_data_address;
      return std::nullopt;
    }
    case mb::Function::write_single_register:
    case mb::Function::write_multiple_registers: {
      if (std::uint32_t{r.address} + r.count > 0x10000u) return mb::Exception::illegal_data_address;
      for (std::uint32_t a = r.address; a < std::uint32_t{r.address} + r.count; ++a) {
        const auto loc = tt::locate(tt::Table::holding, static_cast<std::uint16_t>(a));
        if (!loc || loc->reg->access != tt::Access::read_write)
          return mb::Exception::illegal_data_address;
      }
      // A 32-bit value is written whole, in one FC16 (docs/protocols.md §2): no half writes.
      const auto first = tt::locate(tt::Table::holding, r.address);
      const auto last =
          tt::locate(tt::Table::holding, static_cast<std::uint16_t>(r.address + r.count - 1));
      if (first->word != 0 || last->word + 1 != last->reg->width)
        return mb::Exception::illegal_data_value;
      return std::nullopt;
    }
  }
  return mb::Exception::illegal_function;
}

ModbusSlave::Result ModbusSlave::process(std::span<const std::uint8_t> pdu,
                                         SimClock::WallTime now) {
  ++stats_.requests;
  Result res;
  res.function = pdu.empty() ? 0 : pdu[0];
  const ModbusFaults::Plan plan = faults_.next();
  res.delay = plan.delay;
  res.send = !plan.drop;
  if (plan.exception != 0) {
    res.exception = plan.exception;
    ++stats_.injected;
    return res;
  }
  if (front_) {
    const auto parsed = protocols::desc::parse_server_request(pdu);
    if (const auto* e = std::get_if<mb::Exception>(&parsed)) {
      res.exception = static_cast<std::uint8_t>(*e);
      ++stats_.exceptions;
      return res;
    }
    const auto& req = std::get<protocols::desc::ServerRequest>(parsed);
    if (const auto e = front_->check(req)) {
      res.exception = static_cast<std::uint8_t>(*e);
      ++stats_.exceptions;
      return res;
    }
    std::lock_guard lock(bench_.mutex());
    bench_.advance_to(clock_.sim_s(now), now);
    auto data = front_->execute(req, bench_.table(), now);
    if (!data) {  // a value the controller refuses (a NaN limit, say)
      res.exception = static_cast<std::uint8_t>(mb::Exception::illegal_data_value);
      ++stats_.exceptions;
      return res;
    }
    res.registers = std::move(*data);
    res.described = req;
    return res;
  }
  const auto parsed = mb::parse_request(pdu);
  if (const auto* e = std::get_if<mb::Exception>(&parsed)) {
    res.exception = static_cast<std::uint8_t>(*e);
    ++stats_.exceptions;
    return res;
  }
  const mb::Request& req = std::get<mb::Request>(parsed);
  if (const auto e = check(req)) {
    res.exception = static_cast<std::uint8_t>(*e);
    ++stats_.exceptions;
    return res;
  }
  {
    std::lock_guard lock(bench_.mutex());
    bench_.advance_to(clock_.sim_s(now), now);
    TurntableSim& t = bench_.table();
    switch (req.function) {
      case mb::Function::read_holding_registers:
        res.registers.resize(req.count);
        for (std::size_t i = 0; i < req.count; ++i)
          res.registers[i] = t.holding(static_cast<std::uint16_t>(req.address + i));
        break;
      case mb::Function::read_input_registers:
        res.registers.resize(req.count);
        t.read_input(req.address, res.registers);
        break;
      case mb::Function::write_single_register:
      case mb::Function::write_multiple_registers:
        if (!t.accepts_write(req.address, req.values)) {  // a NaN or negative limit, say
          res.exception = static_cast<std::uint8_t>(mb::Exception::illegal_data_value);
          ++stats_.exceptions;
          return res;
        }
        t.write_holding(req.address, req.values, now);
        break;
    }
  }
  res.request = req;
  return res;
}

void ModbusSlave::serve_description(std::shared_ptr<const devices::TableMap> map) {
  front_ = std::make_unique<DescribedFront>(std::move(map));
  std::lock_guard lock(bench_.mutex());
  front_->attach(bench_.table(), std::chrono::steady_clock::now());
}

int ModbusSlave::unit_id() const noexcept {
  return front_ ? front_->unit_id() : protocols::turntable::kUnitId;
}

mb::Bytes ModbusSlave::response_pdu(const Result& r) {
  if (r.exception == 0 && r.described) return protocols::desc::response_pdu(*r.described, r.registers);
  if (r.exception != 0 || !r.request) return mb::exception_pdu(r.function, r.exception);
  const mb::Request& q = *r.request;
  switch (q.function) {
    case mb::Function::read_holding_registers:
    case mb::Function::read_input_registers:
      return mb::read_response_pdu(q.function, r.registers);
    case mb::Function::write_single_register:
      return mb::write_single_response_pdu(q.address, q.values.at(0));
    case mb::Function::write_multiple_registers:
      return mb::write_multiple_response_pdu(q.address, q.count);
  }
  return mb::exception_pdu(r.function,
                           static_cast<std::uint8_t>(mb::Exception::server_device_failure));
}

}  // namespace fogrig::mocks
