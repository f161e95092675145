#include "daq/usb_protocol.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <string_view>
#include <vector>

#include "electrical/firmware/wire.h"

namespace rapid::daq::usb {
namespace {

using Bytes = std::vector<std::uint8_t>;
using ::testing::HasSubstr;

Bytes cobs(const Bytes& in) {
  Bytes out(in.size() + in.size() / 254 + 2);
  out.resize(rw_cobs_encode(in.data(), in.size(), out.data()));
  return out;
}

Bytes uncobs(const Bytes& in) {
  Bytes out(in.size() + 1);
  out.resize(rw_cobs_decode(in.data(), in.size(), out.data(), out.size()));
  return out;
}

TEST(UsbWire, Crc16IsCcittFalse) {
  // The catalogue check value of CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF): "123456789".
  const std::string_view check = "123456789";
  Bytes b(check.begin(), check.end());
  EXPECT_EQ(crc16(b), 0x29B1);
  EXPECT_EQ(crc16({}), 0xFFFF);
}

TEST(UsbWire, CobsMatchesThePublishedExamples) {
  // Cheshire & Baker's scheme, the worked examples of its common description.
  EXPECT_EQ(cobs({0x00}), (Bytes{0x01, 0x01}));
  EXPECT_EQ(cobs({0x00, 0x00}), (Bytes{0x01, 0x01, 0x01}));
  EXPECT_EQ(cobs({0x00, 0x11, 0x00}), (Bytes{0x01, 0x02, 0x11, 0x01}));
  EXPECT_EQ(cobs({0x11, 0x22, 0x00, 0x33}), (Bytes{0x03, 0x11, 0x22, 0x02, 0x33}));
  EXPECT_EQ(cobs({0x11, 0x22, 0x33, 0x44}), (Bytes{0x05, 0x11, 0x22, 0x33, 0x44}));
  EXPECT_EQ(cobs({0x11, 0x00, 0x00, 0x00}), (Bytes{0x02, 0x11, 0x01, 0x01, 0x01}));
  Bytes run254(254);
  for (std::size_t i = 0; i < run254.size(); ++i) run254[i] = static_cast<std::uint8_t>(i + 1);
  Bytes expect254{0xFF};
  expect254.insert(expect254.end(), run254.begin(), run254.end());
  EXPECT_EQ(cobs(run254), expect254);
  Bytes run255 = run254;
  run255.push_back(0xFF);
  Bytes expect255 = expect254;
  expect255.push_back(0x02);
  expect255.push_back(0xFF);
  EXPECT_EQ(cobs(run255), expect255);
}

TEST(UsbWire, CobsRoundTripsAndNeverEmitsZero) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 500; ++trial) {
    Bytes in(static_cast<std::size_t>(rng() % 300));
    for (auto& b : in) b = (rng() % 4 == 0) ? 0 : static_cast<std::uint8_t>(rng());
    const Bytes enc = cobs(in);
    EXPECT_EQ(std::count(enc.begin(), enc.end(), 0), 0);
    EXPECT_LE(enc.size(), in.size() + 1 + in.size() / 254);
    EXPECT_EQ(uncobs(enc), in);
  }
}

TEST(UsbWire, CobsDecodeRefusesBrokenInput) {
  Bytes out(16);
  const Bytes runs_past_end{0x05, 0x11, 0x22};
  EXPECT_EQ(rw_cobs_decode(runs_past_end.data(), runs_past_end.size(), out.data(), out.size()), 0U);
  const Bytes has_zero{0x03, 0x11, 0x00};
  EXPECT_EQ(rw_cobs_decode(has_zero.data(), has_zero.size(), out.data(), out.size()), 0U);
  const Bytes too_long{0x05, 0x11, 0x22, 0x33, 0x44};
  EXPECT_EQ(rw_cobs_decode(too_long.data(), too_long.size(), out.data(), 3), 0U);
}

