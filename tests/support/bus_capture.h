// A test's own view of a CAN bus: one raw SocketCAN socket on an interface, read by a thread into
// memory. Every frame gets two receive stamps — CLOCK_MONOTONIC taken by the thread right after the
// read (comparable with the test's own clock), and the kernel's stamp from when the frame was queued
// to the socket (SO_TIMESTAMPNS, CLOCK_REALTIME: intervals between frames stay right even when a
// starved thread reads them late) — and the socket's cumulative drop count (SO_RXQ_OVFL) as it stood when the frame was received, so
// a test can tell which parts of a capture are complete: frames were lost between two captured
// frames exactly when their drop counts differ. The receive buffer is forced to 8 MiB so that a
// starved thread (user-mode Linux under load) loses as little as possible — but it can still lose,
// and a test that asserts "exactly one per cycle" must look at the drop counts.
// The same socket also sends frames (fault injection).
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace hdtorque::test {

struct CapturedFrame {
  std::int64_t t_ns = 0;       // CLOCK_MONOTONIC when the capture thread read it
  std::int64_t kernel_ns = 0;  // CLOCK_REALTIME when the kernel queued it (SO_TIMESTAMPNS); 0: none
  std::uint32_t id = 0;      // 11-bit (or 29-bit when extended) identifier
  bool extended = false;
  bool rtr = false;
  std::uint8_t len = 0;
  std::uint8_t data[8] = {};
  std::uint32_t drops = 0;   // frames the socket had dropped (overflow) before this one, cumulative
  // The little-endian 16-bit value at data[at], data[at + 1] (CANopen byte order; at <= 6).
  std::uint16_t u16(std::size_t at) const {
    return static_cast<std::uint16_t>(data[at] | (data[at + 1] << 8));
  }
};

class BusCapture {
 public:
  // Opens and binds the socket and starts the thread; ok() tells whether that worked.
  // receive_buffer_bytes: SO_RCVBUFFORCE (SO_RCVBUF without the privilege); the default holds some
  // 10,000 frames. A tiny one provokes drops, to see a test's overflow handling at work.
  explicit BusCapture(const std::string& iface, int receive_buffer_bytes = kDefaultReceiveBuffer);
  static constexpr int kDefaultReceiveBuffer = 8 << 20;
  ~BusCapture();
  BusCapture(const BusCapture&) = delete;
  BusCapture& operator=(const BusCapture&) = delete;

  bool ok() const { return fd_ >= 0; }
  // Why not ok(): the failing call, the interface and the errno text.
  const std::string& error() const { return error_; }

  // A copy of everything captured so far, in order of receipt.
  // frames() and size() first settle(): the capture thread may lag behind the bus (a loaded
  // machine, user-mode Linux), and what the kernel already queued for this socket belongs to it.
  std::vector<CapturedFrame> frames() const;
  std::size_t size() const;
  // Drops counted by the socket so far (the newest frame's count).
  std::uint32_t drops() const;
  // Waits, at most timeout_ms, until the socket's receive queue is empty and no frame is between
  // the socket and frames() (seen twice, 1 ms apart).
  void settle(int timeout_ms = 2000) const;

  // Sends a standard data frame of bytes.size() (at most 8) bytes; false if the write failed.
  bool send(std::uint32_t id, std::initializer_list<std::uint8_t> bytes);

 private:
  bool open_socket();
  void receive_loop();
  std::string iface_;
  int receive_buffer_bytes_;
  std::string error_;
  int fd_ = -1;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  mutable std::mutex mu_;
  std::atomic<int> in_flight_{0};  // a frame read from the socket, not yet in frames_
  std::vector<CapturedFrame> frames_;
};

// CiA 301 SYNC: COB-ID 0x080, no data or a one-byte counter.
bool is_sync(const CapturedFrame& f);

// One SYNC cycle of a capture: the SYNC at frames[sync] and what followed it up to the next SYNC
// (frames[end], or frames.size() for the last one). complete: a next SYNC was captured and the socket
// dropped nothing from this SYNC up to it, so every frame of the cycle is in [sync + 1, end).
struct SyncWindow {
  std::size_t sync = 0;
  std::size_t end = 0;
  bool complete = false;
};

// The SYNC cycles of frames[from...].
std::vector<SyncWindow> sync_windows(const std::vector<CapturedFrame>& frames, std::size_t from = 0);

}  // namespace hdtorque::test
