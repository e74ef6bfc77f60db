// The HTTP front's TLS: the server context made from the PEM files (TLS 1.2 and later, the
// server's cipher order, TLS 1.2 with ECDHE and AEAD suites only, no compression).
#pragma once

#include <openssl/ssl.h>

#include "service/front_limits.hpp"

namespace hbake::service::front {

// The context for `tls`, or null when both are empty (plain HTTP); the caller frees it.
// Throws Error(io) when only one is given or they cannot be loaded.
SSL_CTX* load_tls_context(const TlsFiles& tls);

}  // namespace hbake::service::front