Bytes tickPacket(std::uint32_t tick, std::int32_t encoder) {
  Bytes p(1 + RW_TICK_LEN, 0);
  p[0] = RW_TICK;
  rw_put_u16(&p[1 + RW_TICK_RUN_ID], 7);
  rw_put_u32(&p[1 + RW_TICK_TICK], tick);
  rw_put_u32(&p[1 + RW_TICK_ENCODER], static_cast<std::uint32_t>(encoder));
  rw_put_u16(&p[1 + RW_TICK_CURRENT], 8000);
  rw_put_u16(&p[1 + RW_TICK_SUPPLY], 9000);
  p[1 + RW_TICK_SAMPLES] = 16;
  p[1 + RW_TICK_LEVEL] = 40;
  p[1 + RW_TICK_FLAGS] = RW_TICKF_HELD;
  return p;
}

TEST(UsbFrameReader, SplitsAStreamInAnyPieces) {
  Bytes stream{0x00, 0x00};  // idle delimiters first
  for (std::uint32_t k = 0; k < 5; ++k) {
    const Bytes f = encodeFrame(tickPacket(k, -static_cast<std::int32_t>(k) * 1000));
    stream.insert(stream.end(), f.begin(), f.end());
  }
  FrameReader reader;
  std::vector<FrameReader::Frame> frames;
  for (const std::uint8_t b : stream) reader.feed(std::span<const std::uint8_t>(&b, 1), frames);
  ASSERT_EQ(frames.size(), 5U);
  for (std::uint32_t k = 0; k < 5; ++k) {
    ASSERT_EQ(frames[k].status, FrameReader::Status::kPacket);
    const auto m = parseDevicePacket(frames[k].packet);
    const auto& t = std::get<Tick>(m);
    EXPECT_EQ(t.tick, k);
    EXPECT_EQ(t.encoder, -static_cast<std::int32_t>(k) * 1000);
    EXPECT_EQ(t.run_id, 7);
    EXPECT_EQ(t.current_sum, 8000);
    EXPECT_EQ(t.supply_sum, 9000);
    EXPECT_EQ(t.samples, 16);
    EXPECT_EQ(t.level, 40);
    EXPECT_EQ(t.flags, RW_TICKF_HELD);
  }
}

TEST(UsbFrameReader, ACorruptedByteCostsOneFrameOnly) {
  Bytes stream;
  for (std::uint32_t k = 0; k < 3; ++k) {
    const Bytes f = encodeFrame(tickPacket(k, 0));
    stream.insert(stream.end(), f.begin(), f.end());
  }
  const std::size_t frame_len = stream.size() / 3;
  stream[frame_len + 5] ^= 0x10;  // inside the second frame
  FrameReader reader;
  std::vector<FrameReader::Frame> frames;
  reader.feed(stream, frames);
  ASSERT_EQ(frames.size(), 3U);
  EXPECT_EQ(frames[0].status, FrameReader::Status::kPacket);
  EXPECT_NE(frames[1].status, FrameReader::Status::kPacket);  // a code byte or a data byte
  EXPECT_EQ(frames[2].status, FrameReader::Status::kPacket);

  // A damaged data byte (no zero in the packet: every byte after the first code is data) is
  // what the CRC catches.
  Bytes no_zeros(20);
  for (std::size_t i = 0; i < no_zeros.size(); ++i) no_zeros[i] = static_cast<std::uint8_t>(i + 1);
  Bytes bad = encodeFrame(no_zeros);
  bad[3] ^= 0x01;
  frames.clear();
  FrameReader r1;
  r1.feed(bad, frames);
  ASSERT_EQ(frames.size(), 1U);
  EXPECT_EQ(frames[0].status, FrameReader::Status::kBadCrc);

  // A lost byte (the delimiter of the first frame) merges two frames: one bad frame, then
  // the reader is in step again.
  Bytes dropped = stream;
  dropped.erase(dropped.begin() + static_cast<std::ptrdiff_t>(frame_len - 1));
  frames.clear();
  FrameReader r2;
  r2.feed(dropped, frames);
  ASSERT_EQ(frames.size(), 2U);
  EXPECT_NE(frames[0].status, FrameReader::Status::kPacket);
  EXPECT_EQ(frames[1].status, FrameReader::Status::kPacket);
}

