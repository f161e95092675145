#include "base/json.h"

#include <algorithm>
#include <cstdint>
#include <iterator>
#include <utility>

#include "base/file.h"

namespace rapid::base {

namespace {

using Json = nlohmann::json;

std::string shownPointer(const std::string& pointer) {
  return pointer.empty() ? "/" : pointer;
}

std::string listed(std::initializer_list<std::string_view> items) {
  std::string s;
  for (const std::string_view item : items) {
    if (!s.empty()) s += ", ";
    s += quote(item);
  }
  return s;
}

// ---------------------------------------------------------------------------------------------
// Position tracking. nlohmann's iterator input adapter dereferences each character exactly once,
// in order, so an iterator that reports its reads tells where every token starts: the first
// character after a SAX event that is neither white space nor a separator (',' ':').

struct ReadTracker {
  std::size_t token_start = 0;  // offset of the current token's first character
  bool in_gap = true;           // no token character read since the last SAX event
  char separator = 0;           // ',' or ':' read in the gap
  char last_char = 0;

  void onRead(std::size_t offset, char c) {
    last_char = c;
    if (!in_gap) return;
    if (c == ' ' || c == '\t' || c == '\n' || c == '\r') return;
    if (c == ',' || c == ':') {
      separator = c;
      return;
    }
    token_start = offset;
    in_gap = false;
  }
  void onEvent() {
    in_gap = true;
    separator = 0;
  }
};

class TrackingIterator {
 public:
  using iterator_category = std::input_iterator_tag;
  using value_type = char;
  using difference_type = std::ptrdiff_t;
  using pointer = const char*;
  using reference = const char&;

  TrackingIterator(const char* begin, const char* at, ReadTracker* tracker)
      : begin_(begin), at_(at), tracker_(tracker) {}
  reference operator*() const {
    tracker_->onRead(static_cast<std::size_t>(at_ - begin_), *at_);
    return *at_;
  }
  TrackingIterator& operator++() {
    ++at_;
    return *this;
  }
  TrackingIterator operator++(int) {
    TrackingIterator old = *this;
    ++at_;
    return old;
  }
  bool operator==(const TrackingIterator& other) const { return at_ == other.at_; }
  bool operator!=(const TrackingIterator& other) const { return at_ != other.at_; }

 private:
  const char* begin_;
  const char* at_;
  ReadTracker* tracker_;
};

// ---------------------------------------------------------------------------------------------
// The SAX handler: builds the DOM (as nlohmann's own DOM parser does), keeps the pointer of
// every value and its offset, refuses duplicate keys and deep nesting, and on a syntax error
// says what the grammar expected at that point.

class Builder {
 public:
  Builder(std::string_view text, ReadTracker& tracker, Json& root,
          std::map<std::string, std::size_t>& offsets)
      : text_(text), tracker_(tracker), root_(root), offsets_(offsets) {}

  bool null() { return put(Json(nullptr)); }
  bool boolean(bool v) { return put(Json(v)); }
  bool number_integer(Json::number_integer_t v) { return putNumber(Json(v)); }
  bool number_unsigned(Json::number_unsigned_t v) { return putNumber(Json(v)); }
  bool number_float(Json::number_float_t v, const Json::string_t& /*text*/) {
    return putNumber(Json(v));
  }
  bool string(Json::string_t& v) { return put(Json(std::move(v))); }
  bool binary(Json::binary_t& /*v*/) { return put(Json()); }  // not produced by the JSON parser

  bool start_object(std::size_t /*elements*/) { return open(Json::object()); }
  bool start_array(std::size_t /*elements*/) { return open(Json::array()); }
  bool end_object() { return close(); }
  bool end_array() { return close(); }

  bool key(Json::string_t& k) {
    Frame& f = frames_.back();
    const std::string pointer = f.pointer + "/" + jsonPointerToken(k);
    if (f.node->contains(k)) {
      const TextPosition first = textPosition(text_, offsets_.at(pointer));
      return refuse(tracker_.token_start, pointer,
                    "each key once (first at line " + std::to_string(first.line) + ")",
                    "a second " + quote(k));
    }
    f.key = k;
    f.state = State::kAfterKey;
    tracker_.onEvent();
    return true;
  }

