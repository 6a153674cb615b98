// TelemetryWriter: the non-RT consumer of the RT loop's telemetry ring, writing the telemetry CSV
// (docs/daemon.md, "Telemetry CSV") (non-RT only; its own thread).
//
// Columns: t_s,theta_m_rad,omega_m_rad_s,r_nm,y_nm,u_nm,u_fb_nm,u_ff_nm,xi_nm (the contract) then
// axis,cycle,statusword,controlling,tpdo_missed,afc_mode,wakeup_late_us,turnaround_us,
// sample_age_cycles,late_sample_cycles (TelemetrySample in cycle.h; -1 without a sample counter),
// then, only when some axis maps 0x6077 (pdo.torque_actual), torque_actual_nm (0x6077 in output Nm;
// 0 for an axis without it): appended, so scripts that read columns by name are unaffected. One row per sample
// the loop pushed (it already decimates). While not recording the ring is still drained, so the
// loop never sees a full ring because nobody reads. Rows are flushed every 100 ms and on stop().
#pragma once

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <mutex>
#include <string>
#include <thread>

#include "daemon/cycle/cycle.h"

namespace hdtorque::daemon {

class TelemetryWriter {
 public:
  // torque_actual: write the torque_actual_nm column (some axis has pdo.torque_actual).
  explicit TelemetryWriter(TelemetryRing& ring, bool torque_actual = false)
      : ring_(ring), torque_actual_(torque_actual) {}
  ~TelemetryWriter() { stop_thread(); }

  void start_thread();
  // Drains what is left, closes the file, joins the thread.
  void stop_thread();

  // Opens (truncates) `path` and starts writing; empty string on success, else the reason.
  std::string start_recording(const std::string& path);
  void stop_recording();

  bool recording() const { return recording_.load(); }
  std::string path() const;
  std::uint64_t rows() const { return rows_.load(); }
  std::uint64_t write_errors() const { return write_errors_.load(); }

  static const char* header();
  // header() with the torque_actual_nm column when `torque_actual`.
  static std::string header(bool torque_actual);

 private:
  void run();
  void drain();

  TelemetryRing& ring_;
  bool torque_actual_ = false;
  mutable std::mutex mu_;  // guards file_ and path_ (non-RT threads only)
  std::FILE* file_ = nullptr;
  std::string path_;
  std::atomic<bool> recording_{false};
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> rows_{0};
  std::atomic<std::uint64_t> write_errors_{0};
  std::thread thread_;
};

}  // namespace hdtorque::daemon
