#include "base/format.h"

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

}  // namespace

std::string quote(std::string_view s) {
  std::size_t cut = s.size();
  if (cut > kQuoteMaxBytes) {
    cut = kQuoteMaxBytes;
    while (cut > 0 && isContinuationByte(s[cut])) --cut;  // keep whole characters
  }
  std::string out;
  out.reserve(cut + 8);
  out.push_back('"');
  for (const char c : s.substr(0, cut)) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '"' || c == '\\') {
      out.push_back('\\');
      out.push_back(c);
    } else if (c == '\n') {
      out.append("\\n");
    } else if (c == '\t') {
      out.append("\\t");
    } else if (c == '\r') {
      out.append("\\r");
    } else if (u < 0x20U || u == 0x7FU) {
      constexpr std::string_view kHex = "0123456789abcdef";
      out.append("\\u00");
      out.push_back(kHex[u >> 4U]);
      out.push_back(kHex[u & 0xFU]);
    } else {
      out.push_back(c);
    }
  }
  out.push_back('"');
  if (cut < s.size()) out.append("...");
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
