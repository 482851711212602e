#include "fogrig/drivers/gyro_decoder.hpp"

#include "gyro_reading.hpp"

namespace fogrig::drivers {

struct GyroDecoder::Impl {
  Impl(std::shared_ptr<const devices::FrameFormat> f, const protocols::kvh::LinkConfig& link,
       std::size_t channel)
      : parser(f, detail::frame_config(*f, link)), rate_hz(link.rate_hz), rate_channel(channel) {}
  protocols::desc::FrameParser parser;
  double rate_hz;
  std::size_t rate_channel;
};

GyroDecoder::GyroDecoder(std::shared_ptr<const devices::FrameFormat> format,
                         const protocols::kvh::LinkConfig& link, std::size_t rate_channel)
    : impl_(std::make_unique<Impl>(detail::format_or_default(std::move(format)), link,
                                   rate_channel)) {}

GyroDecoder::~GyroDecoder() = default;

void GyroDecoder::feed(std::span<const std::uint8_t> bytes, Timestamp arrival, const Sink& sink) {
  impl_->parser.feed(bytes, arrival, [&](const devices::FrameSample& s) {
    GyroReading r = detail::to_reading(s, impl_->rate_channel);
    r.device_time = Seconds(static_cast<double>(r.device_index) / impl_->rate_hz);
    sink(r);
  });
}

const GyroLinkCounters& GyroDecoder::counters() const noexcept { return impl_->parser.counters(); }

const devices::FrameFormat& GyroDecoder::format() const noexcept {
  return impl_->parser.format();
}

}  // namespace fogrig::drivers
