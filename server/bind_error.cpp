#include "server/bind_error.h"

#include <boost/system/error_code.hpp>

namespace testbed::server {

std::string bind_error_message(std::string_view socket, std::string_view flag,
                               const std::string& address, unsigned short port,
                               const boost::system::error_code& ec) {
  namespace errc = boost::system::errc;
  const std::string where =
      (address.find(':') != std::string::npos ? "[" + address + "]" : address) + ":" +
      std::to_string(port);
  std::string cause;
  if (ec == errc::address_in_use)
    cause = " (probably another testbed-server: stop it, or give this one another " +
            std::string(flag) + "; 0 picks a free port)";
  else if (ec == errc::permission_denied)
    cause = " (ports below 1024 need privileges: choose another " + std::string(flag) + ")";
  else if (ec == errc::address_not_available)
    cause = " (not an address of this machine: check --bind)";
  return "cannot bind the " + std::string(socket) + " socket to " + where + ": " + ec.message() +
         cause;
}

}  // namespace testbed::server
