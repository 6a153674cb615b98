#include "daemon/law/harmonic_publisher.h"

#include <algorithm>

namespace hdtorque::daemon {

HarmonicPublisher::HarmonicPublisher(const control::Afc& afc)
    : count_(static_cast<int>(std::min(afc.harmonic_count(), kMaxHarmonics))) {
  HarmonicSnapshot s;
  s.count = count_;
  for (int i = 0; i < count_; ++i) {
    orders_[static_cast<std::size_t>(i)] = afc.harmonic(static_cast<std::size_t>(i)).order;
    s.h[static_cast<std::size_t>(i)].order = orders_[static_cast<std::size_t>(i)];
  }
  latest_ = s;
}

void HarmonicPublisher::publish_from_rt(const control::Afc& afc) noexcept {
  HarmonicSnapshot s;
  s.count = count_;
  for (std::size_t i = 0; i < static_cast<std::size_t>(count_); ++i) {
    const control::AfcHarmonicState& h = afc.harmonic(i);
    HarmonicSnapshot::Harmonic& o = s.h[i];
    o.order = h.order;
    o.a_nm = h.a_nm;
    o.b_nm = h.b_nm;
    o.gain = h.gain;
    o.frozen = h.frozen;
    o.trips = h.guard_events;
    o.rearms = h.rearms;
    o.auto_rearms = h.auto_rearms_total;
    const bool new_trip = h.guard_events != pushed_trips_[i];
    const bool new_rearm = h.rearms != pushed_rearms_[i];
    if (!new_trip && !new_rearm) continue;
    GuardEvent trip;
    trip.harmonic = h.order;
    trip.reason = h.last_reason;
    trip.residual_nm = h.trip_residual_nm;
    trip.limit_nm = h.trip_limit_nm;
    trip.amplitude_nm = h.trip_amplitude_nm;
    trip.at_bound_s = h.trip_at_bound_s;
    trip.wander_nm = h.trip_wander_nm;
    trip.trips = h.guard_events;
    trip.rearms = h.rearms;
    trip.auto_rearms = h.auto_rearms_total;
    GuardEvent rearm = trip;
    rearm.rearmed = true;
    rearm.automatic = h.auto_rearms_total != pushed_auto_rearms_[i];
    // Both since the last publish: the freeze tells which came last.
    if (new_trip && new_rearm && h.frozen) {
      (void)events_.try_push(rearm);
      (void)events_.try_push(trip);
    } else {
      if (new_trip) (void)events_.try_push(trip);
      if (new_rearm) (void)events_.try_push(rearm);
    }
    pushed_trips_[i] = h.guard_events;
    pushed_rearms_[i] = h.rearms;
    pushed_auto_rearms_[i] = h.auto_rearms_total;
  }
  mailbox_.publish(s);
}

HarmonicSnapshot HarmonicPublisher::snapshot_non_rt() const {
  std::lock_guard<std::mutex> lock(mu_);
  HarmonicSnapshot s;
  if (mailbox_.take(s)) latest_ = s;
  return latest_;
}

int HarmonicPublisher::poll_guard_events_non_rt(GuardEvent* out, int max) {
  GuardEvent e;
  while (events_.try_pop(e)) {
    const auto it = std::find(orders_.begin(), orders_.begin() + count_, e.harmonic);
    if (it == orders_.begin() + count_) continue;
    Pending& p = pending_[static_cast<std::size_t>(it - orders_.begin())];
    p.last = e;
    if (e.rearmed) {
      p.rearm = true;
      p.automatic = p.automatic || e.automatic;
    } else {
      p.trip = true;
    }
    p.trip_last = !e.rearmed;
  }
  int k = 0;
  for (std::size_t i = 0; i < static_cast<std::size_t>(count_) && k < max; ++i) {
    Pending& p = pending_[i];
    if (!p.trip && !p.rearm) continue;
    GuardEvent trip = p.last;
    trip.rearmed = false;
    trip.automatic = false;
    GuardEvent rearm = trip;
    rearm.rearmed = true;
    rearm.automatic = p.automatic;
    if (p.trip && p.rearm && p.trip_last) {
      out[k++] = rearm;
      if (k < max) out[k++] = trip;
    } else {
      if (p.trip) out[k++] = trip;
      if (p.rearm && k < max) out[k++] = rearm;
    }
    p.trip = p.rearm = p.automatic = p.trip_last = false;
  }
  return k;
}

}  // namespace hdtorque::daemon
