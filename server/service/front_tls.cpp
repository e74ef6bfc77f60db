#include "service/front_tls.hpp"

#include <openssl/err.h>

#include <string>

#include "common/error.hpp"

namespace hbake::service::front {
namespace {

std::string openssl_error() {
  std::string out;
  while (const unsigned long e = ERR_get_error()) {
    char buf[256];
    ERR_error_string_n(e, buf, sizeof buf);
    if (!out.empty()) out += "; ";
    out += buf;
  }
  return out.empty() ? "unknown error" : out;
}

// TLS 1.2 suites: ECDHE key exchange with AES-GCM or ChaCha20-Poly1305, for ECDSA and RSA
// certificates, in the order of Mozilla's "intermediate" configuration.
constexpr char kTls12Ciphers[] =
    "ECDHE-ECDSA-AES128-GCM-SHA256:ECDHE-RSA-AES128-GCM-SHA256:"
    "ECDHE-ECDSA-AES256-GCM-SHA384:ECDHE-RSA-AES256-GCM-SHA384:"
    "ECDHE-ECDSA-CHACHA20-POLY1305:ECDHE-RSA-CHACHA20-POLY1305";

}  // namespace

SSL_CTX* load_tls_context(const TlsFiles& tls) {
  if (tls.cert.empty() != tls.key.empty())
    throw Error(ErrorCode::io, "TLS needs both --tls-cert and --tls-key");
  if (tls.cert.empty()) return nullptr;
  SSL_CTX* ctx = SSL_CTX_new(TLS_server_method());
  if (!ctx) throw Error(ErrorCode::io, "TLS: " + openssl_error());
  SSL_CTX_set_min_proto_version(ctx, TLS1_2_VERSION);
  SSL_CTX_set_mode(ctx, SSL_MODE_ACCEPT_MOVING_WRITE_BUFFER | SSL_MODE_ENABLE_PARTIAL_WRITE);
  // Our order, not the client's; no TLS-level compression (CRIME); TLS 1.2 only with forward
  // secret AEAD suites (TLS 1.3's are all AEAD: OpenSSL's default list).
  SSL_CTX_set_options(ctx, SSL_OP_CIPHER_SERVER_PREFERENCE | SSL_OP_NO_COMPRESSION);
  std::string why;
  if (SSL_CTX_set_cipher_list(ctx, kTls12Ciphers) != 1)
    why = "cannot set the cipher list: " + openssl_error();
  else if (SSL_CTX_use_certificate_chain_file(ctx, tls.cert.c_str()) != 1)
    why = "cannot load certificate '" + tls.cert + "': " + openssl_error();
  else if (SSL_CTX_use_PrivateKey_file(ctx, tls.key.c_str(), SSL_FILETYPE_PEM) != 1)
    why = "cannot load private key '" + tls.key + "': " + openssl_error();
  else if (SSL_CTX_check_private_key(ctx) != 1)
    why = "the key '" + tls.key + "' does not match the certificate '" + tls.cert + "'";
  if (!why.empty()) {
    SSL_CTX_free(ctx);
    throw Error(ErrorCode::io, "TLS: " + why);
  }
  return ctx;
}

}  // namespace hbake::service::front