TEST(UsbFrameReader, AnOverlongFrameIsDroppedToTheNextDelimiter) {
  Bytes stream(200, 0x55);
  stream.push_back(0);
  const Bytes good = encodeFrame(tickPacket(9, 1));
  stream.insert(stream.end(), good.begin(), good.end());
  FrameReader reader;
  std::vector<FrameReader::Frame> frames;
  reader.feed(stream, frames);
  ASSERT_EQ(frames.size(), 2U);
  EXPECT_EQ(frames[0].status, FrameReader::Status::kBadFrame);
  EXPECT_EQ(std::get<Tick>(parseDevicePacket(frames[1].packet)).tick, 9U);
}

TEST(UsbProtocol, WrongLengthsAndTypesAreProtocolErrors) {
  Bytes short_tick = tickPacket(0, 0);
  short_tick.pop_back();
  EXPECT_THAT([&] { (void)parseDevicePacket(short_tick); },
              ::testing::ThrowsMessage<ProtocolError>(HasSubstr("TICK packet with 19 payload")));
  EXPECT_THROW((void)parseDevicePacket(Bytes{0x42}), ProtocolError);
  EXPECT_THROW((void)parseDevicePacket(Bytes{}), ProtocolError);
}

TEST(UsbProtocol, HostPacketsHaveTheDocumentedLayout) {
  EXPECT_EQ(helloPacket(5), (Bytes{RW_HELLO, 5, RW_PROTOCOL_VERSION}));
  EXPECT_EQ(configPacket(1, 20000, false, 3, 250, 122),
            (Bytes{RW_CONFIG, 1, 0x20, 0x4E, RW_MODE_LOOKAHEAD, 0xFA, 0x00, 122, 0, 3}));
  const std::int16_t duties[2] = {32767, -1};
  EXPECT_EQ(dutiesPacket(2, 0x0102, 0x01020304, duties),
            (Bytes{RW_DUTIES, 2, 0x02, 0x01, 0x04, 0x03, 0x02, 0x01, 2, 0xFF, 0x7F, 0xFF, 0xFF}));
  EXPECT_EQ(stopPacket(9), (Bytes{RW_STOP, 9}));
  const std::vector<std::int16_t> too_many(17, 0);
  EXPECT_THROW((void)dutiesPacket(0, 0, 0, too_many), std::invalid_argument);
}

TEST(UsbProtocol, DutyOnTheWireAndAsApplied) {
  EXPECT_EQ(dutyToWire(1.0), 32767);
  EXPECT_EQ(dutyToWire(-1.0), -32767);
  EXPECT_EQ(dutyToWire(0.0), 0);
  EXPECT_THROW((void)dutyToWire(1.0001), std::invalid_argument);
  EXPECT_THROW((void)dutyToWire(std::nan("")), std::invalid_argument);
  // The firmware's integer rounding gives the nearest of its 500 steps for every wire value
  // (checked against floating point).
  for (int w = -32767; w <= 32767; ++w) {
    const double expected = std::round(std::abs(w) * 500.0 / 32767.0) / 500.0;
    ASSERT_DOUBLE_EQ(std::abs(appliedDuty(static_cast<std::int16_t>(w), 499)), expected) << w;
  }
  EXPECT_DOUBLE_EQ(appliedDuty(dutyToWire(0.5), 499), 0.5);
  EXPECT_DOUBLE_EQ(appliedDuty(dutyToWire(-0.3), 499), -0.3);
}

TEST(UsbProtocol, ReasonsAreNamed) {
  EXPECT_THAT(stopReasonText(RW_STOP_HOST_SILENT, 250), HasSubstr("no valid packet for 250 ms"));
  EXPECT_THAT(stopReasonText(RW_STOP_UNDERRUN, 77), HasSubstr("duties ran out"));
  EXPECT_THAT(stopReasonText(RW_STOP_OVERCURRENT, 130), HasSubstr("over-current"));
  EXPECT_THAT(errorCodeText(RW_ERR_VERSION, 1), HasSubstr("speaks 1"));
  EXPECT_EQ(resetCauseText(RW_RESET_WATCHDOG | RW_RESET_EXTERNAL), "external reset, watchdog");
}

}  // namespace
}  // namespace rapid::daq::usb
