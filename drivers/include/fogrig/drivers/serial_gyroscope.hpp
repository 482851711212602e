#pragma once
/// The real gyro: KVH Format A frames (docs/protocols.md §1) from a serial port (libserialport) or a
/// pty / tty libserialport refuses (termios), read with async_read_some on a
/// posix::stream_descriptor. Part of fogrig::drivers (only the executable links it).
///
///     open (libserialport | termios) --> dup(fd) --> stream_descriptor (on the strand)
///        [configure: =config,1 =dr =rotfmt =tempunits =config,0, each waiting for its echo]
///     async_read_some --> FrameParser --> GyroReading --> subscriber
///        ^        |  EIO / EOF / HUP: close, LINK_DOWN, reopen with backoff, GAP on first frame
///        +--------+  stall timer: no frame for the stall timeout -> STALL (path gone -> unplug)
#include <boost/asio/io_context.hpp>

#include <memory>

#include "fogrig/drivers/endpoints.hpp"
#include "fogrig/drivers/gyroscope.hpp"

namespace fogrig::drivers {

/// Creates the driver for a port by name (Unconfigured until async_configure). Reconnects to the
/// same name after an unplug.
[[nodiscard]] std::unique_ptr<Gyroscope> make_serial_gyroscope(boost::asio::io_context& io,
                                                               GyroEndpoint endpoint,
                                                               GyroOptions options = {});

/// Creates the driver over an already open descriptor (a socketpair or pty in tests, a port
/// opened elsewhere). Takes ownership of `fd`; async_configure does not open anything, and an
/// unplug is final (no name to reopen).
[[nodiscard]] std::unique_ptr<Gyroscope> make_fd_gyroscope(boost::asio::io_context& io, int fd,
                                                           GyroOptions options = {});

}  // namespace fogrig::drivers
