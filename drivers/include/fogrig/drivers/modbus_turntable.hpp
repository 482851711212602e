#pragma once
/// The real turntable: any table map description (TurntableOptions::map, docs/devices.md; the
/// default is register map v1, docs/protocols.md §2) over Modbus TCP or RTU through libmodbus,
/// encoded and decoded by protocols::desc::TableCodec. Part of fogrig::drivers (only the
/// executable links it); the rig sees Turntable.
///
///     strand (io_context thread)                 worker thread (one per table)
///     ---------------------------                -----------------------------
///     async_set_rate ---- post(job) ------------> check limits, FC16 demand, GO,
///                                                 read back, release GO (blocking libmodbus)
///     handler(ec) <------ post(result) ---------- errno captured here
///     poll timer (50 Hz) - post(poll) ----------> heartbeat?, the map's polled blocks
///     events, telemetry <- post(result) --------+
///     reconnect timer (backoff) - post(connect) -> connect, read actual state
///
/// Jobs run one at a time, in order, on the worker; libmodbus's response timeout bounds each call.
#include <boost/asio/io_context.hpp>

#include <memory>

#include "fogrig/drivers/endpoints.hpp"
#include "fogrig/drivers/turntable.hpp"

namespace fogrig::drivers {

/// Creates the driver (Unconfigured: nothing is opened until async_configure). Every handler runs
/// on a strand of `io`. Destroying it joins the worker (waits for the call in flight, at most
/// one response timeout) and drops pending handlers.
[[nodiscard]] std::unique_ptr<Turntable> make_modbus_turntable(boost::asio::io_context& io,
                                                               TurntableEndpoint endpoint,
                                                               TurntableOptions options = {});

}  // namespace fogrig::drivers
