#include "store/store.h"

#include <openssl/evp.h>
#include <xxhash.h>

#include <array>
#include <cstdint>
#include <cstdlib>
#include <memory>

#include "daq/trial_file.h"
#include "store/sqlite_store.h"
#include "store/trial_codec.h"

namespace rapid::store {

namespace {

constexpr std::string_view kUtf8Bom = "\xEF\xBB\xBF";

/// `n` bytes as lower-case hex, two digits each: how both digests are written.
std::string lowerHex(const unsigned char* bytes, std::size_t n) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out(2 * n, '\0');
  for (std::size_t i = 0; i < n; ++i) {
    out[2 * i] = kHex[bytes[i] >> 4U];
    out[2 * i + 1] = kHex[bytes[i] & 0xFU];
  }
  return out;
}

/// SHA-256 over pieces, through OpenSSL's EVP interface (SHA-NI or AVX2 code chosen at run time).
class Sha256 {
 public:
  Sha256() : ctx_(EVP_MD_CTX_new()) {
    if (!ctx_ || EVP_DigestInit_ex(ctx_.get(), EVP_sha256(), nullptr) != 1) {
      throw StoreError("SHA-256 is not available from OpenSSL's libcrypto");
    }
  }
  void update(std::string_view piece) {
    if (!piece.empty()) EVP_DigestUpdate(ctx_.get(), piece.data(), piece.size());
  }
  std::string hex() {
    std::array<unsigned char, EVP_MAX_MD_SIZE> digest{};
    unsigned int n = 0;
    EVP_DigestFinal_ex(ctx_.get(), digest.data(), &n);
    return lowerHex(digest.data(), n);
  }

 private:
  struct Free {
    void operator()(EVP_MD_CTX* c) const { EVP_MD_CTX_free(c); }
  };
  std::unique_ptr<EVP_MD_CTX, Free> ctx_;
};

/// XXH3-128 over pieces (libxxhash's streaming state: the same hash as one XXH3_128bits call
/// over the pieces put together).
class Xxh128 {
 public:
  Xxh128() : state_(XXH3_createState()) {
    if (!state_ || XXH3_128bits_reset(state_.get()) != XXH_OK) {
      throw StoreError("XXH3-128 could not be set up (libxxhash)");
    }
  }
  void update(std::string_view piece) {
    if (!piece.empty()) (void)XXH3_128bits_update(state_.get(), piece.data(), piece.size());
  }
  std::string hex() const { return canonicalHex(XXH3_128bits_digest(state_.get())); }

  /// The canonical form, high half first, as xxh128sum prints it.
  static std::string canonicalHex(XXH128_hash_t hash) {
    XXH128_canonical_t canonical;
    XXH128_canonicalFromHash(&canonical, hash);
    return lowerHex(canonical.digest, sizeof canonical.digest);
  }

 private:
  struct Free {
    void operator()(XXH3_state_t* s) const { XXH3_freeState(s); }
  };
  std::unique_ptr<XXH3_state_t, Free> state_;
};

/// Feeds trialNormalForm(bytes) to `sink` piece by piece, without building it: the BOM dropped,
/// CRLF -> LF, a CR ending the file -> LF (the trial reader takes both as a line end), any
/// other CR kept, a final LF added when missing.
template <typename Sink>
void forEachNormalFormPiece(std::string_view bytes, Sink&& sink) {
  std::string_view body = bytes;
  if (body.starts_with(kUtf8Bom)) body.remove_prefix(kUtf8Bom.size());
  std::size_t start = 0;
  for (;;) {
    const std::size_t cr = body.find('\r', start);
    if (cr == std::string_view::npos) {
      sink(body.substr(start));
      break;
    }
    if (cr + 1 == body.size()) {
      sink(body.substr(start, cr - start));
      sink("\n");
      break;
    }
    const bool crlf = body[cr + 1] == '\n';
    sink(body.substr(start, cr - start + (crlf ? 0 : 1)));
    start = cr + 1;
  }
  if (!body.empty() && body.back() != '\n' && body.back() != '\r') sink("\n");
}

}  // namespace

