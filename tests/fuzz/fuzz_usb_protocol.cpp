// Fuzz target: the USB bench's wire decoder (daq/usb_protocol.h), what the host runs on every
// byte a device (or a corrupted cable) sends. Checked beyond "no crash, no sanitizer report":
// - the frames found do not depend on how the bytes were split into reads (the input's first
//   byte picks the read sizes);
// - every frame that passes the CRC re-encodes (encodeFrame) to bytes that decode to the same
//   packet;
// - a packet is either a device message or refused with ProtocolError, nothing else.

#include <algorithm>
#include <cstdint>
#include <span>
#include <variant>
#include <vector>

#include "daq/usb_protocol.h"
#include "tests/fuzz/fuzz_oracle.h"

namespace {

using rapid::daq::usb::FrameReader;
using rapid::fuzz::check;

bool sameFrames(const std::vector<FrameReader::Frame>& a,
                const std::vector<FrameReader::Frame>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (a[i].status != b[i].status || a[i].packet != b[i].packet) return false;
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace usb = rapid::daq::usb;
  if (size == 0) return 0;
  const std::size_t chunk = 1 + data[0] % 17;
  const std::span<const std::uint8_t> stream(data + 1, size - 1);

  std::vector<FrameReader::Frame> whole, pieces;
  FrameReader at_once, piecewise;
  at_once.feed(stream, whole);
  for (std::size_t at = 0; at < stream.size(); at += chunk) {
    piecewise.feed(stream.subspan(at, std::min(chunk, stream.size() - at)), pieces);
  }
  check(sameFrames(whole, pieces), "frames depend on how the bytes were split");

  for (const auto& frame : whole) {
    if (frame.status != FrameReader::Status::kPacket) continue;
    check(!frame.packet.empty(), "an empty packet passed the CRC");
    const std::vector<std::uint8_t> encoded = usb::encodeFrame(frame.packet);
    std::vector<FrameReader::Frame> again;
    FrameReader fresh;
    fresh.feed(encoded, again);
    check(again.size() == 1 && again[0].status == FrameReader::Status::kPacket &&
              again[0].packet == frame.packet,
          "a decoded packet does not survive encodeFrame and decoding");
    try {
      const usb::DeviceMessage message = usb::parseDevicePacket(frame.packet);
      // The texts the backend puts into abort reasons, for whatever values arrived.
      if (const auto* stopped = std::get_if<usb::Stopped>(&message)) {
        check(!usb::stopReasonText(stopped->reason, stopped->detail).empty(), "empty stop text");
      } else if (const auto* error = std::get_if<usb::ErrorReply>(&message)) {
        check(!usb::errorCodeText(error->code, error->detail).empty(), "empty error text");
      } else if (const auto* boot = std::get_if<usb::Boot>(&message)) {
        check(!usb::resetCauseText(boot->cause).empty(), "empty reset-cause text");
      }
      (void)usb::packetTypeName(frame.packet[0]);
    } catch (const usb::ProtocolError& e) {
      check(e.what()[0] != '\0', "ProtocolError with an empty message");
    }
  }
  return 0;
}
