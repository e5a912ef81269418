#include "rpc/channel.h"

#include <fstream>
#include <sstream>

namespace granlab::rpc {

Result<std::shared_ptr<grpc::ChannelCredentials>> channel_credentials(bool tls, const std::string& ca_cert_file) {
  if (!tls && ca_cert_file.empty()) return grpc::InsecureChannelCredentials();
  grpc::SslCredentialsOptions so;
  if (!ca_cert_file.empty()) {
    std::ifstream in(ca_cert_file, std::ios::binary);
    if (!in) return Status::Io("--ca-cert: cannot read '" + ca_cert_file + "'");
    std::stringstream ss;
    ss << in.rdbuf();
    so.pem_root_certs = ss.str();
    if (so.pem_root_certs.find("-----BEGIN CERTIFICATE-----") == std::string::npos)
      return Status::InvalidArgument("--ca-cert: '" + ca_cert_file + "' holds no PEM certificate");
  }
  return grpc::SslCredentials(so);
}

}  // namespace granlab::rpc
