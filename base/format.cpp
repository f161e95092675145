#include "base/format.h"

#include <algorithm>
#include <array>
#include <charconv>

namespace rapid::base {

std::string shortestDecimal(double v) {
  std::array<char, 32> buf{};
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  return {buf.data(), r.ptr};
}

namespace {

bool isContinuationByte(char c) {
  return (static_cast<unsigned char>(c) & 0xC0U) == 0x80U;
}

/// Bytes of the well-formed UTF-8 character at the start of `s` (RFC 3629: no overlong form, no
/// surrogate, nothing past U+10FFFF), 0 when it does not start with one.
std::size_t utf8CharacterBytes(std::string_view s) {
  const auto byte = [&](std::size_t i) { return static_cast<unsigned char>(s[i]); };
  const unsigned lead = byte(0);
  std::size_t n = 0;
  unsigned low = 0x80U, high = 0xBFU;  // the range of the second byte
  if (lead >= 0xC2U && lead <= 0xDFU) {
    n = 2;
  } else if (lead >= 0xE0U && lead <= 0xEFU) {
    n = 3;
    if (lead == 0xE0U) low = 0xA0U;   // overlong below U+0800
    if (lead == 0xEDU) high = 0x9FU;  // the surrogates U+D800..U+DFFF
  } else if (lead >= 0xF0U && lead <= 0xF4U) {
    n = 4;
    if (lead == 0xF0U) low = 0x90U;   // overlong below U+10000
    if (lead == 0xF4U) high = 0x8FU;  // past U+10FFFF
  } else {
    return 0;
  }
  if (s.size() < n || byte(1) < low || byte(1) > high) return 0;
  for (std::size_t i = 2; i < n; ++i) {
    if (!isContinuationByte(s[i])) return 0;
  }
  return n;
}

}  // namespace

std::string quote(std::string_view s) {
  constexpr std::string_view kHex = "0123456789abcdef";
  std::string out;
  out.reserve(std::min(s.size(), kQuoteMaxBytes) + 8);
  out.push_back('"');
  std::size_t i = 0;
  while (i < s.size()) {
    const char c = s[i];
    const auto u = static_cast<unsigned char>(c);
    // A character is kept whole or left out: the cut is never inside a UTF-8 sequence.
    const std::size_t character =
        u < 0x80U ? 1 : std::max<std::size_t>(utf8CharacterBytes(s.substr(i)), 1);
    if (i + character > kQuoteMaxBytes) break;
    if (u >= 0x80U) {
      if (character > 1) {
        out.append(s.substr(i, character));
      } else {
        // Not part of a well-formed UTF-8 character (a binary file's byte, Latin-1 text): as
        // \xNN, so that the message stays valid UTF-8 on a terminal, in a log and in --json.
        out.append("\\x");
        out.push_back(kHex[u >> 4U]);
        out.push_back(kHex[u & 0xFU]);
      }
    } else if (c == '"' || c == '\\') {
      out.push_back('\\');
      out.push_back(c);
    } else if (c == '\n') {
      out.append("\\n");
    } else if (c == '\t') {
      out.append("\\t");
    } else if (c == '\r') {
      out.append("\\r");
    } else if (u < 0x20U || u == 0x7FU) {
      out.append("\\u00");
      out.push_back(kHex[u >> 4U]);
      out.push_back(kHex[u & 0xFU]);
    } else {
      out.push_back(c);
    }
    i += character;
  }
  out.push_back('"');
  if (i < s.size()) out.append("...");
  return out;
}

TextPosition textPosition(std::string_view text, std::size_t offset) {
  TextPosition p;
  const std::size_t end = offset < text.size() ? offset : text.size();
  for (std::size_t i = 0; i < end; ++i) {
    if (text[i] == '\n') {
      ++p.line;
      p.column = 1;
    } else if (!isContinuationByte(text[i])) {
      ++p.column;
    }
  }
  return p;
}

}  // namespace rapid::base
