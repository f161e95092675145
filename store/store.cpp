#include "store/store.h"

#include <openssl/evp.h>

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
    static constexpr char kHex[] = "0123456789abcdef";
    std::string out(2 * std::size_t{n}, '\0');
    for (unsigned int i = 0; i < n; ++i) {
      out[2 * i] = kHex[digest[i] >> 4U];
      out[2 * i + 1] = kHex[digest[i] & 0xFU];
    }
    return out;
  }

 private:
  struct Free {
    void operator()(EVP_MD_CTX* c) const { EVP_MD_CTX_free(c); }
  };
  std::unique_ptr<EVP_MD_CTX, Free> ctx_;
};

/// True when trialContentHash would hash `bytes` unchanged: no BOM, no CR, a final LF.
bool isNormalForm(std::string_view bytes) {
  return !bytes.starts_with(kUtf8Bom) && (bytes.empty() || bytes.back() == '\n') &&
         bytes.find('\r') == std::string_view::npos;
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

std::string trialContentHash(std::string_view bytes) {
  if (isNormalForm(bytes)) return sha256Hex(bytes);
  std::string_view body = bytes;
  if (body.starts_with(kUtf8Bom)) body.remove_prefix(kUtf8Bom.size());
  // The normal form, hashed piece by piece (no copy): CRLF -> LF, a CR ending the file -> LF
  // (the trial reader takes both as a line end), any other CR kept.
  Sha256 h;
  std::size_t start = 0;
  for (;;) {
    const std::size_t cr = body.find('\r', start);
    if (cr == std::string_view::npos) {
      h.update(body.substr(start));
      break;
    }
    if (cr + 1 == body.size()) {
      h.update(body.substr(start, cr - start));
      h.update("\n");
      break;
    }
    const bool crlf = body[cr + 1] == '\n';
    h.update(body.substr(start, cr - start + (crlf ? 0 : 1)));
    start = cr + 1;
  }
  if (!body.empty() && body.back() != '\n' && body.back() != '\r') h.update("\n");
  return h.hex();
}

void prepareTrialBytes(std::string_view bytes, const daq::TrialTokens& tokens,
                       PreparedTrialBytes& out) {
  out.size = static_cast<std::int64_t>(bytes.size());
  out.sha256 = sha256Hex(bytes);
  out.content_sha256 = isNormalForm(bytes) ? out.sha256 : trialContentHash(bytes);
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

std::unique_ptr<Store> openStore(const std::filesystem::path& location) {
  return std::make_unique<SqliteStore>(location);
}

}  // namespace rapid::store
