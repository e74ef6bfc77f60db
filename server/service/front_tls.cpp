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

}  // namespace

SSL_CTX* load_tls_context(const TlsFiles& tls) {
  if (tls.cert.empty() != tls.key.empty())
    throw Error(ErrorCode::io, "TLS needs both --tls-cert and --tls-key");
  if (tls.cert.empty()) return nullptr;
  SSL_CTX* ctx = SSL_CTX_new(TLS_server_method());
  if (!ctx) throw Error(ErrorCode::io, "TLS: " + openssl_error());
  SSL_CTX_set_min_proto_version(ctx, TLS1_2_VERSION);
  SSL_CTX_set_mode(ctx, SSL_MODE_ACCEPT_MOVING_WRITE_BUFFER | SSL_MODE_ENABLE_PARTIAL_WRITE);
  std::string why;
  if (SSL_CTX_use_certificate_chain_file(ctx, tls.cert.c_str()) != 1)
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