std::filesystem::path defaultDatabasePath() {
  // XDG Base Directory spec: a relative XDG_DATA_HOME is invalid and must be ignored.
  const char* xdg = std::getenv("XDG_DATA_HOME");
  if (xdg != nullptr && *xdg != '\0' && std::filesystem::path(xdg).is_absolute()) {
    return std::filesystem::path(xdg) / "rapid" / "rapid.db";
  }
  const char* home = std::getenv("HOME");
  if (home == nullptr || *home == '\0') {
    throw StoreError("neither XDG_DATA_HOME nor HOME is set; pass --db PATH");
  }
  return std::filesystem::path(home) / ".local" / "share" / "rapid" / "rapid.db";
}

std::string sha256Hex(std::string_view bytes) {
  Sha256 h;
  h.update(bytes);
  return h.hex();
}

std::string xxh128Hex(std::string_view bytes) {
  return Xxh128::canonicalHex(XXH3_128bits(bytes.data(), bytes.size()));
}

bool isTrialNormalForm(std::string_view bytes) {
  return !bytes.starts_with(kUtf8Bom) && (bytes.empty() || bytes.back() == '\n') &&
         bytes.find('\r') == std::string_view::npos;
}

std::string trialNormalForm(std::string_view bytes) {
  if (isTrialNormalForm(bytes)) return std::string(bytes);
  std::string out;
  out.reserve(bytes.size() + 1);
  forEachNormalFormPiece(bytes, [&](std::string_view piece) { out += piece; });
  return out;
}

std::string trialContentXxh128(std::string_view bytes) {
  if (isTrialNormalForm(bytes)) return xxh128Hex(bytes);
  Xxh128 h;
  forEachNormalFormPiece(bytes, [&](std::string_view piece) { h.update(piece); });
  return h.hex();
}

std::string trialContentSha256(std::string_view bytes) {
  if (isTrialNormalForm(bytes)) return sha256Hex(bytes);
  Sha256 h;
  forEachNormalFormPiece(bytes, [&](std::string_view piece) { h.update(piece); });
  return h.hex();
}

void prepareTrialBytes(std::string_view bytes, const daq::TrialTokens& tokens,
                       PreparedTrialBytes& out) {
  out.size = static_cast<std::int64_t>(bytes.size());
  out.xxh128 = xxh128Hex(bytes);
  // One pass for what rapid writes: a file in normal form is its own normal form.
  out.content_xxh128 = isTrialNormalForm(bytes) ? out.xxh128 : trialContentXxh128(bytes);
  if (tokens.valid) {
    out.codec = std::string(kTrialColumnsCodec);
    compressTrialTokens(tokens, out.blob);
  } else {
    out.codec = std::string(kTrialCodec);
    compressTrialBytes(bytes, out.blob);
  }
}

void prepareTrialBytes(std::string_view bytes, PreparedTrialBytes& out) {
  // Tokenised by the one trial reader; bytes it refuses are still stored, as text.
  daq::TrialTokens tokens;
  try {
    (void)daq::parseTrial(bytes, "", tokens);
  } catch (const daq::TrialFormatError&) {
    tokens.clear();
  }
  prepareTrialBytes(bytes, tokens, out);
}

PreparedTrialBytes prepareTrialBytes(std::string_view bytes) {
  PreparedTrialBytes p;
  prepareTrialBytes(bytes, p);
  return p;
}

std::unique_ptr<Store> openStore(const std::filesystem::path& location,
                                 const MigrationObserver& on_long_migration) {
  SqliteStore::Options options;
  options.on_long_migration = on_long_migration;
  return std::make_unique<SqliteStore>(location, options);
}

}  // namespace rapid::store