  bool parse_error(std::size_t position, const std::string& /*last_token*/,
                   const nlohmann::detail::exception& ex) {
    // A lexer error (a bad literal, string or number) carries nlohmann's explanation and points
    // at the offending character; a grammar error points at the unexpected token.
    // (nlohmann's own last_token accumulates structural characters, so the text is cut here.)
    const std::string what = ex.what();
    const std::size_t detail_at = what.find(" - invalid ");
    const bool lexer_error = detail_at != std::string::npos;
    std::string got = "end of input";
    std::size_t offset = text_.size();
    if (!tracker_.in_gap) {
      offset = tracker_.token_start;
      // The whole token, and for a lexer error at least up to the character it stopped at.
      std::size_t end = tokenEnd(tracker_.token_start);
      if (lexer_error) end = std::max(end, std::min(position, text_.size()));
      got = quote(text_.substr(offset, end - offset));
      if (lexer_error) {
        const std::size_t detail_end = what.find("; last read", detail_at);
        got += " (" + what.substr(detail_at + 3, detail_end - detail_at - 3) + ")";
        if (position > 0) offset = std::min(position - 1, text_.size());
      }
    }
    error_ = Error{offset, errorPointer(), expectedHere(), got};
    return false;
  }

  struct Error {
    std::size_t offset = 0;
    std::string pointer, expected, got;
  };
  [[nodiscard]] const std::optional<Error>& error() const { return error_; }

 private:
  enum class State { kAfterOpen, kAfterKey, kAfterValue };
  struct Frame {
    Json* node;
    std::string pointer;
    State state = State::kAfterOpen;
    std::string key;  // objects: the key whose value comes next
  };

