#include "daemon/hdtorqued/telemetry_writer.h"

#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>

namespace hdtorque::daemon {

const char* TelemetryWriter::header() {
  return "t_s,theta_m_rad,omega_m_rad_s,r_nm,y_nm,u_nm,u_fb_nm,u_ff_nm,xi_nm,"
         "axis,cycle,statusword,controlling,tpdo_missed,afc_mode,wakeup_late_us,turnaround_us,"
         "sample_age_cycles,late_sample_cycles\n";
}

std::string TelemetryWriter::header(bool torque_actual) {
  std::string h = header();
  if (torque_actual) h.insert(h.size() - 1, ",torque_actual_nm");
  return h;
}

void TelemetryWriter::start_thread() {
  if (thread_.joinable()) return;
  stop_ = false;
  thread_ = std::thread([this] { run(); });
}

void TelemetryWriter::stop_thread() {
  if (thread_.joinable()) {
    stop_ = true;
    thread_.join();
  }
  drain();
  stop_recording();
}

std::string TelemetryWriter::start_recording(const std::string& path) {
  std::error_code ec;
  const auto parent = std::filesystem::path(path).parent_path();
  if (!parent.empty()) std::filesystem::create_directories(parent, ec);
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) return "cannot open telemetry file " + path + ": " + std::strerror(errno);
  std::fputs(header(torque_actual_).c_str(), f);
  std::lock_guard<std::mutex> lk(mu_);
  if (file_) std::fclose(file_);
  file_ = f;
  path_ = path;
  rows_ = 0;
  recording_ = true;
  return {};
}

void TelemetryWriter::stop_recording() {
  std::lock_guard<std::mutex> lk(mu_);
  recording_ = false;
  if (file_) {
    std::fflush(file_);
    std::fclose(file_);
    file_ = nullptr;
  }
}

std::string TelemetryWriter::path() const {
  std::lock_guard<std::mutex> lk(mu_);
  return path_;
}

void TelemetryWriter::drain() {
  std::lock_guard<std::mutex> lk(mu_);
  TelemetrySample s;
  while (ring_.try_pop(s)) {
    if (!file_) continue;
    int n = std::fprintf(
        file_, "%.6f,%.6f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%u,%llu,%u,%u,%u,%u,%.1f,%.1f,%d,%d", s.t_s,
        s.theta_m_rad, s.omega_m_rad_s, s.r_nm, s.y_nm, s.u_nm, s.u_fb_nm, s.u_ff_nm, s.xi_nm,
        static_cast<unsigned>(s.axis), static_cast<unsigned long long>(s.cycle),
        static_cast<unsigned>(s.statusword), static_cast<unsigned>(s.flags & 1u),
        static_cast<unsigned>((s.flags >> 1) & 1u), static_cast<unsigned>(s.afc_mode),
        static_cast<double>(s.wakeup_late_us),
        static_cast<double>(s.turnaround_us), static_cast<int>(s.sample_age_cycles),
        static_cast<int>(s.late_sample_cycles));
    if (n >= 0 && torque_actual_) n = std::fprintf(file_, ",%.5f", s.torque_actual_nm);
    if (n >= 0) n = std::fputc('\n', file_);
    if (n < 0) write_errors_.fetch_add(1);
    else rows_.fetch_add(1);
  }
  if (file_) std::fflush(file_);
}

void TelemetryWriter::run() {
  while (!stop_.load()) {
    drain();
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}

}  // namespace hdtorque::daemon
