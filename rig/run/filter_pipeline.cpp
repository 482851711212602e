#include "filter_pipeline.hpp"

#include <algorithm>
#include <cmath>

#include "fogrig/filters/registry.hpp"

namespace fogrig::rig {

FilterPipeline::FilterPipeline(const std::vector<plan::FilterSpec>& specs, double fs_hz)
    : dt_(1.0 / fs_hz) {
  filters::FilterParams base;
  base.fs_hz = fs_hz;
  base.mode = filters::Mode::live;
  for (const auto& s : specs) {
    auto kv = s.params;
    kv.erase("mode");  // the runner always filters causally, sample by sample
    filters_.push_back(filters::make_filter(s.type, kv, base));
    labels_.push_back(s.label);
    wants_hints_ = wants_hints_ || filters_.back()->accepts_hints();
  }
  next_out_.assign(filters_.size(), 0);
}

void FilterPipeline::collect(std::size_t f, std::span<const filters::FilterOutput> outs) {
  for (const auto& o : outs) {
    next_out_[f] = o.sample_index + 1;
    if (o.sample_index < base_ || o.sample_index - base_ >= inputs_.size()) continue;
    const std::int64_t raw = inputs_[o.sample_index - base_];
    if (raw < 0) continue;  // a missing frame: no raw sample to attach the value to
    std::int32_t flags = o.flag ? 1 : 0;
    if (o.result == filters::UpdateResult::gated_out) flags |= 2;
    if (o.result == filters::UpdateResult::numerical_failure) flags |= 4;
    out_.push_back({f, raw, o.value_dps, flags});
  }
}

void FilterPipeline::trim() {
  if (filters_.empty()) {
    inputs_.clear();
    return;
  }
  const auto lo = *std::min_element(next_out_.begin(), next_out_.end());
  while (base_ < lo && !inputs_.empty()) {
    inputs_.pop_front();
    ++base_;
  }
}

void FilterPipeline::give(const Hint& h) {
  filters::CommandHint c;
  c.sample = h.sample + raw_to_ordinal_;
  c.spread_samples = h.spread_samples;
  c.delta_dps = h.delta_dps;
  c.accel_dps2 = h.accel_dps2;
  for (auto& f : filters_)
    if (f->accepts_hints()) f->hint(c);
}

void FilterPipeline::give_at_rate(double sample) {
  for (auto& f : filters_)
    if (f->accepts_hints()) f->at_rate(sample + raw_to_ordinal_);
}

void FilterPipeline::hint(const Hint& h) {
  if (!wants_hints_) return;
  if (have_raw_)
    give(h);
  else
    pending_hints_.push_back(h);
}

void FilterPipeline::at_rate(double sample) {
  if (!wants_hints_) return;
  if (have_raw_)
    give_at_rate(sample);
  else
    pending_at_rate_.push_back(sample);
}

std::span<const FilterPipeline::Output> FilterPipeline::push(std::int64_t sample_index,
                                                             double rate_dps) {
  out_.clear();
  if (filters_.empty()) return out_;
  if (wants_hints_) {
    // This sample's input ordinal (missing frames pushed before it count too).
    const auto ordinal = static_cast<double>(base_ + inputs_.size());
    raw_to_ordinal_ = ordinal - static_cast<double>(sample_index);
    if (!have_raw_) {
      have_raw_ = true;
      for (const auto& h : pending_hints_) give(h);
      for (const double s : pending_at_rate_) give_at_rate(s);
      pending_hints_.clear();
      pending_at_rate_.clear();
    }
  }
  inputs_.push_back(sample_index);
  for (std::size_t f = 0; f < filters_.size(); ++f) collect(f, filters_[f]->push(rate_dps, dt_));
  trim();
  return out_;
}

std::span<const FilterPipeline::Output> FilterPipeline::push_missing(std::uint64_t n) {
  out_.clear();
  if (filters_.empty()) return out_;
  for (std::uint64_t i = 0; i < n; ++i) {
    inputs_.push_back(-1);
    for (std::size_t f = 0; f < filters_.size(); ++f)
      collect(f, filters_[f]->push(std::nan(""), dt_));
    trim();
  }
  return out_;
}

std::span<const FilterPipeline::Output> FilterPipeline::finish() {
  out_.clear();
  for (std::size_t f = 0; f < filters_.size(); ++f) collect(f, filters_[f]->finish());
  trim();
  return out_;
}

}  // namespace fogrig::rig