  /// One past the end of the (well-formed) token starting at `start`.
  std::size_t tokenEnd(std::size_t start) const {
    std::size_t i = start;
    if (i >= text_.size()) return i;
    const char c = text_[i];
    if (c == '"') {
      for (++i; i < text_.size() && text_[i] != '"'; ++i) {
        if (text_[i] == '\\') ++i;
      }
      return std::min(i + 1, text_.size());
    }
    auto part_of_word = [](char ch) {
      return (ch >= '0' && ch <= '9') || (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') ||
             ch == '-' || ch == '+' || ch == '.';
    };
    if (!part_of_word(c)) return i + 1;
    while (i < text_.size() && part_of_word(text_[i])) ++i;
    return i;
  }

  std::string nextPointer() const {
    if (frames_.empty()) return "";
    const Frame& f = frames_.back();
    if (f.node->is_object()) return f.pointer + "/" + jsonPointerToken(f.key);
    return f.pointer + "/" + std::to_string(f.node->size());
  }

  /// Places `v` where the grammar is; returns where it went.
  Json* place(Json v) {
    offsets_[nextPointer()] = tracker_.token_start;
    if (frames_.empty()) {
      root_ = std::move(v);
      root_done_ = true;
      return &root_;
    }
    Frame& f = frames_.back();
    f.state = State::kAfterValue;
    if (f.node->is_object()) return &((*f.node)[f.key] = std::move(v));
    f.node->push_back(std::move(v));
    return &f.node->back();
  }

  bool put(Json v) {
    place(std::move(v));
    tracker_.onEvent();
    return true;
  }

  /// A number is the one token read with a character of lookahead: a ',' or ':' read right after
  /// it belongs to the gap that follows.
  bool putNumber(Json v) {
    put(std::move(v));
    if (tracker_.last_char == ',' || tracker_.last_char == ':') {
      tracker_.separator = tracker_.last_char;
    }
    return true;
  }

  bool open(Json container) {
    const std::string pointer = nextPointer();
    if (frames_.size() >= kMaxJsonDepth) {
      return refuse(tracker_.token_start, pointer,
                    "at most " + std::to_string(kMaxJsonDepth) + " nested levels",
                    "a deeper " + std::string(container.is_object() ? "object" : "array"));
    }
    Json* node = place(std::move(container));
    frames_.push_back(Frame{node, pointer, State::kAfterOpen, {}});
    tracker_.onEvent();
    return true;
  }

  bool close() {
    frames_.pop_back();
    tracker_.onEvent();
    return true;
  }

  bool refuse(std::size_t offset, std::string pointer, std::string expected, std::string got) {
    error_ = Error{offset, std::move(pointer), std::move(expected), std::move(got)};
    return false;
  }

  /// The value being read when the syntax broke: the member after its key, else the container.
  std::string errorPointer() const {
    if (frames_.empty()) return "";
    const Frame& f = frames_.back();
    if (f.state == State::kAfterKey) return nextPointer();
    return f.pointer;
  }

  std::string expectedHere() const {
    if (frames_.empty()) return root_done_ ? "the end of the input" : "a JSON value";
    const Frame& f = frames_.back();
    const bool comma = tracker_.separator == ',';
    if (f.node->is_object()) {
      switch (f.state) {
        case State::kAfterOpen:
          return "a key string or '}'";
        case State::kAfterKey:
          return tracker_.separator == ':' ? "a JSON value" : "':'";
        case State::kAfterValue:
          return comma ? "a key string" : "',' or '}'";
      }
    }
    if (f.state == State::kAfterOpen) return "a JSON value or ']'";
    return comma ? "a JSON value" : "',' or ']'";
  }

  std::string_view text_;
  ReadTracker& tracker_;
  Json& root_;
  std::map<std::string, std::size_t>& offsets_;
  std::vector<Frame> frames_;
  bool root_done_ = false;
  std::optional<Error> error_;
};

}  // namespace

std::string jsonPointerToken(std::string_view key) {
  std::string out;
  out.reserve(key.size());
  for (const char c : key) {
    if (c == '~') {
      out += "~0";
    } else if (c == '/') {
      out += "~1";
    } else {
      out += c;
    }
  }
  return out;
}

JsonDocument::JsonDocument(std::string_view text, std::string source)
    : source_(std::move(source)), text_(text) {
  ReadTracker tracker;
  Builder builder(text_, tracker, json_, offsets_);
  const char* begin = text_.data();
  const char* end = begin + text_.size();
  const bool ok = Json::sax_parse(TrackingIterator(begin, begin, &tracker),
                                  TrackingIterator(begin, end, &tracker), &builder);
  if (!ok || builder.error()) {
    Builder::Error e = builder.error().value_or(Builder::Error{text_.size(), "", "JSON", "?"});
    const TextPosition p = textPosition(text_, e.offset);
    throw InputError(source_, p.line, p.column,
                     shownPointer(e.pointer) + ": expected " + e.expected + ", got " + e.got);
  }
}

JsonValue JsonDocument::root() const {
  return JsonValue(this, &json_, "");
}

TextPosition JsonDocument::position(const std::string& pointer) const {
  std::string p = pointer;
  for (;;) {
    if (const auto it = offsets_.find(p); it != offsets_.end())
      return textPosition(text_, it->second);
    if (p.empty()) return {};
    p.erase(p.rfind('/'));
  }
}

JsonDocument readJsonFile(const std::filesystem::path& path) {
  return JsonDocument(readFile(path), path.string());
}

// ---------------------------------------------------------------------------------------------

void JsonValue::fail(std::string_view expected) const {
  fail(expected, describe());
}

void JsonValue::fail(std::string_view expected, std::string_view got) const {
  const TextPosition p = position();
  std::string message = shownPointer(pointer_);
  message += ": expected ";
  message += expected;
  message += ", got ";
  message += got;
  throw InputError(document_->source(), p.line, p.column, std::move(message));
}

std::string JsonValue::describe() const {
  const Json& j = *node_;
  if (j.is_string()) return quote(j.get_ref<const std::string&>());
  if (j.is_number_float()) return shortestDecimal(j.get<double>());
  std::string text = j.dump();
  if (text.size() > kQuoteMaxBytes) {
    text.resize(kQuoteMaxBytes);
    text += "...";
  }
  return text;
}

JsonValue JsonValue::child(const std::string& key, const Json& node) const {
  return JsonValue(document_, &node, pointer_ + "/" + jsonPointerToken(key));
}

JsonValue JsonValue::object() const {
  if (!node_->is_object()) fail("an object");
  return *this;
}

std::optional<JsonValue> JsonValue::find(std::string_view key) const {
  (void)object();
  const auto it = node_->find(key);
  if (it == node_->end()) return std::nullopt;
  return child(std::string(key), *it);
}

JsonValue JsonValue::at(std::string_view key, std::string_view expected) const {
  if (auto v = find(key)) return *std::move(v);
  const std::string pointer = pointer_ + "/" + jsonPointerToken(key);
  const TextPosition p = position();
  throw InputError(document_->source(), p.line, p.column,
                   pointer + ": expected " + std::string(expected) + ", got nothing (missing)");
}

void JsonValue::onlyKeys(std::initializer_list<std::string_view> known,
                         UnderscoreKeys underscore) const {
  (void)object();
  for (const auto& [key, value] : node_->items()) {
    if (underscore == UnderscoreKeys::kComments && key.starts_with('_')) continue;
    bool ok = false;
    for (const std::string_view k : known) ok = ok || key == k;
    if (!ok) child(key, value).fail("a key among " + listed(known), "unknown key " + quote(key));
  }
}

std::vector<std::pair<std::string, JsonValue>> JsonValue::members() const {
  (void)object();
  std::vector<std::pair<std::string, JsonValue>> out;
  for (const auto& [key, value] : node_->items()) out.emplace_back(key, child(key, value));
  return out;
}

std::vector<JsonValue> JsonValue::elements() const {
  if (!node_->is_array()) fail("an array");
  std::vector<JsonValue> out;
  out.reserve(node_->size());
  for (std::size_t i = 0; i < node_->size(); ++i) {
    out.push_back(JsonValue(document_, &(*node_)[i], pointer_ + "/" + std::to_string(i)));
  }
  return out;
}

double JsonValue::number(const Range& range) const {
  if (!node_->is_number()) fail(range.describe());
  const double v = node_->get<double>();
  if (!range.contains(v)) fail(range.describe());
  return v;
}

std::int64_t JsonValue::integer(const Range& range) const {
  const Range whole = range.integer();
  // 2^63 as a double: integral doubles at or beyond it have no int64.
  constexpr double kInt64Limit = 9223372036854775808.0;
  if (node_->is_number_unsigned()) {
    const auto v = node_->get<std::uint64_t>();
    if (v > static_cast<std::uint64_t>(INT64_MAX) || !whole.contains(static_cast<double>(v))) {
      fail(whole.describe());
    }
    return static_cast<std::int64_t>(v);
  }
  if (node_->is_number_integer()) {  // read exactly, also beyond 2^53
    const auto v = node_->get<std::int64_t>();
    if (!whole.contains(static_cast<double>(v))) fail(whole.describe());
    return v;
  }
  const double v = number(whole);
  if (!(v >= -kInt64Limit && v < kInt64Limit)) fail(whole.describe());
  return static_cast<std::int64_t>(v);
}

bool JsonValue::boolean() const {
  if (!node_->is_boolean()) fail("true or false");
  return node_->get<bool>();
}

std::string JsonValue::string() const {
  if (!node_->is_string()) fail("a string");
  return node_->get<std::string>();
}

void JsonValue::expectString(std::string_view expected) const {
  if (!node_->is_string() || node_->get_ref<const std::string&>() != expected) {
    fail(quote(expected));
  }
}

std::size_t JsonValue::oneOf(std::initializer_list<std::string_view> choices) const {
  if (node_->is_string()) {
    const auto& s = node_->get_ref<const std::string&>();
    std::size_t i = 0;
    for (const std::string_view c : choices) {
      if (s == c) return i;
      ++i;
    }
  }
  fail("one of " + listed(choices));
}

}  // namespace rapid::base
